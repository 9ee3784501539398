// The smoothed conical eclipse model (thesis sec. 5.1-5.2, dynamics/eclipse.hpp), the
// Keplerian Sun and Moon from ERFA's states (sec. 5.3.2, dynamics/kepler_orbit.hpp) and
// the solar third body: hand-computed shadow cases, the logistic's limits, derivatives
// against finite differences, and the config's refusals.
#include <catch2/catch.hpp>

#include "spiral_cli.hpp"
#include "test_files.hpp"

#include <spiral/astro/ephemeris.hpp>
#include <spiral/dynamics/dual2.hpp>
#include <spiral/dynamics/eclipse.hpp>
#include <spiral/dynamics/geocentric.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/manyrev/eclipse_mesh.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/kinds/rendezvous/config.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <unistd.h>

using namespace spiral;
using namespace spiral::problems;
using geo::ShadowRegion;
namespace fs = std::filesystem;
using spiral_test::check_refused;
using spiral_test::config_path;
using spiral_test::data;
using spiral_test::read_text;

namespace {

constexpr double kAu = 149597870.7, kRe = 6378.14, kRs = 695500.0;  // km (Table 5.2)

const auto parse = [](const std::string& text, const std::string& source) { return parse_manyrev_config(text, source); };

}  // namespace

// The Sun on the +x axis at 1 au; the expected angles were computed by hand from eq.
// 5.4-5.6 (values to 1e-12 rad from a separate script: asin/acos of the same ratios).
TEST_CASE("Shadow geometry: full sun, umbra, penumbra, antumbra and a Sun nearer than the body", "[eclipse]") {
  const Eigen::Vector3d sun(kAu, 0.0, 0.0);
  const double cs = 289.78;
  const auto gamma = [&](const geo::ShadowGeometry& g) { return geo::logistic(cs * (g.aD - (g.aSR + g.aBR))); };
  {
    // Between the Earth and the Sun, 7000 km out: the Earth is straight behind, aD = pi.
    const auto g = geo::shadow_geometry({7000.0, 0.0, 0.0}, sun, kRs, kRe);
    CHECK(g.region == ShadowRegion::sunlight);
    CHECK(g.aD == Approx(M_PI).margin(1e-12));
    CHECK(g.aBR == Approx(1.1460974649004398).margin(1e-12));  // asin(6378.14/7000)
    CHECK(g.aSR == Approx(0.004649364646886601).margin(1e-14));  // asin(695500/(au - 7000))
    CHECK(gamma(g) == 1.0);
  }
  {
    // The Sun straight behind the Earth, 7000 km on the night side: umbra, aD = 0.
    const auto g = geo::shadow_geometry({-7000.0, 0.0, 0.0}, sun, kRs, kRe);
    CHECK(g.region == ShadowRegion::umbra);
    CHECK(g.aD == Approx(0.0).margin(1e-12));
    CHECK(g.aSR == Approx(0.004648929556947977).margin(1e-14));  // asin(695500/(au + 7000))
    CHECK(gamma(g) == 0.0);
  }
  {
    // Above the terminator at y = R/sin(89.9 deg) = 6378.149714475079 km: aBR = 89.9 deg,
    // aD = 90 deg - atan(y/au); aBR - aSR < aD < aBR + aSR, so penumbra.
    const auto g = geo::shadow_geometry({0.0, 6378.149714475079, 0.0}, sun, kRs, kRe);
    CHECK(g.region == ShadowRegion::penumbra);
    CHECK(g.aD == Approx(1.5707536914974771).margin(1e-12));
    CHECK(g.aBR == Approx(1.5690509975428988).margin(1e-10));
    CHECK(g.aSR == Approx(0.004649147087512223).margin(1e-14));
    CHECK(gamma(g) == Approx(0.2986314718954385).margin(1e-7));  // 1/(1 + exp(289.78 x 0.0029464531))
  }
  {
    // 2e6 km behind the Earth, past the umbra's apex (R_E au/(R_sun - R_E) = 1.38e6 km):
    // the Earth's disc (aBR 0.00319 rad) is inside the Sun's (aSR 0.00459): antumbra.
    // (The thesis' antumbra test reads aD <= aBR - aSR, which no aD >= 0 meets when aSR >
    // aBR; the region is aD <= |aBR - aSR|, as for the umbra.)
    const auto g = geo::shadow_geometry({-2e6, 0.0, 0.0}, sun, kRs, kRe);
    CHECK(g.region == ShadowRegion::antumbra);
    CHECK(g.aBR == Approx(0.0031890754055873987).margin(1e-14));
    CHECK(g.aSR == Approx(0.004587811402693747).margin(1e-14));
    // Far from the Earth the discs are small beside the logistic's width (1/c_s = 0.0035
    // rad for the LEO-tuned c_s): gamma_L = 1/(1 + exp(c_s (aSR + aBR))) = 0.0950 at aD = 0.
    CHECK(gamma(g) == Approx(0.09504057013683846).margin(1e-12));
  }
  {
    // The body farther than the Sun (eq. 5.7 needs |r_B/sc| < |r_sun/sc|): no eclipse,
    // though the discs overlap.
    const auto g = geo::shadow_geometry({2.0 * kAu, 0.0, 0.0}, {1.5 * kAu, 0.0, 0.0}, kRs, kRe);
    CHECK(!g.body_nearer);
    CHECK(g.region == ShadowRegion::sunlight);
  }
}

