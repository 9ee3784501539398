// The CRTBP problem kind (kinds/crtbp, thesis sec. 7.3): the distance penalty of eq. 7.1
// against central differences and zero when inactive (its stage map is in
// tests/stage_map_test.cpp's every_stage_map), the DRO and halo transfers of Tables 7.1 and 7.5 from their
// ballistic first iterates, verified by re-integration, the energy-to-fuel term against
// central differences and a solve continued through it, and the refusals of bad input.
#include <catch2/catch.hpp>

#include "problem_fd.hpp"
#include "spiral_cli.hpp"
#include "test_files.hpp"

#include <spiral/ddp/solver.hpp>
#include <spiral/io/json.hpp>
#include <spiral/kinds/crtbp/crtbp.hpp>
#include <spiral/kinds/crtbp/multi_phase.hpp>
#include <spiral/kinds/crtbp/solution.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <unistd.h>
#include <vector>

using namespace spiral::problems;
namespace fs = std::filesystem;

namespace {

CrtbpConfig parse(const std::string& text, const std::string& source = "test.toml") {
  return parse_crtbp_config(parse_config_document(text, source));
}
CrtbpConfig shipped(const std::string& name) {
  return parse_crtbp_config(load_config_document(spiral_test::config_path(name)));
}

// A search's hop log (--hop-log): one JSON object per line.
std::vector<nlohmann::json> read_hop_log(const fs::path& file) {
  std::vector<nlohmann::json> out;
  std::ifstream is(file);
  for (std::string line; std::getline(is, line);) out.push_back(nlohmann::json::parse(line));
  return out;
}

struct Solved {
  spiral::ddp::Summary summary;
  nlohmann::json solution;
};
Solved solve(const CrtbpConfig& cfg) {
  const CrtbpTransferProblem p(cfg.spec);
  spiral::ddp::PhaseTrajectory g;
  g.u.setZero(3, cfg.spec.stages);  // ballistic, as the thesis starts both cases
  g.w.resize(0);
  g.lambda.setZero(6);
  spiral::ddp::Trajectory t{g};
  spiral::ddp::Solver solver(p, cfg.solver);
  Solved s;
  s.summary = solver.solve(t, nullptr);
  s.solution = crtbp_solution_to_json(p, t[0], s.summary, cfg.text);
  return s;
}

}  // namespace

TEST_CASE("the minimum-distance penalty of eq. 7.1 matches central differences and is zero outside", "[crtbp]") {
  const double mu = EarthMoonTable21::mu;
  const DistancePenaltyTerm moon("moon", 1.0 - mu, 0.08, 1000.0);
  const StageAt at{0, 0.0, 0.1};
  const std::array<double, 3> u{0.3, 0.2, -0.1};
  const auto value = [&](const std::array<double, 7>& x) {
    spiral::ddp::ScalarExpansion e;
    e.resize(10);
    moon.add(at, x, u, e, false);
    return e.value;
  };
  // 0.05 DU from the Moon (inside 0.08) and 0.1 DU (outside).
  const std::array<double, 7> inside{1.0 - mu + 0.03, 0.04, 0.0, 0.1, 0.2, 0.0, 0.9};
  const std::array<double, 7> outside{1.0 - mu + 0.06, 0.08, 0.0, 0.1, 0.2, 0.0, 0.9};
  CHECK(value(inside) == Approx(1000.0 * (0.08 - 0.05) * (0.08 - 0.05)).epsilon(1e-12));
  spiral::ddp::ScalarExpansion e;
  e.resize(10);
  moon.add(at, outside, u, e, true);
  CHECK(e.value == 0.0);
  CHECK(e.grad.norm() == 0.0);
  CHECK(e.hess.norm() == 0.0);
  CHECK_FALSE(DistancePenaltyTerm("off", 1.0 - mu, 0.0, 1000.0).active());

  e.resize(10);
  moon.add(at, inside, u, e, true);
  // Central differences of the value (step 1e-6: truncation ~1e-12 relative, rounding
  // ~1e-10 on a value of 0.9) and of the analytic gradient for the Hessian.
  const double h = 1e-6;
  for (int a = 0; a < 7; ++a) {
    auto xp = inside, xm = inside;
    xp[static_cast<std::size_t>(a)] += h;
    xm[static_cast<std::size_t>(a)] -= h;
    INFO("component " << a);
    CHECK(e.grad[a] == Approx((value(xp) - value(xm)) / (2 * h)).margin(1e-6));
    spiral::ddp::ScalarExpansion ep, em;
    ep.resize(10);
    em.resize(10);
    moon.add(at, xp, u, ep, true);
    moon.add(at, xm, u, em, true);
    for (int b = 0; b < 10; ++b) CHECK(e.hess(b, a) == Approx((ep.grad[b] - em.grad[b]) / (2 * h)).margin(1e-5));
  }
  for (int a = 7; a < 10; ++a) CHECK(e.grad[a] == 0.0);  // no control dependence
}

TEST_CASE("the boundary states are the orbits' points after their phases", "[crtbp]") {
  // The DRO of 13.4 days returns to its initial condition after its period (Table 7.1;
  // tests/crtbp_test.cpp finds 13.39 days): a phase of one period leaves the state
  // unchanged to the six digits of the tabled initial condition.
  CrtbpConfig cfg = shipped("crtbp_dro_dro.toml");
  const CrtbpVec6 x0 = cfg.spec.departure_orbit;
  const double period_days = 13.39;
  const CrtbpVec6 after = crtbp_propagate_ballistic(cfg.spec, x0, period_days);
  CHECK((after - x0).head<3>().norm() < 2e-3);  // the period to 0.005 day: 5.6e-4 DU of motion at 0.49 DU/TU
  const CrtbpVec6 back = crtbp_propagate_ballistic(cfg.spec, crtbp_propagate_ballistic(cfg.spec, x0, 3.0), -3.0);
  CHECK((back - x0).norm() < 1e-10);
}

TEST_CASE("the moving target's constraint has exact first and second derivatives in tau (eq. 7.2-7.3)", "[crtbp]") {
  const CrtbpConfig cfg = shipped("crtbp_dro_dro_free_time.toml");
  const CrtbpTransferProblem p(cfg.spec);
  REQUIRE(p.dims(0).nw == 2);
  spiral::ddp::VectorXd y(9);
  y << p.departure_nd(), 0.99, 4.1, 0.3;  // [x_N, t_f, tau]: tau 1.3 days from the config's 0
  spiral::ddp::VectorExpansion e;
  p.phase_constraints(0, y, e, true);
  // Central differences in tau with step 1e-4 TU: truncation ~ h^2 |d3 x_t/dtau3| ~ 1e-8,
  // the adaptive flow's error (rtol 1e-13) over 2h ~ 1e-9.
  const double h = 1e-4;
  spiral::ddp::VectorXd yp = y, ym = y;
  yp[8] += h;
  ym[8] -= h;
  spiral::ddp::VectorExpansion ep, em;
  p.phase_constraints(0, yp, ep, true);
  p.phase_constraints(0, ym, em, true);
  const spiral::ddp::VectorXd d1 = (ep.value - em.value) / (2 * h);
  CHECK((d1 - e.jac.col(8)).norm() < 1e-7 * std::max(1.0, d1.norm()));
  for (int i = 0; i < 6; ++i) {
    INFO("component " << i);
    CHECK(e.hess[static_cast<std::size_t>(i)](8, 8) == Approx((ep.jac(i, 8) - em.jac(i, 8)) / (2 * h)).margin(1e-6));
    CHECK(e.jac(i, i) == 1.0);
    CHECK(e.jac(i, 7) == 0.0);  // t_f enters through the stages, not psi
  }
  // At the config's phase the target is the orbit's point there.
  spiral::ddp::VectorXd y0 = y;
  y0[8] = 0.0;
  p.phase_constraints(0, y0, e, false);
  CHECK((e.value - (y0.head(6) - p.target_nd())).norm() < 1e-15);
}

TEST_CASE("DRO to DRO (Table 7.1) from a ballistic first iterate reaches the thesis' mass and verifies",
          "[crtbp]") {
  const CrtbpConfig cfg = shipped("crtbp_dro_dro.toml");
  const Solved s = solve(cfg);
  REQUIRE(s.summary.converged());
  // Issue 13's target: the thesis' 1991.54 kg within 0.1 kg.
  CHECK(s.solution["final_mass_kg"].get<double>() == Approx(1991.54).margin(0.1));
  const CrtbpVerifyReport r = verify_crtbp_solution(s.solution, "dro.json", 1e-12);
  REQUIRE(r.integration_error.empty());
  CHECK(r.psi_norm <= 1e-7);  // the thesis' feasibility tolerance (sec. 7.3)
  CHECK(r.final_mass_kg == Approx(s.solution["final_mass_kg"].get<double>()).epsilon(1e-9));
}

