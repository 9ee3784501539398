// The multi-revolution first iterate of a rendezvous (kinds/rendezvous/guess.hpp) on the
// geometry of pykep's TOPS problems, the swept-angle count it rests on, and the shipped
// TOPS configs against their MEE source (geo::mee_to_cartesian, eq. 2.22).
#include <catch2/catch.hpp>

#include "spiral_cli.hpp"

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/rendezvous/config.hpp>
#include <spiral/kinds/rendezvous/guess.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>
#include <spiral/dynamics/geocentric.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>

using namespace spiral;
namespace fs = std::filesystem;

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;

std::string config_path(const std::string& name) { return std::string(SPIRAL_SOURCE_DIR) + "/configs/" + name; }

problems::RendezvousConfig tops_config(int n) {
  return problems::load_rendezvous_config(config_path("tops_p" + std::to_string(n) + ".toml"));
}

// TOPS boundary states (pykep/trajopt/gym/tops/_tops_mee.json), MEE with p in metres.
problems::geo::Mee mee(double p, double f, double g, double h, double k, double L) {
  problems::geo::Mee m;
  m << p, f, g, h, k, L;
  return m;
}
const problems::geo::Mee kJiangStart = mee(149654984885.857604980468750, -0.003159967920532, 0.016705492433629,
                                           0.000007081860749, 0.000002593720250, 0.240005388978809);
problems::geo::Mee jiang_final(double L) {
  return mee(108204221662.185256958007812, -0.004499485159298, 0.005049416150669, 0.006838004167958,
             0.028831463943950, L);
}
constexpr double kJiangFinalL[4] = {14.611969791506613, 20.8951550986862, 27.178340405865786, 33.461525713045376};

// A config boundary against the converted MEE (metres and m/s, scaled by `length_m`
// and `speed_m_s` from the MEE's units): to the millimetre and the micrometre per second.
void check_boundary(const problems::BoundaryConfig& b, const problems::geo::Mee& m, double mu, double length_m,
                    double speed_m_s) {
  problems::geo::Vec3 r, v;
  problems::geo::mee_to_cartesian(m, mu, r, v);
  for (int i = 0; i < 3; ++i) {
    CHECK((*b.position_km)[i] == Approx(r[i] * length_m * 1e-3).margin(1e-6));
    CHECK((*b.velocity_kms)[i] == Approx(v[i] * speed_m_s * 1e-3).margin(1e-9));
  }
}

}  // namespace

TEST_CASE("swept_angle counts signed revolutions about an axis", "[rendezvous_guess]") {
  const Eigen::Vector3d z(0, 0, 1);
  Eigen::Matrix3Xd r(3, 41);
  for (int k = 0; k <= 40; ++k) {
    const double a = 2.5 * kTwoPi * k / 40.0;  // 2.5 revolutions in steps of 22.5 deg
    r.col(k) << 2.0 * std::cos(a), 2.0 * std::sin(a), 0.1 * k;
  }
  CHECK(problems::swept_angle(r, z) == Approx(2.5 * kTwoPi).epsilon(1e-12));
  CHECK(problems::swept_angle(r, -z) == Approx(-2.5 * kTwoPi).epsilon(1e-12));
  CHECK(problems::angle_about(r.col(0), r.col(4), z) == Approx(kTwoPi / 4).epsilon(1e-12));
  CHECK(problems::angle_about(r.col(4), r.col(0), z) == Approx(3 * kTwoPi / 4).epsilon(1e-12));
  CHECK(problems::angle_about(r.col(0), r.col(0), z) == 0.0);
}

TEST_CASE("The shipped TOPS configs hold pykep's boundary states", "[rendezvous_guess][config]") {
  const double mu_m3s2 = 1.32712440018e20;
  for (int n = 1; n <= 4; ++n) {
    INFO("tops_p" << n);
    const auto c = tops_config(n);
    check_boundary(c.departure, kJiangStart, mu_m3s2, 1.0, 1.0);
    check_boundary(c.arrival, jiang_final(kJiangFinalL[n - 1]), mu_m3s2, 1.0, 1.0);
    CHECK(c.spacecraft.mass_kg == 1500.0);
    CHECK(c.spacecraft.thrust_n == 0.33);
    CHECK(c.spacecraft.isp_s * problems::kG0_m_s2 == Approx(37265.27).epsilon(1e-14));
    CHECK(c.transfer.tof_days * problems::kDay_s == 86400000.0);
    CHECK(c.transfer.mu_sun_km3s2 * 1e9 == mu_m3s2);
    CHECK(c.initial_guess.revolutions == n + 1);  // P1 2 revolutions ... P4 5
    // ... which is the integer part of (L_f - L_s) / 2 pi.
    CHECK(static_cast<int>((kJiangFinalL[n - 1] - kJiangStart[5]) / kTwoPi) == n + 1);
  }
  // P0 (Dionysus), normalised: mu = 1, L = 1 AU, TIME s per time unit; m0 1000 kg here.
  const double L = 149597870700.0, TIME = 5022642.8909255192;
  const auto c = tops_config(0);
  const auto s0 = mee(0.999694306527203, -0.003766786954568218, 0.016286832739416737, -7.70204556573997e-6,
                      6.183157574784651e-7, 1.5955219194574601);
  const auto f0 = mee(1.5537192000000046, 0.15302906960883775, -0.5199481742007107, 0.01618310223871937,
                      0.11813952745106716, 33.76353813558095);
  check_boundary(c.departure, s0, 1.0, L, L / TIME);
  check_boundary(c.arrival, f0, 1.0, L, L / TIME);
  CHECK(c.transfer.mu_sun_km3s2 == Approx(L * L * L / (TIME * TIME) * 1e-9).epsilon(1e-14));
  CHECK(c.transfer.tof_days * problems::kDay_s == Approx(60.79091977865148 * TIME).epsilon(1e-14));
  CHECK(c.spacecraft.thrust_n / c.spacecraft.mass_kg == Approx(0.013490919161437792 * L / (TIME * TIME)).epsilon(1e-11));
  CHECK(c.spacecraft.isp_s * problems::kG0_m_s2 == Approx(0.9877459715411968 * L / TIME).epsilon(1e-12));
  CHECK(c.initial_guess.revolutions == 5);
  CHECK(static_cast<int>((f0[5] - s0[5]) / kTwoPi) == 5);
}