TEST_CASE("Logistic sunlight fraction: limits, half value at the transition, sharpness and shift", "[eclipse]") {
  CHECK(geo::logistic(0.0) == 0.5);                 // eq. 5.9: half-valued at the transition
  CHECK(geo::logistic(41.0) == 1.0);                // saturated (exp(-40) below 1.0's rounding)
  CHECK(geo::logistic(-41.0) == 0.0);
  CHECK(geo::logistic(39.0) == Approx(1.0).margin(1e-16));
  CHECK(geo::logistic(-39.0) > 0.0);
  CHECK(geo::logistic(-39.0) < 1e-16);
  CHECK(geo::logistic(2.0) + geo::logistic(-2.0) == Approx(1.0).margin(1e-15));  // symmetry
  // The model on a spacecraft whose aD sits 1 mrad outside aSR + aBR: sharper c_s moves
  // gamma towards the Heaviside value 1; c_t > 1 moves the transition outwards (eq. 5.12).
  geo::SmoothedShadow s;
  s.enabled = true;
  s.sun_radius = kRs;
  s.body_radius = kRe;
  geo::ShadowGeometry g;
  g.aSR = 0.0046;
  g.aBR = 1.0;
  g.aD = 1.0056;
  double last = 0.5;
  for (double cs : {10.0, 100.0, 289.78, 1000.0, 10000.0}) {
    s.sharpness = cs;
    s.transition = 1.0;
    const double v = geo::logistic(s.argument(g));
    CHECK(v > last);
    last = v;
  }
  CHECK(last > 0.99995);
  s.sharpness = 289.78;
  s.transition = 1.002;  // transition at 1.0092 rad: now inside it
  CHECK(geo::logistic(s.argument(g)) < 0.5);
  // Off: always 1.
  geo::SmoothedShadow off;
  CHECK(off.sunlight_at(0.0, Eigen::Vector3d(-1.0, 0.0, 0.0)) == 1.0);
}

