// Many-revolution solution files and their independent verification
// (kinds/manyrev/manyrev.hpp).
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/dynamics/cylindrical_shadow.hpp>
#include <spiral/dynamics/rk8.hpp>
#include <spiral/io/json.hpp>

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace spiral::problems {

using nlohmann::json;
using solution_io::field;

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
                  {"central_body", s.central_body},
                  {"direction", s.backward ? "backward" : "forward"},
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
                  {"moon_ephemeris", to_string(s.moon_ephemeris)},
                  {"sun", s.sun},
                  {"mu_sun_km3s2", s.mu_sun_km3s2},
                  {"r_sun_km", s.r_sun_km},
                  {"sun_time", s.sun_time_mirrored ? "mirrored" : "physical"},
                  {"eclipse",
                   {{"enabled", s.eclipse.enabled},
                    {"model", "smoothed_conical"},
                    {"sharpness", s.eclipse.sharpness},
                    {"transition", s.eclipse.transition},
                    {"mesh_updates", s.eclipse.mesh_updates}}},
                  {"initial_mee", s.initial_mee},
                  {"initial_rv", s.initial_rv},
                  {"target_radius_km", s.target_radius_km},
                  {"target_velocity_kms", s.target_velocity_kms},
                  {"target_mee", s.target_mee ? json(*s.target_mee) : json(nullptr)},
                  {"target_free", s.target_free},
                  {"du_km", s.du_km},
                  {"time_factor", s.time_factor},
                  {"mesh", s.mesh.empty() ? "uniform" : "refined"},
                  {"objective", to_string(s.objective)},
                  {"target_time_days", s.target_time_days ? json(*s.target_time_days) : json(nullptr)}};
  j["frame"] = s.central_body == "mars"
                   ? "Mars-centred, Mars equator (IAU pole), x at the ascending node of the J2000 ecliptic"
                   : "geocentric, Earth equator (ICRF axes)";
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
    tau.push_back(p.stage_start(k));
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
  const geo::SmoothedShadow& shadow = p.cartesian_model().shadow;
  std::vector<double> gam;  // gamma_L at the stage boundaries, with the shadow model
  if (shadow.enabled) {
    // gamma_L (eq. 5.12) at every stage boundary, for plots and reports.
    gam.resize(N + 1);
    for (int k = 0; k <= N; ++k) {
      const ManyRevProblem::State x = t.x.col(k);
      Eigen::Vector3d r, v;
      p.cartesian(x, r, v);
      gam[k] = shadow.sunlight_at(x[0], r);
    }
    tr["sunlight"] = gam;
  }
  const geo::Perturbations& pert = p.perturbations();
  if (shadow.enabled || s.path.eclipse_duration()) {
    // Sec. 6.2: the beta angle (eq. 6.9) and the cylindrical-shadow passage of the
    // osculating orbit (sec. 6.2.4) at every stage boundary, and the eclipses: runs of
    // boundaries with gamma_L <= 0.5 (the thesis' test, Fig. 6.12) or in the cylinder.
    std::vector<double> beta(N + 1), passage(N + 1);
    std::vector<char> dark(N + 1);
    const double tu_min = u.tu_s / 60.0;
    for (int k = 0; k <= N; ++k) {
      // The osculating MEE of the boundary state, whatever the representation.
      const ManyRevProblem::State x =
          s.state == StateRep::mee ? ManyRevProblem::State(t.x.col(k)) : geo::cartesian_state_to_mee(t.x.col(k), p.mu());
      const Eigen::Vector3d sun = pert.sun_orbit.kinematics(x[0]).r.normalized();
      const std::array<double, 3> sh{sun[0], sun[1], sun[2]};
      const double hh = x[4], kk = x[5], s2 = 1.0 + hh * hh + kk * kk;
      const std::array<double, 3> w{2.0 * kk / s2, -2.0 * hh / s2, (1.0 - hh * hh - kk * kk) / s2};
      beta[k] = geo::beta_angle(w, sh) * 180.0 / M_PI;
      const auto d = geo::cylindrical_eclipse_duration(x[1], x[2], x[3], x[4], x[5], x[6], sh, pert.r_earth, p.mu());
      passage[k] = d.current * tu_min;
      dark[k] = (d.in_shadow || (shadow.enabled && gam[k] <= 0.5)) ? 1 : 0;
    }
    tr["beta_deg"] = beta;
    tr["shadow_passage_min"] = passage;
    json ev = json::array();
    for (int k = 0; k <= N;) {
      if (!dark[k]) {
        ++k;
        continue;
      }
      int e = k;
      double longest = 0.0;
      while (e <= N && dark[e]) longest = std::max(longest, passage[e++]);
      Eigen::Vector3d r, v;
      p.cartesian(t.x.col(k), r, v);
      ev.push_back({{"first_stage", k},
                    {"t_days", u.time_days(t.x(0, k))},
                    {"radius_km", r.norm() * u.du_km},
                    {"beta_deg", beta[k]},
                    {"cylinder", longest > 0.0},
                    {"cylinder_passage_min", longest}});
      k = e;
    }
    j["eclipses"] = std::move(ev);
  }
  if (!s.forced_coast.empty()) {
    std::vector<int> fc(N);
    for (int k = 0; k < N; ++k) fc[k] = p.forced_coast(k) ? 1 : 0;
    tr["forced_coast"] = fc;
  }
  tr["alpha_rad"] = al;
  tr["beta_rad"] = be;
  j["trajectory"] = std::move(tr);
  const ManyRevProblem::State xf = t.x.col(N);
  const auto psi = p.terminal_constraints(xf);
  j["final_mass_kg"] = u.mass_kg(xf[7]);
  // Backward in time the mass grows towards the far end, the transfer's start.
  j["propellant_kg"] = std::abs(s.mass_kg - u.mass_kg(xf[7]));
  j["tof_days"] = p.time_of_flight_days(xf);
  j["psi"] = std::vector<double>(psi.data(), psi.data() + 5);
  j["constraint_norm"] = psi.norm();  // the target orbit's (a target time's error is below)
  if (s.target_time_days) j["target_time_error_days"] = p.time_of_flight_days(xf) - *s.target_time_days;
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
  // Added with the Mars transfer; files written before are geocentric and forward.
  if (pr.contains("central_body")) s.central_body = field<std::string>(pr, "central_body", src);
  if (pr.contains("direction")) {
    const auto d = field<std::string>(pr, "direction", src);
    if (d != "forward" && d != "backward") throw SolutionError(src + ": problem.direction must be forward or backward");
    s.backward = d == "backward";
  }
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
  // Added with the eclipse model; files written before have neither (and used neither).
  if (pr.contains("moon_ephemeris")) {
    const auto me = field<std::string>(pr, "moon_ephemeris", src);
    if (me != "erfa" && me != "table_4_2") throw SolutionError(src + ": problem.moon_ephemeris must be erfa or table_4_2");
    s.moon_ephemeris = me == "erfa" ? MoonEphemeris::erfa : MoonEphemeris::table_4_2;
  }
  if (pr.contains("sun")) s.sun = field<bool>(pr, "sun", src);
  if (pr.contains("mu_sun_km3s2")) s.mu_sun_km3s2 = field<double>(pr, "mu_sun_km3s2", src);
  if (pr.contains("r_sun_km")) s.r_sun_km = field<double>(pr, "r_sun_km", src);
  if (pr.contains("sun_time")) s.sun_time_mirrored = field<std::string>(pr, "sun_time", src) == "mirrored";
  if (pr.contains("eclipse")) {
    const json e = field<json>(pr, "eclipse", src);
    s.eclipse.enabled = field<bool>(e, "enabled", src);
    s.eclipse.sharpness = field<double>(e, "sharpness", src);
    s.eclipse.transition = field<double>(e, "transition", src);
    if (e.contains("mesh_updates")) s.eclipse.mesh_updates = field<int>(e, "mesh_updates", src);
  }
  s.initial_mee = field<std::array<double, 6>>(pr, "initial_mee", src);
  s.initial_rv = field<std::array<double, 6>>(pr, "initial_rv", src);
  s.target_radius_km = field<double>(pr, "target_radius_km", src);
  s.target_velocity_kms = field<double>(pr, "target_velocity_kms", src);
  if (pr.contains("target_mee") && !pr["target_mee"].is_null())
    s.target_mee = field<std::array<double, 5>>(pr, "target_mee", src);
  if (pr.contains("target_free")) s.target_free = field<std::array<bool, 5>>(pr, "target_free", src);
  s.du_km = field<double>(pr, "du_km", src);
  s.time_factor = field<double>(pr, "time_factor", src);
  if (pr.contains("objective")) {
    const auto o = field<std::string>(pr, "objective", src);
    if (o != "mass" && o != "time") throw SolutionError(src + ": problem.objective must be mass or time");
    s.objective = o == "time" ? ManyRevObjective::time : ManyRevObjective::mass;
  }
  if (pr.contains("target_time_days") && !pr["target_time_days"].is_null())
    s.target_time_days = field<double>(pr, "target_time_days", src);
  if (pr.contains("mesh")) {
    const auto mesh = field<std::string>(pr, "mesh", src);
    if (mesh != "uniform" && mesh != "refined") throw SolutionError(src + ": problem.mesh must be uniform or refined");
    if (mesh == "refined") {
      const json tr = field<json>(j, "trajectory", src);
      s.mesh = field<std::vector<double>>(tr, "tau", src);
      if (s.backward)  // the spec's mesh is |tau| (ManyRevSpec::mesh)
        for (double& m : s.mesh) m = -m;
      if (tr.contains("forced_coast")) {
        for (const int f : field<std::vector<int>>(tr, "forced_coast", src)) s.forced_coast.push_back(f != 0 ? 1 : 0);
      }
    }
  }
  try {
    s.validate();
  } catch (const std::invalid_argument& e) {
    throw SolutionError(src + ": " + e.what());
  }
  return s;
}

