// The date search's hop in-process (mbh/search): a feasible hop carries a verified
// payload; an unconverged one is infeasible and carries no record; a stop abandons a
// solve before it starts and in the middle of it.
#include <catch2/catch.hpp>

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/rendezvous/rendezvous_tv.hpp>
#include <spiral/kinds/rendezvous/search_config.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>
#include <spiral/search/hop.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <memory>
#include <string>

namespace sp = spiral::problems;
namespace se = spiral::search;
namespace dd = spiral::ddp;
namespace mbh = spiral::mbh;

namespace {

struct Fixture {
  sp::SearchConfig cfg = sp::load_search_config(std::string(SPIRAL_SOURCE_DIR) + "/configs/earth_mars_search.toml");
  sp::VariableTimeRendezvousProblem problem{sp::make_variable_time_spec(cfg)};
  se::HopSolver hop;
  mbh::Candidate start;

  Fixture() {
    hop.problem = &problem;
    hop.solver = cfg.solver;
    hop.config_text = cfg.text;
    hop.tof_min = cfg.window.tof_min_days;
    hop.tof_max = cfg.window.tof_max_days;
    hop.span = problem.spec().t0_max.days_since(problem.spec().reference);
    // The config's first iterate: a coast from 2007-04-10 for 348.79 days (the thesis' case).
    Eigen::VectorXd x0(2);
    x0[0] = cfg.initial_guess.departure->days_since(problem.spec().reference);
    x0[1] = x0[0] + *cfg.initial_guess.tof_days;
    Eigen::VectorXd u0(3);
    u0 << cfg.initial_guess.throttle, 0.0, 0.0;
    auto fb = std::make_shared<se::HopPayload>();
    fb->traj = dd::make_trajectory(problem, {u0}, {se::w_of_days(problem, x0)});
    hop.fallback = fb;
    start.x = x0;
  }
};

}  // namespace

TEST_CASE("search hop: a converged hop is verified and carries its archive record", "[search][hop]") {
  Fixture f;
  // From this start the variable-date solve ends near the 600-day bound after a long
  // endgame: within the config's 600 iterations on one machine, while on another
  // (-march=native, other floating-point contractions) the hop ended at 1200 iterations
  // with ||psi|| 1.53e-8, just above the 1e-8 tolerance, and 3000 converged at 1420.
  // What this case checks does not depend on that budget.
  f.hop.solver.max_iterations = 3000;
  const mbh::LocalResult r = f.hop(f.start);
  REQUIRE(r.iterations > 0);
  REQUIRE(r.feasible);
  const se::HopPayload* out = se::payload_of(r);
  REQUIRE(out != nullptr);
  CHECK(out->feasible);
  CHECK(r.constraint_norm <= f.cfg.solver.feasibility_tolerance);
  const double tof = r.x[1] - r.x[0];
  CHECK(tof >= f.hop.tof_min - 1e-9);
  CHECK(tof <= f.hop.tof_max + 1e-9);
  CHECK(out->tof_days == Approx(tof).margin(1e-9));
  // The record is the fixed-date solution at the hop's dates, re-verified independently.
  const auto j = nlohmann::json::parse(out->solution_json);
  CHECK_FALSE(j.contains("config"));  // the run row holds the config text once
  CHECK(j["verification"]["position_miss_km"].get<double>() < sp::kVerifyMaxPositionKm);
  CHECK(j["verification"]["velocity_miss_kms"].get<double>() * 1e6 < sp::kVerifyMaxVelocityMms);
  CHECK(j["final_mass_kg"].get<double>() == out->final_mass_kg);
  // Physically a rendezvous with mass to spare: neither the start mass nor a dry tank.
  CHECK(out->final_mass_kg > 500.0);
  CHECK(out->final_mass_kg < 1000.0);
  // Its payload starts the next hop.
  mbh::Candidate next{r.x, r.payload};
  CHECK(se::payload_of(next) == out);
}

TEST_CASE("search hop: an unconverged hop is infeasible and has no record", "[search][hop]") {
  Fixture f;
  f.hop.solver.max_iterations = 3;
  const mbh::LocalResult r = f.hop(f.start);
  CHECK(r.iterations == 3);
  CHECK_FALSE(r.feasible);
  REQUIRE(se::payload_of(r) != nullptr);
  CHECK_FALSE(se::payload_of(r)->feasible);
  CHECK(se::payload_of(r)->solution_json.empty());
}

TEST_CASE("search hop: a stop abandons the solve, before it and at an iteration", "[search][hop]") {
  Fixture f;
  f.hop.stop = [] { return true; };
  mbh::LocalResult r = f.hop(f.start);
  CHECK(r.iterations == -1);
  CHECK(r.payload == nullptr);
  CHECK_FALSE(r.feasible);
  int polls = 0;
  f.hop.stop = [&polls] { return ++polls > 5; };  // the 5th DDP iteration's poll stops it
  r = f.hop(f.start);
  CHECK(r.iterations == -1);
  CHECK(r.payload == nullptr);
  CHECK(polls == 6);
}
