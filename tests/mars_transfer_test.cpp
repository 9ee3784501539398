// The Mars orbit transfer of thesis sec. 6.2.6: another central body and its frame, a
// transfer posed backward in time, a target with free elements and the mirrored Sun
// (kinds/manyrev/manyrev.hpp, astro/ephemeris.hpp).
#include <catch2/catch.hpp>

#include "test_files.hpp"

#include <spiral/astro/ephemeris.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/dynamics/rk8.hpp>
#include <spiral/kinds/manyrev/eclipse_mesh.hpp>
#include <spiral/kinds/manyrev/guess.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/kinds/manyrev/state_table.hpp>

#include <cmath>

using namespace spiral;
using namespace spiral::problems;

using spiral_test::check_refused;
using spiral_test::config_path;
using spiral_test::read_text;
using spiral_test::replace;

namespace {
const auto parse = [](const std::string& text, const std::string& source) { return parse_manyrev_config(text, source); };

// The orbit normal of MEE h, k (eq. 2.22: w_hat = [2k, -2h, 1 - h^2 - k^2] / s^2).
Eigen::Vector3d orbit_normal(double h, double k) {
  const double s2 = 1.0 + h * h + k * k;
  return Eigen::Vector3d(2.0 * k, -2.0 * h, 1.0 - h * h - k * k) / s2;
}

// mars_eclipse_40.toml shortened: 5 revolutions of 30 stages to p = 24,800 km.
std::string short_mars_config() {
  std::string t = read_text(config_path("mars_eclipse_40.toml"));
  t = replace(t, "revolutions = 40", "revolutions = 5");
  t = replace(t, "stages_per_revolution = 60", "stages_per_revolution = 30");
  t = replace(t, "p_km = 100000.0", "p_km = 24800.0");
  return t;
}
}  // namespace

