// Many-revolution targets other than GEO (eq. 6.5c, Case E) and the first iterate's
// out-of-plane steering law (sec. 6.1, kinds/manyrev/guess.hpp).
#include <catch2/catch.hpp>

#include "test_files.hpp"

#include <spiral/kinds/manyrev/guess.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>

#include <cmath>

using namespace spiral;
using namespace spiral::problems;

using spiral_test::check_refused;
using spiral_test::config_path;
using spiral_test::read_text;
using spiral_test::replace;

namespace {
const auto parse = [](const std::string& text, const std::string& source) { return parse_manyrev_config(text, source); };
}  // namespace

TEST_CASE("Case E's target: classical elements become Table 6.2's MEE, and psi is eq. 6.5c", "[manyrev][target]") {
  const auto cfg = load_manyrev_config(config_path("case_e_mee60.toml"));
  REQUIRE(cfg.spec.target_mee.has_value());
  const auto& t = *cfg.spec.target_mee;
  // Table 6.2: p 13515 km, f 0, g 0.7, h -1.6003, k 0 (its h is rounded to 5 digits).
  CHECK(t[0] == Approx(13515.0).margin(1e-9));
  CHECK(t[1] == Approx(0.0).margin(1e-12));
  CHECK(t[2] == Approx(0.7).margin(1e-12));
  CHECK(t[3] == Approx(-1.6003).margin(5e-5));
  CHECK(t[4] == Approx(0.0).margin(1e-12));
  // The same target written in MEE gives the same constraints.
  const std::string text = read_text(config_path("case_e_mee60.toml"));
  const std::string classical = "a_km = 26500.0\ne = 0.7\ni_deg = 116.0\nargp_deg = 270.0\nraan_deg = 180.0";
  const std::string mee = "p_km = 13515.0\nf = 0.0\ng = 0.7\nh = " + std::to_string(t[3]) + "\nk = 0.0";
  const auto cfg2 = parse_manyrev_config(replace(text, classical, mee), "mee.toml");
  const ManyRevProblem p(cfg.spec), p2(cfg2.spec);
  ManyRevProblem::State x = p.initial();
  x[1] = p.units().length_nd(13000.0);
  x[3] = 0.65;
  x[4] = -1.5;
  const auto psi = p.terminal_constraints(x), psi2 = p2.terminal_constraints(x);
  CHECK((psi - psi2).norm() < 1e-6);
  CHECK(psi[0] == Approx(p.units().length_nd(13000.0 - 13515.0)).margin(1e-12));
  CHECK(psi[2] == Approx(-0.05).margin(1e-12));
  CHECK(psi[3] == Approx(-1.5 - t[3]).margin(1e-12));
  // Refused: two target forms at once, none, a hyperbolic target, a Cartesian state.
  for (const auto& [bad, mention] : std::vector<std::pair<std::string, std::string>>{
           {replace(text, classical, classical + "\nradius_km = 42164.0"), "target.radius_km"},
           {replace(text, classical, "raan_deg = 180.0"), "target.radius_km"},
           {replace(text, "e = 0.7\ni_deg", "e = 1.2\ni_deg"), "target.e"},
           {replace(text, "state = \"mee\"", "state = \"cartesian\""), "needs transfer.state = \"mee\""},
           {replace(text, "pitch_law = \"decrease_inclination\"", "pitch_law = \"wobble\""), "initial_guess.pitch_law"},
           {replace(text, "pitch_law = \"decrease_inclination\"", "pitch_law = \"decrease_inclination\"\npitch_deg = 5.0"),
            "initial_guess.pitch_deg"}})
    check_refused(parse, bad, mention);
}

TEST_CASE("Out-of-plane steering law: beta switches at the nodes and turns the inclination the way it says",
          "[manyrev][guess]") {
  // The argument of latitude of hand-made states: 28.5 deg, node on the x axis.
  const double i = 28.5 * M_PI / 180;
  for (double u : {-2.5, -1.0, 0.3, 1.2, 2.9}) {
    const Eigen::Vector3d r(std::cos(u), std::sin(u) * std::cos(i), std::sin(u) * std::sin(i));
    const Eigen::Vector3d v(-std::sin(u), std::cos(u) * std::cos(i), std::cos(u) * std::sin(i));
    CHECK(argument_of_latitude(r, v) == Approx(u).margin(1e-12));
  }
  // A 28.5 deg orbit thrusting at full throttle for two revolutions with each law.
  auto cfg = load_manyrev_config(config_path("case_e_mee60.toml"));
  cfg.spec.revolutions = 2;
  cfg.spec.target_mee.reset();
  cfg.spec.initial_mee = {11624.9863, 0.3, 0.0, std::tan(i / 2), 0.0, 0.0};
  cfg.spec.path = PathConstraints{};
  const ManyRevProblem p(cfg.spec);
  InitialGuessConfig ig;
  ig.throttle = 1.0;
  const auto incl = [&](PitchLaw law) {
    const ddp::PhaseTrajectory g = manyrev_first_iterate(p, ig, law);
    ddp::VectorXd x = p.initial(), xn(8);
    int switches = 0;
    for (int k = 0; k < p.stages(); ++k) {
      if (k > 0 && g.u(2, k) != g.u(2, k - 1)) ++switches;
      CHECK(std::abs(g.u(2, k)) == Approx(0.5 * M_PI));
      p.transition(0, k, x, g.u.col(k), g.w, xn);
      x = xn;
    }
    CHECK(switches >= 3);  // twice per revolution, at the nodes
    CHECK(switches <= 4);
    return 2.0 * std::atan(std::hypot(x[4], x[5]));
  };
  const double down = incl(PitchLaw::decrease_inclination), up = incl(PitchLaw::increase_inclination);
  CHECK(down < i - 1e-3);
  CHECK(up > i + 1e-3);
  // The constant law is the old constant guess.
  ig.pitch_deg = 7.0;
  const ddp::PhaseTrajectory c = manyrev_first_iterate(p, ig, PitchLaw::constant);
  CHECK((c.u.row(2).array() == 7.0 * M_PI / 180.0).all());
  CHECK((c.u.row(0).array() == 1.0).all());
}