TEST_CASE("The revolution guess winds the requested revolutions on the TOPS geometry", "[rendezvous_guess]") {
  // P1's geometry (the four Jiang problems share it) with 2 ... 5 revolutions asked for,
  // at the config's stage count. The iterate's controls are re-propagated by the
  // solver's own forward pass, and the angle is measured on those states.
  const auto cfg = tops_config(1);
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  const Eigen::Vector3d axis = problems::departure_normal(p);
  const double theta_t = problems::angle_about(p.departure_nd().head<3>(), p.arrival_nd().head<3>(), axis);
  CHECK(theta_t / kTwoPi == Approx(0.2874).margin(0.01));  // the fraction of (L_f - L_s) / 2 pi
  for (int n = 2; n <= 5; ++n) {
    INFO(n << " revolutions");
    const problems::RevolutionGuess g = problems::revolution_guess(p, n);
    CHECK(g.matched);
    CHECK(g.target_angle_rad == Approx(kTwoPi * n + theta_t).epsilon(1e-14));
    ddp::Trajectory t{g.trajectory};
    ddp::forward_simulate(p, t);
    CHECK((t[0].x - g.trajectory.x).cwiseAbs().maxCoeff() < 1e-12);
    const double swept = problems::trajectory_revolutions(p, t[0].x) * kTwoPi;
    CHECK(std::abs(swept - (kTwoPi * n + theta_t)) < 1e-5);  // rad
    CHECK(std::floor(swept / kTwoPi) == n);
    // ... and ends at the target's orbital energy (semi-major axis), to 1e-6.
    const auto energy = [&](const Eigen::VectorXd& s) {
      return 0.5 * s.segment<3>(3).squaredNorm() - p.model().mu / s.head<3>().norm();
    };
    const Eigen::VectorXd xf = t[0].x.col(cfg.transfer.stages);
    CHECK(energy(xf) == Approx(energy(p.arrival_nd())).epsilon(1e-6));
    CHECK(g.semi_major_axis_au == Approx(g.target_semi_major_axis_au).epsilon(1e-6));
    // A throttle, never above 1; along or against the velocity, in the orbit plane.
    CHECK(t[0].u.row(0).minCoeff() >= 0.0);
    CHECK(t[0].u.row(0).maxCoeff() <= 1.0);
    CHECK(t[0].u.row(2).cwiseAbs().maxCoeff() == 0.0);
  }
  CHECK_THROWS_AS(problems::revolution_guess(p, -1), std::invalid_argument);
}

TEST_CASE("A solution file states its revolutions", "[rendezvous_guess]") {
  const auto cfg = tops_config(0);
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  const problems::RevolutionGuess g = problems::revolution_guess(p, *cfg.initial_guess.revolutions);
  CHECK(g.matched);
  const auto j = problems::solution_to_json(p, g.trajectory, ddp::Summary{}, cfg.text);
  CHECK(j.at("revolutions").get<double>() == Approx(g.swept_angle_rad / kTwoPi).epsilon(1e-12));
  CHECK(j.at("revolutions").get<double>() == Approx(5.12).margin(0.03));  // (L_f - L_s) / 2 pi = 5.1197
  // The readers of solution files take it as before.
  CHECK_NOTHROW(problems::spec_from_json(j, "in-memory"));
  CHECK_NOTHROW(problems::verify_solution(j, "in-memory"));
}

TEST_CASE("spiral solve refuses a bad revolution count with exit 2, naming key and value", "[rendezvous_guess][cli]") {
  const fs::path dir = fs::temp_directory_path() / "spiral_rendezvous_guess_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ifstream in(config_path("tops_p1.toml"));
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string base = ss.str();
  const std::string line = "revolutions = 2";
  REQUIRE(base.find(line) != std::string::npos);
  for (const auto& [value, reason] : {std::pair<std::string, std::string>{"-1", "must be non-negative"},
                                      {"nan", "expected an integer"},
                                      {"2.5", "expected an integer"},
                                      {"\"two\"", "expected an integer"}}) {
    std::string text = base;
    text.replace(text.find(line), line.size(), "revolutions = " + value);
    std::ofstream(dir / "bad.toml") << text;
    const auto r = spiral_test::run_spiral("solve bad.toml -o out.json --quiet", dir);
    INFO(r.err);
    CHECK(r.code == 2);
    CHECK_THAT(r.err, Catch::Contains("initial_guess.revolutions = " + value + ": " + reason));
    CHECK(!fs::exists(dir / "out.json"));
  }
  fs::remove_all(dir);
}
