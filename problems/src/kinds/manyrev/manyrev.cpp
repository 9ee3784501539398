// The many-revolution problem and its continuation (kinds/manyrev/manyrev.hpp).
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/kinds/manyrev/path_terms.hpp>

#include <fmt/core.h>

#include <cmath>
#include <limits>
#include <ostream>
#include <memory>
#include <stdexcept>
#include <utility>
#include <vector>

namespace spiral::problems {

const char* to_string(StateRep s) { return s == StateRep::mee ? "mee" : "cartesian"; }
const char* to_string(ManyRevObjective o) { return o == ManyRevObjective::time ? "time" : "mass"; }
const char* to_string(MoonEphemeris e) { return e == MoonEphemeris::erfa ? "erfa" : "table_4_2"; }
const char* to_string(geo::Anomaly a) {
  switch (a) {
    case geo::Anomaly::true_anomaly: return "true";
    case geo::Anomaly::eccentric: return "eccentric";
    case geo::Anomaly::mean: return "mean";
  }
  return "?";
}

geo::Anomaly anomaly_from(const std::string& s) {
  if (s == "true") return geo::Anomaly::true_anomaly;
  if (s == "eccentric") return geo::Anomaly::eccentric;
  if (s == "mean") return geo::Anomaly::mean;
  throw std::invalid_argument("unknown anomaly '" + s + "'");
}

int ManyRevSpec::stages() const {
  if (!mesh.empty()) return static_cast<int>(mesh.size()) - 1;
  const double n = revolutions * stages_per_revolution;
  return static_cast<int>(std::lround(n));
}

void ManyRevSpec::validate() const {
  const auto bad = [](const std::string& what) { throw std::invalid_argument("ManyRevSpec: " + what); };
  if (!(mass_kg > 0)) bad("mass_kg must be positive");
  if (!(thrust_n > 0)) bad("thrust_n must be positive");
  if (!(isp_s > 0)) bad("isp_s must be positive");
  if (!(revolutions > 0)) bad("revolutions must be positive");
  if (stages_per_revolution < 1 || steps_per_stage < 1) bad("stages and steps must be at least 1");
  const double n = revolutions * stages_per_revolution;
  if (std::abs(n - std::round(n)) > 1e-9 * n) bad("revolutions * stages_per_revolution must be an integer");
  if (n > 5e7) bad("too many stages");
  if (!(mu_earth_km3s2 > 0) || !(r_earth_km > 0) || !(du_km > 0) || !(time_factor > 0)) bad("constants must be positive");
  if (!(target_radius_km > 0)) bad("target radius must be positive");
  if (target_mee && (!((*target_mee)[0] > 0) || !((*target_mee)[1] * (*target_mee)[1] + (*target_mee)[2] * (*target_mee)[2] < 1)))
    bad("the target orbit needs p > 0 and f^2 + g^2 < 1");
  if (!(initial_mee[0] > 0)) bad("initial semi-latus rectum must be positive");
  if (!(mu_sun_km3s2 > 0) || !(r_sun_km > 0)) bad("the Sun's mu and radius must be positive");
  if (target_time_days && !(*target_time_days > 0 && std::isfinite(*target_time_days)))
    bad("the target time of flight must be positive");
  if (target_time_days && objective == ManyRevObjective::time)
    bad("a target time of flight fixes the time: the objective must be the mass");
  if (eclipse.enabled && !(eclipse.sharpness > 0 && std::isfinite(eclipse.sharpness)))
    bad("eclipse sharpness must be positive and finite");
  if (eclipse.enabled && !(eclipse.transition > 0 && std::isfinite(eclipse.transition)))
    bad("eclipse transition must be positive and finite");
  if (central_body != "earth" && central_body != "mars") bad("unknown central body '" + central_body + "'");
  if (moon && central_body != "earth") bad("the Moon perturbs an Earth-centred transfer only");
  if (sun_time_mirrored && !backward) bad("a mirrored Sun is for transfers backward in time");
  if (!(std::isfinite(J2) && std::isfinite(J3) && std::isfinite(J4))) bad("zonal coefficients must be finite");
  path.validate();
  if (!mesh.empty()) {
    const double end = 2.0 * M_PI * revolutions;
    if (mesh.size() < 2 || mesh.front() != 0.0 || !(std::abs(mesh.back() - end) <= 1e-12 * end))
      bad("a refined mesh must run from 0 to 2 pi revolutions");
    for (std::size_t i = 1; i < mesh.size(); ++i)
      if (!(mesh[i] > mesh[i - 1])) bad("a refined mesh must increase strictly");
    if (!forced_coast.empty() && forced_coast.size() + 1 != mesh.size()) bad("one forced-coast flag per stage");
  } else if (!forced_coast.empty()) {
    bad("forced coasts need a refined mesh");
  }
}

Units manyrev_units(const ManyRevSpec& s) {
  return Units::thrust_scaled(s.du_km, s.mu_earth_km3s2, s.thrust_n, s.time_factor);
}

// ---------------------------------------------------------------------------
// State representations. Each is a model (its stages, rk8.hpp), the conversions of its
// state to and from Cartesian, and its form of the GEO constraints; a new one is one
// more struct and one more line in kRepresentations.
struct ManyRevProblem::Representation {
  virtual ~Representation() = default;
  // The stage model of this representation: the stage map and the energy term's eta(x).
  virtual void build(ManyRevProblem& p, const geo::CartesianSundman& cartesian_model) const = 0;
  virtual void cartesian(const State& x, double mu, Eigen::Vector3d& r, Eigen::Vector3d& v) const = 0;
  virtual void from_cartesian(const Eigen::Vector3d& r, const Eigen::Vector3d& v, double mu, State& x) const = 0;
  // The initial state's orbit (nondimensional) from the spec's MEE or Cartesian form.
  virtual void initial_orbit(const ManyRevSpec& s, const Units& u, State& x) const = 0;
  virtual void constraints(const State& x, const std::array<double, 5>& mee_target, double r_target, double v_target,
                           geo::Constraint5& psi, geo::ConstraintJac& J, geo::ConstraintHess& H) const = 0;
  // Whether the representation can target any orbit (spec.target_mee), not only GEO.
  [[nodiscard]] virtual bool element_targets() const = 0;