TEST_CASE("The Mars frame gives the thesis' initial beta angle", "[mars]") {
  const auto cfg = load_manyrev_config(config_path("mars_eclipse_40.toml"));
  const auto& s = cfg.spec;
  REQUIRE(s.central_body == "mars");
  CHECK(s.mu_earth_km3s2 == 42828.3);
  CHECK(s.r_earth_km == 3389.9);
  CHECK(s.J2 == 1.96045e-3);
  // Fig. 6.12: beta_0 = -33.48 deg (eq. 6.9). The IAU pole and eraPlan94's Mars give
  // -33.50; 0.05 deg is ~2 hours of the Sun's motion seen from Mars (0.52 deg/day).
  const GeocentricState sun = sun_planetocentric("mars", s.epoch);
  const double beta = std::asin(orbit_normal(s.initial_mee[3], s.initial_mee[4]).dot(sun.r_km.normalized()));
  CHECK(beta * 180.0 / M_PI == Approx(-33.48).margin(0.05));
  // The Sun is 1.48 au from Mars at the epoch (eraPlan94), and the frame is a rotation.
  CHECK(sun.r_km.norm() / 149597870.7 == Approx(1.4807).margin(1e-3));
  const Eigen::Matrix3d R = mars_equatorial_from_ecliptic(s.epoch);
  CHECK((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-14);
  CHECK(R.determinant() == Approx(1.0).margin(1e-14));
  // The physical Sun is where it was before the epoch: 120 days earlier beta is far
  // from 0 (no eclipse season, mars_eclipse_40_physical.toml); the mirrored one reaches
  // the thesis' end value 23.59 deg after about 102 days.
  const auto beta_at = [&](double days) {
    const Eigen::Vector3d r = sun_planetocentric("mars", s.epoch.plus_days(days)).r_km;
    return std::asin(orbit_normal(s.initial_mee[3], s.initial_mee[4]).dot(r.normalized())) * 180.0 / M_PI;
  };
  CHECK(beta_at(-120.0) < -60.0);
  CHECK(beta_at(102.0) == Approx(23.59).margin(0.3));
}

TEST_CASE("Mars configs: refused with the key named", "[mars][config]") {
  const std::string text = read_text(config_path("mars_eclipse_40.toml"));
  for (const auto& [bad, mention] : std::vector<std::pair<std::string, std::string>>{
           {replace(text, "name = \"mars\"", "name = \"venus\""), "central_body.name"},
           {replace(text, "[perturbations]\nj2 = true", "[perturbations]\nj2 = true\nmoon = true"), "perturbations.moon"},
           {replace(text, "[perturbations]\nj2 = true", "[perturbations]\nj2 = true\nj3 = true"), "perturbations.j3"},
           {replace(text, "[central_body]", "[earth]\nradius_km = 6378.0\n\n[central_body]"), "central_body.name"},
           {replace(text, "free = [\"h\", \"k\"]", "free = [\"p\", \"h\"]"), "target.free"},
           {replace(text, "free = [\"h\", \"k\"]", "free = [\"h\", \"h\"]"), "target.free"},
           {replace(text, "free = [\"h\", \"k\"]", "free = [\"h\", \"L\"]"), "target.free"},
           {replace(text, "free = [\"h\", \"k\"]", "free = [\"g\"]"), "target.g"},
           {replace(text, "free = [\"h\", \"k\"]", "free = [\"h\"]"), "target.k"},
           {replace(text, "direction = \"backward\"", "direction = \"sideways\""), "transfer.direction"},
           {replace(text, "direction = \"backward\"", "direction = \"forward\""), "sun.time"},
           {replace(text, "transition = 1.0", "transition = 1.0\nmesh_updates = 21"), "eclipse.mesh_updates"}})
    check_refused(parse, bad, mention);
  // An Earth-centred config keeps its constants and frame.
  const auto leo = load_manyrev_config(config_path("leo_geo_mee60_248_eclipse.toml"));
  CHECK(leo.spec.central_body == "earth");
  CHECK_FALSE(leo.spec.backward);
}

TEST_CASE("Free target elements: their rows of psi vanish", "[mars][target]") {
  const auto cfg = parse(short_mars_config(), "short.toml");
  const ManyRevProblem p(cfg.spec);
  ManyRevProblem::State x = p.initial();
  x[1] = p.units().length_nd(25000.0);
  x[2] = 0.01;
  x[3] = -0.02;
  const auto psi = p.terminal_constraints(x);
  CHECK(psi[0] == Approx(p.units().length_nd(25000.0 - 24800.0)).margin(1e-14));
  CHECK(psi[1] == 0.01);
  CHECK(psi[2] == -0.02);
  // h, k are the initial plane's, far from the (unused) target value 0: free.
  CHECK(psi[3] == 0.0);
  CHECK(psi[4] == 0.0);
}

// Backward in time: the stage map runs the anomaly down, the clock falls and thrust adds
// mass. Physically the trajectory is then flown forward from its far end: re-integrated
// forward in time (adaptive RK8(7) in the time domain, the stages in reverse order) it must
// return to the given initial state and mass.
TEST_CASE("A backward transfer is the time reverse of a forward flight", "[mars][backward]") {
  const auto cfg = parse(short_mars_config(), "short.toml");
  const ManyRevProblem p(cfg.spec);
  const ddp::PhaseTrajectory g = manyrev_first_iterate(p, cfg.initial_guess, PitchLaw::constant);
  const int N = p.stages();
  Eigen::MatrixXd X(ManyRevProblem::nx, N + 1);
  X.col(0) = p.initial();
  ddp::VectorXd xn(ManyRevProblem::nx);
  for (int k = 0; k < N; ++k) {
    p.transition(0, k, X.col(k), g.u.col(k), g.w, xn);
    X.col(k + 1) = xn;
    CHECK(X(0, k + 1) < X(0, k));  // t falls
    CHECK(X(7, k + 1) > X(7, k));  // half throttle: the mass grows
  }
  CHECK(p.final_tau() == Approx(-10.0 * M_PI));
  // Anti-track thrust backward in time raises the orbit.
  CHECK(X(1, N) > X(1, 0));

  const geo::CartesianTime model = geo::time_domain(p.cartesian_model());
  Eigen::Vector3d r, v;
  p.cartesian(X.col(N), r, v);
  Eigen::Matrix<double, 7, 1> y, y1;
  y << r, v, X(7, N);
  for (int k = N - 1; k >= 0; --k) {
    const Eigen::Vector3d c = g.u.col(k);
    rk87_adaptive(model, y, c, X(0, k + 1), X(0, k), 1e-12, 1e-15, y1);
    y = y1;
  }
  Eigen::Vector3d r0, v0;
  p.cartesian(p.initial(), r0, v0);
  // The stages' fixed RK8 steps err by ~1e-9 over 150 stages of 12 deg (the thesis'
  // 6-deg MEE60 stages err ~1e-11 per stage); 1e-7 of the orbit radius is ~2 m.
  CHECK((y.head<3>() - r0).norm() < 1e-7 * r0.norm());
  CHECK((y.segment<3>(3) - v0).norm() < 1e-7 * v0.norm());
  CHECK(y[6] == Approx(p.initial()[7]).epsilon(1e-10));
}

TEST_CASE("A short backward Mars transfer converges, spends propellant and verifies", "[mars][backward][solve]") {
  const auto cfg = parse(short_mars_config(), "short.toml");
  ManyRevProblem p(cfg.spec);
  ddp::Trajectory traj{manyrev_first_iterate(p, cfg.initial_guess, PitchLaw::constant)};
  ddp::Solver solver(p, cfg.solver);
  const ddp::Summary sum = solver.solve(traj);
  REQUIRE(sum.converged());
  const auto j = manyrev_solution_to_json(p, traj[0], sum, cfg.text);
  // The mass objective minimizes the mass at the far end: propellant is what the flight
  // from 24,800 km down to 23,460 km burns: near m (exp(dv/c) - 1) with dv = 37.0 m/s (the
  // tangential spiral v(23460) - v(24800) = 36.99 m/s and the Hohmann transfer 37.01 m/s
  // bracket the optimum between such close circles to first order) and c = 38.64 km/s,
  // 2.87 kg; +-3% for the five revolutions' discrete steering and the J2 term.
  const double prop = j["propellant_kg"].get<double>();
  CHECK(prop > 2.78);
  CHECK(prop < 2.96);
  CHECK(j["final_mass_kg"].get<double>() == Approx(3000.0 + prop).epsilon(1e-12));
  CHECK(j["tof_days"].get<double>() > 0.0);
  const auto rep = verify_manyrev_solution(j, "short.json", 1e-11, VerifyDomain::anomaly);
  CHECK(rep.psi_norm < 1e-7);
  CHECK(std::abs(rep.final_mass_kg - rep.claimed_final_mass_kg) < 1e-6);
  // The spec survives the solution file.
  const ManyRevSpec back = manyrev_spec_from_json(j, "short.json");
  CHECK(back.central_body == "mars");
  CHECK(back.backward);
  CHECK(back.sun_time_mirrored);
  CHECK(back.target_free == cfg.spec.target_free);

  // `spiral export`'s table (kinds/manyrev/state_table.hpp): in increasing time, each
  // row a state of the solution, each control on the row that starts its stage in time;
  // the OEM rotation takes Mars' pole (z of the frame) to the IAU pole in the ICRF.
  for (const int per_stage : {1, 2}) {
    const StateTable t = manyrev_state_table(j, "short.json", per_stage, 1e-11);
    const auto& tr = j["trajectory"];
    const std::size_t N = tr["throttle"].size();
    REQUIRE(t.rows.size() == per_stage * N + 1);
    CHECK(t.center == "MARS");
    CHECK(t.oem_frame == "ICRF");
    for (std::size_t i = 0; i + 1 < t.rows.size(); ++i) CHECK(t.rows[i + 1].t.days_since(t.rows[i].t) > 0.0);
    // The last row in time is the solution's first (backward: t falls along the stages).
    const auto r0 = tr["r_km"][0].get<std::array<double, 3>>();
    CHECK((t.rows.back().r_km - Eigen::Vector3d(r0[0], r0[1], r0[2])).norm() < 1e-6);
    CHECK(std::isnan(t.rows.back().throttle));
    // The first row in time starts (in time) the last stage.
    CHECK(t.rows.front().stage == static_cast<int>(N) - 1);
    CHECK(t.rows.front().throttle == tr["throttle"][N - 1].get<double>());
    const auto rN = tr["r_km"][N].get<std::array<double, 3>>();
    CHECK((t.rows.front().r_km - Eigen::Vector3d(rN[0], rN[1], rN[2])).norm() < (per_stage == 1 ? 1e-6 : 1.0));
  }
  const StateTable t = manyrev_state_table(j, "short.json", 1, 1e-11);
  const double T = back.epoch.days_since_j2000() / 36525.0, d2r = M_PI / 180.0;
  const double a0 = (317.68143 - 0.1061 * T) * d2r, d0 = (52.88650 - 0.0609 * T) * d2r;
  const Eigen::Vector3d pole(std::cos(d0) * std::cos(a0), std::cos(d0) * std::sin(a0), std::sin(d0));
  CHECK((t.to_oem * Eigen::Vector3d::UnitZ() - pole).norm() < 1e-12);
  CHECK((t.to_oem.transpose() * t.to_oem - Eigen::Matrix3d::Identity()).norm() < 1e-14);
}

// The maximum eclipse duration end to end (sec. 6.2.6 in miniature): five revolutions in
// eclipse season (the mirrored Sun puts beta near 0 on 2024-03-02), every passage about 84
// minutes; a limit of 80 minutes (c = 1000) must shorten them at a propellant cost, and
// both solutions verify. Four RK8 steps per 12-degree stage resolve the c_s = 100 ramp
// (one step leaves ||psi|| 4.6e-5 on re-integration).
TEST_CASE("A short eclipse-season transfer: the duration limit shortens the eclipses", "[mars][eclipse_duration][solve]") {
  std::string text = short_mars_config();
  text = replace(text, "epoch = \"2024-01-01T00:00:00\"", "epoch = \"2024-03-02T00:00:00\"");
  text = replace(text, "stages_per_revolution = 30", "stages_per_revolution = 30\nsteps_per_stage = 4");
  const auto free_cfg = parse(text, "free.toml");
  const auto lim_cfg =
      parse(replace(text, "[initial_guess]", "[path_constraints]\neclipse_duration_max_min = 80.0\n\n[initial_guess]"),
            "limit.toml");
  const auto longest = [](const nlohmann::json& j, int& count) {
    double m = 0.0;
    count = 0;
    for (const auto& e : j["eclipses"])
      if (e["cylinder"].get<bool>()) {
        m = std::max(m, e["cylinder_passage_min"].get<double>());
        ++count;
      }
    return m;
  };
  ManyRevProblem pf(free_cfg.spec);
  ddp::Trajectory tf{manyrev_first_iterate(pf, free_cfg.initial_guess, PitchLaw::constant)};
  const ddp::Summary sf = ddp::Solver(pf, free_cfg.solver).solve(tf);
  REQUIRE(sf.converged());
  const auto jf = manyrev_solution_to_json(pf, tf[0], sf, free_cfg.text);
  int nf = 0;
  const double df = longest(jf, nf);
  CHECK(nf == 5);  // one passage a revolution
  CHECK(df > 82.0);
  ManyRevProblem pl(lim_cfg.spec);
  ddp::Trajectory tl{manyrev_guess_from_json(jf, "free.json", pl)};
  const ddp::Summary sl = ddp::Solver(pl, lim_cfg.solver).solve(tl);
  REQUIRE(sl.converged());
  const auto jl = manyrev_solution_to_json(pl, tl[0], sl, lim_cfg.text);
  int nl = 0;
  const double dl = longest(jl, nl);
  // Shorter eclipses (measured 84.3 -> 83.2 min) for more propellant (2.88 -> 4.05 kg):
  // five revolutions cannot make the orbit eccentric enough to reach 80 minutes, so the
  // quadratic penalty settles where its slope balances the propellant's.
  CHECK(dl < df - 0.5);
  CHECK(jl["propellant_kg"].get<double>() > jf["propellant_kg"].get<double>() + 0.5);
  for (const auto* j : {&jf, &jl}) {
    const auto rep = verify_manyrev_solution(*j, "short.json", 1e-11, VerifyDomain::anomaly);
    CHECK(rep.psi_norm < 1e-7);
  }
}

// Penumbra mesh updates (sec. 5.5) backward in time: the stages run the anomaly down, so
// the refined mesh is the anomaly travelled |tau| and the problem's stages run over -mesh;
// "entry" is towards the shadow along the stages, which is an exit in time. The short
// eclipse-season transfer above on one RK8 step per stage: five passages, each found as
// a terminator pair; after two updates the eclipse stages coast, the re-solve converges
// and the solution verifies in both domains, and the mesh survives the solution file.
TEST_CASE("Penumbra mesh updates on a transfer backward in time", "[mars][backward][eclipse][mesh]") {
  std::string text = short_mars_config();
  text = replace(text, "epoch = \"2024-01-01T00:00:00\"", "epoch = \"2024-03-02T00:00:00\"");
  const auto cfg = parse(text, "short.toml");
  ManyRevProblem p(cfg.spec);
  ddp::Trajectory t{manyrev_first_iterate(p, cfg.initial_guess, PitchLaw::constant)};
  const ddp::Summary sum = ddp::Solver(p, cfg.solver).solve(t);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  const auto j0 = manyrev_solution_to_json(p, t[0], sum, cfg.text);
  const double psi0 = verify_manyrev_solution(j0, "uniform", 1e-13, VerifyDomain::anomaly).psi_norm;

  const auto cr = find_penumbra_crossings(p, t[0]);
  std::vector<PenumbraCrossing> term;
  for (const auto& x : cr)
    if (x.terminator) term.push_back(x);
  // One passage a revolution (the test above counts five), two terminators each.
  CHECK(term.size() == 10);
  for (std::size_t i = 0; i < term.size(); ++i) {
    INFO("crossing " << i << " at tau " << term[i].tau);
    CHECK(term[i].tau < 0.0);
    if (i > 0) {
      CHECK(term[i].entry != term[i - 1].entry);
      CHECK(term[i].tau < term[i - 1].tau);  // stage order: tau falls
    }
    const int k = term[i].stage;
    CHECK(term[i].tau <= p.stage_start(k));
    CHECK(term[i].tau >= p.stage_start(k + 1));
    ddp::VectorXd xk = t[0].x.col(k), uk = t[0].u.col(k), xe(8);
    p.stage_map().propagate(xk, uk, ddp::VectorXd(0), p.stage_start(k), term[i].tau, xe);
    CHECK(std::abs(penumbra_margin(p, xe)) < 1e-9);
  }

  auto up1 = update_eclipse_mesh(p.spec(), p, t[0], cfg.solver);
  INFO(up1.summary.brief_report());
  REQUIRE(up1.summary.converged());
  auto up2 = update_eclipse_mesh(p.spec(), *up1.problem, up1.trajectory[0], cfg.solver);
  INFO(up2.summary.brief_report());
  REQUIRE(up2.summary.converged());
  const ManyRevProblem& q = *up2.problem;
  CHECK(q.stages() > p.stages());
  CHECK(up2.coast_stages > 0);
  for (int k = 0; k < q.stages(); ++k) {
    CHECK(q.stage_start(k + 1) < q.stage_start(k));
    if (q.forced_coast(k)) {
      CHECK(up2.trajectory[0].u(0, k) == 0.0);
      // A forced coast lies in the shadow: its midpoint is past the terminator.
      ddp::VectorXd xk = up2.trajectory[0].x.col(k), uk = up2.trajectory[0].u.col(k), xm(8);
      q.stage_map().propagate(xk, uk, ddp::VectorXd(0), q.stage_start(k),
                              0.5 * (q.stage_start(k) + q.stage_start(k + 1)), xm);
      CHECK(penumbra_margin(q, xm) < 0.0);
    }
  }
  CHECK(q.stage_start(q.stages()) == Approx(p.final_tau()).epsilon(1e-15));
  const auto j = manyrev_solution_to_json(q, up2.trajectory[0], up2.summary, cfg.text);
  // One RK8 step per 12-degree stage does not resolve the c_s = 100 ramp (measured
  // ||psi|| 4.6e-5 on re-integration); the refined mesh does (below). The optimum coasts
  // through the shadow anyway: forcing it changes the mass by 1.5e-5 kg (measured).
  CHECK(psi0 > 1e-6);
  CHECK(std::abs(j["final_mass_kg"].get<double>() - j0["final_mass_kg"].get<double>()) < 1e-3);
  for (const auto dom : {VerifyDomain::anomaly, VerifyDomain::time}) {
    INFO("domain " << to_string(dom));
    const auto r = verify_manyrev_solution(j, "refined", 1e-13, dom);
    CHECK(r.psi_norm <= 1e-7);  // measured 9.0e-8 (anomaly) and 8.4e-8 (time)
    CHECK(r.final_mass_kg == Approx(j["final_mass_kg"].get<double>()).margin(1e-3));
  }
  const ManyRevSpec back = manyrev_spec_from_json(j, "refined");
  CHECK(back.mesh == q.spec().mesh);
  CHECK(back.forced_coast == q.spec().forced_coast);
  const ManyRevProblem q2(back);
  for (int k = 0; k <= q.stages(); ++k) CHECK(q2.stage_start(k) == q.stage_start(k));
  const ddp::PhaseTrajectory g = manyrev_guess_from_json(j, "refined", q2);
  CHECK((g.u - up2.trajectory[0].u).cwiseAbs().maxCoeff() == 0.0);
}
