// Many-revolution Sundman-transformed problems (thesis ch. 4) through the
// ddp::Problem interface: derivatives, configs, solution files, a short
// transfer that converges, and its independent re-verification in time.
#include <catch2/catch.hpp>

#include "problem_fd.hpp"
#include "spiral_cli.hpp"
#include "test_files.hpp"

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/crtbp/crtbp.hpp>
#include <spiral/kinds/crtbp/multi_phase.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/kinds/rendezvous/search_config.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <unistd.h>

using namespace spiral;
namespace fs = std::filesystem;

using spiral_test::config_path;
using spiral_test::data;
using spiral_test::read_text;
using spiral_test::replace;

namespace {

// Central-difference check of the STM and STT through ddp::Problem. Steps
// scale with the state; truncation O(h^2) and rounding O(eps |f| / h) ~ 1e-10
// relative to a column, so 1e-6 (STM) and 1e-5 (STT, a difference of
// differences) leave a wide margin yet catch any wrong term.
void check_transition_derivatives(const problems::ManyRevProblem& p, const ddp::VectorXd& x, const ddp::VectorXd& u,
                                  int k) {
  spiral_test::TransitionFdTolerances tol;
  tol.value = 1e-13;
  tol.stm = 1e-6;
  tol.stt = 1e-5;
  tol.relative_step = true;
  spiral_test::check_transition_fd(p, 0, k, x, u, ddp::VectorXd(0), tol);
}
}  // namespace

TEST_CASE("Many-revolution problems: transition STM/STT against finite differences of the transition",
          "[manyrev][derivatives]") {
  for (const char* file : {"manyrev_short_mee.toml", "manyrev_short_ijk.toml"}) {
    auto cfg = problems::load_manyrev_config(data(file));
    // Every perturbation on, so that each enters the checked derivatives.
    cfg.spec.j2 = cfg.spec.j3 = cfg.spec.j4 = cfg.spec.moon = true;
    for (auto an : {problems::geo::Anomaly::true_anomaly, problems::geo::Anomaly::eccentric,
                    problems::geo::Anomaly::mean}) {
      cfg.spec.anomaly = an;
      const problems::ManyRevProblem p(cfg.spec);
      INFO(file << " anomaly " << problems::to_string(an));
      ddp::VectorXd x = p.initial();
      x[0] = 0.37;   // some time into the transfer (the Moon moves)
      x[7] *= 0.93;  // some propellant used
      ddp::VectorXd u(3);
      u << 0.7, 0.4, -0.3;
      check_transition_derivatives(p, x, u, 5);
    }
  }
}

TEST_CASE("Many-revolution problems: GEO constraints' Jacobian and Hessians against finite differences",
          "[manyrev][derivatives]") {
  for (const char* file : {"manyrev_short_mee.toml", "manyrev_short_ijk.toml"}) {
    const auto cfg = problems::load_manyrev_config(data(file));
    const problems::ManyRevProblem p(cfg.spec);
    ddp::VectorXd y = p.initial();
    ddp::VectorExpansion e;
    p.phase_constraints(0, y, e, true);
    for (int a = 0; a < 8; ++a) {
      const double h = 1e-6;
      ddp::VectorXd yp = y, ym = y;
      yp[a] += h;
      ym[a] -= h;
      ddp::VectorExpansion ep, em;
      p.phase_constraints(0, yp, ep, true);
      p.phase_constraints(0, ym, em, true);
      const Eigen::VectorXd col = (ep.value - em.value) / (2 * h);
      INFO(file << " column " << a);
      CHECK((col - e.jac.col(a)).norm() <= 1e-8);
      for (int c = 0; c < 5; ++c) {
        const Eigen::VectorXd hd = (ep.jac.row(c) - em.jac.row(c)).transpose() / (2 * h);
        CHECK((hd - e.hess[static_cast<std::size_t>(c)].col(a)).norm() <= 1e-7);
      }
    }
  }
}

