// The maximum-eclipse-duration stage penalty (thesis eq. 6.6 with eq. 6.2,
// phase/eclipse_duration_term.hpp): its gradient and Hessian over [t, MEE, m, u] against
// central differences, the Sun's motion included; zero when the stage is sunlit or the
// passage is short enough; the [path_constraints] keys.
#include <catch2/catch.hpp>

#include "test_files.hpp"

#include <spiral/astro/elements.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/phase/eclipse_duration_term.hpp>

#include <cmath>

using namespace spiral::problems;
using spiral_test::check_refused;
using spiral_test::config_path;
using spiral_test::read_text;
using spiral_test::replace;

namespace {

// Mars in DU = 23,460 km, TU = 10 sqrt(DU^3/mu) (mars_eclipse_40.toml's units).
const Units kUnits = Units::thrust_scaled(23460.0, 42828.3, 0.2907, 10.0);
const double kMu = kUnits.mu_nd(42828.3), kRb = kUnits.length_nd(3389.9);
const double kTuMin = kUnits.tu_s / 60.0;

// The Sun 1.48 au away along +x at t = 0, moving on its Kepler orbit about Mars.
geo::KeplerOrbit sun() {
  const double r = kUnits.length_nd(1.48 * 149597870.7);
  const double mu_sun = kUnits.mu_nd(132712440018.0);
  return geo::KeplerOrbit::from_state(Eigen::Vector3d(r, 0, 0), Eigen::Vector3d(0, std::sqrt(mu_sun / r), 0.05),
                                      mu_sun, 0.0);
}

struct Eval {
  double value;
  Eigen::VectorXd grad;
  Eigen::MatrixXd hess;
};
Eval eval(const ManyRevStageTerm& t, const std::array<double, 8>& x, bool derivs) {
  spiral::ddp::ScalarExpansion out;
  out.resize(11);
  t.add({3, 0.0, 0.1}, x, {0.5, 0.1, 0.2}, out, derivs);
  return {out.value, out.grad, out.hess};
}

// Central differences of the gradient and Hessian of a term at x (the value's and the
// gradient's), step 1e-6 of max(1, |x_a|), against the analytic e0: the duration's third
// derivatives are O(d / (e-scale)^3) so truncation stays below 1e-8 of the entries;
// rounding ~1e-16 / 1e-6. Tolerance 1e-6 of the largest entry.
void check_central_differences(const ManyRevStageTerm& term, const std::array<double, 8>& x, const Eval& e0) {
  const double sg = std::max(1.0, e0.grad.cwiseAbs().maxCoeff());
  const double sh = std::max(1.0, e0.hess.cwiseAbs().maxCoeff());
  for (int a = 0; a < 8; ++a) {
    const double h = 1e-6 * std::max(1.0, std::abs(x[static_cast<std::size_t>(a)]));
    auto xp = x, xm = x;
    xp[static_cast<std::size_t>(a)] += h;
    xm[static_cast<std::size_t>(a)] -= h;
    const Eval ep = eval(term, xp, true), em = eval(term, xm, true);
    INFO("x[" << a << "]: analytic " << e0.grad[a] << ", difference " << (ep.value - em.value) / (2 * h));
    CHECK(std::abs((ep.value - em.value) / (2 * h) - e0.grad[a]) <= 1e-6 * sg);
    CHECK(((ep.grad - em.grad) / (2 * h) - e0.hess.col(a)).cwiseAbs().maxCoeff() <= 1e-6 * sh);
  }
}

// An eccentric, inclined orbit at the anti-Sun longitude (in the shadow) at t = 0.3 TU.
std::array<double, 8> shadowed_state(double p_du, double f, double g) {
  return {0.3, p_du, f, g, 0.02, -0.01, M_PI, 0.9};
}

}  // namespace