TEST_CASE("halo L2 to L1 (Table 7.5) from a ballistic first iterate reaches the thesis' mass and flyby",
          "[crtbp]") {
  const CrtbpConfig cfg = shipped("crtbp_halo_l2_l1.toml");
  const Solved s = solve(cfg);
  REQUIRE(s.summary.converged());
  // Issue 13's target: 1964.25 kg within 0.3 kg; the thesis' closest approach, 18,808 km,
  // within 200 km (the stage points sample the flyby every 0.1 day).
  CHECK(s.solution["final_mass_kg"].get<double>() == Approx(1964.25).margin(0.3));
  const CrtbpVerifyReport r = verify_crtbp_solution(s.solution, "halo.json", 1e-12);
  REQUIRE(r.integration_error.empty());
  CHECK(r.psi_norm <= 1e-7);
  CHECK(r.min_moon_distance_km == Approx(18808.0).margin(200.0));

  // The same with the Moon kept at 25,000 km (Table 7.6): the flyby moves out to the
  // bound, within what the quadratic penalty lets through (the thesis: 24,985 km).
  CrtbpConfig c25 = shipped("crtbp_halo_l2_l1_moon_25000.toml");
  const Solved s25 = solve(c25);
  REQUIRE(s25.summary.converged());
  const CrtbpVerifyReport r25 = verify_crtbp_solution(s25.solution, "halo25.json", 1e-12);
  CHECK(r25.psi_norm <= 1e-7);
  CHECK(r25.min_moon_distance_km > 24900.0);
  CHECK(r25.min_moon_distance_km < 25100.0);
  CHECK(s25.solution["final_mass_kg"].get<double>() < s.solution["final_mass_kg"].get<double>());
}

TEST_CASE("DRO to DRO with free t_f and tau (sec. 7.3.1) gains on the fixed-time transfer and verifies", "[crtbp]") {
  const CrtbpConfig cfg = shipped("crtbp_dro_dro_free_time.toml");
  const CrtbpTransferProblem p(cfg.spec);
  spiral::ddp::PhaseTrajectory g;
  g.u.setZero(3, cfg.spec.stages);
  g.w = p.initial_parameters();
  g.lambda.setZero(6);
  spiral::ddp::Trajectory t{g};
  spiral::ddp::Solver solver(p, cfg.solver);
  const auto sum = solver.solve(t, nullptr);
  REQUIRE(sum.converged());
  const CrtbpTransferProblem fixed(p.fixed_spec(t[0].w));
  const auto j = crtbp_solution_to_json(fixed, t[0], sum, cfg.text);
  // The thesis found 1992.78 kg at t_f 17.6 d, tau -0.45 d; this solve goes on along the
  // valley where the transfer ends with a coast on the target DRO (t_f - tau stays near
  // the thesis' 18.05 d) to 1992.91 kg at 19.0 d: at least the thesis' mass.
  CHECK(j["final_mass_kg"].get<double>() > 1992.78 - 0.01);
  const double tf = j["tof_days"].get<double>(), tau = j["arrival"]["phase_days"].get<double>();
  CHECK(tf - tau == Approx(18.05).margin(0.2));
  const CrtbpVerifyReport r = verify_crtbp_solution(j, "free.json", 1e-12);
  REQUIRE(r.integration_error.empty());
  CHECK(r.psi_norm <= 1e-7);
}

TEST_CASE("a two-phase CRTBP problem: its stages' STMs, initial functions and links are exact", "[crtbp]") {
  const CrtbpConfig cfg = shipped("crtbp_halo_l2_l1_two_phase.toml");
  const CrtbpMultiPhaseProblem p(cfg.spec);
  REQUIRE(p.num_phases() == 2);
  const auto t = p.first_iterate();
  // Phase 0: w_0 = [dt_0]; phase 1: w_1 = [dt_1, tau, x_1,0 (7)] (eq. 7.9).
  CHECK(p.dims(0).nw == 1);
  CHECK(p.dims(1).nw == 9);
  CHECK(p.dims(0).nc == 7);
  CHECK(p.dims(1).nc == 6);
  spiral::ddp::VectorXd x(7), u(3);
  x << p.departure_nd(), 0.98;
  u << 0.7, 0.3, -0.4;
  spiral_test::TransitionFdTolerances tol;
  tol.stm = 1e-7;
  tol.stt = 1e-5;
  spiral_test::check_transition_fd(p, 0, 4, x, u, t[0].w, tol);
  x.head(6) = p.target_nd();
  // Phase 1's map is padded: the 7 trailing parameters (its initial state) have zero columns.
  spiral_test::check_transition_fd(p, 1, 4, x, u, t[1].w, tol);
  // Gamma_1(w_1) = w_1's state (eq. 7.5) with its Jacobian.
  spiral::ddp::VectorExpansion g;
  p.initial_state(1, t[1].w, g, true);
  CHECK((g.value - t[1].w.tail(7)).norm() == 0.0);
  CHECK((g.jac.rightCols(7) - Eigen::MatrixXd::Identity(7, 7)).norm() == 0.0);
  CHECK(g.jac.leftCols(2).norm() == 0.0);
  // psi_0 = x_{0,N} - x_{1,0} over y = [x_{0,N}, w_0, x_{1,0}, w_1] (eq. 7.6d).
  spiral::ddp::VectorXd y(7 + 1 + 7 + 9);
  y.setLinSpaced(0.1, 2.4);
  spiral::ddp::VectorExpansion c;
  p.phase_constraints(0, y, c, true);
  CHECK((c.value - (y.head(7) - y.segment(8, 7))).norm() < 1e-15);
  CHECK((c.jac.leftCols(7) - Eigen::MatrixXd::Identity(7, 7)).norm() == 0.0);
  CHECK((c.jac.middleCols(8, 7) + Eigen::MatrixXd::Identity(7, 7)).norm() == 0.0);
  CHECK(c.jac.col(7).norm() == 0.0);
  // The later phase's initial mass is bounded by m_0.
  spiral::ddp::VectorXd lo(9), hi(9);
  p.parameter_bounds(1, lo, hi);
  CHECK(hi[8] == 1.0);
  CHECK(lo[8] > 0.0);
  // Its trust-region entry is the config's 0.1 (sec. 7.3.6), every other one 1.
  CHECK(cfg.spec.mass_parameter_scaling == 0.1);
  spiral::ddp::VectorXd d0(1), d1(9);
  p.parameter_scaling(0, d0);
  p.parameter_scaling(1, d1);
  CHECK(d0[0] == 1.0);
  CHECK(d1[8] == 0.1);
  CHECK(d1.head(8) == spiral::ddp::VectorXd::Ones(8));
}

TEST_CASE("the two-phase DRO transfer (sec. 7.3.3) converges from its discontinuous first iterate and verifies",
          "[crtbp]") {
  const CrtbpConfig cfg = shipped("crtbp_dro_dro_two_phase.toml");
  const CrtbpMultiPhaseProblem p(cfg.spec);
  spiral::ddp::Trajectory t = p.first_iterate();
  // The first iterate: phase 2 starts on the target state, far from phase 1's end.
  spiral::ddp::forward_simulate(p, t);
  REQUIRE((t[0].x.col(40) - t[1].x.col(0)).norm() > 0.1);
  // The kind's [solver] stalls here (the CLI test below sees its portfolio step in);
  // the portfolio's first alternative, a penalty of 100, converges.
  REQUIRE(!cfg.portfolio.entries.empty());
  REQUIRE(cfg.portfolio.entries.front().name == "penalty_100");
  spiral::ddp::Solver solver(p, cfg.portfolio.entries.front().options);
  const auto sum = solver.solve(t, nullptr);
  REQUIRE(sum.converged());
  const auto j = crtbp_solution_to_json(p, t, sum, cfg.text);
  // Issue 13's target: the single-phase 1991.54 kg within 0.1 kg.
  CHECK(j["final_mass_kg"].get<double>() == Approx(1991.54).margin(0.1));
  const CrtbpVerifyReport r = verify_crtbp_solution(j, "two.json", 1e-12);
  REQUIRE(r.integration_error.empty());
  CHECK(r.psi_norm <= 1e-7);
  CHECK(r.continuity_norm <= 1e-7);
  CHECK(r.continuity_norm > 0.0);  // the phases are integrated apart
  // The solution restarts the same problem exactly where it ended.
  const auto again = crtbp_guess_from_json(j, "two.json", p);
  for (int i = 0; i < 2; ++i) {
    CHECK((again[static_cast<std::size_t>(i)].u - t[static_cast<std::size_t>(i)].u).norm() == 0.0);
    CHECK((again[static_cast<std::size_t>(i)].w - t[static_cast<std::size_t>(i)].w).norm() == 0.0);
  }
}

TEST_CASE("the thrust-norm penalty of the Cartesian controls matches central differences and is zero inside",
          "[crtbp]") {
  const ThrustNormPenaltyTerm term(1000.0);
  const StageAt at{0, 0.0, 0.1};
  const std::array<double, 7> x{1.1, 0.1, 0.0, 0.0, -0.5, 0.0, 0.99};
  const auto eval = [&](const std::array<double, 3>& u, bool derivs) {
    spiral::ddp::ScalarExpansion e;
    e.resize(10);
    term.add(at, x, u, e, derivs);
    return e;
  };
  const auto inside = eval({0.6, -0.5, 0.3}, true);
  CHECK(inside.value == 0.0);
  CHECK(inside.grad.norm() == 0.0);
  const std::array<double, 3> u{0.9, -0.6, 0.4};  // |u|^2 = 1.33
  const auto e = eval(u, true);
  CHECK(e.value == Approx(1000.0 * 0.33 * 0.33).epsilon(1e-12));
  const double h = 1e-6;  // central differences: truncation ~1e-9 on values ~100
  for (int a = 0; a < 3; ++a) {
    auto up = u, um = u;
    up[static_cast<std::size_t>(a)] += h;
    um[static_cast<std::size_t>(a)] -= h;
    INFO("control " << a);
    CHECK(e.grad[7 + a] == Approx((eval(up, false).value - eval(um, false).value) / (2 * h)).epsilon(1e-7));
    const auto ep = eval(up, true), em = eval(um, true);
    for (int b = 7; b < 10; ++b) CHECK(e.hess(b, 7 + a) == Approx((ep.grad[b] - em.grad[b]) / (2 * h)).margin(1e-4));
  }
  CHECK(e.grad.head(7).norm() == 0.0);
}

