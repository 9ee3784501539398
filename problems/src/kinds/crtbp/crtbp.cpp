// The CRTBP transfer problem and its config schema (kinds/crtbp/crtbp.hpp).
#include <spiral/kinds/crtbp/crtbp.hpp>

#include <spiral/dynamics/dual2.hpp>
#include <spiral/dynamics/rk8.hpp>
#include <spiral/io/continuation.hpp>
#include <spiral/phase/cartesian_controls.hpp>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <tuple>

namespace spiral::problems {

namespace {
// The ballistic flow over dt (TU, either sign), adaptive RK8(7) at rtol 1e-13.
CrtbpVec6 ballistic_flow(double mu, const CrtbpVec6& x0, double dt) {
  if (dt == 0.0) return x0;
  CrtbpThrust m;
  m.mu = mu;  // thrust 0: ballistic, the mass constant
  Eigen::Matrix<double, 7, 1> x, x1;
  x << x0, 1.0;
  rk87_adaptive(m, x, Eigen::Vector3d::Zero(), 0.0, dt, 1e-13, 1e-15, x1);
  return x1.head<6>();
}
}  // namespace

CrtbpVec6 crtbp_propagate_ballistic(const CrtbpSpec& spec, const CrtbpVec6& x0, double days) {
  return ballistic_flow(spec.mu, x0, days * kDay_s / spec.time_s);
}

// Two settings differ from the solver's defaults (the Earth-Mars ones), chosen on
// tools/bench/crtbp_settings.sh: 16 transfers (the single-phase ones of sec. 7.3 up to
// 87.5 days from their thesis first iterates, variants in phase, time of flight and
// thrust, and the multi-phase ones), each solved with the 8 combinations of D (eq. 7.7
// or the identity), Delta_0 (0.1 or 0.01) and model_error_floor (1 or 0.1). This one
// converged on 10, every single-phase thesis case at the best mass any combination
// found; the thesis' radius with the library's floor on 6; the best, floor 1, on 11 at
// worse masses. With Delta_0 = 0.1 the first steps from a ballistic halo iterate (||psi||
// 0.6) leave the region where the model holds and the solve stalls at the minimum
// radius; the lower floor judges a step by |ER| rather than by the sum of the predicted
// changes, which the multiplier steps inflate while ||psi|| is large. The built-in
// portfolio (crtbp_builtin_portfolio) takes the defaults to 13. (CHANGELOG.md has the table.)
ddp::Options crtbp_default_solver_options() {
  ddp::Options o;
  o.feasibility_tolerance = 1e-7;  // sec. 7.3
  o.optimality_tolerance = 1e-8;
  o.control_scaling = {1.0, 1.0 / std::numbers::pi, 1.0 / std::numbers::pi};  // eq. 7.7
  o.trust_region_initial = 0.01;
  o.model_error_floor = 0.1;
  return o;
}

Units crtbp_units(const CrtbpSpec& s) {
  Units u;
  u.du_km = s.length_km;
  u.tu_s = s.time_s;
  u.mu_kg = s.mass_kg;
  u.gm_km3_s2 = u.gm_unit();
  return u;
}

void check_crtbp_spec(const CrtbpSpec& spec, const char* who) {
  const auto fail = [who](const std::string& what) { throw std::invalid_argument(std::string(who) + ": " + what); };
  if (!(spec.mu > 0.0 && spec.mu < 0.5) || !(spec.length_km > 0) || !(spec.time_s > 0))
    fail("mu in (0, 0.5), length and time units positive");
  if (!(spec.mass_kg > 0) || !(spec.thrust_n > 0) || !(spec.isp_s > 0) || spec.steps_per_stage < 1)
    fail("mass, thrust, Isp and steps per stage must be positive");
  if (!(spec.earth_distance_min_km >= 0) || !(spec.moon_distance_min_km >= 0) || !(spec.distance_penalty >= 0))
    fail("minimum distances and their weight must not be negative");
  if (spec.free_phase &&
      !(spec.phase_min_days <= spec.arrival_phase_days && spec.arrival_phase_days <= spec.phase_max_days))
    fail("a free phase needs phase_min_days <= phase_days <= phase_max_days");
  if (spec.cartesian() && !(spec.mass_leak > 0.0)) fail("the mass leak eps_T must be positive");
  if (!(spec.energy_homotopy >= 0.0 && spec.energy_homotopy <= 1.0) || (spec.cartesian() && spec.energy_homotopy != 0.0))
    fail("the energy homotopy needs a throttle and epsilon in [0, 1]");
}

CrtbpTransferProblem::CrtbpTransferProblem(const CrtbpSpec& spec) : spec_(spec), units_(crtbp_units(spec)) {
  check_crtbp_spec(spec, "CrtbpTransferProblem");
  if (!(spec.tof_days > 0) || spec.stages < 1)
    throw std::invalid_argument("CrtbpTransferProblem: time of flight and stages must be positive");
  if (spec.free_tof && !(spec.tof_min_days > 0 && spec.tof_min_days <= spec.tof_days && spec.tof_days <= spec.tof_max_days))
    throw std::invalid_argument("CrtbpTransferProblem: a free t_f needs 0 < tof_min_days <= tof_days <= tof_max_days");
  if (!spec.phases.empty()) throw std::invalid_argument("CrtbpTransferProblem: one phase (CrtbpMultiPhaseProblem for more)");
  if (spec.minimum_time && !spec.free_tof) throw std::invalid_argument("CrtbpTransferProblem: minimum time needs a free t_f");
  if (spec.minimum_time) {
    objective_index_ = nx;  // w = [t_f, ...]
    objective_sign_ = 1.0;
  }
  model_ = crtbp_rsw_model(spec, units_);
  nw_ = spec.time_variables();
  set_stages(make_crtbp_stage_map(spec, units_, spec.stages, spec.free_tof, spec.free_phase),
             spec.free_tof ? 1.0 : units_.days_nd(spec.tof_days) / spec.stages);
  x0_ = crtbp_propagate_ballistic(spec, spec.departure_orbit, spec.departure_phase_days);
  xt_ = crtbp_propagate_ballistic(spec, spec.arrival_orbit, spec.arrival_phase_days);
  add_crtbp_stage_terms(spec, units_, cost_);
}

void add_crtbp_stage_terms(const CrtbpSpec& spec, const Units& units, StageCost<kCrtbpNx, kCrtbpNu>& cost) {
  if (spec.cartesian()) cost.add<ThrustNormPenaltyTerm>(spec.thrust_norm_weight);
  if (spec.energy_homotopy > 0.0) {  // checked by check_crtbp_spec
    const CrtbpThrust m = crtbp_rsw_model(spec, units);
    cost.add<ThrottleEnergyTerm>(spec.energy_homotopy, m.thrust / m.exhaust_velocity);
  }
  // Eq. 7.1: r_1 about the Earth at (-mu, 0, 0), r_2 about the Moon at (1 - mu, 0, 0).
  cost.add<DistancePenaltyTerm>("earth_distance_min", -spec.mu, units.length_nd(spec.earth_distance_min_km),
                                spec.distance_penalty);
  cost.add<DistancePenaltyTerm>("moon_distance_min", 1.0 - spec.mu, units.length_nd(spec.moon_distance_min_km),
                                spec.distance_penalty);
}

void evaluate_crtbp_stage_cost(const StageCost<kCrtbpNx, kCrtbpNu>& cost, const StageAt& at, const ddp::VectorXd& x,
                               const ddp::VectorXd& u, int nw, ddp::ScalarExpansion& out, bool derivs) {
  constexpr int nx = kCrtbpNx, nu = kCrtbpNu;
  std::array<double, nx> xs;
  std::array<double, nu> us;
  for (int i = 0; i < nx; ++i) xs[static_cast<std::size_t>(i)] = x[i];
  for (int i = 0; i < nu; ++i) us[static_cast<std::size_t>(i)] = u[i];
  if (nw == 0) {
    cost.evaluate(at, xs, us, out, derivs);
    return;
  }
  // The terms are over [x, u] and do not depend on w. One scratch expansion per thread,
  // sized once (no allocation per stage).
  thread_local ddp::ScalarExpansion xu;
  cost.evaluate(at, xs, us, xu, derivs);
  out.resize(nx + nu + nw);
  out.value = xu.value;
  if (derivs) {
    out.grad.head(nx + nu) = xu.grad;
    out.hess.topLeftCorner(nx + nu, nx + nu) = xu.hess;
  }
}

void CrtbpTransferProblem::initial_state(int, const ddp::VectorXd& w, ddp::VectorExpansion& out, bool) const {
  out.resize(nx, static_cast<int>(w.size()));
  out.value.head(6) = x0_;
  out.value[6] = 1.0;  // m_0 = 1 MU
}

ddp::VectorXd CrtbpTransferProblem::initial_parameters() const {
  ddp::VectorXd w(nw_);
  int i = 0;
  if (spec_.free_tof) w[i++] = units_.days_nd(spec_.tof_days);
  if (spec_.free_phase) w[i++] = units_.days_nd(spec_.arrival_phase_days);
  return w;
}

CrtbpSpec CrtbpTransferProblem::fixed_spec(const ddp::VectorXd& w) const {
  CrtbpSpec s = spec_;
  int i = 0;
  if (spec_.free_tof) s.tof_days = units_.time_days(w[i++]);
  if (spec_.free_phase) s.arrival_phase_days = units_.time_days(w[i++]);
  s.free_tof = s.free_phase = false;
  s.minimum_time = false;  // the solution's transfer at its t_f
  return s;
}

void CrtbpTransferProblem::parameter_bounds(int, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const {
  crtbp_time_bounds(units_, spec_.free_tof, spec_.tof_min_days, spec_.tof_max_days, &spec_, lo, hi);
}

int crtbp_time_bounds(const Units& units, bool free_tof, double tof_min_days, double tof_max_days,
                      const CrtbpSpec* free_phase_of, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) {
  int i = 0;
  if (free_tof) {
    lo[i] = units.days_nd(tof_min_days);
    hi[i++] = units.days_nd(tof_max_days);
  }
  if (free_phase_of && free_phase_of->free_phase) {
    lo[i] = units.days_nd(free_phase_of->phase_min_days);
    hi[i++] = units.days_nd(free_phase_of->phase_max_days);
  }
  return i;
}

namespace {
// x_t(tau) of the target orbit and its first and second time derivatives (eq. 7.2-7.3):
// the ballistic flow from `base`, the target at `base_tau` (TU), so that the flow covers
// only the phase change.
void target_at(double mu, const CrtbpVec6& base, double base_tau, double tau, CrtbpVec6& xt, CrtbpVec6& dxt,
               CrtbpVec6& ddxt) {
  xt = ballistic_flow(mu, base, tau - base_tau);
  // x_t' = f(x_t); x_t'' = (df/dx) f, the derivative of f along f by a one-seed jet.
  using D = ad::Dual2<1>;
  std::array<double, 7> xa{};
  for (int i = 0; i < 6; ++i) xa[static_cast<std::size_t>(i)] = xt[i];
  xa[6] = 1.0;
  std::array<double, 3> a;
  crtbp_ballistic(xa, mu, a);
  dxt << xt.tail<3>(), a[0], a[1], a[2];
  std::array<D, 7> xd;
  for (int i = 0; i < 7; ++i) {
    xd[static_cast<std::size_t>(i)] = D(xa[static_cast<std::size_t>(i)]);
    if (i < 6) xd[static_cast<std::size_t>(i)].g[0] = dxt[i];
  }
  std::array<D, 3> ad;
  crtbp_ballistic(xd, mu, ad);
  ddxt << a[0], a[1], a[2], ad[0].g[0], ad[1].g[0], ad[2].g[0];
}
}  // namespace

void crtbp_target_constraints(const CrtbpSpec& spec, const Units& units, const CrtbpVec6& target,
                              const ddp::VectorXd& y, int tau_index, ddp::VectorExpansion& out, bool derivs) {
  out.resize(6, static_cast<int>(y.size()));
  if (tau_index < 0) {
    out.value = y.head(6) - target;  // eq. 7.4b
    if (derivs) out.jac.leftCols(6).setIdentity();
    return;
  }
  CrtbpVec6 xt, dxt, ddxt;
  target_at(spec.mu, target, units.days_nd(spec.arrival_phase_days), y[tau_index], xt, dxt, ddxt);
  out.value = y.head(6) - xt;  // eq. 7.2
  if (derivs) {
    out.jac.leftCols(6).setIdentity();
    out.jac.col(tau_index) = -dxt;
    for (int i = 0; i < 6; ++i) out.hess[static_cast<std::size_t>(i)](tau_index, tau_index) = -ddxt[i];
  }
}

// Measured (CHANGELOG.md): the two-phase DRO of sec. 7.3.3 stalls with Sigma = I and
// converges with a penalty of 100 (not 10); of the 13 single-phase transfers of
// tools/bench/crtbp_settings.sh, the halo over 14 days converged only with
// model_error_floor = 1. Each entry is a whole solve from the first iterate, tried only
// when the ones before it did not converge and re-integrate, so a case the defaults
// solve is solved exactly as without them.
std::vector<PortfolioEntry> crtbp_builtin_portfolio(const ddp::Options& solver) {
  std::vector<PortfolioEntry> out;
  ddp::Options a = solver;
  a.penalty = {100.0};
  out.push_back({"penalty_100", a});
  ddp::Options b = solver;
  b.model_error_floor = 1.0;
  out.push_back({"model_error_floor_1", b});
  return out;
}

CrtbpThrust crtbp_rsw_model(const CrtbpSpec& spec, const Units& units) {
  return CrtbpThrust::from_si(units, spec.mu, spec.thrust_n, spec.isp_s);
}

CrtbpSynodicThrust crtbp_synodic_model(const CrtbpSpec& spec, const Units& units) {
  return CrtbpSynodicThrust::from_si(units, spec.mu, spec.thrust_n, spec.isp_s);
}

CrtbpCartesianThrust crtbp_cartesian_model(const CrtbpSpec& spec, const Units& units) {
  return CrtbpCartesianThrust::from_si(units, spec.mu, spec.thrust_n, spec.isp_s, spec.mass_leak);
}

namespace {
// The model with the time variables as inputs, chosen once (eq. 3.48-3.49 for t_f).
template <class Controls, class Model>
std::shared_ptr<const StageMap> with_time_variables(const Model& model, int stages, int steps, bool free_tof,
                                                    bool free_phase) {
  const auto with = [&]<bool kTf, bool kTau>() {
    CrtbpTimeVariables<Model, kTf, kTau> m{model, stages};
    return make_stage_map<Controls>(m, steps);
  };
  if (free_tof && free_phase) return with.template operator()<true, true>();
  if (free_tof) return with.template operator()<true, false>();
  if (free_phase) return with.template operator()<false, true>();
  return make_stage_map<Controls>(model, steps);
}
}  // namespace

std::shared_ptr<const StageMap> make_crtbp_stage_map(const CrtbpSpec& spec, const Units& units, int stages,
                                                     bool free_tof, bool free_phase) {
  return visit_crtbp_model(spec, units, [&](const auto& model, auto controls) {
    return with_time_variables<typename decltype(controls)::type>(model, stages, spec.steps_per_stage, free_tof,
                                                                  free_phase);
  });
}

void CrtbpTransferProblem::stage_cost(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u,
                                      const ddp::VectorXd&, ddp::ScalarExpansion& out, bool derivs) const {
  evaluate_crtbp_stage_cost(cost_, {k, stage_start(k), stage_duration_nd()}, x, u, nw_, out, derivs);
}

void CrtbpTransferProblem::phase_objective(int, const ddp::VectorXd& y, ddp::ScalarExpansion& out, bool derivs) const {
  out.resize(static_cast<int>(y.size()));
  out.value = objective_sign_ * y[objective_index_];  // eq. 7.4a: -m_f; or t_f
  if (derivs) out.grad[objective_index_] = objective_sign_;
}

void CrtbpTransferProblem::phase_constraints(int, const ddp::VectorXd& y, ddp::VectorExpansion& out,
                                             bool derivs) const {
  // y = [x_N (7), w]; a free tau is w's last entry.
  crtbp_target_constraints(spec_, units_, xt_, y, spec_.free_phase ? nx + nw_ - 1 : -1, out, derivs);
}

// ---------------------------------------------------------------------------------------
// The schema. Each [table] has its reader, called in turn by parse_crtbp_config.
namespace {

void read_system(const ConfigReader& s, CrtbpSpec& spec) {
  spec.mu = s.number_or("mu", spec.mu, Bounds{0.0, 0.5, true, true});
  spec.length_km = s.number_or("length_km", spec.length_km, Bounds::positive());
  spec.time_s = s.number_or("time_s", spec.time_s, Bounds::positive());
  s.reject_unknown();
}

// [phase_1] ... [phase_N] of a multi-phase transfer ([transfer] phases = N): each phase's
// tof_days, stages, free_tof with its bounds, its first iterate's controls (throttle,
// yaw_deg, pitch_deg) and, after the first, its initial state's first iterate
// (initial_state = "target", the default, or six numbers; the mass starts at m_0).
// A free time of flight (sec. 7.2) in `t`: free_tof, and its bounds tof_min_days and
// tof_max_days (by default half and twice tof_days), which must hold tof_days.
void read_free_tof(const ConfigReader& t, double tof_days, bool& free, double& lo, double& hi) {
  free = t.boolean_or("free_tof", false);
  for (const char* key : {"tof_min_days", "tof_max_days"})
    if (!free && t.contains(key)) t.fail(key, "only with " + t.key_path("free_tof") + " = true");
  lo = t.number_or("tof_min_days", 0.5 * tof_days, Bounds::positive());
  hi = t.number_or("tof_max_days", 2.0 * tof_days, Bounds::positive());
  if (free && lo > tof_days) t.fail("tof_min_days", "must be at most " + t.key_path("tof_days"));
  if (free && hi < tof_days) t.fail("tof_max_days", "must be at least " + t.key_path("tof_days"));
}

void read_phase(const ConfigReader& t, int i, CrtbpPhaseSpec& p) {
  p.tof_days = t.number("tof_days", Bounds::positive());
  p.stages = t.integer("stages", Bounds::at_least(1));
  read_free_tof(t, p.tof_days, p.free_tof, p.tof_min_days, p.tof_max_days);
  p.throttle = t.number_or("throttle", 0.0, Bounds::closed(0.0, 1.0));
  p.yaw_deg = t.number_or("yaw_deg", 0.0);
  p.pitch_deg = t.number_or("pitch_deg", 0.0);
  if (i == 0) {
    if (t.contains("initial_state")) t.fail("initial_state", "the first phase starts at [departure]");
  } else if (const toml::node* n = t.node("initial_state"); n && !n->is_string()) {
    const std::vector<double> v = t.numbers("initial_state", 6);
    p.guess_at_target = false;
    for (int a = 0; a < 6; ++a) p.guess_state[a] = v[static_cast<std::size_t>(a)];
  } else if (n) {
    t.one_of("initial_state", {"target"});
  }
  t.reject_unknown();
}

void read_transfer(const ConfigReader& root, const ConfigReader& t, CrtbpConfig& c) {
  CrtbpSpec& s = c.spec;
  const int phases = t.integer_or("phases", 1, Bounds::closed(1, 16));
  if (phases > 1) {
    for (const char* key : {"tof_days", "stages", "free_tof", "tof_min_days", "tof_max_days"})
      if (t.contains(key)) t.fail(key, "with transfer.phases > 1 every [phase_N] sets its own");
    s.phases.resize(static_cast<std::size_t>(phases));
    s.tof_days = 0.0;
    s.stages = 0;
    for (int i = 0; i < phases; ++i) {
      const std::string name = "phase_" + std::to_string(i + 1);
      if (!root.contains(name)) t.fail("phases", "needs a table [" + name + "]");
      CrtbpPhaseSpec& p = s.phases[static_cast<std::size_t>(i)];
      read_phase(root.table(name), i, p);
      s.tof_days += p.tof_days;
      s.stages += p.stages;
    }
    s.mass_parameter_scaling = t.number_or("mass_parameter_scaling", 1.0, Bounds::positive());
  } else {
    if (t.contains("mass_parameter_scaling"))
      t.fail("mass_parameter_scaling", "only with transfer.phases > 1 (a later phase's initial mass)");
    s.tof_days = t.number("tof_days", Bounds::positive());
    s.stages = t.integer("stages", Bounds::at_least(1));
  }
  // The control set (RSW angles about the Moon, angles in the synodic frame, or Cartesian
  // components; dynamics/crtbp.hpp). Cartesian thrust solves once per mass leak eps_T,
  // in the order given, each from the previous solution (sec. 7.3.4: 1e-8, 1e-12, 1e-16).
  s.set_control(t.one_of_or("control", "rsw", kCrtbpControlNames));
  if (!s.cartesian() && t.contains("mass_leak")) t.fail("mass_leak", "only with transfer.control = \"cartesian\"");
  if (!s.cartesian() && t.contains("thrust_norm_weight"))
    t.fail("thrust_norm_weight", "only with transfer.control = \"cartesian\"");
  if (const auto leak = t.optional_number_or_numbers("mass_leak", Bounds{0.0, 1.0, true, false})) c.mass_leaks = *leak;
  if (c.mass_leaks.empty()) c.mass_leaks = {s.mass_leak};
  s.mass_leak = c.mass_leaks.front();
  s.thrust_norm_weight = t.number_or("thrust_norm_weight", s.thrust_norm_weight, Bounds::positive());
  s.steps_per_stage = t.integer_or("steps_per_stage", s.steps_per_stage, Bounds::closed(1, kMaxStepsPerStage));
  c.max_steps_per_stage = read_max_steps_per_stage(t, c.max_steps_per_stage, s.steps_per_stage);
  if (phases == 1) read_free_tof(t, s.tof_days, s.free_tof, s.tof_min_days, s.tof_max_days);
  s.minimum_time = t.one_of_or("objective", "mass", {"mass", "time"}) == "time";
  if (s.minimum_time && phases > 1) t.fail("objective", "\"time\" is for a single-phase transfer");
  if (s.minimum_time && !s.free_tof) t.fail("objective", "\"time\" needs transfer.free_tof = true");
  if (phases > 1 && t.contains("coarse_mesh_factor"))
    t.fail("coarse_mesh_factor", "is for a single-phase transfer (transfer.phases = " + std::to_string(phases) + ")");
  c.coarse_mesh_factor = t.integer_or("coarse_mesh_factor", c.coarse_mesh_factor, Bounds::closed(1, 64));
  t.reject_unknown();
}

// A boundary: a point of a periodic orbit, its initial condition [x, y, z, vx, vy, vz]
// (nondimensional, synodic) propagated ballistically by phase_days.
void read_boundary(const ConfigReader& b, CrtbpVec6& orbit, double& phase_days) {
  const std::vector<double> v = b.numbers("state", 6);
  for (int i = 0; i < 6; ++i) orbit[i] = v[static_cast<std::size_t>(i)];
  if (orbit.head<3>().norm() == 0.0) b.fail("state", "the position must not be the barycentre");
  phase_days = b.number_or("phase_days", 0.0, Bounds::closed(-1000.0, 1000.0));
}

// The moving target (sec. 7.2): the phase free within [phase_min_days, phase_max_days],
// by default phase_days -+ the time of flight.
void read_moving_target(const ConfigReader& a, CrtbpSpec& s) {
  s.free_phase = a.boolean_or("free_phase", false);
  for (const char* key : {"phase_min_days", "phase_max_days"})
    if (!s.free_phase && a.contains(key)) a.fail(key, "only with arrival.free_phase = true");
  s.phase_min_days = a.number_or("phase_min_days", s.arrival_phase_days - s.tof_days, Bounds::closed(-1000.0, 1000.0));
  s.phase_max_days = a.number_or("phase_max_days", s.arrival_phase_days + s.tof_days, Bounds::closed(-1000.0, 1000.0));
  if (s.free_phase && s.phase_min_days > s.arrival_phase_days) a.fail("phase_min_days", "must be at most arrival.phase_days");
  if (s.free_phase && s.phase_max_days < s.arrival_phase_days) a.fail("phase_max_days", "must be at least arrival.phase_days");
}

void read_path(const ConfigReader& p, CrtbpSpec& s) {
  s.earth_distance_min_km = p.number_or("earth_distance_min_km", 0.0, Bounds::non_negative());
  s.moon_distance_min_km = p.number_or("moon_distance_min_km", 0.0, Bounds::non_negative());
  s.distance_penalty = p.number_or("weight", s.distance_penalty, Bounds::positive());
  if (s.earth_distance_min_km >= s.length_km) p.fail("earth_distance_min_km", "must be below the Earth-Moon distance");
  if (s.moon_distance_min_km >= s.length_km) p.fail("moon_distance_min_km", "must be below the Earth-Moon distance");
  p.reject_unknown();
}

}  // namespace

CrtbpConfig parse_crtbp_config(const ConfigDocument& doc) {
  CrtbpConfig c;
  c.source = doc.source;
  c.text = doc.provenance_text;
  const ConfigReader root(doc);
  const ConfigReader problem = root.table("problem");
  problem.one_of("kind", {"crtbp"});
  c.spec.name = problem.optional_string("name").value_or("");
  problem.reject_unknown();
  if (auto s = root.optional_table("system")) read_system(*s, c.spec);
  SpacecraftConfig sc;
  read_spacecraft(root.table("spacecraft"), sc);
  c.spec.mass_kg = sc.mass_kg;
  c.spec.thrust_n = sc.thrust_n;
  c.spec.isp_s = sc.isp_s;
  read_transfer(root, root.table("transfer"), c);
  const ConfigReader dep = root.table("departure"), arr = root.table("arrival");
  read_boundary(dep, c.spec.departure_orbit, c.spec.departure_phase_days);
  dep.reject_unknown();
  read_boundary(arr, c.spec.arrival_orbit, c.spec.arrival_phase_days);
  read_moving_target(arr, c.spec);
  arr.reject_unknown();
  if (auto p = root.optional_table("path")) read_path(*p, c.spec);
  if (auto g = root.optional_table("initial_guess")) {
    read_initial_guess(*g, c.initial_guess);
    if (!c.spec.phases.empty())
      for (const char* key : {"throttle", "yaw_deg", "pitch_deg"})
        if (g->contains(key)) g->fail(key, "with transfer.phases > 1 each [phase_N] has its own first iterate");
  }
  if (c.spec.cartesian()) {
    // Eq. 7.8: the Cartesian components are scaled alike (1: they are thrust over its maximum).
    c.solver.control_scaling = {1.0};
    if (c.initial_guess.throttle != 0.0)
      root.table("initial_guess").fail("throttle", "a Cartesian-thrust first iterate is a coast (or a solution file)");
    for (std::size_t i = 0; i < c.spec.phases.size(); ++i)
      if (c.spec.phases[i].throttle != 0.0)
        root.table("phase_" + std::to_string(i + 1)).fail("throttle", "a Cartesian-thrust first iterate is a coast");
  }
  if (auto s = root.optional_table("solver")) c.solver = read_solver_options(*s, c.solver);
  c.portfolio.entries = crtbp_builtin_portfolio(c.solver);
  if (auto p = root.optional_table("portfolio")) {
    if (p->contains("concurrent")) p->fail("concurrent", "the CRTBP kind tries its attempts one after another");
    read_portfolio(*p, c.solver, c.portfolio);
  }
  if (auto h = root.optional_table("continuation")) {
    c.energy_to_fuel = read_energy_to_fuel(*h);
    if (c.spec.cartesian())
      h->fail("energy_to_fuel", "needs a throttle: transfer.control = \"cartesian\" has none (its mass leaks "
                                "transfer.mass_leak are its continuation)");
  }
  c.search = read_optional_crtbp_search(root);
  if (root.contains("eclipse"))
    root.fail("eclipse", "the CRTBP kind has no Sun: the eclipse model is for planet-centred problems (kind = \"manyrev\")");
  root.reject_unknown();
  // The boundary states must exist: a phase that runs into a primary is refused here.
  for (auto [orbit, phase, key] : {std::tuple{&c.spec.departure_orbit, c.spec.departure_phase_days, "departure"},
                                   std::tuple{&c.spec.arrival_orbit, c.spec.arrival_phase_days, "arrival"}}) {
    try {
      (void)crtbp_propagate_ballistic(c.spec, *orbit, phase);
    } catch (const std::runtime_error& e) {
      root.table(key).fail("phase_days", std::string("the orbit cannot be propagated that far: ") + e.what());
    }
  }
  return c;
}

}  // namespace spiral::problems