TEST_CASE("Many-revolution problems: energy-to-fuel stage cost against finite differences and the Sundman factor",
          "[manyrev][derivatives]") {
  for (const char* file : {"manyrev_short_mee.toml", "manyrev_short_ijk.toml"}) {
    auto cfg = problems::load_manyrev_config(data(file));
    cfg.spec.j2 = cfg.spec.moon = true;
    for (auto an : {problems::geo::Anomaly::true_anomaly, problems::geo::Anomaly::eccentric,
                    problems::geo::Anomaly::mean}) {
      cfg.spec.anomaly = an;
      problems::ManyRevProblem p(cfg.spec);
      INFO(file << " anomaly " << problems::to_string(an));
      CHECK_FALSE(p.has_stage_cost(0));  // epsilon = 0: the fuel-optimal problem, no stage cost
      p.set_energy_homotopy(0.6);
      REQUIRE(p.has_stage_cost(0));
      ddp::VectorXd x = p.initial();
      x[0] = 0.37;
      x[7] *= 0.93;
      ddp::VectorXd u(3);
      u << 0.3, 0.4, -0.3;
      const ddp::VectorXd w(0);
      ddp::ScalarExpansion L, Lv;
      p.stage_cost(0, 5, x, u, w, L, true);
      p.stage_cost(0, 5, x, u, w, Lv, false);
      CHECK(std::abs(L.value - Lv.value) <= 1e-15 * std::abs(L.value));
      // Independent value: -epsilon (T_max/c) T (1 - T) (dt/dtau) dtau, with
      // dt/dtau from the transition itself: (t_{k+1} - t_k)/dtau over a tiny
      // stage is eta to O(dtau). Here a full stage: eta varies over it, so
      // compare with the stage's duration only to 20 %, a check of units and
      // sign (the O(h^2) finite differences below check the derivatives).
      ddp::VectorXd xn(8);
      p.transition(0, 5, x, u, w, xn);
      const double approx = -0.6 * (p.thrust() / p.exhaust_velocity()) * 0.3 * 0.7 * (xn[0] - x[0]);
      CHECK(L.value < 0.0);
      CHECK(std::abs(L.value - approx) <= 0.2 * std::abs(approx));
      for (int a = 0; a < 11; ++a) {
        const double h = 1e-6 * (a < 8 ? std::max(1.0, std::abs(x[a])) : 1.0);
        ddp::VectorXd xp = x, xm = x, up = u, um = u;
        if (a < 8) { xp[a] += h; xm[a] -= h; } else { up[a - 8] += h; um[a - 8] -= h; }
        ddp::ScalarExpansion Lp, Lm;
        p.stage_cost(0, 5, xp, up, w, Lp, true);
        p.stage_cost(0, 5, xm, um, w, Lm, true);
        const double g = (Lp.value - Lm.value) / (2 * h);
        const Eigen::VectorXd hc = (Lp.grad - Lm.grad) / (2 * h);
        INFO("variable " << a);
        // O(h^2) truncation and O(eps/h) rounding, both far below 1e-7 here.
        CHECK(std::abs(g - L.grad[a]) <= 1e-7 * std::max(1.0, std::abs(g)));
        CHECK((hc - L.hess.col(a)).norm() <= 1e-6 * std::max(1.0, hc.norm()));
      }
    }
  }
}

TEST_CASE("Many-revolution problems: both representations start on the same orbit (eq. 4.25)", "[manyrev]") {
  // The thesis' GTO (eq. 4.25a-b): the MEE config's Cartesian state must be
  // eq. 4.25a to the printed digits.
  const auto cfg = problems::load_manyrev_config(config_path("gto_geo_mee24_two_body.toml"));
  const auto& rv = cfg.spec.initial_rv;
  CHECK(rv[0] == Approx(6678.1363).margin(1e-4));
  CHECK(std::abs(rv[1]) < 1e-6);
  CHECK(std::abs(rv[2]) < 1e-6);
  CHECK(std::abs(rv[3]) < 1e-9);
  CHECK(rv[4] == Approx(8.92130624).margin(1e-8));
  CHECK(rv[5] == Approx(4.84387407).margin(1e-8));
  auto spec = cfg.spec;
  spec.state = problems::StateRep::cartesian;
  const problems::ManyRevProblem pc(spec);
  const problems::ManyRevProblem pm(cfg.spec);
  Eigen::Vector3d rc, vc, rm, vm;
  pc.cartesian(pc.initial(), rc, vc);
  pm.cartesian(pm.initial(), rm, vm);
  CHECK((rc - rm).norm() < 1e-12);
  CHECK((vc - vm).norm() < 1e-12);
  // Units of eq. 4.27: FU = T_max is 1, MU = FU TU^2 / DU.
  CHECK(pm.thrust() == Approx(1.0).epsilon(1e-14));
  CHECK(pm.units().tu_s == Approx(10.0 * std::sqrt(std::pow(42164.0, 3) / 398600.44)).epsilon(1e-14));
  CHECK(pm.stages() == 10812);
}