TEST_CASE("the energy-to-fuel term is the quadratic cost at epsilon 1, matches central differences and is off at 0",
          "[crtbp]") {
  CrtbpSpec spec = shipped("crtbp_dro_dro.toml").spec;
  const Units units = crtbp_units(spec);
  const CrtbpThrust m = crtbp_rsw_model(spec, units);
  const double k = m.thrust / m.exhaust_velocity;  // the mass flow at full throttle, MU/TU
  const StageAt at{3, 0.3, 0.1};                   // a stage of 0.1 TU
  const std::array<double, 7> x{1.1, 0.1, 0.0, 0.0, -0.5, 0.0, 0.99};
  const auto eval = [&](const StageCost<kCrtbpNx, kCrtbpNu>& c, const std::array<double, 3>& u, bool derivs) {
    spiral::ddp::ScalarExpansion e;
    c.evaluate(at, x, u, e, derivs);
    return e;
  };
  spec.energy_homotopy = 0.0;
  StageCost<kCrtbpNx, kCrtbpNu> off;
  add_crtbp_stage_terms(spec, units, off);
  CHECK_FALSE(off.active());  // the fuel-optimal problem has no stage cost
  for (double eps : {1.0, 0.4}) {
    spec.energy_homotopy = eps;
    StageCost<kCrtbpNx, kCrtbpNu> cost;
    add_crtbp_stage_terms(spec, units, cost);
    REQUIRE(cost.active());
    const std::array<double, 3> u{0.35, 0.7, -0.2};
    const auto e = eval(cost, u, true);
    // The stage's fuel k u dt plus the term is k dt [(1 - eps) u + eps u^2].
    CHECK(k * 0.1 * u[0] + e.value == Approx(k * 0.1 * ((1 - eps) * u[0] + eps * u[0] * u[0])).epsilon(1e-14));
    const double h = 1e-6;  // central differences of a quadratic: exact up to rounding ~1e-10 relative
    for (int a = 0; a < 3; ++a) {
      auto up = u, um = u;
      up[static_cast<std::size_t>(a)] += h;
      um[static_cast<std::size_t>(a)] -= h;
      INFO("epsilon " << eps << ", control " << a);
      CHECK(e.grad[7 + a] == Approx((eval(cost, up, false).value - eval(cost, um, false).value) / (2 * h))
                                 .margin(1e-9 * k));
      const auto ep = eval(cost, up, true), em = eval(cost, um, true);
      for (int b = 0; b < 10; ++b)
        CHECK(e.hess(b, 7 + a) == Approx((ep.grad[b] - em.grad[b]) / (2 * h)).margin(1e-8 * k));
    }
    CHECK(e.hess(7, 7) == Approx(2 * eps * k * 0.1).epsilon(1e-14));  // its curvature in the throttle
    CHECK(e.grad.head(7).norm() == 0.0);                               // and none in the state
  }
}

TEST_CASE("a DRO transfer with Cartesian thrust and a mass-leak continuation converges and verifies", "[crtbp]") {
  // The 40-stage DRO transfer with the controls of eq. 2.4 and eps_T 1e-8 then 1e-12.
  CrtbpConfig cfg = shipped("crtbp_dro_dro.toml");
  cfg.spec.stages = 40;
  REQUIRE(cfg.spec.set_control("cartesian"));
  cfg.solver.control_scaling = {1.0};  // eq. 7.8
  spiral::ddp::PhaseTrajectory g;
  g.u.setZero(3, 40);
  g.w.resize(0);
  g.lambda.setZero(6);
  nlohmann::json j;
  for (const double leak : {1e-8, 1e-12}) {
    cfg.spec.mass_leak = leak;
    const CrtbpTransferProblem p(cfg.spec);
    spiral::ddp::Trajectory t{g};
    spiral::ddp::Solver solver(p, cfg.solver);
    const auto sum = solver.solve(t, nullptr);
    REQUIRE(sum.converged());
    j = crtbp_solution_to_json(p, t[0], sum, cfg.text);
    g = t[0];
  }
  CHECK(j["control"] == "cartesian");
  const CrtbpVerifyReport r = verify_crtbp_solution(j, "cart.json", 1e-12);
  REQUIRE(r.integration_error.empty());
  CHECK(r.psi_norm <= 1e-7);
  // The penalty lets |u| exceed 1 only slightly (measured 1.0000x).
  CHECK(r.max_thrust_norm <= 1.01);
  // Within 0.5 kg of the RSW transfer's 1991.53 kg on the same 40 stages (measured: 0.14 kg below).
  CHECK(j["final_mass_kg"].get<double>() > 1991.0);
}

TEST_CASE("the CRTBP schema refuses bad input naming the key", "[crtbp][config]") {
  const std::string base = spiral_test::read_text(spiral_test::config_path("crtbp_dro_dro.toml"));
  using spiral_test::replace;
  const auto refused = [&](const std::string& text, const std::string& mention) {
    spiral_test::check_refused([](const std::string& t, const std::string& s) { return parse(t, s); }, text, mention);
  };
  refused(base + "\n[path]\nmoon_distance_min_km = -100.0\n", "path.moon_distance_min_km");
  refused(base + "\n[path]\nearth_distance_min_km = 500000.0\n", "path.earth_distance_min_km");
  refused(base + "\n[path]\nweight = 0.0\n", "path.weight");
  refused(replace(base, "stages = 80", "stages = 0"), "transfer.stages");
  refused(replace(base, "state = [1.171359, 0.0, 0.0, 0.0, -0.489458, 0.0]", "state = [1.171359, 0.0, 0.0]"),
          "departure.state");
  refused(replace(base, "[arrival]\n", "[arrival]\nphase = 2.0\n"), "arrival.phase");
  refused(replace(base, "kind = \"crtbp\"", "kind = \"crtbp\"\n[system]\nmu = 0.7"), "system.mu");
  refused(base + "\n[eclipse]\nsharpness = 100.0\n", "eclipse");
  refused(replace(base, "[transfer]\n", "[transfer]\ntof_max_days = 30.0\n"), "transfer.tof_max_days");
  refused(replace(base, "[transfer]\n", "[transfer]\nfree_tof = true\ntof_min_days = 20.0\n"), "transfer.tof_min_days");
  refused(replace(base, "[arrival]\n", "[arrival]\nphase_min_days = -3.0\n"), "arrival.phase_min_days");
  refused(replace(base, "[arrival]\n", "[arrival]\nfree_phase = true\nphase_max_days = -1.0\n"), "arrival.phase_max_days");
  refused(replace(base, "[departure]\n", "[departure]\nfree_phase = true\n"), "departure.free_phase");
  refused(replace(base, "[transfer]\n", "[transfer]\nmass_leak = 1e-8\n"), "transfer.mass_leak");
  refused(replace(base, "[transfer]\n", "[transfer]\ncontrol = \"cartesian\"\nmass_leak = [1e-8, -1e-12]\n"),
          "transfer.mass_leak");
  refused(replace(base, "[transfer]\n", "[transfer]\ncontrol = \"polar\"\n"), "transfer.control");
  refused(replace(base, "[transfer]\n", "[transfer]\nobjective = \"time\"\n"), "transfer.objective");
  refused(replace(base, "[transfer]\n", "[transfer]\nobjective = \"fuel\"\n"), "transfer.objective");
  refused(replace(replace(base, "[transfer]\n", "[transfer]\ncontrol = \"cartesian\"\n"), "throttle = 0.0", "throttle = 0.5"),
          "initial_guess.throttle");
  // Multi-phase: a phase with zero stages, a missing [phase_N], per-transfer keys with
  // phases, a stray [phase_3], an initial state for the first phase.
  const std::string two = spiral_test::read_text(spiral_test::config_path("crtbp_dro_dro_two_phase.toml"));
  refused(replace(two, "[phase_2]\ntof_days = 8.75\nstages = 40", "[phase_2]\ntof_days = 8.75\nstages = 0"),
          "phase_2.stages");
  refused(replace(two, "phases = 2", "phases = 3"), "[phase_3]");
  refused(replace(two, "phases = 2", "phases = 2\nobjective = \"time\""), "transfer.objective");
  refused(replace(two, "phases = 2", "phases = 2\nstages = 80"), "transfer.stages");
  refused(two + "\n[phase_3]\ntof_days = 1.0\nstages = 4\n", "phase_3");
  refused(replace(two, "[phase_1]\n", "[phase_1]\ninitial_state = \"target\"\n"), "phase_1.initial_state");
  refused(replace(two, "initial_state = \"target\"", "initial_state = \"previous\""), "phase_2.initial_state");
  // The trust-region scaling of a later phase's initial mass: positive, multi-phase only.
  refused(replace(two, "phases = 2", "phases = 2\nmass_parameter_scaling = 0.0"), "transfer.mass_parameter_scaling");
  refused(replace(base, "[transfer]\n", "[transfer]\nmass_parameter_scaling = 0.1\n"), "transfer.mass_parameter_scaling");
  // The energy-to-fuel continuation: decreasing to 0, and only with a throttle.
  refused(base + "\n[continuation]\nenergy_to_fuel = [1.0, 0.5]\n", "continuation.energy_to_fuel");
  refused(base + "\n[continuation]\nenergy_to_fuel = [0.5, 1.0, 0.0]\n", "continuation.energy_to_fuel");
  refused(base + "\n[continuation]\nenergy_to_fuel = [1.5, 0.0]\n", "continuation.energy_to_fuel");
  refused(base + "\n[continuation]\nepsilon = [1.0, 0.0]\n", "continuation.energy_to_fuel: missing");
  refused(base + "\n[continuation]\nenergy_to_fuel = [1.0, 0.0]\nsteps = 3\n", "continuation.steps");
  refused(replace(base, "[transfer]\n", "[transfer]\ncontrol = \"cartesian\"\n") +
              "\n[continuation]\nenergy_to_fuel = [1.0, 0.0]\n",
          "continuation.energy_to_fuel");
  CHECK(parse(base + "\n[continuation]\nenergy_to_fuel = [1.0, 0.3, 0.0]\n").energy_to_fuel ==
        std::vector<double>{1.0, 0.3, 0.0});
  const CrtbpConfig ok = parse(base);
  CHECK(ok.spec.stages == 80);
  CHECK(ok.solver.control_scaling.size() == 3);  // eq. 7.7 by default
}

