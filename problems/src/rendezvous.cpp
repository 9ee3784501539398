#include <spiral/problems/rendezvous.hpp>
#include <spiral/problems/ephemeris.hpp>
#include <spiral/problems/rk8.hpp>
#include <spiral/problems/steering.hpp>

#include <stdexcept>

namespace spiral::problems {

namespace {
Vec6 boundary_state(const BoundaryConfig& b) {
  Vec6 s;
  if (b.has_state()) {
    s << *b.position_km, *b.velocity_kms;
  } else {
    const BodyState bs = body_state(b.body, b.epoch);
    s << bs.r_km, bs.v_kms;
  }
  return s;
}
}  // namespace

RendezvousSpec make_rendezvous_spec(const RendezvousConfig& cfg) {
  RendezvousSpec s;
  s.mass_kg = cfg.spacecraft.mass_kg;
  s.thrust_n = cfg.spacecraft.thrust_n;
  s.isp_s = cfg.spacecraft.isp_s;
  s.mu_sun_km3s2 = cfg.transfer.mu_sun_km3s2;
  s.departure = cfg.transfer.departure;
  s.tof_days = cfg.transfer.tof_days;
  s.stages = cfg.transfer.stages;
  s.steps_per_stage = cfg.transfer.steps_per_stage;
  s.departure_state_km = boundary_state(cfg.departure);
  s.arrival_state_km = boundary_state(cfg.arrival);
  s.departure_body = cfg.departure.body;
  s.arrival_body = cfg.arrival.body;
  return s;
}

RendezvousProblem::RendezvousProblem(const RendezvousSpec& spec)
    : spec_(spec), units_(Units::heliocentric(spec.mu_sun_km3s2, spec.mass_kg)) {
  if (!(spec.mass_kg > 0) || !(spec.thrust_n > 0) || !(spec.isp_s > 0) || !(spec.tof_days > 0) || spec.stages < 1 ||
      spec.steps_per_stage < 1)
    throw std::invalid_argument("RendezvousProblem: mass, thrust, Isp, time of flight and stages must be positive");
  model_ = HeliocentricThrust::from_si(units_, spec.mu_sun_km3s2, spec.thrust_n, spec.isp_s);
  h_ = units_.days_nd(spec.tof_days) / spec.stages;
  for (int i = 0; i < 3; ++i) {
    x0_[i] = units_.length_nd(spec.departure_state_km[i]);
    x0_[i + 3] = units_.speed_nd(spec.departure_state_km[i + 3]);
    xf_[i] = units_.length_nd(spec.arrival_state_km[i]);
    xf_[i + 3] = units_.speed_nd(spec.arrival_state_km[i + 3]);
  }
}

void RendezvousProblem::initial_state(int, const ddp::VectorXd& w, ddp::VectorExpansion& out, bool derivs) const {
  out.resize(nx, static_cast<int>(w.size()));
  out.value.head(6) = x0_;
  out.value[6] = 1.0;  // m0 = 1 MU
}

void RendezvousProblem::transition(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd&,
                                   Eigen::Ref<ddp::VectorXd> x_next) const {
  const Eigen::Matrix<double, 7, 1> x0 = x;
  const Eigen::Matrix<double, 3, 1> p = u;
  Eigen::Matrix<double, 7, 1> x1;
  rk8_propagate(model_, x0, p, k * h_, (k + 1) * h_, spec_.steps_per_stage, x1);
  x_next = x1;
}

void RendezvousProblem::transition_derivatives(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u,
                                               const ddp::VectorXd&, ddp::TransitionOut& out) const {
  const Eigen::Matrix<double, 7, 1> x0 = x;
  const Eigen::Matrix<double, 3, 1> p = u;
  StageDerivatives<HeliocentricThrust> d;
  rk8_propagate_stt(model_, x0, p, k * h_, (k + 1) * h_, spec_.steps_per_stage, d);
  constexpr int nz = nx + nu;
  out.x_next = d.x1;
  out.stm = d.stm;
  for (int i = 0; i < nx; ++i) out.stt.middleCols(i * nz, nz) = d.stt[static_cast<std::size_t>(i)];
}

void RendezvousProblem::phase_objective(int, const ddp::VectorXd& y, ddp::ScalarExpansion& out, bool derivs) const {
  out.resize(static_cast<int>(y.size()));
  out.value = -y[6];  // eq. 3.47: maximize final mass
  if (derivs) out.grad[6] = -1.0;
}

void RendezvousProblem::phase_constraints(int, const ddp::VectorXd& y, ddp::VectorExpansion& out,
                                          bool derivs) const {
  out.resize(nc, static_cast<int>(y.size()));
  out.value = y.head(6) - xf_;  // eq. 3.47
  if (derivs) out.jac.leftCols(6).setIdentity();
}

void RendezvousProblem::control_bounds(int, int, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const {
  // Throttle in [0, 1] (sec. 2.1, sec. 6); the RSW angles are left unbounded (sec. 2.1.2).
  lo << 0.0, -std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity();
  hi << 1.0, std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity();
}

bool RendezvousProblem::orient_idle_controls(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& w,
                                             const Eigen::Ref<const ddp::VectorXd>& vx_next,
                                             Eigen::Ref<ddp::VectorXd> u) const {
  return orient_coasting_steering(model_, x, w, k * h_, h_, vx_next, u);
}

}  // namespace spiral::problems