TEST_CASE("A many-revolution config without a penalty starts Sigma at m_0 in its mass unit", "[manyrev][config]") {
  // config.cpp: Sigma = max(1, m_0 / MU), MU = T_max TU^2 / DU (eq. 4.27), unless
  // [solver] sets it. Computed here from the definitions, not from Units.
  const auto sigma_of = [](const std::string& text) {
    return problems::parse_manyrev_config(text, "t.toml").solver.penalty;
  };
  const auto mass_unit_kg = [](double thrust_n, double du_km, double mu, double factor) {
    const double tu = factor * std::sqrt(du_km * du_km * du_km / mu);
    return thrust_n * 1e-3 * tu * tu / du_km;
  };
  // GTO-GEO of Table 4.11 without its [solver] and [continuation] tables: 17.94.
  std::string gto = read_text(config_path("gto_geo_mee24_two_body.toml"));
  gto = gto.substr(0, gto.find("[initial_guess]"));
  const double m0 = 2000.0 / mass_unit_kg(0.25, 42164.0, 398600.44, 10.0);
  CHECK(m0 == Approx(17.94).margin(0.01));
  REQUIRE(sigma_of(gto).size() == 1);
  CHECK(sigma_of(gto)[0] == Approx(m0).epsilon(1e-12));
  // Twice the thrust halves it; [solver] penalty is kept as written.
  CHECK(sigma_of(replace(gto, "thrust_n = 0.25", "thrust_n = 0.5"))[0] == Approx(m0 / 2).epsilon(1e-12));
  CHECK(sigma_of(gto + "\n[solver]\npenalty = 3.0\n") == std::vector<double>{3.0});
  // Never below the library's Sigma = 1: the 3 N test transfer (m_0 = 1.50 MU) with its
  // penalty removed, and with 6 N (0.75 MU).
  const std::string base = replace(read_text(data("manyrev_short_mee.toml")), "penalty = 10.0\n", "");
  CHECK(sigma_of(base)[0] == Approx(2000.0 / mass_unit_kg(3.0, 42164.0, 398600.4418, 10.0)).epsilon(1e-3));
  CHECK(sigma_of(replace(base, "thrust_n = 3.0", "thrust_n = 6.0")) == std::vector<double>{1.0});
}

TEST_CASE("Many-revolution configs: bad input names the key and the value", "[manyrev][config]") {
  const std::string base = read_text(data("manyrev_short_mee.toml"));
  struct Case {
    std::string from, to, must_mention;
  };
  const std::vector<Case> cases = {
      {"mass_kg = 2000.0", "mass_kg = -5.0", "spacecraft.mass_kg = -5.0"},
      {"thrust_n = 3.0", "thrust_n = 0.0", "spacecraft.thrust_n = 0.0"},
      {"revolutions = 5.5", "revolutions = 5.51", "transfer.revolutions"},
      {"anomaly = \"eccentric\"", "anomaly = \"hyperbolic\"", "transfer.anomaly"},
      {"state = \"mee\"", "state = \"keplerian\"", "transfer.state"},
      {"stages_per_revolution = 24", "stages_per_revolution = \"24\"", "transfer.stages_per_revolution"},
      {"stages_per_revolution = 24", "stages_per_revolutions = 24", "stages_per_revolutions"},
      {"epoch = \"2000-01-01T12:00:00\"", "epoch = \"2000-13-01\"", "transfer.epoch"},
      {"p_km = 38000.0", "p_km = -1.0", "initial_orbit.p_km = -1.0"},
      {"f = 0.05", "f = 1.5", "initial_orbit.f"},
      {"radius_km = 42164.169972", "radius = 42164.169972", "target.radius"},
      {"j2 = true", "j2 = 1", "perturbations.j2"},
      {"penalty = 10.0", "penalty = [1.0, 2.0]", "solver.penalty"},
      {"stages_per_revolution = 24", "stages_per_revolution = 24\nmax_steps_per_stage = 0",
       "transfer.max_steps_per_stage = 0"},
      {"stages_per_revolution = 24", "stages_per_revolution = 24\nsteps_per_stage = 4\nmax_steps_per_stage = 2",
       "transfer.max_steps_per_stage = 2: must be at least transfer.steps_per_stage (4)"},
  };
  for (const auto& c : cases) {
    INFO(c.to);
    const std::string text = replace(base, c.from, c.to);
    try {
      (void)problems::parse_manyrev_config(text, "test.toml");
      FAIL("accepted a bad config");
    } catch (const problems::ConfigError& e) {
      CHECK_THAT(std::string(e.what()), Catch::Contains(c.must_mention));
    }
  }
  // The continuation schedule: decreasing epsilons in [0, 1] ending at 0.
  for (const auto& [sched, mention] : std::vector<std::pair<std::string, std::string>>{
           {"energy_to_fuel = [1.0, 0.3]", "must end at 0"},
           {"energy_to_fuel = [1.5, 0.0]", "epsilon 1.5"},
           {"energy_to_fuel = [0.3, 1.0, 0.0]", "must decrease"},
           {"energy_to_fuel = []", "at least one"},
           {"energy_to_fuel = \"yes\"", "continuation.energy_to_fuel"},
           {"energy_to_fuel = [1.0, 0.0]\nsteps = 3", "continuation.steps"}}) {
    INFO(sched);
    try {
      (void)problems::parse_manyrev_config(base + "\n[continuation]\n" + sched + "\n", "test.toml");
      FAIL("accepted a bad continuation");
    } catch (const problems::ConfigError& e) {
      CHECK_THAT(std::string(e.what()), Catch::Contains(mention));
    }
  }
  CHECK(problems::parse_manyrev_config(base + "\n[continuation]\nenergy_to_fuel = [1.0, 0.1, 0.0]\n", "t.toml")
            .energy_to_fuel == std::vector<double>{1.0, 0.1, 0.0});
  // A config with no initial orbit at all.
  const auto pos = base.find("[initial_orbit]");
  std::string cut = base.substr(0, pos) + base.substr(base.find("[target]"));
  CHECK_THROWS_AS(problems::parse_manyrev_config(cut, "test.toml"), problems::ConfigError);
}