TEST_CASE("spiral solve, verify and export on a CRTBP config", "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // A shortened DRO transfer (40 stages) keeps this under a second.
  {
    std::ofstream os(dir / "dro.toml");
    os << "extends = \"" << spiral_test::config_path("crtbp_dro_dro.toml") << "\"\n[transfer]\nstages = 40\n";
  }
  const auto s = spiral_test::run_spiral("solve dro.toml -o dro.json", dir);
  INFO(s.out << s.err);
  REQUIRE(s.code == 0);
  CHECK_THAT(s.out, Catch::Contains("final mass 199"));
  const auto v = spiral_test::run_spiral("verify dro.json", dir);
  INFO(v.out << v.err);
  CHECK(v.code == 0);
  CHECK_THAT(v.out, Catch::Contains("FEASIBLE"));
  // A negative minimum distance: exit 2, naming the key and the value, nothing written.
  {
    std::ofstream os(dir / "bad.toml");
    os << "extends = \"dro.toml\"\n[path]\nmoon_distance_min_km = -5.0\n";
  }
  const auto b = spiral_test::run_spiral("solve bad.toml -o bad.json", dir);
  CHECK(b.code == 2);
  CHECK_THAT(b.err, Catch::Contains("path.moon_distance_min_km") && Catch::Contains("-5"));
  CHECK_FALSE(fs::exists(dir / "bad.json"));
  // The two-phase DRO (sec. 7.3.3) converges at 1991.5x kg (the thesis' 1991.54 kg) and
  // verifies. (Its [solver] attempt converges since controls leaving a bound take no
  // feedback, ddp/src/solver.cpp; before, the portfolio's second attempt did.)
  const auto m = spiral_test::run_spiral(
      "solve " + spiral_test::config_path("crtbp_dro_dro_two_phase.toml") + " -o two.json --quiet", dir);
  INFO(m.out << m.err);
  CHECK(m.code == 0);
  CHECK_THAT(m.out, Catch::Contains("final mass 1991.5"));
  CHECK(spiral_test::run_spiral("verify two.json", dir).code == 0);
  // [portfolio] concurrent is refused: the attempts run one after another.
  {
    std::ofstream os(dir / "conc.toml");
    os << "extends = \"dro.toml\"\n[portfolio]\nconcurrent = 2\n";
  }
  const auto pc = spiral_test::run_spiral("solve conc.toml -o conc.json", dir);
  CHECK(pc.code == 2);
  CHECK_THAT(pc.err, Catch::Contains("portfolio.concurrent"));
  // Export: the CSV in the synodic frame with days since departure; an OEM is refused
  // with the reason (exit 2, nothing written).
  const auto e = spiral_test::run_spiral("export dro.json --format csv -o dro.csv", dir);
  INFO(e.out << e.err);
  CHECK(e.code == 0);
  {
    std::ifstream is(dir / "dro.csv");
    std::string line, header;
    int rows = 0;
    while (std::getline(is, line)) {
      if (line.empty() || line[0] == '#') continue;
      if (header.empty()) header = line;
      else ++rows;
    }
    CHECK(header.rfind("t_days,x_km,y_km,z_km,", 0) == 0);
    CHECK(rows == 41);
  }
  const auto eo = spiral_test::run_spiral("export dro.json --format oem -o dro.oem", dir);
  CHECK(eo.code == 2);
  CHECK_THAT(eo.err, Catch::Contains("--format oem") && Catch::Contains("synodic"));
  CHECK_FALSE(fs::exists(dir / "dro.oem"));
  fs::remove_all(dir);
}

TEST_CASE("a CRTBP solve with an energy-to-fuel continuation ends at the fuel optimum and verifies", "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_energy_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  {
    std::ofstream os(dir / "dro.toml");  // the 40-stage DRO transfer, as above
    os << "extends = \"" << spiral_test::config_path("crtbp_dro_dro.toml") << "\"\n[transfer]\nstages = 40\n";
  }
  {
    std::ofstream os(dir / "energy.toml");
    os << "extends = \"dro.toml\"\n[continuation]\nenergy_to_fuel = [1.0, 0.0]\n";
  }
  const auto plain = spiral_test::run_spiral("solve dro.toml -o dro.json --quiet", dir);
  const auto s = spiral_test::run_spiral("solve energy.toml -o energy.json --quiet", dir);
  INFO(s.out << s.err);
  REQUIRE(plain.code == 0);
  REQUIRE(s.code == 0);
  CHECK_THAT(s.out, Catch::Contains("continuation 1/2: epsilon = 1 (energy-to-fuel homotopy)") &&
                        Catch::Contains("continuation 2/2: epsilon = 0 (fuel-optimal)"));
  const auto v = spiral_test::run_spiral("verify energy.json", dir);
  INFO(v.out << v.err);
  CHECK(v.code == 0);
  CHECK_THAT(v.out, Catch::Contains("FEASIBLE"));
  // The energy-optimal transfer spends more propellant than the fuel-optimal one the
  // solve ends at (its step line prints its mass), and that end is an optimum of the
  // same problem as the plain solve's: the two are within 0.05 kg of each other (the
  // 16 cold starts of tools/bench/crtbp_stages.sh end within 0.06 kg of the plain solve
  // or at another optimum; here both reach the thesis' basin, 1991.5 kg at 80 stages).
  const std::string tag = "step 1: final mass ";
  const auto at = s.out.find(tag);
  REQUIRE(at != std::string::npos);
  const double energy_kg = std::stod(s.out.substr(at + tag.size()));
  const double fuel_kg = spiral::problems::read_json_file((dir / "energy.json").string())["final_mass_kg"].get<double>();
  const double plain_kg = spiral::problems::read_json_file((dir / "dro.json").string())["final_mass_kg"].get<double>();
  CHECK(energy_kg < fuel_kg - 0.1);
  CHECK(std::abs(fuel_kg - plain_kg) < 0.05);
  fs::remove_all(dir);
}

TEST_CASE("a CRTBP cold start that nothing solves is solved once more through the energy-to-fuel continuation",
          "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_fallback_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // Twenty iterations are too few for any attempt, on any mesh, with or without the
  // continuation: the fallback runs once, after the attempts (and, single-phase, after
  // mesh sequencing), its iterations are counted, and the solve fails with exit 1.
  const auto write = [&](const std::string& name, const std::string& base, const std::string& more) {
    std::ofstream os(dir / name);
    os << "extends = \"" << spiral_test::config_path(base) << "\"\n[solver]\nmax_iterations = 20\n" << more;
  };
  write("one.toml", "crtbp_dro_dro.toml", "[transfer]\nstages = 40\n");
  write("two.toml", "crtbp_dro_dro_two_phase.toml", "");
  write("off.toml", "crtbp_dro_dro.toml", "[transfer]\nstages = 40\n[portfolio]\nenabled = false\n");
  write("own.toml", "crtbp_dro_dro.toml", "[transfer]\nstages = 40\n[continuation]\nenergy_to_fuel = [1.0, 0.0]\n");
  const std::string line = "energy-to-fuel continuation: no attempt converged and re-integrated";
  for (const char* name : {"one", "two"}) {
    const auto r = spiral_test::run_spiral(std::string("solve ") + name + ".toml -o " + name + ".json --quiet", dir);
    INFO(name << "\n" << r.out << r.err);
    CHECK(r.code == 1);
    CHECK_THAT(r.out, Catch::Contains(line));
    CHECK_THAT(r.out, Catch::Contains("continuation 1/2: epsilon = 1"));
    const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / (std::string(name) + ".json")));
    // Three attempts before and three after, each at its 20-iteration limit at least once.
    CHECK(j["summary"]["iterations"].get<int>() > 6 * 20);
  }
  // Off with the portfolio, and not added to a config's own continuation.
  for (const char* name : {"off", "own"}) {
    const auto r = spiral_test::run_spiral(std::string("solve ") + name + ".toml -o " + name + ".json --quiet", dir);
    INFO(name << "\n" << r.out << r.err);
    CHECK(r.code == 1);
    CHECK_THAT(r.out, !Catch::Contains(line));
  }
  // A solve that converges never runs it (the 40-stage DRO converges in its first attempt).
  {
    std::ofstream os(dir / "ok.toml");
    os << "extends = \"" << spiral_test::config_path("crtbp_dro_dro.toml") << "\"\n[transfer]\nstages = 40\n";
  }
  const auto ok = spiral_test::run_spiral("solve ok.toml -o ok.json --quiet", dir);
  CHECK(ok.code == 0);
  CHECK_THAT(ok.out, !Catch::Contains(line));
  CHECK_THAT(ok.out, !Catch::Contains("synodic angles: nothing converged"));
  fs::remove_all(dir);
}

