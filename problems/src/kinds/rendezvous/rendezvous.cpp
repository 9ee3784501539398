#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/astro/ephemeris.hpp>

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
  set_stages(make_stage_map<RswSphericalControls>(model_, spec.steps_per_stage),
             units_.days_nd(spec.tof_days) / spec.stages);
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

}  // namespace spiral::problems