TEST_CASE("Sunlight fraction: value, gradient and Hessian in time and position against finite differences",
          "[eclipse][derivatives]") {
  // Nondimensional as the LEO-GEO problem: DU = 42164 km, a Kepler Sun from ERFA's.
  const auto spec = load_manyrev_config(config_path("leo_geo_mee60_248_eclipse.toml")).spec;
  const ManyRevProblem p(spec);
  const geo::SmoothedShadow& sh = p.cartesian_model().shadow;
  REQUIRE(sh.enabled);
  // Points across the penumbra of a 7000 km orbit in the Sun-Earth plane at t = 0.2
  // (anti-Sun direction from the Kepler Sun), at several depths of the transition.
  Eigen::Vector3d rs, vs;
  sh.sun_orbit.state(0.2, rs, vs);
  const Eigen::Vector3d u = -rs.normalized();
  const Eigen::Vector3d w = u.cross(Eigen::Vector3d::UnitZ()).normalized();
  const double r = 7000.0 / spec.du_km;
  int tested = 0;
  for (double ang = 0.5; ang < 1.2; ang += 0.0005) {
    const Eigen::Vector3d pos = r * (std::cos(ang) * u + std::sin(ang) * w);
    const double g0 = sh.sunlight_at(0.2, pos);
    if (!(g0 > 0.02 && g0 < 0.98)) continue;
    if (tested++ % 4 != 0) continue;  // a spread of points through the transition
    INFO("angle " << ang << ", gamma " << g0);
    using D = ad::Dual2<4>;
    const D t = D::variable(0.2, 0), x = D::variable(pos[0], 1), y = D::variable(pos[1], 2), z = D::variable(pos[2], 3);
    const D gj = sh.sunlight(t, x, y, z);
    CHECK(gj.v == Approx(g0).margin(1e-14));
    const auto f = [&](const Eigen::Vector4d& q) { return sh.sunlight_at(q[0], q.tail<3>()); };
    const Eigen::Vector4d q0(0.2, pos[0], pos[1], pos[2]);
    // Central differences with h = 1e-7 (TU and DU). The radial derivative is the
    // steepest: d aBR/dr ~ 13 rad/DU at 7000 km, so d/dr ~ c_s 13 ~ 4e3 per DU and the
    // third derivative up to ~0.125 (4e3)^3 ~ 7e9: truncation f''' h^2/6 ~ 1e-5 of a
    // gradient ~1e3 (1e-8 relative), rounding 1e-16/h ~ 1e-9. For the Hessian (~1e6):
    // truncation f'''' h^2 ~ 1 and rounding 1e-16/h^2 ~ 1e-2: measured up to 1.5e-6 of
    // the largest entry. At h = 1e-6 the radial gradient's truncation alone was 1.5e-3
    // (1.5e-6 relative), measured. Tolerances: 1e-6 (gradient) and 1e-5 (Hessian)
    // relative to the largest entry.
    const double h = 1e-7;
    for (int a = 0; a < 4; ++a) {
      Eigen::Vector4d qp = q0, qm = q0;
      qp[a] += h;
      qm[a] -= h;
      const double fd = (f(qp) - f(qm)) / (2 * h);
      INFO("component " << a);
      CHECK(gj.g[a] == Approx(fd).epsilon(1e-6).margin(1e-6 * gj.g.cwiseAbs().maxCoeff()));
      for (int b = 0; b < 4; ++b) {
        Eigen::Vector4d pp = qp, pm = qp, mp = qm, mm = qm;
        pp[b] += h;
        pm[b] -= h;
        mp[b] += h;
        mm[b] -= h;
        const double fd2 = ((f(pp) - f(pm)) - (f(mp) - f(mm))) / (4 * h * h);
        CHECK(gj.h(a, b) == Approx(fd2).epsilon(1e-5).margin(1e-5 * gj.h.cwiseAbs().maxCoeff()));
      }
    }
  }
  CHECK(tested >= 8);
}