TEST_CASE("a CRTBP cold start that RSW angles do not solve is solved once more with synodic angles",
          "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_synodic_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // Case c17 of tools/bench/crtbp_robustness.sh (seed 1): the L2 Lyapunov orbit of Table
  // 7.4 to the L1 one in 17.6 days, 0.851 N, 68 stages, from points 10.558 and 3.374 days
  // along the orbits. With RSW angles about the Moon every attempt, the coarse mesh and
  // the energy-to-fuel continuation stall at the minimum trust-region radius (||psi||
  // about 5e-3: the frame turns with r2 x v through a radial lunar passage); with the
  // angles in the synodic frame the same first iterate converges.
  const auto write = [&](const std::string& name, const std::string& more) {
    std::ofstream os(dir / name);
    os << "[problem]\nkind = \"crtbp\"\n[spacecraft]\nmass_kg = 2000.0\nthrust_n = 0.851\nisp_s = 1950.0\n"
          "[transfer]\ntof_days = 17.6\nstages = 68\n" << more
       << "[departure]\nstate = [1.151358, 0.11526, 0.0, 0.107474, -0.116568, 0.0]\nphase_days = 10.558\n"
          "[arrival]\nstate = [0.868113, 0.1243646, 0.0, 0.080688, -0.022968, 0.0]\nphase_days = 3.374\n";
  };
  write("rsw.toml", "");
  write("off.toml", "[portfolio]\nenabled = false\n");
  const std::string line = "synodic angles: nothing converged and re-integrated with RSW angles";
  const auto r = spiral_test::run_spiral("solve rsw.toml -o rsw.json --quiet", dir);
  INFO(r.out << r.err);
  CHECK(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains(line));
  CHECK_THAT(r.out, Catch::Contains("controls: \"synodic\", not the config's \"rsw\""));
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "rsw.json"));
  CHECK(j["control"] == "synodic");
  CHECK(j["summary"]["termination"] == "converged");
  CHECK(j["propellant_kg"].get<double>() > 0.0);
  // The file verifies (its own control set), and solving from it with synodic angles
  // starts at the solution; with the config's RSW angles it is refused, naming the key.
  CHECK(spiral_test::run_spiral("verify rsw.json", dir).code == 0);
  write("syn.toml", "control = \"synodic\"\n");
  const auto again = spiral_test::run_spiral("solve syn.toml --initial-guess rsw.json -o again.json --quiet", dir);
  INFO(again.out << again.err);
  CHECK(again.code == 0);
  CHECK_THAT(again.out, !Catch::Contains(line));
  const auto mismatch = spiral_test::run_spiral("solve rsw.toml --initial-guess rsw.json -o m.json --quiet", dir);
  CHECK(mismatch.code == 2);
  CHECK_THAT(mismatch.err, Catch::Contains("transfer.control"));
  // Off with the portfolio: the RSW solve fails (exit 1) and its file keeps RSW angles.
  const auto off = spiral_test::run_spiral("solve off.toml -o off.json --quiet", dir);
  INFO(off.out << off.err);
  CHECK(off.code == 1);
  CHECK_THAT(off.out, !Catch::Contains(line));
  CHECK(nlohmann::json::parse(std::ifstream(dir / "off.json"))["control"] == "rsw");
  fs::remove_all(dir);
}

TEST_CASE("a CRTBP cold start that ends infeasible is solved through its fastest transfer", "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_time_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // Case c27 of tools/bench/crtbp_robustness.sh (seed 1): the DRO pair of Table 7.1
  // reversed, 15.83 days at 0.527 N, 72 stages. Every attempt, the coarse mesh, the
  // energy-to-fuel continuation and synodic angles end locally infeasible at full thrust;
  // the fastest transfer takes 14.80 d, and from it the fuel optimum with t_f free up to
  // 15.83 d converges at that bound.
  const auto write = [&](const std::string& name, const std::string& tof) {
    std::ofstream os(dir / name);
    os << "[problem]\nkind = \"crtbp\"\n[spacecraft]\nmass_kg = 2000.0\nthrust_n = 0.527\nisp_s = 1950.0\n"
          "[transfer]\ntof_days = " << tof << "\nstages = 72\n"
          "[departure]\nstate = [1.301844, 0.0, 0.0, 0.0, -0.642177, 0.0]\nphase_days = 15.362\n"
          "[arrival]\nstate = [1.171359, 0.0, 0.0, 0.0, -0.489458, 0.0]\nphase_days = 12.548\n";
  };
  write("c27.toml", "15.83");
  const std::string line = "time of flight: nothing converged and re-integrated in 15.8300 d";
  const auto r = spiral_test::run_spiral("solve c27.toml -o c27.json --quiet", dir);
  INFO(r.out << r.err);
  CHECK(r.code == 0);
  CHECK_THAT(r.out, Catch::Contains(line) && Catch::Contains("time of flight: the fastest transfer takes 14.8"));
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "c27.json"));
  // The config's problem: its fixed time of flight, converged, and it verifies.
  CHECK(j["tof_days"].get<double>() == Approx(15.83).epsilon(1e-12));
  CHECK(j["summary"]["termination"] == "converged");
  CHECK_FALSE(j["time_variables"]["free_tof"].get<bool>());
  // It coasts part of the way: the propellant (20.92 kg measured) is below full thrust's
  // over 15.83 d (37.69 kg), which the failed attempts all spent.
  CHECK(j["propellant_kg"].get<double>() < 0.9 * 0.527 / (1950.0 * 9.80665) * 15.83 * 86400.0);
  const auto v = spiral_test::run_spiral("verify c27.json", dir);
  INFO(v.out << v.err);
  CHECK(v.code == 0);
  CHECK_THAT(v.out, Catch::Contains("FEASIBLE"));
  fs::remove_all(dir);
}

TEST_CASE("a CRTBP cold start that stops at its iteration limit near a solution is solved again from it",
          "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_restart_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // The 40-stage DRO with synodic angles (no synodic fallback), one mesh and 185
  // iterations a solve: every attempt and the energy-to-fuel continuation stop at the
  // limit, the best within 100x the feasibility tolerance (about 1e-6); the restart from
  // it, with 185 more, converges.
  const auto write = [&](const std::string& name, const std::string& more) {
    std::ofstream os(dir / name);
    os << "extends = \"" << spiral_test::config_path("crtbp_dro_dro.toml")
       << "\"\n[transfer]\nstages = 40\ncoarse_mesh_factor = 1\ncontrol = \"synodic\"\n[solver]\nmax_iterations = "
       << more;
  };
  write("near.toml", "185\n");
  write("far.toml", "20\n");
  const std::string line = "restart: the best attempt stopped at its iteration limit";
  const auto r = spiral_test::run_spiral("solve near.toml -o near.json --quiet", dir);
  INFO(r.out << r.err);
  // The premise: the attempts and the continuation all stopped at the limit.
  REQUIRE_THAT(r.out, Catch::Contains("energy-to-fuel continuation: no attempt converged"));
  CHECK_THAT(r.out, Catch::Contains(line));
  CHECK(r.code == 0);
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "near.json"));
  CHECK(j["summary"]["termination"] == "converged");
  CHECK(j["control"] == "synodic");
  // Every solve's iterations are counted: at least the three attempts, twice, and one more.
  CHECK(j["summary"]["iterations"].get<int>() > 6 * 185);
  CHECK(spiral_test::run_spiral("verify near.json", dir).code == 0);
  // Far from a solution (20 iterations a solve) there is no restart.
  const auto f = spiral_test::run_spiral("solve far.toml -o far.json --quiet", dir);
  CHECK(f.code == 1);
  CHECK_THAT(f.out, !Catch::Contains(line));
  fs::remove_all(dir);
}