TEST_CASE("Eclipse-duration penalty: exact derivatives, the Sun's motion included", "[eclipse_duration][stage_terms]") {
  for (const auto stages : {EclipseStages::in_shadow, EclipseStages::eclipse_season}) {
    for (const auto& [p, f, g] : {std::tuple{2.0, 0.2, 0.1}, std::tuple{1.2, 0.01, -0.3}, std::tuple{3.0, 1e-4, 0.0}}) {
      const std::array<double, 8> x = shadowed_state(p, f, g);
      // A limit 10 minutes below the passage's duration makes the penalty bind.
      const EclipseDurationTerm probe(sun(), kRb, kMu, kTuMin, 1.0, 1.0, stages);
      const double d = probe.duration_minutes(x);
      INFO("p " << p << " f " << f << " g " << g << " duration " << d << " min");
      REQUIRE(d > 30.0);
      // g is in the time unit (TU = 2894 min here): c = 1e4 makes c g^2 ~ 0.1.
      const EclipseDurationTerm term(sun(), kRb, kMu, kTuMin, d - 10.0, 1e4, stages);
      const Eval e0 = eval(term, x, true), v0 = eval(term, x, false);
      CHECK(e0.value == Approx(1e4 * (10.0 / kTuMin) * (10.0 / kTuMin)).epsilon(1e-10));
      // The double path takes the quartic's polished roots, the Dual2 path two Newton
      // steps more: the durations agree to ~1e-13 relative, which g = d - limit (10 of
      // ~130 minutes) amplifies ~13x and the square doubles.
      CHECK(std::abs(e0.value - v0.value) <= 1e-10 * e0.value);
      check_central_differences(term, x, e0);
      // The Sun moves: the duration depends on the time (the penalty's t-derivative).
      CHECK(e0.grad[0] != 0.0);
      // No dependence on the mass or the controls.
      CHECK(e0.grad[7] == 0.0);
      CHECK(e0.grad.tail<3>().isZero());
    }
  }
}

// The Cartesian state x = [t, r, v, m]: the term forms the osculating MEE over T, so it
// must give the MEE term's duration on the same orbit, and its own exact derivatives.
TEST_CASE("Eclipse-duration penalty on the Cartesian state: the MEE term's value, exact derivatives",
          "[eclipse_duration][stage_terms]") {
  using CartTerm = EclipseDurationTerm<geo::CartesianSundman>;
  for (const auto stages : {EclipseStages::in_shadow, EclipseStages::eclipse_season}) {
    for (const auto& [p, f, g] : {std::tuple{2.0, 0.2, 0.1}, std::tuple{1.2, 0.01, -0.3}, std::tuple{3.0, 1e-4, 0.0}}) {
      const std::array<double, 8> xm = shadowed_state(p, f, g);
      geo::State8 xm8;
      for (int a = 0; a < 8; ++a) xm8[a] = xm[static_cast<std::size_t>(a)];
      const geo::State8 xc8 = geo::mee_state_to_cartesian(xm8, kMu);
      std::array<double, 8> x;
      for (int a = 0; a < 8; ++a) x[static_cast<std::size_t>(a)] = xc8[a];
      const EclipseDurationTerm mee_probe(sun(), kRb, kMu, kTuMin, 1.0, 1.0, stages);
      const CartTerm probe(sun(), kRb, kMu, kTuMin, 1.0, 1.0, stages);
      const double d = mee_probe.duration_minutes(xm);
      INFO("p " << p << " f " << f << " g " << g << " duration " << d << " min");
      REQUIRE(d > 30.0);
      // The round trip MEE -> Cartesian -> MEE loses ~1e-16 relative; the duration (the
      // quartic's roots and Kepler's equation) ~1e-13 of its ~130 minutes.
      CHECK(probe.duration_minutes(x) == Approx(d).epsilon(1e-11));
      const CartTerm term(sun(), kRb, kMu, kTuMin, d - 10.0, 1e4, stages);
      const Eval e0 = eval(term, x, true), v0 = eval(term, x, false);
      // c g^2 with g = 10 min: the value to 1e-9 (g amplifies the duration's ~1e-13 13x).
      CHECK(e0.value == Approx(1e4 * (10.0 / kTuMin) * (10.0 / kTuMin)).epsilon(1e-9));
      CHECK(std::abs(e0.value - v0.value) <= 1e-10 * e0.value);
      // As for the MEE state (r ~ 1-4 DU, v ~ 0.5-1 DU/TU).
      check_central_differences(term, x, e0);
      // Every position and velocity component moves the duration of this inclined orbit.
      for (int a = 1; a <= 6; ++a) CHECK(e0.grad[a] != 0.0);
      CHECK(e0.grad[0] != 0.0);
      CHECK(e0.grad[7] == 0.0);
      CHECK(e0.grad.tail<3>().isZero());
    }
  }
}