TEST_CASE("Minimum time and a target time at a fixed number of revolutions trade fuel against time of flight",
          "[manyrev][objective]") {
  const std::string base = read_text(spiral_test::data("manyrev_short_mee.toml"));
  const auto solve = [](const ManyRevConfig& cfg, const ddp::PhaseTrajectory* from, ddp::Summary& sum) {
    ManyRevProblem p(cfg.spec);
    ddp::PhaseTrajectory g;
    if (from) {
      g = *from;
      g.lambda.conservativeResize(p.num_constraints());
      if (g.lambda.size() > ManyRevProblem::nc) g.lambda.tail(g.lambda.size() - ManyRevProblem::nc).setZero();
    } else {
      g.u = Eigen::MatrixXd::Zero(3, p.stages());
      g.w.resize(0);
      g.lambda.setZero(p.num_constraints());
    }
    ddp::Trajectory t{g};
    sum = solve_manyrev(p, {}, cfg.solver, t);
    return std::make_pair(manyrev_solution_to_json(p, t[0], sum, cfg.text), t[0]);
  };
  ddp::Summary s0, s1, s2;
  const auto fuel = solve(parse_manyrev_config(base, "fuel.toml"), nullptr, s0);
  REQUIRE(s0.converged());
  const double tof_fuel = fuel.first["tof_days"].get<double>(), m_fuel = fuel.first["final_mass_kg"].get<double>();
  // Minimum time from the fuel-optimal solution: shorter, and it burns more.
  const std::string timed = replace(base, "revolutions = 5.5", "revolutions = 5.5\nobjective = \"time\"");
  const auto fast = solve(parse_manyrev_config(timed, "time.toml"), &fuel.second, s1);
  INFO(s1.brief_report());
  REQUIRE(s1.converged());
  const double tof_min = fast.first["tof_days"].get<double>(), m_min = fast.first["final_mass_kg"].get<double>();
  CHECK(tof_min < tof_fuel - 0.05);
  CHECK(m_min < m_fuel);
  CHECK(fast.first["problem"]["objective"] == "time");
  CHECK(verify_manyrev_solution(fast.first, "time", 1e-11).psi_norm <= 1e-7);
  // A time of flight halfway: met, and a mass between the two.
  const double target = 0.5 * (tof_min + tof_fuel);
  const std::string mid =
      replace(base, "revolutions = 5.5", "revolutions = 5.5\ntarget_time_days = " + std::to_string(target));
  const auto cfg_mid = parse_manyrev_config(mid, "mid.toml");
  REQUIRE(ManyRevProblem(cfg_mid.spec).num_constraints() == 6);
  // Five penalties (one per orbit constraint) get a sixth, their largest, for the time.
  const auto five = parse_manyrev_config(replace(mid, "penalty = 10.0", "penalty = [1.0, 2.0, 30.0, 4.0, 5.0]"), "five.toml");
  CHECK(five.solver.penalty == std::vector<double>{1.0, 2.0, 30.0, 4.0, 5.0, 30.0});
  const auto half = solve(cfg_mid, &fuel.second, s2);
  INFO(s2.brief_report());
  REQUIRE(s2.converged());
  const double tof_mid = half.first["tof_days"].get<double>(), m_mid = half.first["final_mass_kg"].get<double>();
  CHECK(tof_mid == Approx(std::stod(std::to_string(target))).margin(1e-6));
  CHECK(std::abs(half.first["target_time_error_days"].get<double>()) < 1e-6);
  CHECK(m_mid < m_fuel + 1e-6);
  CHECK(m_mid > m_min - 1e-6);
  CHECK(verify_manyrev_solution(half.first, "mid", 1e-11).psi_norm <= 1e-7);
  // The spec survives the file; refusals name the key.
  const ManyRevSpec back = manyrev_spec_from_json(half.first, "mid");
  REQUIRE(back.target_time_days.has_value());
  CHECK(*back.target_time_days == Approx(target).epsilon(1e-6));
  for (const auto& [bad, mention] : std::vector<std::pair<std::string, std::string>>{
           {replace(base, "revolutions = 5.5", "revolutions = 5.5\nobjective = \"energy\""), "transfer.objective"},
           {replace(base, "revolutions = 5.5", "revolutions = 5.5\ntarget_time_days = -3.0"), "transfer.target_time_days"},
           {replace(base, "revolutions = 5.5", "revolutions = 5.5\nobjective = \"time\"\ntarget_time_days = 4.0"),
            "transfer.target_time_days"}})
    check_refused(parse, bad, mention);
}