TEST_CASE("Kepler orbits from a state reproduce it, close after a period, and ERFA's Sun is where it should be",
          "[eclipse][ephemeris]") {
  // The Sun seen from the Earth at the LEO-GEO epoch, 2015-12-21 00:00 TDB (JD 2457377.5),
  // hours before the December solstice: declination -23.44 deg, right ascension near
  // 270 deg, distance 0.9838 au (perihelion, 0.9833 au, is on 2016-01-02).
  const Epoch ep = parse_epoch("2015-12-21T00:00:00", "TDB");
  const GeocentricState s = sun_geocentric_equatorial(ep);
  const double dist = s.r_km.norm();
  CHECK(dist / kAu == Approx(0.98376).margin(2e-4));
  CHECK(std::asin(s.r_km.z() / dist) * 180 / M_PI == Approx(-23.43).margin(0.02));
  CHECK(std::atan2(s.r_km.y(), s.r_km.x()) * 180 / M_PI + 360.0 == Approx(269.0).margin(1.5));
  const double mu = 132712440018.0 + 398600.436380;
  const auto o = geo::KeplerOrbit::from_state(s.r_km, s.v_kms, mu, 0.0);
  CHECK(o.e == Approx(0.0167).margin(0.001));
  CHECK(o.a / kAu == Approx(1.0).margin(0.001));
  CHECK(o.i * 180 / M_PI == Approx(23.44).margin(0.01));  // the ecliptic's tilt to the equator
  Eigen::Vector3d r, v;
  o.state(0.0, r, v);
  CHECK((r - s.r_km).norm() < 1e-9 * dist);
  CHECK((v - s.v_kms).norm() < 1e-9 * s.v_kms.norm());
  const double period = 2 * M_PI / o.n;
  o.state(period, r, v);
  CHECK((r - s.r_km).norm() < 1e-8 * dist);
  // The Moon: ERFA's geocentric Moon, osculating (e ~ 0.03-0.08, a ~ 3.8e5 km).
  const GeocentricState m = moon_geocentric_equatorial(ep);
  const auto om = geo::KeplerOrbit::from_state(m.r_km, m.v_kms, 398600.436380 + 4902.798815, 0.0);
  CHECK(om.a == Approx(383000.0).margin(15000.0));
  CHECK(om.e < 0.1);
  om.state(0.0, r, v);
  CHECK((r - m.r_km).norm() < 1e-6);
  // Out of eraEpv00's range: refused with the epoch named.
  CHECK_THROWS_WITH(sun_geocentric_equatorial(parse_epoch("2150-01-01", "TDB")), Catch::Contains("2150-01-01"));
}

TEST_CASE("The solar third body: the direct form against the tidal approximation, and its jets", "[eclipse]") {
  geo::Perturbations P;
  P.sun = true;
  P.mu_sun = 132712440018.0;
  P.sun_orbit = geo::KeplerOrbit::from_elements(kAu, 0.0167, 0.4, 0.1, 0.2, 0.3, 132712440018.0 + 398600.0, 0.0);
  Eigen::Vector3d rs, vs;
  P.sun_orbit.state(0.0, rs, vs);
  const Eigen::Vector3d r(30000.0, 25000.0, 1000.0);
  std::array<double, 3> a;
  geo::detail::third_body_accelerations(P, 0.0, r[0], r[1], r[2], a);
  // Tidal (first order in |r|/|r_s|): mu_s/|r_s|^3 (3 (r_s_hat . r) r_s_hat - r).
  const Eigen::Vector3d sh = rs.normalized();
  const Eigen::Vector3d tidal = P.mu_sun / std::pow(rs.norm(), 3) * (3.0 * sh.dot(r) * sh - r);
  const Eigen::Vector3d ad(a[0], a[1], a[2]);
  // The next order is ~(3/2)|r|/|r_s| ~ 4e-4 of the tidal term.
  CHECK((ad - tidal).norm() < 1e-3 * tidal.norm());
  CHECK(tidal.norm() > 1e-9);  // km/s^2: the solar tide at 39,000 km, ~3e-9
}

TEST_CASE("Eclipse and Sun configs: bad input names the key and the value, exit 2 and nothing written",
          "[eclipse][config]") {
  const std::string base = read_text(config_path("leo_geo_mee60_248.toml"));
  const auto with = [&](const std::string& extra) { return base + "\n" + extra + "\n"; };
  struct Case {
    std::string extra, must_mention;
  };
  const std::vector<Case> cases = {
      {"[eclipse]\nsharpness = 0.0", "eclipse.sharpness = 0.0"},
      {"[eclipse]\nsharpness = -289.78", "eclipse.sharpness = -289.78"},
      {"[eclipse]\nsharpness = 289.78\ntransition = -1.0", "eclipse.transition = -1.0"},
      {"[eclipse]\nsharpness = 289.78\nmodel = \"cylindrical\"", "eclipse.model"},
      {"[eclipse]\nsharpnes = 289.78", "sharpnes"},
      {"[eclipse]\ntransition = 1.0", "eclipse.sharpness"},
  };
  for (const auto& c : cases) {
    INFO(c.extra);
    check_refused(parse, with(c.extra), c.must_mention);
  }
  // [sun] and [moon] keys.
  for (const auto& [from, to, mention] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"radius_km = 695500.0", "radius_km = -1.0", "sun.radius_km = -1.0"},
           {"ephemeris = \"erfa\"", "ephemeris = \"de440\"", "moon.ephemeris"}}) {
    check_refused(parse, spiral_test::replace(base, from, to), mention);
  }
  // A heliocentric rendezvous has no occulting body.
  const std::string rv = read_text(config_path("earth_mars_2007.toml"));
  try {
    (void)parse_rendezvous_config(rv + "\n[eclipse]\nsharpness = 289.78\n", "test.toml");
    FAIL("accepted an eclipse model without an occulting body");
  } catch (const ConfigError& e) {
    CHECK_THAT(std::string(e.what()), Catch::Contains("eclipse"));
    CHECK_THAT(std::string(e.what()), Catch::Contains("no occulting body"));
  }
  // The command line: exit 2, the key named, no file written.
  const fs::path dir = fs::temp_directory_path() / ("spiral_eclipse_cli_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "bad.toml") << spiral_test::replace(read_text(data("leo_raise_eclipse_short.toml")),
                                                          "sharpness = 289.78", "sharpness = 0.0");
  const auto r = spiral_test::run_spiral("solve bad.toml -o out.json --quiet", dir);
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Catch::Contains("eclipse.sharpness = 0.0"));
  CHECK(!fs::exists(dir / "out.json"));
  fs::remove_all(dir);
}

