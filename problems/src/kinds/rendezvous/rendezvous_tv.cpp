// Variable-date heliocentric rendezvous (thesis sec. 3.9.1, eq. 3.47-3.50).
#include <spiral/kinds/rendezvous/rendezvous_tv.hpp>
#include <spiral/dynamics/steering.hpp>
#include <spiral/dynamics/rk8.hpp>

#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace spiral::problems {

namespace {

// The boundary functions evaluate the ephemeris up to a few stencil steps around an
// epoch (the earth/emb jerk stencil spans +-0.2 d; eraPlan94 nodes and their
// differences reach 3 steps, and eraPlan94 still computes, with a warning status,
// just outside its millennium). Windows keep this margin from the ephemeris' ends.
constexpr double kJerkMarginDays = 1.0;

bool finite_epoch(const Epoch& e) { return std::isfinite(e.jd1) && std::isfinite(e.jd2); }

// Nondimensional ephemeris state of a body at TU time t and its first two time
// derivatives (TU): r' = v, r'' = v' = a, v'' = jerk.
struct BodyJet {
  Vec3 r, v, a, j;
};

BodyJet body_jet(const Units& un, const std::string& body, const Epoch& e, bool with_jerk) {
  const BodyState s = body_state(body, e, with_jerk);
  BodyJet b;
  const double acc_unit = un.au_km_s2();                   // km/s^2 per DU/TU^2
  const double jerk_unit = acc_unit / un.tu_s;             // km/s^3 per DU/TU^3
  b.r = s.r_km / un.du_km;
  b.v = s.v_kms / un.vu_km_s();
  b.a = s.a_kms2 / acc_unit;
  b.j = s.j_kms3 / jerk_unit;
  return b;
}

}  // namespace

VariableTimeRendezvousProblem::VariableTimeRendezvousProblem(const VariableTimeSpec& spec) : spec_(spec) {
  const auto bad = [](const std::string& m) { throw std::invalid_argument("VariableTimeRendezvousProblem: " + m); };
  if (!(spec.mass_kg > 0) || !(spec.thrust_n > 0) || !(spec.isp_s > 0) || !(spec.mu_sun_km3s2 > 0))
    bad("mass, thrust, Isp and mu must be positive");
  if (!std::isfinite(spec.mass_kg) || !std::isfinite(spec.thrust_n) || !std::isfinite(spec.isp_s) ||
      !std::isfinite(spec.mu_sun_km3s2))
    bad("mass, thrust, Isp and mu must be finite");
  if (spec.stages < 1 || spec.steps_per_stage < 1) bad("stages and steps_per_stage must be >= 1");
  if (!is_known_body(spec.departure_body)) bad("unknown departure body '" + spec.departure_body + "'");
  if (!is_known_body(spec.arrival_body)) bad("unknown arrival body '" + spec.arrival_body + "'");
  for (const Epoch* e : {&spec.reference, &spec.t0_min, &spec.t0_max, &spec.tf_min, &spec.tf_max})
    if (!finite_epoch(*e)) bad("epochs must be finite");
  if (spec.t0_max.days_since(spec.t0_min) < 0) bad("t0_min is after t0_max");
  if (spec.tf_max.days_since(spec.tf_min) < 0) bad("tf_min is after tf_max");
  if (!(spec.tof_min_days > 0) || !(spec.tof_max_days >= spec.tof_min_days))
    bad("need 0 < tof_min_days <= tof_max_days");
  if (!(spec.tf_max.days_since(spec.t0_min) > 0)) bad("the arrival window ends before the departure window opens");
  // The boundary functions must stay inside the ephemeris (see kJerkMarginDays).
  const double margin = kJerkMarginDays;
  const auto check_range = [&](const std::string& body, const Epoch& lo, const Epoch& hi, const char* what) {
    if (lo.days_since(ephemeris_first_epoch(body)) < margin || ephemeris_last_epoch(body).days_since(hi) < margin)
      bad(std::string(what) + " window is outside the ephemeris range of '" + body + "'");
  };
  check_range(spec.departure_body, spec.t0_min, spec.t0_max, "departure");
  check_range(spec.arrival_body, spec.tf_min, spec.tf_max, "arrival");

  units_ = Units::heliocentric(spec.mu_sun_km3s2, spec.mass_kg);
  TimeScaledStage<HeliocentricThrust> model;
  model.inner = HeliocentricThrust::from_si(units_, spec.mu_sun_km3s2, spec.thrust_n, spec.isp_s);
  model.stages = spec.stages;
  // Stage k of the accordion mesh (eq. 3.48) is s in [k, k+1], inputs p = [u, t0, tf];
  // the STM/STT's (t0, tf) columns carry the chained mesh terms of eq. 3.49 (see
  // heliocentric.hpp).
  set_stages(make_stage_map<RswSphericalControls>(model, spec.steps_per_stage), 1.0);
}

double VariableTimeRendezvousProblem::time_nd(const Epoch& e) const {
  return units_.days_nd(e.days_since(spec_.reference));
}

Epoch VariableTimeRendezvousProblem::epoch_of(double t_nd) const {
  return Epoch{spec_.reference.jd1, spec_.reference.jd2 + units_.time_days(t_nd)};
}