TEST_CASE("Eclipse-duration penalty: zero when sunlit or short enough", "[eclipse_duration][stage_terms]") {
  std::array<double, 8> x = shadowed_state(2.0, 0.2, 0.1);
  const EclipseDurationTerm shadow_only(sun(), kRb, kMu, kTuMin, 1.0, 1.0, EclipseStages::in_shadow);
  const EclipseDurationTerm season(sun(), kRb, kMu, kTuMin, 1.0, 1.0, EclipseStages::eclipse_season);
  const double d = shadow_only.duration_minutes(x);
  // Below the limit: no cost, no derivatives.
  const EclipseDurationTerm loose(sun(), kRb, kMu, kTuMin, d + 1.0, 1.0, EclipseStages::in_shadow);
  const Eval e = eval(loose, x, true);
  CHECK(e.value == 0.0);
  CHECK(e.grad.isZero());
  CHECK(e.hess.isZero());
  // Sunlit (L = 0, towards the Sun): in_shadow charges nothing, eclipse_season the orbit's
  // passage all the same.
  x[6] = 0.0;
  CHECK(eval(shadow_only, x, false).value == 0.0);
  CHECK(season.duration_minutes(x) == Approx(d).epsilon(1e-12));
  CHECK(eval(season, x, false).value > 0.0);
  // An orbit whose plane faces the Sun (k = tan(i/2) sin Omega = 1: i = 90 deg, Omega =
  // 90 deg, the normal w = [2k, -2h, 1 - h^2 - k^2]/s^2 = +x, the Sun line) sees no shadow.
  std::array<double, 8> face = {0.0, 2.0, 0.0, 0.0, 0.0, 1.0, M_PI, 0.9};
  CHECK(season.duration_minutes(face) == 0.0);
  CHECK(eval(season, face, true).value == 0.0);
}

TEST_CASE("Eclipse-duration constraint: config keys and refusals", "[eclipse_duration][config]") {
  std::string text = read_text(config_path("mars_eclipse_40.toml"));
  const std::string limit = "[path_constraints]\neclipse_duration_max_min = 94.0\neclipse_duration_weight = 1000.0\n\n";
  text = replace(text, "[initial_guess]", limit + "[initial_guess]");
  const auto cfg = parse_manyrev_config(text, "limit.toml");
  CHECK(cfg.spec.path.eclipse_duration_max_min == 94.0);
  CHECK(cfg.spec.path.eclipse_duration_weight == 1000.0);
  CHECK(cfg.spec.path.eclipse_stages == EclipseStages::eclipse_season);  // the default
  const ManyRevProblem p(cfg.spec);
  bool found = false;
  for (const auto& t : p.stage_terms().terms()) found = found || t->name() == "eclipse_duration_max";
  CHECK(found);
  const auto parse = [](const std::string& t, const std::string& s) { return parse_manyrev_config(t, s); };
  for (const auto& [bad, mention] : std::vector<std::pair<std::string, std::string>>{
           {replace(text, "eclipse_duration_max_min = 94.0", "eclipse_duration_max_min = -94.0"),
            "path_constraints.eclipse_duration_max_min"},
           {replace(text, "eclipse_duration_max_min = 94.0", "eclipse_duration_max_min = 0.0"),
            "path_constraints.eclipse_duration_max_min"},
           {replace(text, "eclipse_duration_weight = 1000.0", "eclipse_duration_weight = -1.0"),
            "path_constraints.eclipse_duration_weight"},
           {replace(text, "eclipse_duration_max_min = 94.0\n", ""), "path_constraints.eclipse_duration_max_min"},
           {replace(text, "eclipse_duration_weight = 1000.0", "eclipse_stages = \"sometimes\""),
            "path_constraints.eclipse_stages"},
           {replace(text, "free = [\"h\", \"k\"]", "free = [\"h\", \"k\"]\neclipse_duration_max_min = 9.0"),
            "target.eclipse_duration_max_min"}})
    check_refused(parse, bad, mention);
  // The Cartesian state takes it too (the term converts to the osculating MEE).
  const std::string leo = read_text(spiral_test::data("leo_raise_eclipse_short.toml"));
  const auto cart = parse_manyrev_config(
      replace(replace(leo, "state = \"mee\"", "state = \"cartesian\""), "[transfer]", limit + "[transfer]"), "cart.toml");
  REQUIRE(cart.spec.state == StateRep::cartesian);
  const ManyRevProblem pc(cart.spec);
  found = false;
  for (const auto& t : pc.stage_terms().terms()) found = found || t->name() == "eclipse_duration_max";
  CHECK(found);
}