 protected:
  template <class Model>
  static void install(ManyRevProblem& p, const Model& model) {
    p.install_model(model);
  }
};

namespace {

// The energy term's eta(x) = dt/dtau depends on the state alone (eq. 4.2, 4.18): it
// evaluates the model without thrust and perturbations, whose terms it would not use.
template <class Model>
Model without_forces(Model m) {
  m.perturbations = geo::Perturbations{};
  m.shadow = geo::SmoothedShadow{};
  m.thrust = 0.0;
  return m;
}

// The osculating Kepler orbit (nondimensional, t = 0 at the transfer's epoch) of a body
// whose geocentric state ERFA gives at the epoch, about the Earth with mu_earth + mu_body.
geo::KeplerOrbit osculating_orbit(const GeocentricState& s, const Units& u, double mu_sum_km3s2) {
  return geo::KeplerOrbit::from_state(s.r_km / u.du_km, s.v_kms / u.vu_km_s(), u.mu_nd(mu_sum_km3s2), 0.0);
}

// x = [t, p, f, g, h, k, L, m] (eq. 4.19b), GEO as eq. 4.26a.
struct MeeRepresentation final : ManyRevProblem::Representation {
  void build(ManyRevProblem& p, const geo::CartesianSundman& c) const override;
  void cartesian(const ManyRevProblem::State& x, double mu, Eigen::Vector3d& r, Eigen::Vector3d& v) const override {
    const geo::Mee e = x.segment<6>(1);
    geo::mee_to_cartesian(e, mu, r, v);
  }
  void from_cartesian(const Eigen::Vector3d& r, const Eigen::Vector3d& v, double mu,
                      ManyRevProblem::State& x) const override {
    x.segment<6>(1) = geo::cartesian_to_mee(r, v, mu);
  }
  void initial_orbit(const ManyRevSpec& s, const Units& u, ManyRevProblem::State& x) const override {
    x.segment<6>(1) << u.length_nd(s.initial_mee[0]), s.initial_mee[1], s.initial_mee[2], s.initial_mee[3],
        s.initial_mee[4], s.initial_mee[5];
  }
  void constraints(const ManyRevProblem::State& x, const std::array<double, 5>& mee_target, double, double,
                   geo::Constraint5& psi, geo::ConstraintJac& J, geo::ConstraintHess& H) const override {
    geo::mee_target_constraints(x, mee_target, psi, J, H);  // eq. 4.26a (GEO), 6.5c
  }
  [[nodiscard]] bool element_targets() const override { return true; }
};

// x = [t, r, v, m] (eq. 4.19a), GEO as eq. 4.16b.
struct CartesianRepresentation final : ManyRevProblem::Representation {
  void build(ManyRevProblem& p, const geo::CartesianSundman& c) const override;
  void cartesian(const ManyRevProblem::State& x, double, Eigen::Vector3d& r, Eigen::Vector3d& v) const override {
    r = x.segment<3>(1);
    v = x.segment<3>(4);
  }
  void from_cartesian(const Eigen::Vector3d& r, const Eigen::Vector3d& v, double,
                      ManyRevProblem::State& x) const override {
    x.segment<3>(1) = r;
    x.segment<3>(4) = v;
  }
  void initial_orbit(const ManyRevSpec& s, const Units& u, ManyRevProblem::State& x) const override {
    for (int i = 0; i < 3; ++i) {
      x[1 + i] = u.length_nd(s.initial_rv[static_cast<std::size_t>(i)]);
      x[4 + i] = u.speed_nd(s.initial_rv[static_cast<std::size_t>(3 + i)]);
    }
  }
  void constraints(const ManyRevProblem::State& x, const std::array<double, 5>&, double r_target, double v_target,
                   geo::Constraint5& psi, geo::ConstraintJac& J, geo::ConstraintHess& H) const override {
    geo::geo_constraints_cartesian(x, r_target, v_target, psi, J, H);  // eq. 4.16b
  }
  [[nodiscard]] bool element_targets() const override { return false; }
};

struct RepresentationEntry {
  StateRep state;
  std::shared_ptr<const ManyRevProblem::Representation> rep;
};
const std::vector<RepresentationEntry>& representations() {
  static const std::vector<RepresentationEntry> kRepresentations{
      {StateRep::mee, std::make_shared<const MeeRepresentation>()},
      {StateRep::cartesian, std::make_shared<const CartesianRepresentation>()},
  };
  return kRepresentations;
}

}  // namespace

// The models share the Cartesian one's constants, anomaly and perturbations.
template <class Model>
void ManyRevProblem::install_model(const Model& model) {
  // Backward in time (sec. 6.2.6): the anomaly decreases stage by stage, dt = eta dtau < 0.
  set_stages(make_stage_map<RswSphericalControls>(model, spec_.steps_per_stage),
             (spec_.backward ? -2.0 : 2.0) * M_PI / spec_.stages_per_revolution);
  add_stage_terms(without_forces(model));
}

void MeeRepresentation::build(ManyRevProblem& p, const geo::CartesianSundman& c) const {
  geo::MeeSundman m;
  m.mu = c.mu;
  m.thrust = c.thrust;
  m.exhaust_velocity = c.exhaust_velocity;
  m.anomaly = c.anomaly;
  m.perturbations = c.perturbations;
  m.shadow = c.shadow;
  install(p, m);
}

void CartesianRepresentation::build(ManyRevProblem& p, const geo::CartesianSundman& c) const {
  install(p, c);
}

ManyRevProblem::ManyRevProblem(const ManyRevSpec& spec) : spec_(spec) {
  spec_.validate();
  units_ = manyrev_units(spec_);
  n_ = spec_.stages();
  mu_ = units_.mu_nd(spec_.mu_earth_km3s2);
  thrust_ = units_.thrust_nd(spec_.thrust_n);  // = 1 FU
  c_ = units_.exhaust_velocity_nd(spec_.isp_s);
  pert_.j2 = spec_.j2;
  pert_.j3 = spec_.j3;
  pert_.j4 = spec_.j4;
  pert_.moon = spec_.moon;
  pert_.J2 = spec_.J2;
  pert_.J3 = spec_.J3;
  pert_.J4 = spec_.J4;
  pert_.r_earth = units_.length_nd(spec_.r_earth_km);
  pert_.mu_moon = units_.mu_nd(spec_.mu_moon_km3s2);
  if (spec_.moon_ephemeris == MoonEphemeris::erfa) {
    pert_.moon_orbit =
        osculating_orbit(moon_geocentric_equatorial(spec_.epoch), units_, spec_.mu_earth_km3s2 + spec_.mu_moon_km3s2);
  } else {
    const double t_el = units_.days_nd(spec_.moon_elements_epoch.days_since(spec_.epoch));
    pert_.moon_orbit =
        geo::KeplerOrbit::table_4_2(units_.du_km, units_.tu_s, spec_.mu_earth_km3s2, spec_.mu_moon_km3s2, t_el);
  }
  pert_.sun = spec_.sun;
  geo::SmoothedShadow shadow;
  if (spec_.sun || spec_.eclipse.enabled || spec_.path.eclipse_duration()) {
    // Sec. 5.3.2: the Sun from the central body's heliocentric Keplerian motion, started
    // from its osculating elements at the epoch (mu_sun + mu_body: the relative orbit).
    pert_.mu_sun = units_.mu_nd(spec_.mu_sun_km3s2);
    GeocentricState sun = sun_planetocentric(spec_.central_body, spec_.epoch);
    // Kepler motion is time-reversible: the orbit from (r, -v) is at time t where the
    // orbit from (r, v) is at -t, so a mirrored Sun is at epoch + |t| for t < 0.
    if (spec_.sun_time_mirrored) sun.v_kms = -sun.v_kms;
    pert_.sun_orbit = osculating_orbit(sun, units_, spec_.mu_sun_km3s2 + spec_.mu_earth_km3s2);
  }
  if (spec_.eclipse.enabled) {
    shadow.enabled = true;
    shadow.sun_radius = units_.length_nd(spec_.r_sun_km);
    shadow.body_radius = units_.length_nd(spec_.r_earth_km);
    shadow.sharpness = spec_.eclipse.sharpness;
    shadow.transition = spec_.eclipse.transition;
    shadow.sun_orbit = pert_.sun_orbit;
  }
  cart_.mu = mu_;
  cart_.thrust = thrust_;
  cart_.exhaust_velocity = c_;
  cart_.anomaly = spec_.anomaly;
  cart_.perturbations = pert_;
  cart_.shadow = shadow;
  for (const auto& e : representations())
    if (e.state == spec_.state) rep_ = e.rep;
  if (!rep_) throw std::invalid_argument("ManyRevProblem: no such state representation");
  rep_->build(*this, cart_);
  if (!spec_.mesh.empty()) {
    // The spec's mesh is the anomaly travelled, |tau|; backward in time tau runs down.
    std::vector<double> mesh = spec_.mesh;
    mesh.back() = 2.0 * M_PI * spec_.revolutions;
    if (spec_.backward)
      for (double& m : mesh) m = -m;
    set_mesh(std::move(mesh), spec_.forced_coast);
  }
  r_target_ = units_.length_nd(spec_.target_radius_km);
  mee_target_ = {r_target_, 0.0, 0.0, 0.0, 0.0};
  if (spec_.target_mee) {
    if (!rep_->element_targets())
      throw std::invalid_argument("ManyRevProblem: a target orbit in elements needs the MEE state");
    const auto& t = *spec_.target_mee;
    mee_target_ = {units_.length_nd(t[0]), t[1], t[2], t[3], t[4]};
  }
  target_free_ = spec_.target_free;
  v_target_ = spec_.target_velocity_kms > 0 ? units_.speed_nd(spec_.target_velocity_kms) : std::sqrt(mu_ / r_target_);
  if (spec_.target_time_days) {
    nc_ = nc + 1;
    t_target_ = units_.days_nd(*spec_.target_time_days) * (spec_.backward ? -1.0 : 1.0);
  }
  x0_.setZero();  // t = 0
  rep_->initial_orbit(spec_, units_, x0_);
  x0_[7] = units_.mass_nd(spec_.mass_kg);
}

void ManyRevProblem::cartesian(const State& x, Eigen::Vector3d& r, Eigen::Vector3d& v) const {
  rep_->cartesian(x, mu_, r, v);
}

ManyRevProblem::State ManyRevProblem::from_cartesian(double t, const Eigen::Vector3d& r, const Eigen::Vector3d& v,
                                                     double m) const {
  State x;
  x[0] = t;
  x[7] = m;
  rep_->from_cartesian(r, v, mu_, x);
  return x;
}

void ManyRevProblem::constraints(const State& x, geo::Constraint5& psi, geo::ConstraintJac& J,
                                 geo::ConstraintHess& H) const {
  rep_->constraints(x, mee_target_, r_target_, v_target_, psi, J, H);
  for (int i = 0; i < nc; ++i)  // a free element's row is identically zero
    if (target_free_[static_cast<std::size_t>(i)]) {
      psi[i] = 0.0;
      J.row(i).setZero();
      H[static_cast<std::size_t>(i)].setZero();
    }
}

Eigen::Matrix<double, 5, 1> ManyRevProblem::terminal_constraints(const State& x) const {
  geo::Constraint5 psi;
  geo::ConstraintJac J;
  geo::ConstraintHess H;
  constraints(x, psi, J, H);
  return psi;
}

void ManyRevProblem::initial_state(int, const ddp::VectorXd& w, ddp::VectorExpansion& out, bool) const {
  out.resize(nx, static_cast<int>(w.size()));
  out.value = x0_;
}

void ManyRevProblem::phase_objective(int, const ddp::VectorXd& y, ddp::ScalarExpansion& out, bool derivs) const {
  out.resize(static_cast<int>(y.size()));
  if (spec_.objective == ManyRevObjective::time) {
    // Sec. 5.3.3: minimize the time of flight (t_0 = 0), scaled by T_max/c to the
    // propellant full thrust would burn in it, so that the objective has the size of
    // the mass objective (the time unit is ~1.6 days: t_f itself is ~30 for LEO-GEO,
    // and the first steps overshoot).
    // Backward in time t_f < 0: minimize -t_f.
    const double w = (spec_.backward ? -1.0 : 1.0) * thrust_ / c_;
    out.value = w * y[0];
    if (derivs) out.grad[0] = w;
    return;
  }
  // Eq. 4.16a: maximize the final mass; backward in time, minimize the mass at the far
  // end, which is the transfer's initial mass (eq. 6.28a).
  const double sign = spec_.backward ? 1.0 : -1.0;
  out.value = sign * y[7];
  if (derivs) out.grad[7] = sign;
}

void ManyRevProblem::phase_constraints(int, const ddp::VectorXd& y, ddp::VectorExpansion& out, bool derivs) const {
  out.resize(nc_, static_cast<int>(y.size()));
  const State x = y.head<nx>();
  geo::Constraint5 psi;
  geo::ConstraintJac J;
  geo::ConstraintHess H;
  constraints(x, psi, J, H);
  out.value.head<nc>() = psi;
  if (nc_ > nc) out.value[nc] = x[0] - t_target_;  // t_f = t_target (sec. 5.3.3)
  if (derivs) {
    out.jac.topLeftCorner(nc, nx) = J;
    for (int i = 0; i < nc; ++i) out.hess[static_cast<std::size_t>(i)].topLeftCorner(nx, nx) = H[static_cast<std::size_t>(i)];
    if (nc_ > nc) out.jac(nc, 0) = 1.0;
  }
}

void ManyRevProblem::set_energy_homotopy(double epsilon) {
  if (!(epsilon >= 0.0 && epsilon <= 1.0))
    throw std::invalid_argument(fmt::format("energy homotopy epsilon {} is outside [0, 1]", epsilon));
  energy_->set_epsilon(epsilon);
}

template <class Model>
void ManyRevProblem::add_stage_terms(const Model& eta_model) {
  auto& energy = stage_cost_.add<EnergyToFuelTerm<Model>>(eta_model, thrust_ / c_);
  energy_ = &energy;
  add_path_terms<Model>(spec_.path, mu_, units_, pert_, stage_cost_, penalty_weights_);
}

void ManyRevProblem::set_penalty_scale(double s) {
  if (!(s > 0.0 && s <= 1.0)) throw std::invalid_argument(fmt::format("penalty scale {} is outside (0, 1]", s));
  penalty_scale_ = s;
  for (auto* w : penalty_weights_) w->set_weight_scale(s);
}

void ManyRevProblem::stage_cost(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd&,
                                ddp::ScalarExpansion& out, bool derivs) const {
  std::array<double, nx> xs;
  std::array<double, nu> us;
  for (int i = 0; i < nx; ++i) xs[static_cast<std::size_t>(i)] = x[i];
  for (int i = 0; i < nu; ++i) us[static_cast<std::size_t>(i)] = u[i];
  stage_cost_.evaluate({k, stage_start(k), stage_length(k)}, xs, us, out, derivs);
}

ddp::Summary solve_manyrev(ManyRevProblem& problem, const std::vector<double>& energy_to_fuel,
                           const ddp::Options& options, ddp::Trajectory& traj, ddp::Observer* observer,
                           std::ostream* log) {
  const std::vector<double> eps = energy_to_fuel.empty() ? std::vector<double>{0.0} : energy_to_fuel;
  if (eps.back() != 0.0) throw std::invalid_argument("solve_manyrev: the continuation must end at epsilon = 0");
  // The steps (epsilon, penalty factor): the energy continuation at the first factor,
  // then the penalty continuation at epsilon = 0.
  const std::vector<double> pen =
      problem.spec().path.continuation.empty() ? std::vector<double>{1.0} : problem.spec().path.continuation;
  std::vector<std::pair<double, double>> steps;
  for (double e : eps) steps.emplace_back(e, pen.front());
  for (std::size_t i = 1; i < pen.size(); ++i) steps.emplace_back(0.0, pen[i]);
  ddp::Summary sum;
  int iterations = 0, accepted = 0;
  double seconds = 0.0, stm = 0.0, backward = 0.0, forward = 0.0;
  for (std::size_t step = 0; step < steps.size(); ++step) {
    const auto [epsilon, factor] = steps[step];
    problem.set_energy_homotopy(epsilon);
    problem.set_penalty_scale(factor);
    const auto what = [&] {
      std::string w = epsilon == 0.0 ? "fuel-optimal" : "energy-to-fuel homotopy";
      if (pen.size() > 1) w += fmt::format(", path penalties x {}", factor);
      return w;
    };
    if (log && steps.size() > 1)
      *log << fmt::format("continuation {}/{}: epsilon = {} ({})\n", step + 1, steps.size(), epsilon, what())
           << std::flush;
    ddp::Solver solver(problem, options);
    sum = solver.solve(traj, observer);
    iterations += sum.iterations;
    accepted += sum.accepted_iterations;
    seconds += sum.total_seconds;
    stm += sum.stm_seconds;
    backward += sum.backward_seconds;
    forward += sum.forward_seconds;
    if (log && steps.size() > 1)
      *log << fmt::format("  step {}: final mass {:.4f} kg, ||psi|| {:.3e}, {} iterations, {:.1f} s ({})\n",
                          step + 1, problem.units().mass_kg(traj[0].x(7, problem.stages())), sum.constraint_norm,
                          sum.iterations, sum.total_seconds, ddp::to_string(sum.termination))
           << std::flush;
    // An unconverged intermediate step still gives the next one its start;
    // only the last (fuel-optimal, weights as given) solve decides the outcome.
  }
  sum.iterations = iterations;
  sum.accepted_iterations = accepted;
  sum.total_seconds = seconds;
  sum.stm_seconds = stm;
  sum.backward_seconds = backward;
  sum.forward_seconds = forward;
  return sum;
}

}  // namespace spiral::problems