TEST_CASE("a CRTBP solve that no attempt solves keeps the attempt nearest a solution", "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_nearest_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // The 40-stage DRO on one mesh: [solver] stops after 60 iterations, near a solution
  // (||psi|| about 1e-2), and the last attempt, "short", after 5, far from one (||psi||
  // about 0.7, 150,000 km off). Neither converges, nor does the energy-to-fuel fallback
  // within those limits, so the solve fails (exit 1); the file it writes must be the
  // nearer one, not the last attempt's (as it was).
  const auto write = [&](const std::string& name, const std::string& more) {
    std::ofstream os(dir / name);
    os << "extends = \"" << spiral_test::config_path("crtbp_dro_dro.toml")
       << "\"\n[transfer]\nstages = 40\ncoarse_mesh_factor = 1\n" << more;
  };
  write("both.toml", "[solver]\nmax_iterations = 60\n[portfolio.short]\nmax_iterations = 5\n");
  write("long.toml", "[solver]\nmax_iterations = 60\n[portfolio]\nenabled = false\n");
  write("short.toml", "[solver]\nmax_iterations = 5\n[portfolio]\nenabled = false\n");
  const auto psi = [&](const char* name) {
    const auto r = spiral_test::run_spiral(std::string("solve ") + name + ".toml -o " + name + ".json --quiet", dir);
    INFO(name << "\n" << r.out << r.err);
    CHECK(r.code == 1);
    const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / (std::string(name) + ".json")));
    return std::pair{j["summary"]["constraint_norm"].get<double>(), r.out};
  };
  const auto [p_long, o_long] = psi("long");
  const auto [p_short, o_short] = psi("short");
  const auto [p_both, o_both] = psi("both");
  REQUIRE(p_long < 0.1 * p_short);  // the premise: [solver]'s 60 iterations end far nearer
  CHECK_THAT(o_both, Catch::Contains("no attempt converged and re-integrated: keeping attempt 1 (solver)"));
  // The kept file is [solver]'s, or the fallback's when that ended nearer still.
  CHECK(p_both <= p_long);
  fs::remove_all(dir);
}

TEST_CASE("a minimum-time CRTBP transfer thrusts throughout, bounds the feasible times of flight and verifies",
          "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_mintime_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto write = [&](const std::string& name, const std::string& more) {
    std::ofstream os(dir / name);
    os << "extends = \"" << spiral_test::config_path("crtbp_dro_dro.toml") << "\"\n" << more;
  };
  // The DRO of Table 7.1 (17.5 d at 0.25 N, feasible), t_f free in the default [8.75, 35] d.
  write("mintime.toml", "[transfer]\nobjective = \"time\"\nfree_tof = true\n");
  const auto s = spiral_test::run_spiral("solve mintime.toml -o mintime.json --quiet", dir);
  INFO(s.out << s.err);
  REQUIRE(s.code == 0);
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "mintime.json"));
  const double tf = j["tof_days"].get<double>();
  // No longer than a feasible time of flight (17.5 d), and above the lower bound; the
  // same transfer in 14 days ends locally infeasible at full thrust (the test below).
  CHECK(tf < 17.5);
  CHECK(tf > 14.0);
  // The fastest transfer thrusts at the maximum throughout: its propellant is full
  // thrust's over t_f (0.25 N / (1950 s g0)), to 0.5 %, the throttle's last stages'
  // rounding at the bound.
  CHECK(j["propellant_kg"].get<double>() == Approx(0.25 / (1950.0 * 9.80665) * tf * 86400.0).epsilon(5e-3));
  const auto v = spiral_test::run_spiral("verify mintime.json", dir);
  INFO(v.out << v.err);
  CHECK(v.code == 0);
  CHECK_THAT(v.out, Catch::Contains("FEASIBLE"));
  // Refused with exit 2: a minimum time without a free t_f, and a search of one.
  write("fixed.toml", "[transfer]\nobjective = \"time\"\n");
  const auto f = spiral_test::run_spiral("solve fixed.toml -o fixed.json --quiet", dir);
  CHECK(f.code == 2);
  CHECK_THAT(f.err, Catch::Contains("transfer.objective") && Catch::Contains("free_tof"));
  CHECK_FALSE(fs::exists(dir / "fixed.json"));
  write("search.toml", "[transfer]\nobjective = \"time\"\nfree_tof = true\n[search]\nseed = 1\nmax_hops = 1\n"
                       "archive = \"search.db\"\n");
  const auto q = spiral_test::run_spiral("search search.toml", dir);
  CHECK(q.code == 2);
  CHECK_THAT(q.err, Catch::Contains("transfer.objective"));
  CHECK_FALSE(fs::exists(dir / "search.db"));
  fs::remove_all(dir);
}

TEST_CASE("a CRTBP solve that fails with the thrust at its maximum on every stage says so", "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_saturated_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // The DRO of Table 7.1 in 14 days instead of 17.5 at its 0.25 N: the solve ends locally
  // infeasible with full thrust on all 80 stages, 15.81 kg, the propellant of 14 days at
  // full thrust (0.25 N / (1950 s g0)). With 2 N the same transfer needs 28.4 kg, more
  // than the 0.25 N spacecraft can spend in 14 days. Within 30 iterations the DRO in 17.5
  // days thrusts below the maximum everywhere: the count, without the hint.
  const auto write = [&](const std::string& name, const std::string& more) {
    std::ofstream os(dir / name);
    os << "extends = \"" << spiral_test::config_path("crtbp_dro_dro.toml") << "\"\n[portfolio]\nenabled = false\n"
       << more;
  };
  write("short.toml", "[transfer]\ntof_days = 14.0\n");
  write("early.toml", "[solver]\nmax_iterations = 30\n");
  const std::string hint = "likely needs more thrust (spacecraft.thrust_n) or another time of flight "
                           "(transfer.free_tof = true finds the fuel-optimal one near it";
  const auto s = spiral_test::run_spiral("solve short.toml -o short.json --quiet", dir);
  INFO(s.out << s.err);
  CHECK(s.code == 1);
  CHECK_THAT(s.err, Catch::Contains("the thrust is at its maximum on 80 of 80 stages") && Catch::Contains(hint));
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "short.json"));
  // 0.25 N over 14 days at Isp 1950 s: 15.8136 kg; the solve spends all of it.
  CHECK(j["propellant_kg"].get<double>() == Approx(0.25 / (1950.0 * 9.80665) * 14.0 * 86400.0).epsilon(1e-4));
  const auto e = spiral_test::run_spiral("solve early.toml -o early.json --quiet", dir);
  INFO(e.out << e.err);
  CHECK(e.code == 1);
  CHECK_THAT(e.err, Catch::Contains("the thrust is at its maximum on ") && !Catch::Contains(hint));
  fs::remove_all(dir);
}

TEST_CASE("the thesis' two-phase halo at its own durations converges and verifies", "[crtbp][cli]") {
  // Sec. 7.3.6 at 14.4 + 12.6 d and tau 0.8 d, fixed (tools/bench/reproduce_ch7.sh writes
  // the same config). Its cold start is sensitive to the CPU's rounding: on one machine
  // the attempts converged (1967.44 kg), on the next they end at ||psi|| 2e-3 and the
  // energy-to-fuel fallback converges (1967.43 kg, about 35 s in all). Either way the
  // solve must end converged, re-integrating, near the thesis' 1970.62 kg.
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_halo2_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  {
    std::ofstream os(dir / "halo.toml");
    std::string text = spiral_test::read_text(spiral_test::config_path("crtbp_halo_l2_l1_two_phase.toml"));
    text = spiral_test::replace(text, "free_phase = true", "phase_days = 0.8");
    // The first phase's 12.7 d becomes 14.4, the second's 12.6; neither duration free.
    const auto first = text.find("tof_days = 12.7");
    REQUIRE(first != std::string::npos);
    text.replace(first, 15, "tof_days = 14.4");
    text = spiral_test::replace(text, "tof_days = 12.7", "tof_days = 12.6");
    std::string::size_type at;
    while ((at = text.find("free_tof = true")) != std::string::npos) text.replace(at, 15, "free_tof = false");
    os << text;
  }
  const auto s = spiral_test::run_spiral("solve halo.toml -o halo.json --quiet", dir);
  INFO(s.out << s.err);
  REQUIRE(s.code == 0);
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "halo.json"));
  CHECK(j["tof_days"].get<double>() == Approx(27.0).margin(1e-9));
  // Within 5 kg of the thesis: the two optima found so far are 3.2 kg below it.
  CHECK(j["final_mass_kg"].get<double>() > 1965.6);
  const auto v = spiral_test::run_spiral("verify halo.json", dir);
  INFO(v.out << v.err);
  CHECK(v.code == 0);
  fs::remove_all(dir);
}