TEST_CASE("Short many-revolution transfers (MEE with J2 and Moon, Cartesian) converge and verify in time",
          "[manyrev][regression]") {
 for (const char* file : {"manyrev_short_mee.toml", "manyrev_short_ijk.toml"}) {
  INFO(file);
  const auto cfg = problems::load_manyrev_config(data(file));
  const problems::ManyRevProblem p(cfg.spec);
  std::vector<ddp::VectorXd> u{ddp::VectorXd::Zero(3)}, w{ddp::VectorXd::Zero(0)};
  ddp::Trajectory t = ddp::make_trajectory(p, u, w);
  ddp::Solver s(p, cfg.solver);
  const ddp::Summary sum = s.solve(t);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  CHECK(sum.constraint_norm <= 1e-8);
  const auto j = problems::manyrev_solution_to_json(p, t[0], sum, cfg.text);
  const double mf = j["final_mass_kg"].get<double>();
  // A fuel-optimal transfer coasts part of the time: it must use less
  // propellant than thrusting throughout its time of flight, and some (the
  // orbit change needs roughly 0.2 km/s, about 20 kg at Isp 1950 s).
  const double tof_s = j["tof_days"].get<double>() * 86400.0;
  const double continuous = 3.0 / (1950.0 * 9.80665) * tof_s;
  CHECK(cfg.spec.mass_kg - mf > 5.0);
  CHECK(cfg.spec.mass_kg - mf < continuous);
  // Independent checks: the control schedule integrated in Cartesian
  // coordinates with the adaptive RK8(7) at rtol 1e-11, in the anomaly (the
  // thesis' check) and in time. MEE24 truncation error over a few
  // revolutions is ~1e-10 (thesis Table 4.10 scale); the Cartesian 50 stages
  // per revolution in true anomaly are about as accurate.
  for (const auto dom : {problems::VerifyDomain::anomaly, problems::VerifyDomain::time}) {
    INFO("domain " << problems::to_string(dom));
    const auto r = problems::verify_manyrev_solution(j, "in-memory", 1e-11, dom);
    CHECK(r.psi_norm <= 1e-7);
    CHECK(r.final_mass_kg == Approx(mf).margin(1e-6));
    CHECK(r.position_diff_km < 1e-2);
    CHECK(r.tof_days == Approx(j["tof_days"].get<double>()).margin(1e-6));
  }
  // ... and they catch a schedule that does not produce the claimed states:
  // one stage's throttle flipped (0.1 revolution of thrust or coast, about
  // 1e-3 in psi) without re-propagating the solution file.
  {
    auto bad = j;
    auto& th = bad["trajectory"]["throttle"];
    th[10] = 1.0 - th[10].get<double>();
    for (const auto dom : {problems::VerifyDomain::anomaly, problems::VerifyDomain::time})
      CHECK(problems::verify_manyrev_solution(bad, "in-memory", 1e-11, dom).psi_norm > 1e-5);
  }

  // The solution file round trip: the spec, and the guess from it (resampled
  // to twice the stages per revolution).
  const problems::ManyRevSpec back = problems::manyrev_spec_from_json(j, "in-memory");
  const problems::ManyRevProblem p2(back);
  CHECK((p2.initial() - p.initial()).norm() == 0.0);
  CHECK(p2.stages() == p.stages());
  auto spec2 = back;
  spec2.stages_per_revolution = 2 * back.stages_per_revolution;
  const problems::ManyRevProblem p3(spec2);
  const ddp::PhaseTrajectory g = problems::manyrev_guess_from_json(j, "in-memory", p3);
  REQUIRE(g.u.cols() == 2 * p.stages());
  for (int k = 0; k < p.stages(); ++k) {
    CHECK(g.u(0, 2 * k) == t[0].u(0, k));
    CHECK(g.u(0, 2 * k + 1) == t[0].u(0, k));
  }
  for (int i = 0; i < 5; ++i) CHECK(g.lambda[i] == t[0].lambda[i]);
 }
}

