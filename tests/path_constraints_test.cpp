// Apsis path constraints end to end (thesis sec. 6.1 in miniature, tests/data/case_e_short.toml):
// the penalty continuation over the weights (path_terms.hpp, solve_manyrev) converges to a
// transfer that rides the apoapsis bound, costs more propellant than the unconstrained one,
// and verifies.
#include <catch2/catch.hpp>

#include "test_files.hpp"

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/manyrev/guess.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>

using namespace spiral;
using namespace spiral::problems;

using spiral_test::data;
using spiral_test::read_text;
using spiral_test::replace;

namespace {
struct Solved {
  ddp::Summary sum;
  nlohmann::json j;
  std::vector<double> r_apo_km;  // of the osculating orbit at every stage boundary
  std::string log;
};

Solved solve(const std::string& text) {
  const auto cfg = parse_manyrev_config(text, "case_e_short.toml");
  ManyRevProblem p(cfg.spec);
  ddp::Trajectory traj{manyrev_first_iterate(p, cfg.initial_guess, pitch_law_from(cfg.pitch_law))};
  std::ostringstream log;
  Solved s;
  s.sum = solve_manyrev(p, cfg.energy_to_fuel, cfg.solver, traj, nullptr, &log);
  s.log = log.str();
  CHECK(p.penalty_scale() == 1.0);  // left at the weights given
  s.j = manyrev_solution_to_json(p, traj[0], s.sum, cfg.text);
  for (int k = 0; k <= p.stages(); ++k) {
    const auto& x = traj[0].x;
    const double e = std::hypot(x(2, k), x(3, k));
    s.r_apo_km.push_back(p.units().length_km(x(1, k) / (1.0 - e)));
  }
  return s;
}
}  // namespace

TEST_CASE("An apsis-constrained transfer rides its bound through the penalty continuation",
          "[path_constraints][solve]") {
  const std::string text = read_text(data("case_e_short.toml"));
  const auto cut = [&](const std::string& from, const std::string& to) {
    return text.substr(0, text.find(from)) + text.substr(text.find(to));
  };
  // The continuation spiral solve uses from a first iterate of its own: c/100, c/10, c.
  const std::string continued =
      replace(text, "apoapsis_max_km = 41500.0", "apoapsis_max_km = 41500.0\ncontinuation = [0.01, 0.1, 1.0]");
  const Solved con = solve(continued);
  REQUIRE(con.sum.converged());
  CHECK(con.log.find("continuation 3/3") != std::string::npos);
  const Solved free = solve(cut("[path_constraints]", "[initial_guess]"));
  REQUIRE(free.sum.converged());
  const double bound = 41500.0;
  // Both start at 42,273 km. Unconstrained, the apoapsis falls evenly to the target's
  // 40,800 km and is above the bound for half the transfer (measured: 82 of 161
  // boundaries); constrained, it is under the bound within 1.5 of the 8 revolutions
  // (measured: 28) and stays within 1 km of it (measured: 0.49 km over, the quadratic
  // penalty's violation where its slope 2 c g balances the propellant's).
  const auto above = [&](const Solved& s) {
    return std::count_if(s.r_apo_km.begin(), s.r_apo_km.end(), [&](double r) { return r > bound + 1.0; });
  };
  CHECK(above(free) > 70);
  CHECK(above(con) < 45);
  const auto first_below = std::find_if(con.r_apo_km.begin(), con.r_apo_km.end(), [&](double r) { return r < bound; });
  REQUIRE(first_below != con.r_apo_km.end());
  CHECK(*std::max_element(first_below, con.r_apo_km.end()) < bound + 1.0);
  // Coming down early costs propellant (measured 20.42 -> 24.63 kg).
  CHECK(con.j["propellant_kg"].get<double>() > free.j["propellant_kg"].get<double>() + 2.0);
  // The feedback gains' bound (ddp::Options::max_feedback_gain, 100) applies, with apsis
  // bounds, only along directions where a stage's model is not convex (ddp solve_gains;
  // the manyrev config sets bound_convex_gains = false). Applied to every gain (true, the
  // library's default), it cuts the feedback with which the periapsis penalty's c_0 =
  // 1e6 holds a stage at its bound, and the solve crawls in rejected steps. Measured: 193
  // iterations against 1824, the same optimum (24.6296 and 24.6306 kg of propellant;
  // within 10 g asked).
  CHECK_FALSE(parse_manyrev_config(continued, "c.toml").solver.bound_convex_gains);
  CHECK(parse_manyrev_config(cut("[path_constraints]", "[initial_guess]"), "c.toml").solver.bound_convex_gains);
  const Solved bounded = solve(replace(continued, "[solver]", "[solver]\nbound_convex_gains = true"));
  REQUIRE(bounded.sum.converged());
  CHECK(con.sum.iterations * 4 < bounded.sum.iterations);
  CHECK(std::abs(bounded.j["propellant_kg"].get<double>() - con.j["propellant_kg"].get<double>()) < 0.01);
  for (const auto* s : {&con, &free, &bounded}) {
    const auto rep = verify_manyrev_solution(s->j, "case_e_short.json", 1e-11, VerifyDomain::anomaly);
    CHECK(rep.psi_norm < 1e-7);
  }
}