// Gamma(w) = [r_dep(t0), v_dep(t0), 1] (eq. 3.6); dGamma/dt0 = [v, a],
// d2Gamma/dt0^2 = [a, jerk]; nothing depends on tf.
void VariableTimeRendezvousProblem::initial_state(int, const ddp::VectorXd& w, ddp::VectorExpansion& out,
                                                  bool derivs) const {
  out.resize(nx, nw);
  const BodyJet b = body_jet(units_, spec_.departure_body, epoch_of(w[0]), derivs);
  out.value << b.r, b.v, 1.0;  // m0 = 1 MU
  if (!derivs) return;
  out.jac.col(0) << b.v, b.a, 0.0;
  for (int i = 0; i < 3; ++i) {
    out.hess[static_cast<std::size_t>(i)](0, 0) = b.a[i];
    out.hess[static_cast<std::size_t>(i + 3)](0, 0) = b.j[i];
  }
}

void VariableTimeRendezvousProblem::phase_objective(int, const ddp::VectorXd& y, ddp::ScalarExpansion& out,
                                                    bool derivs) const {
  out.resize(static_cast<int>(y.size()));
  if (spec_.objective == VariableTimeObjective::time_of_flight) {
    // Minimum time: phi = (tf - t0) / 2 pi over y = [x_N, t0, tf], the time of flight in
    // years (2 pi TU), O(1) and varying by O(0.1) like -m_f in MU; linear, no Hessian.
    constexpr double kPerYear = 1.0 / (2.0 * 3.14159265358979323846);
    out.value = kPerYear * (y[nx + 1] - y[nx]);
    if (derivs) {
      out.grad[nx] = -kPerYear;
      out.grad[nx + 1] = kPerYear;
    }
    return;
  }
  out.value = -y[6];  // eq. 3.47: maximize final mass
  if (derivs) out.grad[6] = -1.0;
}

// psi = [r_N - r_arr(tf); v_N - v_arr(tf)] (eq. 3.47) over y = [x_N, t0, tf]:
// dpsi/dtf = -[v_arr, a_arr], d2psi/dtf2 = -[a_arr, jerk_arr].
void VariableTimeRendezvousProblem::phase_constraints(int, const ddp::VectorXd& y, ddp::VectorExpansion& out,
                                                      bool derivs) const {
  const int ny = static_cast<int>(y.size());
  out.resize(nc, ny);
  const int itf = nx + 1;
  const BodyJet b = body_jet(units_, spec_.arrival_body, epoch_of(y[itf]), derivs);
  out.value.head(3) = y.head(3) - b.r;
  out.value.tail(3) = y.segment(3, 3) - b.v;
  if (!derivs) return;
  out.jac.leftCols(6).setIdentity();
  out.jac.col(itf) << -b.v, -b.a;
  for (int i = 0; i < 3; ++i) {
    out.hess[static_cast<std::size_t>(i)](itf, itf) = -b.a[i];
    out.hess[static_cast<std::size_t>(i + 3)](itf, itf) = -b.j[i];
  }
}

void VariableTimeRendezvousProblem::parameter_bounds(int, Eigen::Ref<ddp::VectorXd> lo,
                                                     Eigen::Ref<ddp::VectorXd> hi) const {
  lo << time_nd(spec_.t0_min), time_nd(spec_.tf_min);
  hi << time_nd(spec_.t0_max), time_nd(spec_.tf_max);
}

VariableTimeSpec make_min_time_spec(const RendezvousConfig& cfg) {
  VariableTimeSpec s;
  s.mass_kg = cfg.spacecraft.mass_kg;
  s.thrust_n = cfg.spacecraft.thrust_n;
  s.isp_s = cfg.spacecraft.isp_s;
  s.mu_sun_km3s2 = cfg.transfer.mu_sun_km3s2;
  s.stages = cfg.transfer.stages;
  s.steps_per_stage = cfg.transfer.steps_per_stage;
  s.departure_body = cfg.departure.body;
  s.arrival_body = cfg.arrival.body;
  s.reference = cfg.transfer.departure;
  s.t0_min = s.t0_max = cfg.transfer.departure;  // t0 fixed by equal bounds
  s.tof_min_days = kMinTimeTofMinDays;
  s.tof_max_days = cfg.transfer.tof_max_days;
  s.tf_min = cfg.transfer.departure.plus_days(s.tof_min_days);
  s.tf_max = cfg.transfer.departure.plus_days(s.tof_max_days);
  s.objective = VariableTimeObjective::time_of_flight;
  return s;
}

RendezvousSpec VariableTimeRendezvousProblem::fixed_spec(const ddp::VectorXd& w) const {
  if (w.size() != nw || !std::isfinite(w[0]) || !std::isfinite(w[1]) || !(w[1] > w[0]))
    throw std::invalid_argument("VariableTimeRendezvousProblem::fixed_spec: need finite w = [t0, tf] with tf > t0");
  RendezvousSpec s;
  s.mass_kg = spec_.mass_kg;
  s.thrust_n = spec_.thrust_n;
  s.isp_s = spec_.isp_s;
  s.mu_sun_km3s2 = spec_.mu_sun_km3s2;
  s.departure = epoch_of(w[0]);
  s.tof_days = units_.time_days(w[1] - w[0]);
  s.stages = spec_.stages;
  s.steps_per_stage = spec_.steps_per_stage;
  const Epoch arr = epoch_of(w[1]);  // the epoch psi uses (= departure + tof up to rounding)
  const BodyState d = body_state(spec_.departure_body, s.departure);
  const BodyState a = body_state(spec_.arrival_body, arr);
  s.departure_state_km << d.r_km, d.v_kms;
  s.arrival_state_km << a.r_km, a.v_kms;
  s.departure_body = spec_.departure_body;
  s.arrival_body = spec_.arrival_body;
  return s;
}

}  // namespace spiral::problems