TEST_CASE("Eclipse mesh: crossings become mesh points, the stages between entry and exit coast", "[eclipse][mesh]") {
  ManyRevSpec base = load_manyrev_config(data("leo_raise_eclipse_short.toml")).spec;
  base.revolutions = 2;  // 120 stages of 2 pi/60
  const double d = 2 * M_PI / 60;
  std::vector<PenumbraCrossing> c = {
      {0.5 * d, false, true, 0},          // exit: the trajectory starts in the shadow
      {10.25 * d, true, false, 10},       // a band edge before the entry: a mesh point, no coast
      {10.5 * d, true, true, 10},         // entry
      {30.0002 * d, false, true, 30},     // exit within 1e-3 of a mesh point: the point moves
      {110.7 * d, true, true, 110},       // entry: the trajectory ends in the shadow
  };
  const ManyRevSpec s = eclipse_refined_spec(base, c);
  REQUIRE(!s.mesh.empty());
  CHECK(s.mesh.front() == 0.0);
  CHECK(s.mesh.back() == Approx(4 * M_PI).epsilon(1e-15));
  CHECK(s.stages() == 120 + 4);  // 5 points, one of them moved instead of inserted
  const ManyRevProblem p(s);
  REQUIRE(p.stages() == 124);
  for (const auto& x : c) {
    bool present = false;
    for (const double m : s.mesh) present = present || std::abs(m - x.tau) < 1e-15;
    CHECK(present);
  }
  for (int k = 0; k < p.stages(); ++k) {
    const double mid = 0.5 * (p.stage_start(k) + p.stage_start(k + 1));
    const bool dark = mid < 0.5 * d || (mid > 10.5 * d && mid < 30.0002 * d) || mid > 110.7 * d;
    INFO("stage " << k << " mid " << mid / d);
    CHECK(p.forced_coast(k) == dark);
    // A coasting stage's throttle is bounded to 0, the others' to [0, 1].
    ddp::VectorXd lo(3), hi(3);
    p.control_bounds(0, k, lo, hi);
    CHECK(hi[0] == (dark ? 0.0 : 1.0));
  }
  // Bad meshes are refused.
  ManyRevSpec bad = s;
  bad.mesh[3] = bad.mesh[2];
  CHECK_THROWS_AS(ManyRevProblem(bad), std::invalid_argument);
  bad = s;
  bad.forced_coast.pop_back();
  CHECK_THROWS_AS(ManyRevProblem(bad), std::invalid_argument);
}