TEST_CASE("Energy-to-fuel continuation on the short MEE transfer converges to a verified fuel-optimal transfer",
          "[manyrev][regression]") {
  const auto cfg = problems::load_manyrev_config(data("manyrev_short_mee.toml"));
  problems::ManyRevProblem p(cfg.spec);
  std::vector<ddp::VectorXd> u{ddp::VectorXd::Zero(3)}, w{ddp::VectorXd::Zero(0)};
  // The direct fuel-optimal solve, for comparison.
  ddp::Trajectory direct = ddp::make_trajectory(p, u, w);
  const ddp::Summary sd = problems::solve_manyrev(p, {}, cfg.solver, direct);
  REQUIRE(sd.converged());
  // Storage is what the solver allocates, with and without the stage cost.
  CHECK(ddp::Solver::storage_bytes(p) == ddp::Solver(p, cfg.solver).storage_bytes());
  p.set_energy_homotopy(0.5);
  CHECK(ddp::Solver::storage_bytes(p) == ddp::Solver(p, cfg.solver).storage_bytes());

  ddp::Trajectory t = ddp::make_trajectory(p, u, w);
  std::ostringstream log;
  const ddp::Summary sum = problems::solve_manyrev(p, {1.0, 0.3, 0.0}, cfg.solver, t, nullptr, &log);
  INFO(log.str());
  REQUIRE(sum.converged());
  CHECK(p.energy_homotopy() == 0.0);  // left at the fuel-optimal problem
  CHECK_THAT(log.str(), Catch::Contains("continuation 3/3: epsilon = 0 (fuel-optimal)"));
  CHECK(sum.constraint_norm <= 1e-8);
  const auto j = problems::manyrev_solution_to_json(p, t[0], sum, cfg.text);
  const double mf = j["final_mass_kg"].get<double>();
  // The reported objective is the fuel-optimal one, -m_f, with no stage cost left in it.
  CHECK(sum.objective == Approx(-p.units().mass_nd(mf)).epsilon(1e-12));
  // The epsilon = 1 solve is the energy-optimal transfer, a different problem;
  // the continuation must still end at a fuel optimum at least as good as the
  // direct solve's, up to 0.5 kg (two local optima of a 5.5-revolution
  // transfer; measured: 1978.11 kg after the continuation, 1978.04 kg direct).
  const auto jd = problems::manyrev_solution_to_json(p, direct[0], sd, cfg.text);
  CHECK(mf >= jd["final_mass_kg"].get<double>() - 0.5);
  for (const auto dom : {problems::VerifyDomain::anomaly, problems::VerifyDomain::time})
    CHECK(problems::verify_manyrev_solution(j, "in-memory", 1e-11, dom).psi_norm <= 1e-7);
}

