#include <spiral/problems/manyrev.hpp>
#include <spiral/problems/steering.hpp>
#include <spiral/problems/dual2.hpp>
#include <spiral/problems/rk8.hpp>
#include <spiral/problems/solution_io.hpp>

#include <fmt/core.h>

#include <cmath>
#include <limits>
#include <ostream>
#include <stdexcept>

namespace spiral::problems {

using nlohmann::json;
using solution_io::field;

const char* to_string(StateRep s) { return s == StateRep::mee ? "mee" : "cartesian"; }
const char* to_string(geo::Anomaly a) {
  switch (a) {
    case geo::Anomaly::true_anomaly: return "true";
    case geo::Anomaly::eccentric: return "eccentric";
    case geo::Anomaly::mean: return "mean";
  }
  return "?";
}

namespace {
geo::Anomaly anomaly_from(const std::string& s) {
  if (s == "true") return geo::Anomaly::true_anomaly;
  if (s == "eccentric") return geo::Anomaly::eccentric;
  if (s == "mean") return geo::Anomaly::mean;
  throw std::invalid_argument("unknown anomaly '" + s + "'");
}
}  // namespace

int ManyRevSpec::stages() const {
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
  if (!(initial_mee[0] > 0)) bad("initial semi-latus rectum must be positive");
  if (!(periapsis_weight >= 0) || !(apoapsis_weight >= 0) || !std::isfinite(periapsis_weight) ||
      !std::isfinite(apoapsis_weight))
    bad("path-constraint weights must be finite and non-negative");
  if (periapsis_weight > 0 && !(periapsis_min_km > 0 && std::isfinite(periapsis_min_km)))
    bad("periapsis_min_km must be positive");
  if (apoapsis_weight > 0 && !(apoapsis_max_km > 0 && std::isfinite(apoapsis_max_km)))
    bad("apoapsis_max_km must be positive");
}

Units manyrev_units(const ManyRevSpec& s) {
  return Units::thrust_scaled(s.du_km, s.mu_earth_km3s2, s.thrust_n, s.time_factor);
}

ManyRevProblem::ManyRevProblem(const ManyRevSpec& spec) : spec_(spec) {
  spec_.validate();
  units_ = manyrev_units(spec_);
  n_ = spec_.stages();
  dtau_ = 2.0 * M_PI / spec_.stages_per_revolution;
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
  const double t_el = units_.days_nd(spec_.moon_elements_epoch.days_since(spec_.epoch));
  pert_.moon_orbit =
      geo::MoonOrbit::table_4_2(units_.du_km, units_.tu_s, spec_.mu_earth_km3s2, spec_.mu_moon_km3s2, t_el);
  const auto setup = [&](auto& m) {
    m.mu = mu_;
    m.thrust = thrust_;
    m.exhaust_velocity = c_;
    m.anomaly = spec_.anomaly;
    m.perturbations = pert_;
  };
  setup(cart_);
  setup(mee_);
  // The energy term's eta(x) = dt/dtau depends on the state alone (eq. 4.2, 4.18): it
  // evaluates the model without thrust and perturbations, whose terms it would not use.
  const auto without_forces = [](auto m) {
    m.perturbations = geo::Perturbations{};
    m.thrust = 0.0;
    return m;
  };
  if (spec_.state == StateRep::mee) add_stage_terms(without_forces(mee_));
  else add_stage_terms(without_forces(cart_));
  p_target_ = units_.length_nd(spec_.target_radius_km);
  r_target_ = p_target_;
  v_target_ = spec_.target_velocity_kms > 0 ? units_.speed_nd(spec_.target_velocity_kms) : std::sqrt(mu_ / r_target_);
  const double m0 = units_.mass_nd(spec_.mass_kg);
  if (spec_.state == StateRep::mee) {
    x0_ << 0.0, units_.length_nd(spec_.initial_mee[0]), spec_.initial_mee[1], spec_.initial_mee[2],
        spec_.initial_mee[3], spec_.initial_mee[4], spec_.initial_mee[5], m0;
  } else {
    x0_[0] = 0.0;
    for (int i = 0; i < 3; ++i) {
      x0_[1 + i] = units_.length_nd(spec_.initial_rv[static_cast<std::size_t>(i)]);
      x0_[4 + i] = units_.speed_nd(spec_.initial_rv[static_cast<std::size_t>(3 + i)]);
    }
    x0_[7] = m0;
  }
}

void ManyRevProblem::cartesian(const State& x, Eigen::Vector3d& r, Eigen::Vector3d& v) const {
  if (spec_.state == StateRep::cartesian) {
    r = x.segment<3>(1);
    v = x.segment<3>(4);
  } else {
    const geo::Mee e = x.segment<6>(1);
    geo::mee_to_cartesian(e, mu_, r, v);
  }
}

ManyRevProblem::State ManyRevProblem::from_cartesian(double t, const Eigen::Vector3d& r, const Eigen::Vector3d& v,
                                                     double m) const {
  State x;
  x[0] = t;
  x[7] = m;
  if (spec_.state == StateRep::cartesian) {
    x.segment<3>(1) = r;
    x.segment<3>(4) = v;
  } else {
    x.segment<6>(1) = geo::cartesian_to_mee(r, v, mu_);
  }
  return x;
}

void ManyRevProblem::constraints(const State& x, geo::Constraint5& psi, geo::ConstraintJac& J,
                                 geo::ConstraintHess& H) const {
  if (spec_.state == StateRep::mee)
    geo::geo_constraints_mee(x, p_target_, psi, J, H);  // eq. 4.26a
  else
    geo::geo_constraints_cartesian(x, r_target_, v_target_, psi, J, H);  // eq. 4.16b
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

void ManyRevProblem::transition(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd&,
                                Eigen::Ref<ddp::VectorXd> x_next) const {
  const State x0 = x;
  const Eigen::Vector3d p = u;
  State x1;
  const double t0 = k * dtau_, t1 = (k + 1) * dtau_;
  if (spec_.state == StateRep::mee)
    rk8_propagate(mee_, x0, p, t0, t1, spec_.steps_per_stage, x1);
  else
    rk8_propagate(cart_, x0, p, t0, t1, spec_.steps_per_stage, x1);
  x_next = x1;
}

namespace {
template <class M>
void stage_derivatives(const M& model, const Eigen::Matrix<double, 8, 1>& x0, const Eigen::Vector3d& p, double t0,
                       double t1, int steps, ddp::TransitionOut& out) {
  StageDerivatives<M> d;
  rk8_propagate_stt(model, x0, p, t0, t1, steps, d);
  constexpr int nx = M::nx, nz = M::nx + M::np;
  out.x_next = d.x1;
  out.stm = d.stm;
  for (int i = 0; i < nx; ++i) out.stt.middleCols(i * nz, nz) = d.stt[static_cast<std::size_t>(i)];
}
}  // namespace

void ManyRevProblem::transition_derivatives(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u,
                                            const ddp::VectorXd&, ddp::TransitionOut& out) const {
  const State x0 = x;
  const Eigen::Vector3d p = u;
  const double t0 = k * dtau_, t1 = (k + 1) * dtau_;
  if (spec_.state == StateRep::mee)
    stage_derivatives(mee_, x0, p, t0, t1, spec_.steps_per_stage, out);
  else
    stage_derivatives(cart_, x0, p, t0, t1, spec_.steps_per_stage, out);
}

void ManyRevProblem::phase_objective(int, const ddp::VectorXd& y, ddp::ScalarExpansion& out, bool derivs) const {
  out.resize(static_cast<int>(y.size()));
  out.value = -y[7];  // eq. 4.16a: maximize final mass
  if (derivs) out.grad[7] = -1.0;
}

void ManyRevProblem::phase_constraints(int, const ddp::VectorXd& y, ddp::VectorExpansion& out, bool derivs) const {
  out.resize(nc, static_cast<int>(y.size()));
  const State x = y.head<nx>();
  geo::Constraint5 psi;
  geo::ConstraintJac J;
  geo::ConstraintHess H;
  constraints(x, psi, J, H);
  out.value = psi;
  if (derivs) {
    out.jac.leftCols(nx) = J;
    for (int i = 0; i < nc; ++i) out.hess[static_cast<std::size_t>(i)].topLeftCorner(nx, nx) = H[static_cast<std::size_t>(i)];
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
  if (spec_.periapsis_weight > 0.0)
    stage_cost_.add<ApsisPenaltyTerm<Model>>(Apsis::periapsis_min, mu_, units_.length_nd(spec_.periapsis_min_km),
                                            spec_.periapsis_weight);
  if (spec_.apoapsis_weight > 0.0)
    stage_cost_.add<ApsisPenaltyTerm<Model>>(Apsis::apoapsis_max, mu_, units_.length_nd(spec_.apoapsis_max_km),
                                            spec_.apoapsis_weight);
}

void ManyRevProblem::stage_cost(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd&,
                                ddp::ScalarExpansion& out, bool derivs) const {
  std::array<double, nx> xs;
  std::array<double, nu> us;
  for (int i = 0; i < nx; ++i) xs[static_cast<std::size_t>(i)] = x[i];
  for (int i = 0; i < nu; ++i) us[static_cast<std::size_t>(i)] = u[i];
  stage_cost_.evaluate({k, k * dtau_, dtau_}, xs, us, out, derivs);
}

ddp::Summary solve_manyrev(ManyRevProblem& problem, const std::vector<double>& energy_to_fuel,
                           const ddp::Options& options, ddp::Trajectory& traj, ddp::Observer* observer,
                           std::ostream* log) {
  const std::vector<double> eps = energy_to_fuel.empty() ? std::vector<double>{0.0} : energy_to_fuel;
  if (eps.back() != 0.0) throw std::invalid_argument("solve_manyrev: the continuation must end at epsilon = 0");
  ddp::Summary sum;
  int iterations = 0, accepted = 0;
  double seconds = 0.0, stm = 0.0, backward = 0.0, forward = 0.0;
  for (std::size_t step = 0; step < eps.size(); ++step) {
    problem.set_energy_homotopy(eps[step]);
    if (log && eps.size() > 1)
      *log << fmt::format("continuation {}/{}: epsilon = {} ({})\n", step + 1, eps.size(), eps[step],
                          eps[step] == 0.0 ? "fuel-optimal" : "energy-to-fuel homotopy")
           << std::flush;
    ddp::Solver solver(problem, options);
    sum = solver.solve(traj, observer);
    iterations += sum.iterations;
    accepted += sum.accepted_iterations;
    seconds += sum.total_seconds;
    stm += sum.stm_seconds;
    backward += sum.backward_seconds;
    forward += sum.forward_seconds;
    if (log && eps.size() > 1)
      *log << fmt::format("  epsilon {}: final mass {:.4f} kg, ||psi|| {:.3e}, {} iterations, {:.1f} s ({})\n",
                          eps[step], problem.units().mass_kg(traj[0].x(7, problem.stages())), sum.constraint_norm,
                          sum.iterations, sum.total_seconds, ddp::to_string(sum.termination))
           << std::flush;
    // An unconverged intermediate step still gives the next one its start;
    // only the last (fuel-optimal) solve decides the outcome.
  }
  sum.iterations = iterations;
  sum.accepted_iterations = accepted;
  sum.total_seconds = seconds;
  sum.stm_seconds = stm;
  sum.backward_seconds = backward;
  sum.forward_seconds = forward;
  return sum;
}

bool ManyRevProblem::orient_idle_controls(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& w,
                                          const Eigen::Ref<const ddp::VectorXd>& vx_next,
                                          Eigen::Ref<ddp::VectorXd> u) const {
  if (spec_.state == StateRep::mee) return orient_coasting_steering(mee_, x, w, k * dtau_, dtau_, vx_next, u);
  return orient_coasting_steering(cart_, x, w, k * dtau_, dtau_, vx_next, u);
}

void ManyRevProblem::control_bounds(int, int, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const {
  // Throttle T in [0, 1] (eq. 4.20); RSW angles free.
  lo << 0.0, -std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity();
  hi << 1.0, std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity();
}

// ---------------------------------------------------------------------------
// Config

namespace {
void read_problem_table(const ConfigReader& p, ManyRevSpec& s) {
  p.one_of("kind", {"manyrev"});
  s.name = p.optional_string("name").value_or("");
  p.reject_unknown();
}

void read_transfer_table(const ConfigReader& t, ManyRevSpec& s) {
  const std::string st = t.one_of("state", {"mee", "cartesian"});
  s.state = st == "mee" ? StateRep::mee : StateRep::cartesian;
  s.anomaly = anomaly_from(t.one_of("anomaly", {"true", "eccentric", "mean"}));
  s.revolutions = t.number("revolutions", Bounds::positive());
  s.stages_per_revolution = t.integer("stages_per_revolution", Bounds::at_least(1));
  s.steps_per_stage = t.integer_or("steps_per_stage", 1, Bounds::closed(1, kMaxStepsPerStage));
  const double n = s.revolutions * s.stages_per_revolution;
  if (std::abs(n - std::round(n)) > 1e-9 * n)
    t.fail("revolutions", fmt::format("revolutions x stages_per_revolution = {} must be a whole number of stages", n));
  if (n > 5e7) t.fail("revolutions", fmt::format("{} stages is more than the 50,000,000 supported", n));
  const std::string scale = t.one_of_or("time_scale", "TDB", {"TDB", "TT", "TAI", "UTC"});
  s.epoch = read_epoch(t, "epoch", scale);
  t.reject_unknown();
}

void read_earth_table(const ConfigReader& e, ManyRevSpec& s) {
  s.mu_earth_km3s2 = e.number_or("mu_km3s2", s.mu_earth_km3s2, Bounds::positive());
  s.r_earth_km = e.number_or("radius_km", s.r_earth_km, Bounds::positive());
  s.J2 = e.number_or("j2", s.J2);
  s.J3 = e.number_or("j3", s.J3);
  s.J4 = e.number_or("j4", s.J4);
  e.reject_unknown();
}

void read_perturbations_table(const ConfigReader& p, ManyRevSpec& s) {
  s.j2 = p.boolean_or("j2", false);
  s.j3 = p.boolean_or("j3", false);
  s.j4 = p.boolean_or("j4", false);
  s.moon = p.boolean_or("moon", false);
  p.reject_unknown();
}

void read_moon_table(const ConfigReader& m, ManyRevSpec& s) {
  s.mu_moon_km3s2 = m.number_or("mu_km3s2", s.mu_moon_km3s2, Bounds::positive());
  m.reject_unknown();
}

// Either MEE (p_km, f, g, h, k, L_deg), classical elements (a_km, e, i_deg,
// raan_deg, argp_deg, true_anomaly_deg) or a Cartesian state.
void read_initial_orbit(const ConfigReader& o, ManyRevSpec& s) {
  const double mu = s.mu_earth_km3s2;
  const bool has_mee = o.contains("p_km"), has_kep = o.contains("a_km"), has_rv = o.contains("position_km");
  if (int(has_mee) + int(has_kep) + int(has_rv) != 1)
    o.fail_missing("p_km", "give exactly one of p_km (MEE), a_km (classical) or position_km (Cartesian)");
  constexpr double d2r = M_PI / 180.0;
  if (has_mee) {
    s.initial_mee = {o.number("p_km", Bounds::positive()), o.number("f"), o.number("g"), o.number("h"), o.number("k"),
                     o.number_or("L_deg", 0.0) * d2r};
    if (s.initial_mee[1] * s.initial_mee[1] + s.initial_mee[2] * s.initial_mee[2] >= 1.0)
      o.fail("f", "f^2 + g^2 must be below 1 (an elliptic orbit)");
    Eigen::Vector3d r, v;
    geo::mee_to_cartesian(geo::Mee(s.initial_mee.data()), mu, r, v);
    s.initial_rv = {r[0], r[1], r[2], v[0], v[1], v[2]};
  } else if (has_kep) {
    const double a = o.number("a_km", Bounds::positive());
    const double e = o.number("e", Bounds{0.0, 1.0, false, true});
    const double i = o.number("i_deg", Bounds::closed(0.0, 179.0));
    const double raan = o.number_or("raan_deg", 0.0), argp = o.number_or("argp_deg", 0.0);
    const double nu = o.number_or("true_anomaly_deg", 0.0);
    if (a * (1 - e) <= s.r_earth_km) o.fail("a_km", "perigee is below the Earth's surface");
    const geo::Mee m = geo::classical_to_mee(a, e, i * d2r, raan * d2r, argp * d2r, nu * d2r);
    for (int c = 0; c < 6; ++c) s.initial_mee[static_cast<std::size_t>(c)] = m[c];
    Eigen::Vector3d r, v;
    geo::mee_to_cartesian(m, mu, r, v);
    s.initial_rv = {r[0], r[1], r[2], v[0], v[1], v[2]};
  } else {
    const auto r = o.numbers("position_km", 3), v = o.numbers("velocity_kms", 3);
    const Eigen::Vector3d rr(r[0], r[1], r[2]), vv(v[0], v[1], v[2]);
    if (rr.norm() <= s.r_earth_km) o.fail("position_km", "is inside the Earth");
    if (vv.squaredNorm() >= 2 * mu / rr.norm()) o.fail("velocity_kms", "gives an unbound (hyperbolic) orbit");
    if (rr.cross(vv).norm() == 0) o.fail("velocity_kms", "is parallel to position_km (rectilinear orbit)");
    s.initial_rv = {r[0], r[1], r[2], v[0], v[1], v[2]};
    const geo::Mee m = geo::cartesian_to_mee(rr, vv, mu);
    for (int c = 0; c < 6; ++c) s.initial_mee[static_cast<std::size_t>(c)] = m[c];
  }
  o.reject_unknown();
}

void read_target_table(const ConfigReader& t, ManyRevSpec& s) {
  s.target_radius_km = t.number("radius_km", Bounds::positive());
  s.target_velocity_kms = t.number_or("velocity_kms", 0.0, Bounds::non_negative());
  t.reject_unknown();
}

void read_units_table(const ConfigReader& u, ManyRevSpec& s) {
  s.du_km = u.number_or("distance_km", s.du_km, Bounds::positive());
  s.time_factor = u.number_or("time_factor", s.time_factor, Bounds::positive());
  u.reject_unknown();
}

// [path_constraints] (eq. 6.2-6.3): each bound with its weight; the weight defaults to
// 1e6 for the periapsis and 1e3 for the apoapsis (sec. 6.1: c_0 = 1e6, c_1 = 1e3).
void read_path_constraints(const ConfigReader& p, ManyRevSpec& s) {
  if (auto r = p.optional_number("periapsis_min_km", Bounds::positive())) {
    s.periapsis_min_km = *r;
    s.periapsis_weight = p.number_or("periapsis_weight", 1e6, Bounds::positive());
  } else if (p.contains("periapsis_weight")) {
    p.fail_missing("periapsis_min_km", "required with " + p.key_path("periapsis_weight"));
  }
  if (auto r = p.optional_number("apoapsis_max_km", Bounds::positive())) {
    s.apoapsis_max_km = *r;
    s.apoapsis_weight = p.number_or("apoapsis_weight", 1e3, Bounds::positive());
  } else if (p.contains("apoapsis_weight")) {
    p.fail_missing("apoapsis_max_km", "required with " + p.key_path("apoapsis_weight"));
  }
  if (s.periapsis_weight > 0 && s.apoapsis_weight > 0 && !(s.periapsis_min_km < s.apoapsis_max_km))
    p.fail("apoapsis_max_km", "must exceed " + p.key_path("periapsis_min_km") + " = " + p.written("periapsis_min_km"));
  p.reject_unknown();
}
}  // namespace

ManyRevConfig parse_manyrev_config(std::string_view text, std::string source_name) {
  return parse_manyrev_config(parse_config_document(text, std::move(source_name)));
}

ManyRevConfig parse_manyrev_config(const ConfigDocument& doc) {
  ManyRevConfig c;
  c.source = doc.source;
  c.text = doc.provenance_text;
  const ConfigReader root(doc);
  auto& s = c.spec;
  read_problem_table(root.table("problem"), s);
  SpacecraftConfig sc;
  read_spacecraft(root.table("spacecraft"), sc);
  s.mass_kg = sc.mass_kg;
  s.thrust_n = sc.thrust_n;
  s.isp_s = sc.isp_s;
  read_transfer_table(root.table("transfer"), s);
  if (auto e = root.optional_table("earth")) read_earth_table(*e, s);
  if (auto p = root.optional_table("perturbations")) read_perturbations_table(*p, s);
  if (auto m = root.optional_table("moon")) read_moon_table(*m, s);
  read_initial_orbit(root.table("initial_orbit"), s);
  read_target_table(root.table("target"), s);
  if (auto u = root.optional_table("units")) read_units_table(*u, s);
  if (auto pc = root.optional_table("path_constraints")) read_path_constraints(*pc, s);
  if (auto g = root.optional_table("initial_guess")) read_initial_guess(*g, c.initial_guess);
  if (auto o = root.optional_table("solver")) c.solver = read_solver_options(*o);
  if (auto h = root.optional_table("continuation")) {
    // Energy-to-fuel continuation (ManyRevProblem::set_energy_homotopy): a
    // decreasing list of epsilon in [0, 1] ending at 0, one solve each.
    const auto eps = h->numbers("energy_to_fuel");
    if (eps.empty()) h->fail("energy_to_fuel", "must list at least one epsilon");
    for (std::size_t i = 0; i < eps.size(); ++i) {
      if (!(eps[i] >= 0.0 && eps[i] <= 1.0))
        h->fail("energy_to_fuel", fmt::format("epsilon {} is outside [0, 1]", eps[i]));
      if (i > 0 && !(eps[i] < eps[i - 1]))
        h->fail("energy_to_fuel", fmt::format("must decrease strictly ({} follows {})", eps[i], eps[i - 1]));
    }
    if (eps.back() != 0.0)
      h->fail("energy_to_fuel", fmt::format("must end at 0 (the fuel-optimal problem), not {}", eps.back()));
    c.energy_to_fuel = eps;
    h->reject_unknown();
  }
  root.reject_unknown();
  if (c.solver.penalty.size() != 1 && c.solver.penalty.size() != 5)
    throw ConfigError("solver.penalty", fmt::format("{} entries", c.solver.penalty.size()),
                      "expected one number or 5 (one per GEO constraint)", c.source);
  return c;
}

ManyRevConfig load_manyrev_config(const std::string& path) { return parse_manyrev_config(load_config_document(path)); }

// ---------------------------------------------------------------------------
// Solution files

namespace {
json arr3(const Eigen::Vector3d& v) { return json::array({v[0], v[1], v[2]}); }
}  // namespace

bool is_manyrev_solution(const json& j) {
  return j.is_object() && j.contains("format") && j["format"] == "spiral-manyrev-solution";
}

json manyrev_solution_to_json(const ManyRevProblem& p, const ddp::PhaseTrajectory& t, const ddp::Summary& sum,
                              const std::string& config_text) {
  const auto& s = p.spec();
  const auto& u = p.units();
  const int N = p.stages();
  json j;
  j["format"] = "spiral-manyrev-solution";
  j["version"] = 1;
  j["problem"] = {{"kind", "manyrev"},
                  {"name", s.name},
                  {"state", to_string(s.state)},
                  {"anomaly", to_string(s.anomaly)},
                  {"revolutions", s.revolutions},
                  {"stages_per_revolution", s.stages_per_revolution},
                  {"steps_per_stage", s.steps_per_stage},
                  {"stages", N},
                  {"mass_kg", s.mass_kg},
                  {"thrust_n", s.thrust_n},
                  {"isp_s", s.isp_s},
                  {"mu_earth_km3s2", s.mu_earth_km3s2},
                  {"r_earth_km", s.r_earth_km},
                  {"j2", s.j2},
                  {"j3", s.j3},
                  {"j4", s.j4},
                  {"moon", s.moon},
                  {"J2", s.J2},
                  {"J3", s.J3},
                  {"J4", s.J4},
                  {"mu_moon_km3s2", s.mu_moon_km3s2},
                  {"epoch_jd_tdb", s.epoch.jd()},
                  {"epoch_jd1", s.epoch.jd1},
                  {"epoch_jd2", s.epoch.jd2},
                  {"epoch", format_epoch_tdb(s.epoch)},
                  {"moon_elements_epoch_jd_tdb", s.moon_elements_epoch.jd()},
                  {"initial_mee", s.initial_mee},
                  {"initial_rv", s.initial_rv},
                  {"target_radius_km", s.target_radius_km},
                  {"target_velocity_kms", s.target_velocity_kms},
                  {"du_km", s.du_km},
                  {"time_factor", s.time_factor}};
  j["frame"] = "geocentric, Earth equator (ICRF axes)";
  j["units"] = {{"du_km", u.du_km}, {"tu_s", u.tu_s}, {"mu_kg", u.mu_kg}, {"fu_n", s.thrust_n}, {"g0_m_s2", kG0_m_s2}};
  j["control_model"] =
      "throttle T in [0,1], RSW angles alpha, beta (thesis eq. 2.11), constant over each stage of equal anomaly";
  json tr;
  json tau = json::array(), td = json::array(), mk = json::array(), st = json::array(), rk = json::array(),
       vk = json::array();
  for (int k = 0; k <= N; ++k) {
    const ManyRevProblem::State x = t.x.col(k);
    Eigen::Vector3d r, v;
    p.cartesian(x, r, v);
    tau.push_back(k * p.dtau());
    td.push_back(u.time_days(x[0]));
    mk.push_back(u.mass_kg(x[7]));
    st.push_back(std::vector<double>(x.data(), x.data() + 8));
    rk.push_back(arr3(r * u.du_km));
    vk.push_back(arr3(v * u.vu_km_s()));
  }
  tr["tau"] = std::move(tau);
  tr["t_days"] = std::move(td);
  tr["mass_kg"] = std::move(mk);
  tr["state"] = std::move(st);
  tr["r_km"] = std::move(rk);
  tr["v_kms"] = std::move(vk);
  std::vector<double> th(N), al(N), be(N);
  for (int k = 0; k < N; ++k) {
    th[k] = t.u(0, k);
    al[k] = t.u(1, k);
    be[k] = t.u(2, k);
  }
  tr["throttle"] = th;
  tr["alpha_rad"] = al;
  tr["beta_rad"] = be;
  j["trajectory"] = std::move(tr);
  const ManyRevProblem::State xf = t.x.col(N);
  const auto psi = p.terminal_constraints(xf);
  j["final_mass_kg"] = u.mass_kg(xf[7]);
  j["propellant_kg"] = s.mass_kg - u.mass_kg(xf[7]);
  j["tof_days"] = u.time_days(xf[0]);
  j["psi"] = std::vector<double>(psi.data(), psi.data() + 5);
  j["constraint_norm"] = psi.norm();
  j["multipliers"] = std::vector<double>(t.lambda.data(), t.lambda.data() + t.lambda.size());
  j["summary"] = summary_to_json(sum);
  j["config"] = config_text;
  return j;
}

ManyRevSpec manyrev_spec_from_json(const json& j, const std::string& src) {
  if (!is_manyrev_solution(j)) throw SolutionError(src + ": not a spiral-manyrev-solution file");
  const json pr = field<json>(j, "problem", src);
  ManyRevSpec s;
  s.name = field<std::string>(pr, "name", src);
  const auto st = field<std::string>(pr, "state", src);
  if (st != "mee" && st != "cartesian") throw SolutionError(src + ": problem.state must be mee or cartesian");
  s.state = st == "mee" ? StateRep::mee : StateRep::cartesian;
  try {
    s.anomaly = anomaly_from(field<std::string>(pr, "anomaly", src));
  } catch (const std::invalid_argument& e) {
    throw SolutionError(src + ": problem.anomaly: " + e.what());
  }
  s.revolutions = field<double>(pr, "revolutions", src);
  s.stages_per_revolution = field<int>(pr, "stages_per_revolution", src);
  s.steps_per_stage = field<int>(pr, "steps_per_stage", src);
  s.mass_kg = field<double>(pr, "mass_kg", src);
  s.thrust_n = field<double>(pr, "thrust_n", src);
  s.isp_s = field<double>(pr, "isp_s", src);
  s.mu_earth_km3s2 = field<double>(pr, "mu_earth_km3s2", src);
  s.r_earth_km = field<double>(pr, "r_earth_km", src);
  s.j2 = field<bool>(pr, "j2", src);
  s.j3 = field<bool>(pr, "j3", src);
  s.j4 = field<bool>(pr, "j4", src);
  s.moon = field<bool>(pr, "moon", src);
  s.J2 = field<double>(pr, "J2", src);
  s.J3 = field<double>(pr, "J3", src);
  s.J4 = field<double>(pr, "J4", src);
  s.mu_moon_km3s2 = field<double>(pr, "mu_moon_km3s2", src);
  s.epoch = Epoch{field<double>(pr, "epoch_jd1", src), field<double>(pr, "epoch_jd2", src)};
  const double mj = field<double>(pr, "moon_elements_epoch_jd_tdb", src);
  s.moon_elements_epoch = Epoch{std::floor(mj), mj - std::floor(mj)};
  s.initial_mee = field<std::array<double, 6>>(pr, "initial_mee", src);
  s.initial_rv = field<std::array<double, 6>>(pr, "initial_rv", src);
  s.target_radius_km = field<double>(pr, "target_radius_km", src);
  s.target_velocity_kms = field<double>(pr, "target_velocity_kms", src);
  s.du_km = field<double>(pr, "du_km", src);
  s.time_factor = field<double>(pr, "time_factor", src);
  try {
    s.validate();
  } catch (const std::invalid_argument& e) {
    throw SolutionError(src + ": " + e.what());
  }
  return s;
}

ddp::PhaseTrajectory manyrev_guess_from_json(const json& j, const std::string& src, const ManyRevProblem& p) {
  if (!is_manyrev_solution(j)) throw SolutionError(src + ": not a spiral-manyrev-solution file");
  const json tr = field<json>(j, "trajectory", src);
  const auto th = field<std::vector<double>>(tr, "throttle", src);
  const auto al = field<std::vector<double>>(tr, "alpha_rad", src);
  const auto be = field<std::vector<double>>(tr, "beta_rad", src);
  const std::size_t n0 = th.size();
  if (n0 == 0 || al.size() != n0 || be.size() != n0) throw SolutionError(src + ": control arrays are empty or differ in length");
  ddp::PhaseTrajectory g;
  const int N = p.stages();
  g.u.resize(3, N);
  for (int k = 0; k < N; ++k) {
    // Stage k of N covers the fraction [k/N, (k+1)/N) of the anomaly span; take
    // the old stage containing its midpoint.
    const std::size_t i = std::min(n0 - 1, static_cast<std::size_t>((k + 0.5) * static_cast<double>(n0) / N));
    g.u(0, k) = th[i];
    g.u(1, k) = al[i];
    g.u(2, k) = be[i];
  }
  if (!g.u.allFinite()) throw SolutionError(src + ": non-finite controls");
  g.w.resize(0);
  g.lambda.setZero(ManyRevProblem::nc);
  if (j.contains("multipliers")) {
    const auto l = field<std::vector<double>>(j, "multipliers", src);
    if (l.size() == ManyRevProblem::nc)
      for (int i = 0; i < ManyRevProblem::nc; ++i) g.lambda[i] = l[static_cast<std::size_t>(i)];
  }
  return g;
}

const char* to_string(VerifyDomain d) { return d == VerifyDomain::anomaly ? "anomaly" : "time"; }

ManyRevVerifyReport verify_manyrev_solution(const json& j, const std::string& src, double rtol, VerifyDomain domain) {
  const ManyRevSpec spec = manyrev_spec_from_json(j, src);
  const ManyRevProblem p(spec);
  const auto& u = p.units();
  const json tr = field<json>(j, "trajectory", src);
  const auto td = field<std::vector<double>>(tr, "t_days", src);
  const auto th = field<std::vector<double>>(tr, "throttle", src);
  const auto al = field<std::vector<double>>(tr, "alpha_rad", src);
  const auto be = field<std::vector<double>>(tr, "beta_rad", src);
  const auto rk = field<std::vector<std::array<double, 3>>>(tr, "r_km", src);
  const auto vk = field<std::vector<std::array<double, 3>>>(tr, "v_kms", src);
  const auto mk = field<std::vector<double>>(tr, "mass_kg", src);
  const std::size_t N = static_cast<std::size_t>(p.stages());
  if (td.size() != N + 1 || th.size() != N || al.size() != N || be.size() != N || rk.size() != N + 1 ||
      vk.size() != N + 1 || mk.size() != N + 1)
    throw SolutionError(src + ": trajectory arrays do not match " + std::to_string(N) + " stages");

  // Start from the spec's initial orbit in Cartesian form, independent of the
  // representation the solve used.
  Eigen::Vector3d r, v;
  for (int i = 0; i < 3; ++i) {
    r[i] = u.length_nd(spec.initial_rv[static_cast<std::size_t>(i)]);
    v[i] = u.speed_nd(spec.initial_rv[static_cast<std::size_t>(3 + i)]);
  }
  double m = u.mass_nd(spec.mass_kg), t = 0.0;
  ManyRevVerifyReport rep;
  rep.domain = domain;
  rep.rtol = rtol;
  const double atol = rtol * 1e-3;
  if (domain == VerifyDomain::time) {
    const geo::CartesianSundman& cm = p.cartesian_model();
    geo::CartesianTime model;
    model.mu = cm.mu;
    model.thrust = cm.thrust;
    model.exhaust_velocity = cm.exhaust_velocity;
    model.perturbations = cm.perturbations;
    Eigen::Matrix<double, 7, 1> x, x1;
    x << r, v, m;
    for (std::size_t k = 0; k < N; ++k) {
      const Eigen::Vector3d c(th[k], al[k], be[k]);
      const double t0 = u.days_nd(td[k]), t1 = u.days_nd(td[k + 1]);
      if (!(t1 > t0)) throw SolutionError(src + ": stage times must increase (stage " + std::to_string(k) + ")");
      AdaptiveStats stats;
      try {
        rk87_adaptive(model, x, c, t0, t1, rtol, atol, x1, &stats);
      } catch (const std::runtime_error& e) {
        throw ReintegrationFailure(src + ": the re-integration in time failed in stage " + std::to_string(k) + ": " + e.what());
      }
      rep.steps += stats.accepted;
      x = x1;
    }
    r = x.head<3>();
    v = x.segment<3>(3);
    m = x[6];
    t = u.days_nd(td[N]);
  } else {
    // eq. 4.13: dx/dtau = eta [1, v, a, mdot] with the solution's anomaly.
    const geo::CartesianSundman& model = p.cartesian_model();
    Eigen::Matrix<double, 8, 1> x, x1;
    x << 0.0, r, v, m;
    for (std::size_t k = 0; k < N; ++k) {
      const Eigen::Vector3d c(th[k], al[k], be[k]);
      AdaptiveStats stats;
      try {
        rk87_adaptive(model, x, c, static_cast<double>(k) * p.dtau(), static_cast<double>(k + 1) * p.dtau(), rtol,
                      atol, x1, &stats);
      } catch (const std::runtime_error& e) {
        throw ReintegrationFailure(src + ": the re-integration in anomaly failed in stage " + std::to_string(k) + ": " +
                            e.what());
      }
      rep.steps += stats.accepted;
      x = x1;
    }
    t = x[0];
    r = x.segment<3>(1);
    v = x.segment<3>(4);
    m = x[7];
  }
  const ManyRevProblem::State xs = p.from_cartesian(t, r, v, m);
  rep.psi = p.terminal_constraints(xs);
  rep.psi_norm = rep.psi.norm();
  rep.claimed_psi_norm = field<double>(j, "constraint_norm", src);
  const Eigen::Vector3d rf(rk[N][0], rk[N][1], rk[N][2]), vf(vk[N][0], vk[N][1], vk[N][2]);
  rep.position_diff_km = (r * u.du_km - rf).norm();
  rep.velocity_diff_kms = (v * u.vu_km_s() - vf).norm();
  rep.final_mass_kg = u.mass_kg(m);
  rep.claimed_final_mass_kg = mk[N];
  rep.tof_days = u.time_days(t);
  return rep;
}

}  // namespace spiral::problems