// A solution file reports the beta angle, the passage at every boundary and the eclipses
// from the osculating MEE of either state: the same transfer (the short eclipsed LEO
// raise at half throttle, rolled out, not solved) on the two representations.
TEST_CASE("Solution files report the eclipses of a Cartesian transfer as of an MEE one", "[eclipse_duration][solution]") {
  const std::string mee_text = read_text(spiral_test::data("leo_raise_eclipse_short.toml"));
  const std::string cart_text = replace(mee_text, "state = \"mee\"", "state = \"cartesian\"");
  std::vector<nlohmann::json> js;
  for (const std::string* text : {&mee_text, &cart_text}) {
    const auto cfg = parse_manyrev_config(*text, "leo.toml");
    const ManyRevProblem p(cfg.spec);
    std::vector<spiral::ddp::VectorXd> u{spiral::ddp::VectorXd::Zero(3)}, w{spiral::ddp::VectorXd::Zero(0)};
    u[0][0] = 0.5;
    const spiral::ddp::Trajectory t = spiral::ddp::make_trajectory(p, u, w);
    js.push_back(manyrev_solution_to_json(p, t[0], spiral::ddp::Summary{}, cfg.text));
  }
  const auto& em = js[0]["eclipses"];
  const auto& ec = js[1]["eclipses"];
  REQUIRE(em.size() >= 20);  // one a revolution
  REQUIRE(ec.size() == em.size());
  const auto bm = js[0]["trajectory"]["beta_deg"].get<std::vector<double>>();
  const auto bc = js[1]["trajectory"]["beta_deg"].get<std::vector<double>>();
  const auto pm = js[0]["trajectory"]["shadow_passage_min"].get<std::vector<double>>();
  const auto pc = js[1]["trajectory"]["shadow_passage_min"].get<std::vector<double>>();
  REQUIRE(bc.size() == bm.size());
  // The two representations' RK8 stages differ by ~1e-10 of the state over 20
  // revolutions; the durations (~35 min) and beta angles agree to 1e-6 of a minute and
  // of a degree.
  for (std::size_t k = 0; k < bm.size(); ++k) {
    CHECK(bc[k] == Approx(bm[k]).margin(1e-6));
    CHECK(pc[k] == Approx(pm[k]).margin(1e-6));
  }
  for (std::size_t i = 0; i < em.size(); ++i) {
    CHECK(ec[i]["first_stage"] == em[i]["first_stage"]);
    CHECK(ec[i]["cylinder_passage_min"].get<double>() ==
          Approx(em[i]["cylinder_passage_min"].get<double>()).margin(1e-6));
    CHECK(em[i]["cylinder_passage_min"].get<double>() > 30.0);
  }
}