TEST_CASE("spiral solve and verify on many-revolution configs: bad input exits 2 and writes nothing", "[manyrev][cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_manyrev_cli_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string base = read_text(data("manyrev_short_mee.toml"));
  {
    std::ofstream(dir / "bad.toml") << replace(base, "isp_s = 1950.0", "isp_s = 0.0");
    const auto r = spiral_test::run_spiral("solve bad.toml -o out.json --quiet", dir);
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("spacecraft.isp_s = 0.0"));
    CHECK(!fs::exists(dir / "out.json"));
  }
  {
    std::ofstream(dir / "good.toml") << base;
    const auto r = spiral_test::run_spiral("solve good.toml --stages 7 -o out.json --quiet", dir);
    CHECK(r.code == 2);  // 5.5 revolutions x 7 stages is not whole
    CHECK_THAT(r.err, Catch::Contains("--stages"));
    CHECK(!fs::exists(dir / "out.json"));
  }
  {
    std::ofstream(dir / "broken.json") << "{\"format\": \"spiral-manyrev-solution\", \"problem\": {}}";
    const auto r = spiral_test::run_spiral("verify broken.json", dir);
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("broken.json"));
  }
  {
    // A solution starting at the Earth's centre cannot be re-integrated: NOT FEASIBLE
    // (exit 1, as for rendezvous), naming the file and the stage, not an internal error
    // (found by fuzzing; the Moon's position at the resulting NaN time was also
    // undefined behaviour).
    auto j = nlohmann::json::parse(
        read_text(std::string(SPIRAL_SOURCE_DIR) + "/tests/fuzz/corpus/solution/manyrev_short_mee_4_per_rev.json"));
    j["problem"]["initial_rv"] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    std::ofstream(dir / "centre.json") << j.dump();
    CHECK_THROWS_AS(problems::verify_manyrev_solution(j, "centre.json"), problems::ReintegrationFailure);
    const auto r = spiral_test::run_spiral("verify centre.json", dir);
    CHECK(r.code == 1);
    CHECK_THAT(r.out, Catch::Contains("centre.json: the re-integration in anomaly failed in stage 0"));
    CHECK_THAT(r.out, Catch::Contains("NOT FEASIBLE"));
  }
  fs::remove_all(dir);
}