TEST_CASE("spiral solve sequences the mesh of a CRTBP cold start that fails", "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_mesh_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string base = spiral_test::config_path("crtbp_daddy_lyapunov.toml");
  // DADDy's Lyapunov transfer on 200 stages: from a coast every attempt ends locally
  // infeasible (||psi|| 0.14, tools/bench/crtbp_stages.sh), the 50-stage mesh converges
  // and the 200 converge from it (997.45 kg; DADDy 997.49 kg on 600). If a solver change
  // makes the 200 stages converge directly, this case no longer exercises the fallback
  // and needs another that does. The Isp is pinned at 2000 s (at Spiral's g0): with the
  // config's (DADDy's exhaust velocity, 0.034% more) the third attempt converges on 200.
  {
    std::ofstream os(dir / "lyap.toml");
    os << "extends = \"" << base << "\"\n[spacecraft]\nisp_s = 2000.0\n[transfer]\nstages = 200\n";
  }
  const auto s = spiral_test::run_spiral("solve lyap.toml -o lyap.json --quiet", dir);
  INFO(s.out << s.err);
  REQUIRE(s.code == 0);
  CHECK_THAT(s.out, Catch::Contains("solving on 50 stages from the first iterate, then on 200"));
  CHECK_THAT(s.out, Catch::Contains("on 50 stages; solving on 200 stages from it"));
  CHECK_THAT(s.out, Catch::Contains("final mass 997."));
  const auto v = spiral_test::run_spiral("verify lyap.json", dir);
  INFO(v.out << v.err);
  CHECK(v.code == 0);
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "lyap.json"));
  CHECK(j["stages"].get<int>() == 200);
  // The iterations of every solve are counted: more than the 200-stage attempts alone.
  CHECK(j["summary"]["iterations"].get<int>() > 1000);
  // Bad input: a factor below 1, and a factor for a multi-phase transfer (exit 2, nothing written).
  {
    std::ofstream os(dir / "bad0.toml");
    os << "extends = \"" << base << "\"\n[transfer]\ncoarse_mesh_factor = 0\n";
  }
  const auto b0 = spiral_test::run_spiral("solve bad0.toml -o bad0.json", dir);
  CHECK(b0.code == 2);
  CHECK_THAT(b0.err, Catch::Contains("transfer.coarse_mesh_factor") && Catch::Contains("0"));
  CHECK_FALSE(fs::exists(dir / "bad0.json"));
  {
    std::ofstream os(dir / "bad2.toml");
    os << "extends = \"" << spiral_test::config_path("crtbp_dro_dro_two_phase.toml")
       << "\"\n[transfer]\ncoarse_mesh_factor = 2\n";
  }
  const auto b2 = spiral_test::run_spiral("solve bad2.toml -o bad2.json", dir);
  CHECK(b2.code == 2);
  CHECK_THAT(b2.err, Catch::Contains("transfer.coarse_mesh_factor") && Catch::Contains("single-phase"));
  CHECK_FALSE(fs::exists(dir / "bad2.json"));
  fs::remove_all(dir);
}

TEST_CASE("spiral solve with angles in the synodic frame solves DADDy's Lyapunov transfer from a coast", "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_synodic_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string base = spiral_test::config_path("crtbp_daddy_lyapunov.toml");
  // On 300 stages the RSW controls converge in no attempt and on no coarser mesh
  // (tools/bench/crtbp_stages.sh): the transfer's angular momentum about the Moon
  // reverses, where the RSW frame flips. With the angles in the synodic frame it
  // converges from the coast (on the 2-core machine in the first attempt: 997.47 kg,
  // 1154 iterations). Which attempt converges is not checked: this cold start is
  // sensitive to rounding, which another CPU's code generation changes.
  {
    std::ofstream os(dir / "syn.toml");
    os << "extends = \"" << base << "\"\n[transfer]\nstages = 300\ncontrol = \"synodic\"\n";
  }
  const auto s = spiral_test::run_spiral("solve syn.toml -o syn.json --quiet", dir);
  INFO(s.out << s.err);
  REQUIRE(s.code == 0);
  CHECK_THAT(s.out, Catch::Contains("final mass 997."));
  // `spiral verify` integrates the synodic-frame model.
  const auto v = spiral_test::run_spiral("verify syn.json", dir);
  INFO(v.out << v.err);
  CHECK(v.code == 0);
  CHECK_THAT(v.out, Catch::Contains("FEASIBLE") && !Catch::Contains("NOT FEASIBLE"));
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "syn.json"));
  CHECK(j["control"] == "synodic");
  CHECK_THAT(j["control_model"].get<std::string>(), Catch::Contains("synodic frame"));
  // The file starts its own problem again (its controls read as synodic angles: the
  // solve stays in the file's basin, within 10 g of it, where the other optima of this
  // transfer found on 200 to 600 stages are 25 to 56 g away), and an RSW problem refuses it.
  const auto again = spiral_test::run_spiral("solve syn.toml -o again.json --initial-guess syn.json --quiet", dir);
  INFO(again.out << again.err);
  CHECK(again.code == 0);
  CHECK(nlohmann::json::parse(std::ifstream(dir / "again.json"))["final_mass_kg"].get<double>() ==
        Approx(j["final_mass_kg"].get<double>()).margin(0.01));
  {
    std::ofstream os(dir / "rsw.toml");
    os << "extends = \"" << base << "\"\n[transfer]\nstages = 300\n";
  }
  const auto r = spiral_test::run_spiral("solve rsw.toml -o rsw.json --initial-guess syn.json", dir);
  CHECK(r.code == 2);
  CHECK_THAT(r.err, Catch::Contains("\"synodic\"") && Catch::Contains("\"rsw\""));
  CHECK_FALSE(fs::exists(dir / "rsw.json"));
  // A misspelt control set is refused with the choices.
  {
    std::ofstream os(dir / "bad.toml");
    os << "extends = \"" << base << "\"\n[transfer]\ncontrol = \"synodc\"\n";
  }
  const auto b = spiral_test::run_spiral("solve bad.toml -o bad.json", dir);
  CHECK(b.code == 2);
  CHECK_THAT(b.err, Catch::Contains("transfer.control") && Catch::Contains("synodic"));
  CHECK_FALSE(fs::exists(dir / "bad.json"));
  fs::remove_all(dir);
}

TEST_CASE("the Lyapunov heteroclinic transfer (sec. 7.3.4) with its second duration free is nearly free and verifies",
          "[crtbp][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_lyapunov_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // The shipped config: 2 x 80 stages from the two orbits' arcs, Cartesian thrust,
  // eps_T 1e-8 -> 1e-12 -> 1e-16, phase 2's duration free (about 25 s on one core).
  // Table 7.4 rounds the heteroclinic connection's durations to 0.1 d; fixed at them the
  // best transfer found costs 47 g, so this checks the free duration as well as the mass.
  const auto s = spiral_test::run_spiral(
      "solve " + spiral_test::config_path("crtbp_lyapunov_l1_l2.toml") + " -o lyap.json --quiet", dir);
  INFO(s.out << s.err);
  REQUIRE(s.code == 0);
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(dir / "lyap.json"));
  // Issue 13's target: at least 1999.99 kg (the thesis: 1999.997 kg in 41.5 d).
  CHECK(j["final_mass_kg"].get<double>() >= 1999.99);
  CHECK(j["final_mass_kg"].get<double>() <= 2000.0);
  // Phase 1 keeps the table's 18.8 d; the total rounds to the thesis' 41.5 d.
  REQUIRE(j["phases"].size() == 2);
  CHECK(j["phases"][0]["tof_days"].get<double>() == Approx(18.8).margin(1e-12));
  CHECK(j["tof_days"].get<double>() == Approx(41.5).margin(0.05));
  CHECK(j["tof_days"].get<double>() != Approx(41.5).margin(1e-6));  // it moved
  const auto v = spiral_test::run_spiral("verify lyap.json", dir);
  INFO(v.out << v.err);
  CHECK(v.code == 0);
  CHECK_THAT(v.out, Catch::Contains("FEASIBLE") && !Catch::Contains("NOT FEASIBLE"));
  fs::remove_all(dir);
}