Eigen::MatrixXd resample_manyrev_controls(const std::vector<double>& tau, const Eigen::MatrixXd& u,
                                          const ManyRevProblem& p) {
  const std::size_t n0 = static_cast<std::size_t>(u.cols());
  if (n0 == 0 || tau.size() != n0 + 1)
    throw std::invalid_argument("resample_manyrev_controls: tau must have n + 1 entries");
  // Along |tau| (a backward solve's anomaly decreases): the source's boundaries from 0.
  std::vector<double> a(n0 + 1);
  for (std::size_t i = 0; i <= n0; ++i) a[i] = std::abs(tau[i] - tau.front());
  const double old_span = a.back();
  if (!(old_span > 0.0) || !std::isfinite(old_span))
    throw std::invalid_argument("resample_manyrev_controls: tau must span a finite, non-zero anomaly");
  const double new_span = std::abs(p.final_tau());
  const double scale = old_span / new_span;
  constexpr double kTwoPi = 2.0 * M_PI;
  const int N = p.stages();
  Eigen::MatrixXd out(3, N);
  for (int k = 0; k < N; ++k) {
    // The new stage's midpoint, and the source anomaly at the same phase in the orbit
    // (the same anomaly mod 2 pi) in the revolution nearest the proportional one
    // (mid * scale): thrust arcs stay about the apsides they were optimized for, which
    // the plain proportional map loses (a step of half a revolution in 10 would put
    // apogee arcs at perigee by mid-transfer). With equal spans the shift is zero and
    // the map is the proportional one.
    const double mid = std::abs(0.5 * (p.stage_start(k) + p.stage_start(k + 1)));
    const double shift = kTwoPi * std::round((mid * scale - mid) / kTwoPi);
    // Past either end, the nearest revolution at that phase that the source has.
    double at = mid + shift;
    if (at > old_span && at - kTwoPi >= 0.0) at -= kTwoPi;
    if (at < 0.0 && at + kTwoPi <= old_span) at += kTwoPi;
    at = std::clamp(at, 0.0, old_span);
    const auto it = std::upper_bound(a.begin(), a.end(), at);
    const std::size_t i =
        std::min(n0 - 1, static_cast<std::size_t>(std::max<std::ptrdiff_t>(0, (it - a.begin()) - 1)));
    out.col(k) = u.col(static_cast<Eigen::Index>(i));
    if (p.forced_coast(k)) out(0, k) = 0.0;
  }
  return out;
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
  Eigen::MatrixXd u(3, static_cast<Eigen::Index>(n0));
  for (std::size_t i = 0; i < n0; ++i) u.col(static_cast<Eigen::Index>(i)) << th[i], al[i], be[i];
  // The solution's stage boundaries in its anomaly (equal stages over p's span if the
  // file has no tau).
  std::vector<double> tau(n0 + 1);
  if (tr.contains("tau")) {
    tau = field<std::vector<double>>(tr, "tau", src);
    if (tau.size() != n0 + 1 || !(tau.back() != tau.front()) || !std::isfinite(tau.back() - tau.front()))
      throw SolutionError(src + ": trajectory.tau does not match the controls");
  } else {
    for (std::size_t i = 0; i <= n0; ++i) tau[i] = p.final_tau() * static_cast<double>(i) / static_cast<double>(n0);
  }
  g.u = resample_manyrev_controls(tau, u, p);
  if (!g.u.allFinite()) throw SolutionError(src + ": non-finite controls");
  g.w.resize(0);
  g.lambda.setZero(p.num_constraints());
  if (j.contains("multipliers")) {
    // The orbit's multipliers carry over; a target time's only to a problem with one.
    const auto l = field<std::vector<double>>(j, "multipliers", src);
    const std::size_t n = std::min(l.size(), static_cast<std::size_t>(p.num_constraints()));
    if (l.size() >= ManyRevProblem::nc)
      for (std::size_t i = 0; i < n; ++i) g.lambda[static_cast<Eigen::Index>(i)] = l[i];
  }
  return g;
}