TEST_CASE("spiral solve re-solves a many-revolution solution that does not re-integrate with twice the RK8 steps",
          "[manyrev][cli]") {
  // The short MEE transfer in mean anomaly from an eccentric orbit (f = 0.3) on 4 stages
  // per revolution: one RK8 step per 90 degrees of mean anomaly converges (23 iterations)
  // but re-integrates at ||psi|| 1.2e-5 (measured), far above spiral verify's 1e-7; with
  // two steps per stage it re-integrates at 1.5e-8 after 3 more iterations.
  const fs::path dir = fs::temp_directory_path() / ("spiral_manyrev_refine_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::string cfg = read_text(data("manyrev_short_mee.toml"));
  cfg = replace(cfg, "stages_per_revolution = 24", "stages_per_revolution = 4");
  cfg = replace(cfg, "anomaly = \"eccentric\"", "anomaly = \"mean\"");
  cfg = replace(cfg, "f = 0.05", "f = 0.3");
  SECTION("by default: solved again with two steps per stage, and verified") {
    std::ofstream(dir / "coarse.toml") << cfg;
    const auto r = spiral_test::run_spiral("solve coarse.toml -o coarse.json --quiet", dir);
    INFO(r.out << r.err);
    REQUIRE(r.code == 0);
    CHECK_THAT(r.out, Catch::Contains("with 1 RK8 steps per stage: solving again from this solution with 2"));
    CHECK_THAT(r.out, Catch::Contains("feasible"));
    CHECK(r.err.find("does not re-integrate") == std::string::npos);
    const auto j = nlohmann::json::parse(read_text((dir / "coarse.json").string()));
    CHECK(j["problem"]["steps_per_stage"].get<int>() == 2);
    const auto v = spiral_test::run_spiral("verify coarse.json", dir);
    INFO(v.out);
    CHECK(v.code == 0);
  }
  SECTION("max_steps_per_stage = steps_per_stage: the solution as solved, and a warning") {
    std::ofstream(dir / "coarse.toml") << replace(cfg, "stages_per_revolution = 4",
                                                  "stages_per_revolution = 4\nmax_steps_per_stage = 1");
    const auto r = spiral_test::run_spiral("solve coarse.toml -o coarse.json --quiet", dir);
    INFO(r.out << r.err);
    CHECK(r.code == 0);
    CHECK(r.out.find("solving again") == std::string::npos);
    CHECK_THAT(r.err, Catch::Contains("does not re-integrate"));
    CHECK_THAT(r.err, Catch::Contains("transfer.max_steps_per_stage (now 1)"));
    const auto j = nlohmann::json::parse(read_text((dir / "coarse.json").string()));
    CHECK(j["problem"]["steps_per_stage"].get<int>() == 1);
    CHECK(spiral_test::run_spiral("verify coarse.json", dir).code == 1);
  }
  fs::remove_all(dir);
}

TEST_CASE("Every shipped config parses under its own schema", "[config]") {
  int n = 0;
  for (const auto& e : fs::directory_iterator(std::string(SPIRAL_SOURCE_DIR) + "/configs")) {
    if (e.path().extension() != ".toml") continue;
    const std::string path = e.path().string();
    INFO(path);
    const std::string kind = problems::config_kind(problems::load_config_document(path));
    if (kind == "manyrev") {
      const auto c = problems::load_manyrev_config(path);
      CHECK_NOTHROW(problems::ManyRevProblem(c.spec));
      CHECK(c.solver.validate().empty());
    } else if (kind == "search") {
      CHECK_NOTHROW(problems::load_search_config(path));
    } else if (kind == "crtbp") {
      const auto c = problems::parse_crtbp_config(problems::load_config_document(path));
      if (c.spec.phases.empty()) CHECK_NOTHROW(problems::CrtbpTransferProblem(c.spec));
      else CHECK_NOTHROW(problems::CrtbpMultiPhaseProblem(c.spec));
      CHECK(c.solver.validate().empty());
    } else {
      CHECK(kind == "rendezvous");
      CHECK_NOTHROW(problems::load_rendezvous_config(path));
    }
    ++n;
  }
  CHECK(n >= 16);  // the configs shipped today (tops_p0 ... tops_p4 included)
}

TEST_CASE("Resampling to another number of revolutions keeps each control's phase in the orbit",
          "[manyrev]") {
  const auto cfg = problems::load_manyrev_config(data("manyrev_short_mee.toml"));
  const int per_rev = cfg.spec.stages_per_revolution;
  // A source of 5 revolutions whose control i records its stage's phase (i mod per_rev)
  // and revolution (i / per_rev), on equal stages of 2 pi / per_rev.
  const int n0 = 5 * per_rev;
  Eigen::MatrixXd u(3, n0);
  std::vector<double> tau(static_cast<std::size_t>(n0) + 1);
  for (int i = 0; i <= n0; ++i) tau[static_cast<std::size_t>(i)] = 2.0 * M_PI * i / per_rev;
  for (int i = 0; i < n0; ++i) u.col(i) << 0.5, i % per_rev, i / per_rev;
  for (const double revs : {4.0, 5.0, 6.0, 9.0, 5.5}) {
    INFO(revs << " revolutions");
    auto spec = cfg.spec;
    spec.revolutions = revs;
    const problems::ManyRevProblem p(spec);
    const Eigen::MatrixXd g = problems::resample_manyrev_controls(tau, u, p);
    REQUIRE(g.cols() == p.stages());
    for (int k = 0; k < p.stages(); ++k) {
      INFO("stage " << k);
      // The same phase, in the revolution nearest the proportional one (k's revolution
      // scaled by 5 / revs): within half a revolution of it, or within one in the last
      // revolution, where the nearest one may lie past the source's end.
      CHECK(g(1, k) == k % per_rev);
      const double proportional = (k + 0.5) / per_rev * 5.0 / revs;
      const double at = g(2, k) + (k % per_rev + 0.5) / per_rev;
      CHECK(std::abs(at - proportional) <= (proportional < 4.0 ? 0.5 : 1.0) + 1e-12);
      CHECK(g(0, k) == 0.5);
    }
  }
  // The same span on another mesh: the proportional map (each new stage in the old one
  // holding its midpoint), here twice the stages per revolution.
  auto spec = cfg.spec;
  spec.revolutions = 5.0;
  spec.stages_per_revolution = 2 * per_rev;
  const problems::ManyRevProblem p(spec);
  const Eigen::MatrixXd g = problems::resample_manyrev_controls(tau, u, p);
  for (int k = 0; k < p.stages(); ++k) CHECK(g.col(k) == u.col(k / 2));
}