TEST_CASE("spiral search on a CRTBP config hops over the controls, archives its optima and is reproducible",
          "[crtbp][cli][search]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_search_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto write = [&](const std::string& name, const std::string& base, const std::string& more) {
    std::ofstream os(dir / name);
    os << "extends = \"" << spiral_test::config_path(base) << "\"\n" << more;
  };
  // The 40-stage DRO (0.3 s a solve): the cold start and four hops from it.
  write("s.toml", "crtbp_dro_dro.toml", "[transfer]\nstages = 40\n[search]\nseed = 3\nmax_hops = 4\narchive = \"a.db\"\n");
  const auto hops = [&](const std::string& log) { return read_hop_log(dir / log); };
  const auto a = spiral_test::run_spiral("search s.toml --hop-log a.jsonl", dir);
  INFO(a.out << a.err);
  REQUIRE(a.code == 0);
  CHECK_THAT(a.out, Catch::Contains("Spiral search over the controls") && Catch::Contains("CRTBP search done"));
  const auto la = hops("a.jsonl");
  REQUIRE(la.size() == 5);  // hop 0 (the cold start) and four hops
  double best = 0.0;
  for (const auto& h : la) {
    // The DRO's optimum (Table 7.1, 1991.54 kg on 80 stages; 40 stages 1991.53 kg): every
    // hop that is feasible re-integrates and is near it; the best never falls.
    if (h["feasible"].get<bool>()) {
      CHECK(h["result"]["verify_psi"].get<double>() <= 1e-7);
      CHECK(h["result"]["final_mass_kg"].get<double>() == Approx(1991.53).margin(0.2));
    }
    CHECK(h["best_kg"].get<double>() >= best);
    best = h["best_kg"].get<double>();
  }
  CHECK(la[0]["feasible"].get<bool>());
  // The same seed, another archive: the same hops (one solve at a time is deterministic).
  const auto b = spiral_test::run_spiral("search s.toml --archive b.db --hop-log b.jsonl --quiet", dir);
  REQUIRE(b.code == 0);
  const auto lb = hops("b.jsonl");
  REQUIRE(lb.size() == la.size());
  for (std::size_t i = 0; i < la.size(); ++i) {
    CHECK(lb[i]["result"]["iterations"] == la[i]["result"]["iterations"]);
    CHECK(lb[i]["result"]["final_mass_kg"] == la[i]["result"]["final_mass_kg"]);
  }
  // The archive: its best, without dates (no epoch in the CRTBP), exported and verified.
  const auto best_out = spiral_test::run_spiral("archive best --archive a.db", dir);
  CHECK(best_out.code == 0);
  CHECK_THAT(best_out.out, Catch::Contains("1991.5") && !Catch::Contains("-4713"));
  REQUIRE(spiral_test::run_spiral("archive export 1 --archive a.db -o best.json", dir).code == 0);
  CHECK(spiral_test::run_spiral("verify best.json", dir).code == 0);
  // --resume: from the archive's heaviest solution, re-verified (hop 0 without a solve).
  const auto r = spiral_test::run_spiral("search s.toml --resume --hops 1 --hop-log r.jsonl --quiet", dir);
  INFO(r.out << r.err);
  CHECK(r.code == 0);
  const auto lr = hops("r.jsonl");
  REQUIRE(lr.size() == 2);
  CHECK(lr[0]["result"]["iterations"].get<int>() == 0);
  // The heaviest record, which is the best hop: a heavier optimum within the archive's
  // duplicate tolerance (1e-3 kg) of an archived one takes that row's place.
  CHECK(lr[0]["result"]["final_mass_kg"].get<double>() == Approx(best).epsilon(1e-14));

  // Two solves at once (search.concurrency): every hop is logged once, and each feasible
  // one re-integrates and is archived.
  write("k2.toml", "crtbp_dro_dro.toml",
        "[transfer]\nstages = 40\n[search]\nseed = 3\nmax_hops = 4\nconcurrency = 2\narchive = \"k2.db\"\n");
  const auto k2 = spiral_test::run_spiral("search k2.toml --hop-log k2.jsonl", dir);
  INFO(k2.out << k2.err);
  REQUIRE(k2.code == 0);
  CHECK_THAT(k2.out, Catch::Contains("2 solves at once"));
  const auto lk = hops("k2.jsonl");
  REQUIRE(lk.size() == 5);
  std::set<int> numbers;
  for (const auto& h : lk) {
    numbers.insert(h["hop"].get<int>());
    if (h["feasible"].get<bool>()) CHECK(h["result"]["verify_psi"].get<double>() <= 1e-7);
  }
  CHECK(numbers == std::set<int>{0, 1, 2, 3, 4});
  CHECK(spiral_test::run_spiral("archive best --archive k2.db", dir).code == 0);

  // Bad input: exit 2 naming the key, no archive written.
  write("step.toml", "crtbp_dro_dro.toml", "[search]\nseed = 1\nmax_hops = 1\nstep = 0.0\narchive = \"x.db\"\n");
  write("seed.toml", "crtbp_dro_dro.toml", "[search]\nmax_hops = 1\narchive = \"x.db\"\n");
  write("stop.toml", "crtbp_dro_dro.toml", "[search]\nseed = 1\narchive = \"x.db\"\n");
  write("typo.toml", "crtbp_dro_dro.toml", "[search]\nseed = 1\nmax_hops = 1\nstpe = 0.1\narchive = \"x.db\"\n");
  write("k0.toml", "crtbp_dro_dro.toml", "[search]\nseed = 1\nmax_hops = 1\nconcurrency = 0\narchive = \"x.db\"\n");
  write("none.toml", "crtbp_dro_dro.toml", "");
  for (const auto& [name, key] : std::vector<std::pair<std::string, std::string>>{{"step", "search.step"},
                                                                                 {"seed", "search.seed"},
                                                                                 {"stop", "max_hops"},
                                                                                 {"typo", "search.stpe"},
                                                                                 {"k0", "search.concurrency"},
                                                                                 {"none", "search"}}) {
    const auto e = spiral_test::run_spiral("search " + name + ".toml", dir);
    INFO(name << "\n" << e.out << e.err);
    CHECK(e.code == 2);
    CHECK_THAT(e.err, Catch::Contains(key));
  }
  CHECK(!fs::exists(dir / "x.db"));
  fs::remove_all(dir);
}

TEST_CASE("spiral search hops a free t_f and tau with the controls", "[crtbp][search][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_search_tf_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // Sec. 7.3.1's DRO with free t_f and tau on 40 stages (0.3-2 s a solve), steps of 0.2
  // time units (0.87 d) on both.
  std::ofstream(dir / "s.toml") << "extends = \"" << spiral_test::config_path("crtbp_dro_dro_free_time.toml")
                                << "\"\n[transfer]\nstages = 40\n[search]\nseed = 2\nmax_hops = 2\nstep = 0.2\n"
                                   "archive = \"a.db\"\n";
  const auto a = spiral_test::run_spiral("search s.toml --hop-log a.jsonl", dir);
  INFO(a.out << a.err);
  REQUIRE(a.code == 0);
  CHECK_THAT(a.out, Catch::Contains("2 time variable(s)"));
  const auto cfg = parse_crtbp_config(load_config_document((dir / "s.toml").string()));
  const std::vector<nlohmann::json> hops = read_hop_log(dir / "a.jsonl");
  REQUIRE(hops.size() == 3);
  REQUIRE(hops[0]["feasible"].get<bool>());
  const double tf0 = hops[0]["result"]["tof_days"].get<double>();
  for (std::size_t i = 1; i < hops.size(); ++i) {
    INFO("hop " << i);
    const auto t = hops[i]["start"]["time_variables_days"];
    REQUIRE(t.size() == 2);
    // Each hop starts at perturbed times within the bounds: t_f then tau.
    CHECK(t[0].get<double>() != tf0);
    CHECK(t[0].get<double>() >= cfg.spec.tof_min_days);
    CHECK(t[0].get<double>() <= cfg.spec.tof_max_days);
    CHECK(t[1].get<double>() >= cfg.spec.phase_min_days);
    CHECK(t[1].get<double>() <= cfg.spec.phase_max_days);
    if (hops[i]["feasible"].get<bool>()) CHECK(hops[i]["result"]["verify_psi"].get<double>() <= 1e-7);
  }
  fs::remove_all(dir);
}

TEST_CASE("spiral search hops a two-phase CRTBP transfer's controls in both phases", "[crtbp][search][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_crtbp_search2_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  // The two-phase DRO (sec. 7.3.3) on 2 x 20 stages: about 1 s a solve.
  std::ofstream(dir / "s.toml") << "extends = \"" << spiral_test::config_path("crtbp_dro_dro_two_phase.toml")
                                << "\"\n[phase_1]\nstages = 20\n[phase_2]\nstages = 20\n[search]\nseed = 3\n"
                                   "max_hops = 3\narchive = \"a.db\"\n";
  const auto a = spiral_test::run_spiral("search s.toml --hop-log a.jsonl", dir);
  INFO(a.out << a.err);
  REQUIRE(a.code == 0);
  CHECK_THAT(a.out, Catch::Contains("20 + 20 stages"));
  const std::vector<nlohmann::json> hops = read_hop_log(dir / "a.jsonl");
  REQUIRE(hops.size() == 4);
  double best = 0.0;
  int feasible = 0;
  for (const auto& h : hops) {
    // Table 7.1's optimum, 1991.54 kg on 80 stages (1991.53 kg on 40): each feasible hop
    // re-integrates, phase by phase, and is near it; the best never falls.
    if (h["feasible"].get<bool>()) {
      ++feasible;
      CHECK(h["result"]["verify_psi"].get<double>() <= 1e-7);
      CHECK(h["result"]["final_mass_kg"].get<double>() == Approx(1991.53).margin(0.2));
    }
    CHECK(h["best_kg"].get<double>() >= best);
    best = h["best_kg"].get<double>();
  }
  CHECK(feasible >= 2);  // the cold start and at least one hop (all four, as measured)
  // The archived best is a two-phase solution that `spiral verify` passes.
  REQUIRE(spiral_test::run_spiral("archive export 1 --archive a.db -o best.json", dir).code == 0);
  const auto j = nlohmann::json::parse(spiral_test::read_text((dir / "best.json").string()));
  CHECK(j.at("phases").size() == 2);
  CHECK(spiral_test::run_spiral("verify best.json", dir).code == 0);
  // --resume: from the archive's heaviest two-phase solution, without a solve.
  const auto r = spiral_test::run_spiral("search s.toml --resume --hops 1 --hop-log r.jsonl --quiet", dir);
  INFO(r.out << r.err);
  CHECK(r.code == 0);
  const auto resumed = read_hop_log(dir / "r.jsonl");
  REQUIRE(!resumed.empty());
  CHECK(resumed[0]["result"]["iterations"].get<int>() == 0);
  // A single-phase config finds nothing of its shape to resume from: exit 2.
  std::ofstream(dir / "one.toml") << "extends = \"" << spiral_test::config_path("crtbp_dro_dro.toml")
                                  << "\"\n[search]\nseed = 1\nmax_hops = 1\narchive = \"a.db\"\n";
  const auto one = spiral_test::run_spiral("search one.toml --resume", dir);
  CHECK(one.code == 2);
  CHECK_THAT(one.err, Catch::Contains("--resume"));
  fs::remove_all(dir);
}