TEST_CASE("An eclipsed LEO raise converges; penumbra mesh updates make it verify", "[eclipse][mesh][regression]") {
  const auto cfg = load_manyrev_config(data("leo_raise_eclipse_short.toml"));
  ManyRevProblem p(cfg.spec);
  std::vector<ddp::VectorXd> u{ddp::VectorXd::Constant(3, 0.0)}, w{ddp::VectorXd::Zero(0)};
  u[0][0] = cfg.initial_guess.throttle;
  ddp::Trajectory t = ddp::make_trajectory(p, u, w);
  const ddp::Summary sum = solve_manyrev(p, cfg.energy_to_fuel, cfg.solver, t);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  const auto j0 = manyrev_solution_to_json(p, t[0], sum, cfg.text);
  // The sunlight fraction is in the file, and the trajectory does pass through the shadow.
  const auto gam = j0["trajectory"]["sunlight"].get<std::vector<double>>();
  REQUIRE(gam.size() == static_cast<std::size_t>(p.stages() + 1));
  CHECK(*std::min_element(gam.begin(), gam.end()) < 1e-6);
  CHECK(*std::max_element(gam.begin(), gam.end()) == 1.0);
  // On the uniform mesh one RK8 step per stage does not resolve the logistic's ramp (a
  // few tenths of a degree of anomaly inside a 6-degree stage): the re-integration
  // misses the target by far more than the solve's 1e-8 (measured 3.2e-5).
  CHECK(verify_manyrev_solution(j0, "uniform", 1e-11).psi_norm > 1e-6);

  // Crossings: on the terminator the margin aD - (aSR + aBR) vanishes; entries and exits
  // alternate, one pair per revolution in the shadow.
  const auto cr = find_penumbra_crossings(p, t[0]);
  std::vector<PenumbraCrossing> term;
  for (const auto& x : cr)
    if (x.terminator) term.push_back(x);
  CHECK(term.size() >= 2 * 15);
  for (std::size_t i = 0; i < term.size(); ++i) {
    INFO("crossing " << i << " at tau " << term[i].tau);
    if (i > 0) CHECK(term[i].entry != term[i - 1].entry);
    const int k = term[i].stage;
    ddp::VectorXd xk = t[0].x.col(k), uk = t[0].u.col(k), xe(8);
    p.stage_map().propagate(xk, uk, ddp::VectorXd(0), p.stage_start(k), term[i].tau, xe);
    CHECK(std::abs(penumbra_margin(p, xe)) < 1e-9);
  }

  // Two mesh updates (sec. 5.5): each re-solve converges, and the final solution verifies
  // in both domains at the solve's accuracy.
  auto up1 = update_eclipse_mesh(p.spec(), p, t[0], cfg.solver);
  REQUIRE(up1.summary.converged());
  auto up2 = update_eclipse_mesh(p.spec(), *up1.problem, up1.trajectory[0], cfg.solver);
  REQUIRE(up2.summary.converged());
  const ManyRevProblem& q = *up2.problem;
  CHECK(q.stages() > p.stages());
  CHECK(up2.coast_stages > 0);
  for (int k = 0; k < q.stages(); ++k)
    if (q.forced_coast(k)) CHECK(up2.trajectory[0].u(0, k) == 0.0);
  const auto j = manyrev_solution_to_json(q, up2.trajectory[0], up2.summary, cfg.text);
  // Coasting through the whole penumbra costs propellant the smoothed model on the fixed
  // mesh gave away (measured 995.9005 kg before, 995.8623 kg after two updates).
  CHECK(j["final_mass_kg"].get<double>() < j0["final_mass_kg"].get<double>());
  for (const auto dom : {VerifyDomain::anomaly, VerifyDomain::time}) {
    INFO("domain " << to_string(dom));
    const auto r = verify_manyrev_solution(j, "refined", 1e-13, dom);
    CHECK(r.psi_norm <= 1e-7);
    CHECK(r.final_mass_kg == Approx(j["final_mass_kg"].get<double>()).margin(1e-3));
  }
  // The refined mesh and its coasts survive the solution file; a guess from the file on
  // the refined problem is the solution's controls.
  const ManyRevSpec back = manyrev_spec_from_json(j, "refined");
  CHECK(back.mesh == q.spec().mesh);
  CHECK(back.forced_coast == q.spec().forced_coast);
  const ManyRevProblem q2(back);
  const ddp::PhaseTrajectory g = manyrev_guess_from_json(j, "refined", q2);
  CHECK((g.u - up2.trajectory[0].u).cwiseAbs().maxCoeff() == 0.0);
}