const char* to_string(VerifyDomain d) { return d == VerifyDomain::anomaly ? "anomaly" : "time"; }

ManyRevTrajectoryArrays read_manyrev_trajectory(const json& j, const std::string& src, int stages) {
  const json tr = field<json>(j, "trajectory", src);
  ManyRevTrajectoryArrays a;
  a.t_days = field<std::vector<double>>(tr, "t_days", src);
  a.throttle = field<std::vector<double>>(tr, "throttle", src);
  a.alpha_rad = field<std::vector<double>>(tr, "alpha_rad", src);
  a.beta_rad = field<std::vector<double>>(tr, "beta_rad", src);
  a.r_km = field<std::vector<std::array<double, 3>>>(tr, "r_km", src);
  a.v_kms = field<std::vector<std::array<double, 3>>>(tr, "v_kms", src);
  a.mass_kg = field<std::vector<double>>(tr, "mass_kg", src);
  const auto N = static_cast<std::size_t>(stages);
  if (a.t_days.size() != N + 1 || a.throttle.size() != N || a.alpha_rad.size() != N || a.beta_rad.size() != N ||
      a.r_km.size() != N + 1 || a.v_kms.size() != N + 1 || a.mass_kg.size() != N + 1)
    throw SolutionError(src + ": trajectory arrays do not match " + std::to_string(N) + " stages");
  return a;
}

