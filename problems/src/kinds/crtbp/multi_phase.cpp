// Multi-phase CRTBP transfers (kinds/crtbp/multi_phase.hpp).
#include <spiral/kinds/crtbp/multi_phase.hpp>

#include <cmath>
#include <limits>
#include <stdexcept>

namespace spiral::problems {

CrtbpMultiPhaseProblem::CrtbpMultiPhaseProblem(const CrtbpSpec& spec) : spec_(spec), units_(crtbp_units(spec)) {
  if (spec.phases.size() < 2) throw std::invalid_argument("CrtbpMultiPhaseProblem: two or more phases");
  check_crtbp_spec(spec, "CrtbpMultiPhaseProblem");
  std::vector<PhaseStages> stages;
  for (int i = 0; i <= last(); ++i) {
    const CrtbpPhaseSpec& p = spec.phases[static_cast<std::size_t>(i)];
    if (!(p.tof_days > 0) || p.stages < 1)
      throw std::invalid_argument("CrtbpMultiPhaseProblem: every phase needs a positive time of flight and stages");
    if (p.free_tof && !(p.tof_min_days > 0 && p.tof_min_days <= p.tof_days && p.tof_days <= p.tof_max_days))
      throw std::invalid_argument("CrtbpMultiPhaseProblem: a free duration needs 0 < min <= tof_days <= max");
    auto map = make_crtbp_stage_map(spec, units_, p.stages, p.free_tof, i == last() && spec.free_phase);
    if (i > 0) map = std::make_shared<const PaddedStageMap>(map, nx);  // x_{i,0} in w_i
    stages.push_back({map, p.free_tof ? 1.0 : units_.days_nd(p.tof_days) / p.stages, p.stages});
  }
  set_phases(std::move(stages));
  x0_ = crtbp_propagate_ballistic(spec, spec.departure_orbit, spec.departure_phase_days);
  xt_ = crtbp_propagate_ballistic(spec, spec.arrival_orbit, spec.arrival_phase_days);
  add_crtbp_stage_terms(spec, units_, cost_);
}

int CrtbpMultiPhaseProblem::time_variables(int i) const {
  return (spec_.phases[static_cast<std::size_t>(i)].free_tof ? 1 : 0) + (i == last() && spec_.free_phase ? 1 : 0);
}

ddp::PhaseDims CrtbpMultiPhaseProblem::dims(int i) const {
  const int nw = time_variables(i) + (i > 0 ? nx : 0);
  return {nx, nu, nw, i == last() ? 6 : nx, spec_.phases[static_cast<std::size_t>(i)].stages};
}

void CrtbpMultiPhaseProblem::initial_state(int i, const ddp::VectorXd& w, ddp::VectorExpansion& out, bool derivs) const {
  out.resize(nx, static_cast<int>(w.size()));
  if (i == 0) {
    out.value << x0_, 1.0;  // m_0 = 1 MU
    return;
  }
  const int off = time_variables(i);
  out.value = w.segment(off, nx);  // eq. 7.5
  if (derivs) out.jac.middleCols(off, nx).setIdentity();
}

void CrtbpMultiPhaseProblem::stage_cost(int i, int k, const ddp::VectorXd& x, const ddp::VectorXd& u,
                                        const ddp::VectorXd& w, ddp::ScalarExpansion& out, bool derivs) const {
  const PhaseStages& p = phase_stages(i);
  const CrtbpPhaseSpec& ph = spec_.phases[static_cast<std::size_t>(i)];
  evaluate_crtbp_stage_cost(cost_, {k, k * p.dtau, units_.days_nd(ph.tof_days) / ph.stages}, x, u,
                            static_cast<int>(w.size()), out, derivs);
}

void CrtbpMultiPhaseProblem::phase_objective(int i, const ddp::VectorXd& y, ddp::ScalarExpansion& out,
                                             bool derivs) const {
  out.resize(static_cast<int>(y.size()));
  if (i != last()) return;  // eq. 7.6b
  out.value = -y[6];        // eq. 7.6a
  if (derivs) out.grad[6] = -1.0;
}

void CrtbpMultiPhaseProblem::phase_constraints(int i, const ddp::VectorXd& y, ddp::VectorExpansion& out,
                                               bool derivs) const {
  if (i != last()) {
    // y = [x_{i,N} (7), w_i, x_{i+1,0} (7), w_{i+1}]: continuity (eq. 7.6d).
    out.resize(nx, static_cast<int>(y.size()));
    const int next = nx + dims(i).nw;
    out.value = y.head(nx) - y.segment(next, nx);
    if (derivs) {
      out.jac.leftCols(nx).setIdentity();
      out.jac.middleCols(next, nx) = -Eigen::MatrixXd::Identity(nx, nx);
    }
    return;
  }
  // Eq. 7.6c, or 7.2 with tau after the duration in w.
  crtbp_target_constraints(spec_, units_, xt_, y, spec_.free_phase ? nx + time_variables(i) - 1 : -1, out, derivs);
}

void CrtbpMultiPhaseProblem::parameter_bounds(int i, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const {
  constexpr double inf = std::numeric_limits<double>::infinity();
  lo.setConstant(-inf);
  hi.setConstant(inf);
  const CrtbpPhaseSpec& p = spec_.phases[static_cast<std::size_t>(i)];
  const int j = crtbp_time_bounds(units_, p.free_tof, p.tof_min_days, p.tof_max_days, i == last() ? &spec_ : nullptr,
                                  lo, hi);
  if (i > 0) {
    // The phase's initial mass: positive, and never above m_0. Why the upper bound: the
    // objective gains from every unit of mass the later phase starts with, and with
    // Sigma = I the first steps raised m_1,0 to 1.35 m_0 from the thesis' two-phase DRO
    // iterate, and the solve stalled there with ||psi|| 0.5 (an unbounded mass is no
    // spacecraft's).
    lo[j + 6] = 1e-3;
    hi[j + 6] = 1.0;
  }
}

void CrtbpMultiPhaseProblem::parameter_scaling(int i, Eigen::Ref<ddp::VectorXd> d) const {
  d.setOnes();
  if (i > 0) d[time_variables(i) + 6] = spec_.mass_parameter_scaling;  // m_{i,0} in x_{i,0} (eq. 7.5)
}

ddp::Trajectory CrtbpMultiPhaseProblem::first_iterate() const {
  ddp::Trajectory t(spec_.phases.size());
  for (int i = 0; i <= last(); ++i) {
    const CrtbpPhaseSpec& p = spec_.phases[static_cast<std::size_t>(i)];
    ddp::PhaseTrajectory& a = t[static_cast<std::size_t>(i)];
    a.u.resize(nu, p.stages);
    a.u.row(0).setConstant(p.throttle);
    a.u.row(1).setConstant(p.yaw_deg * M_PI / 180.0);
    a.u.row(2).setConstant(p.pitch_deg * M_PI / 180.0);
    const ddp::PhaseDims d = dims(i);
    a.w.resize(d.nw);
    int j = 0;
    if (p.free_tof) a.w[j++] = units_.days_nd(p.tof_days);
    if (i == last() && spec_.free_phase) a.w[j++] = units_.days_nd(spec_.arrival_phase_days);
    if (i > 0) a.w.segment(j, nx) << (p.guess_at_target ? xt_ : p.guess_state), 1.0;
    a.lambda.setZero(d.nc);
  }
  return t;
}

std::vector<double> CrtbpMultiPhaseProblem::phase_durations_days(const ddp::Trajectory& t) const {
  std::vector<double> d;
  for (int i = 0; i <= last(); ++i) {
    const CrtbpPhaseSpec& p = spec_.phases[static_cast<std::size_t>(i)];
    d.push_back(p.free_tof ? units_.time_days(t[static_cast<std::size_t>(i)].w[0]) : p.tof_days);
  }
  return d;
}

double CrtbpMultiPhaseProblem::target_phase_days(const ddp::Trajectory& t) const {
  if (!spec_.free_phase) return spec_.arrival_phase_days;
  const auto& w = t[static_cast<std::size_t>(last())].w;
  return units_.time_days(w[time_variables(last()) - 1]);
}

}  // namespace spiral::problems