ManyRevVerifyReport verify_manyrev_solution(const json& j, const std::string& src, double rtol, VerifyDomain domain) {
  const ManyRevSpec spec = manyrev_spec_from_json(j, src);
  const ManyRevProblem p(spec);
  const auto& u = p.units();
  const ManyRevTrajectoryArrays a = read_manyrev_trajectory(j, src, p.stages());
  const auto& [td, th, al, be, mk, rk, vk] = a;
  const std::size_t N = static_cast<std::size_t>(p.stages());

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
    const geo::CartesianTime model = geo::time_domain(p.cartesian_model());
    Eigen::Matrix<double, 7, 1> x, x1;
    x << r, v, m;
    for (std::size_t k = 0; k < N; ++k) {
      const Eigen::Vector3d c(th[k], al[k], be[k]);
      const double t0 = u.days_nd(td[k]), t1 = u.days_nd(td[k + 1]);
      if (!(spec.backward ? t1 < t0 : t1 > t0))
        throw SolutionError(src + ": stage times must " + (spec.backward ? "decrease" : "increase") + " (stage " +
                            std::to_string(k) + ")");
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
        rk87_adaptive(model, x, c, p.stage_start(static_cast<int>(k)), p.stage_start(static_cast<int>(k) + 1), rtol,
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
  rep.tof_days = std::abs(u.time_days(t));
  return rep;
}

}  // namespace spiral::problems
