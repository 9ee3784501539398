// `spiral export` (io/state_table.hpp): CCSDS OEM 2.0 and CSV of solution files. The
// OEM is read back by the KVN reader below, written for this test from CCSDS
// 502.0-B-3 and independent of the writer, and compared with the solution file.
// (No Debian package reads OEM: neither Orekit nor a Python reader is packaged.) A CRTBP
// solution's CSV: synodic states and each control set's thrust direction; no OEM.
#include <catch2/catch.hpp>

#include "spiral_cli.hpp"
#include "test_files.hpp"

#include <spiral/astro/ephemeris.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/io/state_table.hpp>
#include <spiral/kinds/crtbp/crtbp.hpp>
#include <spiral/kinds/crtbp/solution.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
namespace sp = spiral::problems;
using nlohmann::json;

namespace {

struct Oem {
  std::map<std::string, std::string> header, meta;
  std::vector<std::string> epochs;
  std::vector<std::array<double, 6>> states;
  std::vector<std::string> errors;  // what the reader found wrong
};

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r"), b = s.find_last_not_of(" \t\r");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

// KVN: "KEY = value" lines, COMMENT lines and blank lines; one META_START..META_STOP
// block; then data lines "epoch x y z vx vy vz".
Oem read_oem(const fs::path& f) {
  Oem o;
  std::ifstream is(f);
  std::string line;
  int section = 0;  // 0 header, 1 metadata, 2 data
  while (std::getline(is, line)) {
    line = trim(line);
    if (line.empty() || line.rfind("COMMENT", 0) == 0) continue;
    if (line == "META_START") {
      if (section != 0) o.errors.push_back("a second META_START");
      section = 1;
      continue;
    }
    if (line == "META_STOP") {
      if (section != 1) o.errors.push_back("META_STOP outside metadata");
      section = 2;
      continue;
    }
    const auto eq = line.find('=');
    if (section < 2) {
      if (eq == std::string::npos) {
        o.errors.push_back("not a KVN line: " + line);
        continue;
      }
      (section == 0 ? o.header : o.meta)[trim(line.substr(0, eq))] = trim(line.substr(eq + 1));
      continue;
    }
    std::istringstream ls(line);
    std::string ep;
    std::array<double, 6> x{};
    ls >> ep;
    for (double& v : x) ls >> v;
    std::string extra;
    if (!ls || (ls >> extra)) o.errors.push_back("not a state line: " + line);
    o.epochs.push_back(ep);
    o.states.push_back(x);
  }
  return o;
}

json read_json(const fs::path& f) {
  std::ifstream is(f);
  return json::parse(is);
}

std::vector<std::string> csv_lines(const fs::path& f) {
  std::ifstream is(f);
  std::vector<std::string> out;
  std::string line;
  while (std::getline(is, line))
    if (!line.empty() && line[0] != '#') out.push_back(line);
  return out;
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream is(s);
  while (std::getline(is, cell, ',')) out.push_back(cell);
  if (!s.empty() && s.back() == ',') out.push_back("");
  return out;
}

fs::path temp_dir(const char* tag) {
  const fs::path d = fs::temp_directory_path() / (std::string("spiral_export_") + tag + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

}  // namespace

TEST_CASE("export: the OEM of an Earth-Mars solution reads back as the solution", "[export][cli]") {
  const fs::path dir = temp_dir("oem");
  const std::string cfg = std::string(SPIRAL_SOURCE_DIR) + "/configs/earth_mars_2007.toml";
  REQUIRE(spiral_test::run_spiral("solve '" + cfg + "' -o sol.json --quiet", dir).code == 0);
  const auto r = spiral_test::run_spiral("export sol.json --format oem -o t.oem", dir);
  REQUIRE(r.code == 0);
  const json j = read_json(dir / "sol.json");
  const auto& tr = j.at("trajectory");
  const Oem o = read_oem(dir / "t.oem");
  CHECK(o.errors.empty());
  CHECK(o.header.at("CCSDS_OEM_VERS") == "2.0");
  CHECK(o.header.count("CREATION_DATE") == 1);
  CHECK(o.header.at("ORIGINATOR") == "SPIRAL");
  for (const char* k : {"OBJECT_NAME", "OBJECT_ID", "START_TIME", "STOP_TIME"}) CHECK(o.meta.count(k) == 1);
  CHECK(o.meta.at("CENTER_NAME") == "SUN");
  CHECK(o.meta.at("REF_FRAME") == "ICRF");
  CHECK(o.meta.at("TIME_SYSTEM") == "TDB");
  REQUIRE(o.states.size() == tr.size());
  CHECK(o.meta.at("START_TIME") == o.epochs.front());
  CHECK(o.meta.at("STOP_TIME") == o.epochs.back());
  // The solution is in the J2000 ecliptic; the OEM in ICRF axes. Back by R1(eps), eps
  // the IAU 1976 obliquity 84381.448" (JPL's ecliptic), written out here again.
  const double eps = 84381.448 / 3600.0 * M_PI / 180.0, ce = std::cos(eps), se = std::sin(eps);
  double worst_r = 0, worst_v = 0, worst_t = 0;
  for (std::size_t k = 0; k < tr.size(); ++k) {
    const auto& s = o.states[k];
    const double rx = s[0], ry = ce * s[1] + se * s[2], rz = -se * s[1] + ce * s[2];
    const double vx = s[3], vy = ce * s[4] + se * s[5], vz = -se * s[4] + ce * s[5];
    const auto rj = tr[k].at("r_km").get<std::array<double, 3>>();
    const auto vj = tr[k].at("v_kms").get<std::array<double, 3>>();
    worst_r = std::max({worst_r, std::abs(rx - rj[0]), std::abs(ry - rj[1]), std::abs(rz - rj[2])});
    worst_v = std::max({worst_v, std::abs(vx - vj[0]), std::abs(vy - vj[1]), std::abs(vz - vj[2])});
    // Epochs: microseconds in the OEM, milliseconds in the JSON.
    const sp::Epoch eo = sp::parse_epoch(o.epochs[k]), ej = sp::parse_epoch(tr[k].at("epoch").get<std::string>());
    worst_t = std::max(worst_t, std::abs(eo.days_since(ej)) * 86400.0);
    if (k > 0) CHECK(eo.days_since(sp::parse_epoch(o.epochs[k - 1])) > 0.0);
  }
  INFO("worst differences: " << worst_r << " km, " << worst_v << " km/s, " << worst_t << " s");
  // The OEM prints 1e-6 km and 1e-9 km/s; the rotation adds rounding of 1e-16 of 2e8 km.
  CHECK(worst_r < 2e-6);
  CHECK(worst_v < 2e-9);
  CHECK(worst_t <= 0.5e-3 + 1e-6);  // the JSON's millisecond rounding
  fs::remove_all(dir);
}

TEST_CASE("export: CSV rows and a re-integrated dense table agree with the solution", "[export][cli]") {
  const fs::path dir = temp_dir("csv");
  const std::string cfg = std::string(SPIRAL_SOURCE_DIR) + "/configs/earth_mars_2007.toml";
  REQUIRE(spiral_test::run_spiral("solve '" + cfg + "' -o sol.json --quiet", dir).code == 0);
  REQUIRE(spiral_test::run_spiral("export sol.json --format csv -o t.csv", dir).code == 0);
  REQUIRE(spiral_test::run_spiral("export sol.json --format csv --per-stage 4 -o dense.csv", dir).code == 0);
  const json j = read_json(dir / "sol.json");
  const auto& tr = j.at("trajectory");
  const auto rows = csv_lines(dir / "t.csv"), dense = csv_lines(dir / "dense.csv");
  REQUIRE(rows.size() == tr.size() + 1);  // + the header row
  const auto head = split(rows[0]);
  REQUIRE(head.size() == 16);
  CHECK(head[0] == "epoch_tdb");
  CHECK(head[8] == "mass_kg");
  CHECK(head[15] == "stage");
  const std::size_t N = tr.size() - 1;
  for (std::size_t k = 0; k <= N; ++k) {
    const auto c = split(rows[k + 1]);
    REQUIRE(c.size() == 16);
    CHECK(std::stod(c[8]) == Approx(tr[k].at("mass_kg").get<double>()).margin(1e-6));
    CHECK(std::stoi(c[15]) == static_cast<int>(k));
    if (k == N) {
      CHECK(c[9].empty());  // no control after the last row
      continue;
    }
    CHECK(std::stod(c[9]) == Approx(tr[k].at("throttle").get<double>()).margin(1e-9));
    // The thrust direction: a unit vector, and (yaw, pitch) of eq. 2.10 at the row's state.
    const Eigen::Vector3d d(std::stod(c[12]), std::stod(c[13]), std::stod(c[14]));
    CHECK(d.norm() == Approx(1.0).margin(1e-8));
    const auto r = tr[k].at("r_km").get<std::array<double, 3>>();
    const auto v = tr[k].at("v_kms").get<std::array<double, 3>>();
    const Eigen::Vector3d rv(r[0], r[1], r[2]), vv(v[0], v[1], v[2]);
    const Eigen::Vector3d w = rv.cross(vv).normalized();
    CHECK(std::asin(d.dot(w)) == Approx(tr[k].at("pitch_rad").get<double>()).margin(1e-8));
    const double radial = d.dot(rv.normalized()), along = d.dot(w.cross(rv.normalized()));
    CHECK(std::remainder(std::atan2(radial, along) - tr[k].at("yaw_rad").get<double>(), 2 * M_PI) ==
          Approx(0.0).margin(1e-7));
  }
  // Dense: 4 rows per stage, re-integrated by adaptive RK8(7). Every 4th row is a stage
  // boundary, and matches the solution's fixed-step state there to within the
  // difference of the two integrations (measured: 7e-3 km on this solution;
  // spiral verify's gate is 10 km at the end).
  REQUIRE(dense.size() == 4 * N + 2);
  double worst = 0;
  for (std::size_t k = 0; k <= N; ++k) {
    const auto c = split(dense[4 * k + 1]);
    CHECK(std::stoi(c[15]) == static_cast<int>(k));
    const auto r = tr[k].at("r_km").get<std::array<double, 3>>();
    for (int i = 0; i < 3; ++i) worst = std::max(worst, std::abs(std::stod(c[2 + i]) - r[i]));
  }
  INFO("largest dense-vs-solution position difference at stage boundaries: " << worst << " km");
  CHECK(worst < 1.0);
  // Between boundaries the rows move on: a sample inside the first stage is not its start.
  CHECK(split(dense[2])[2] != split(dense[1])[2]);
  fs::remove_all(dir);
}

TEST_CASE("export: a many-revolution solution, at the stage points and re-integrated", "[export][cli]") {
  const fs::path dir = temp_dir("manyrev");
  REQUIRE(spiral_test::run_spiral("solve '" + spiral_test::data("manyrev_short_mee.toml") + "' -o sol.json --quiet", dir)
              .code == 0);
  REQUIRE(spiral_test::run_spiral("export sol.json --format oem -o t.oem", dir).code == 0);
  REQUIRE(spiral_test::run_spiral("export sol.json -f oem --per-stage 3 --rtol 1e-11 -o dense.oem", dir).code == 0);
  const json j = read_json(dir / "sol.json");
  const auto& tr = j.at("trajectory");
  const std::size_t N = tr.at("throttle").size();
  const Oem o = read_oem(dir / "t.oem"), d = read_oem(dir / "dense.oem");
  CHECK(o.errors.empty());
  CHECK(d.errors.empty());
  CHECK(o.meta.at("CENTER_NAME") == "EARTH");
  CHECK(o.meta.at("REF_FRAME") == "ICRF");
  REQUIRE(o.states.size() == N + 1);
  REQUIRE(d.states.size() == 3 * N + 1);
  double worst_o = 0, worst_d = 0;
  for (std::size_t k = 0; k <= N; ++k) {
    const auto r = tr.at("r_km")[k].get<std::array<double, 3>>();
    for (int i = 0; i < 3; ++i) {
      worst_o = std::max(worst_o, std::abs(o.states[k][static_cast<std::size_t>(i)] - r[static_cast<std::size_t>(i)]));
      worst_d = std::max(worst_d, std::abs(d.states[3 * k][static_cast<std::size_t>(i)] - r[static_cast<std::size_t>(i)]));
    }
  }
  INFO("stage points: " << worst_o << " km; re-integrated at the boundaries: " << worst_d << " km");
  CHECK(worst_o < 2e-6);
  // The adaptive re-integration against the solve's one RK8 step per stage (24 per
  // revolution): measured 5e-7 km, the OEM's rounding; 10 m leaves room for other builds.
  CHECK(worst_d < 1e-2);
  fs::remove_all(dir);
}

TEST_CASE("export: a backward transfer's rows are put in increasing time with their controls", "[export]") {
  sp::StateTable t;
  for (int k = 0; k <= 3; ++k) {
    sp::StateRow r;
    r.t = sp::Epoch{2451545.0, -static_cast<double>(k)};  // stage k runs from day -k to day -(k + 1)
    r.r_km = Eigen::Vector3d(7000.0 + k, 0.0, 0.0);
    r.v_kms = Eigen::Vector3d(0.0, 7.5, 0.0);
    r.stage = k;
    if (k < 3) {
      r.throttle = 0.1 * (k + 1);
      r.alpha_rad = 0.2 * (k + 1);
      r.beta_rad = -0.1 * (k + 1);
    }
    t.rows.push_back(r);
  }
  sp::sort_rows_in_time(t);
  REQUIRE(t.rows.size() == 4);
  for (int i = 0; i < 3; ++i) CHECK(t.rows[i + 1].t.days_since(t.rows[i].t) == 1.0);
  // In time: day -3 (old row 3) starts stage 2, day -2 stage 1, day -1 stage 0, day 0 none.
  CHECK(t.rows[0].r_km.x() == 7003.0);
  CHECK(t.rows[0].throttle == Approx(0.3));
  CHECK(t.rows[0].stage == 2);
  CHECK(t.rows[2].throttle == Approx(0.1));
  CHECK(t.rows[2].alpha_rad == Approx(0.2));
  CHECK(t.rows[2].stage == 0);
  CHECK(std::isnan(t.rows[3].throttle));
  CHECK(t.rows[3].stage == 3);
  // Already in increasing time: unchanged. Neither: refused.
  const auto before = t.rows;
  sp::sort_rows_in_time(t);
  CHECK(t.rows[0].throttle == before[0].throttle);
  std::swap(t.rows[1], t.rows[2]);
  CHECK_THROWS_AS(sp::sort_rows_in_time(t), std::invalid_argument);
}

TEST_CASE("export: the thrust direction of eq. 2.10 in the RSW frame", "[export]") {
  const Eigen::Vector3d r(7000.0, 0.0, 0.0), v(0.0, 7.5, 0.0);  // R = x, S = y, W = z
  CHECK((sp::rsw_direction(r, v, M_PI / 2, 0.0) - Eigen::Vector3d::UnitX()).norm() < 1e-15);
  CHECK((sp::rsw_direction(r, v, 0.0, 0.0) - Eigen::Vector3d::UnitY()).norm() < 1e-15);
  CHECK((sp::rsw_direction(r, v, 0.3, M_PI / 2) - Eigen::Vector3d::UnitZ()).norm() < 1e-15);
  CHECK((sp::rsw_direction(r, v, M_PI, 0.0) + Eigen::Vector3d::UnitY()).norm() < 1e-15);
}

TEST_CASE("export: bad arguments are refused with exit 2, naming the value, and write nothing", "[export][cli]") {
  const fs::path dir = temp_dir("bad");
  const std::string cfg = std::string(SPIRAL_SOURCE_DIR) + "/configs/earth_mars_2007.toml";
  REQUIRE(spiral_test::run_spiral("solve '" + cfg + "' -o sol.json --quiet", dir).code == 0);
  struct Case {
    std::string args, says;
  };
  for (const Case& c : {Case{"export sol.json --format kml -o out", "--format = kml: unknown format (known: oem, csv)"},
                        Case{"export sol.json --format oem --per-stage 0 -o out", "--per-stage = 0"},
                        Case{"export sol.json --format oem --rtol 0.1 -o out", "--rtol = 0.1"},
                        Case{"export missing.json --format oem -o out", "missing.json"},
                        Case{"export sol.json -o out", "--format"}}) {
    INFO(c.args);
    const auto r = spiral_test::run_spiral(c.args, dir);
    CHECK(r.code == 2);
    CHECK(r.err.find(c.says) != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "out"));
    CHECK_FALSE(fs::exists(dir / "out.tmp"));
  }
  {
    std::ofstream(dir / "foreign.json") << R"({"format": "someone-else"})";
    const auto r = spiral_test::run_spiral("export foreign.json --format csv -o out", dir);
    CHECK(r.code == 2);
    CHECK_FALSE(fs::exists(dir / "out"));
  }
  fs::remove_all(dir);
}

namespace {

// A CRTBP solution file of the DRO transfer (Table 7.1) on 20 stages with varied,
// not optimal, controls of the given set: export reads any solution file.
json crtbp_file(const std::string& control, int steps_per_stage) {
  auto cfg = sp::parse_crtbp_config(sp::load_config_document(spiral_test::config_path("crtbp_dro_dro.toml")));
  REQUIRE(cfg.spec.set_control(control));
  cfg.spec.stages = 20;
  cfg.spec.steps_per_stage = steps_per_stage;
  const sp::CrtbpTransferProblem p(cfg.spec);
  spiral::ddp::PhaseTrajectory g;
  g.u.resize(3, 20);
  for (int k = 0; k < 20; ++k) {
    if (cfg.spec.cartesian()) g.u.col(k) << 0.3 * std::cos(0.7 * k), 0.2 * std::sin(0.4 * k), 0.1 - 0.01 * k;
    else g.u.col(k) << 0.05 * k, 0.3 * k - 2.0, 0.5 * std::sin(0.9 * k);
  }
  g.w.resize(0);
  g.lambda.setZero(6);
  spiral::ddp::Trajectory t{g};
  spiral::ddp::forward_simulate(p, t);
  spiral::ddp::Summary sum;
  return sp::crtbp_solution_to_json(p, t[0], sum, cfg.text);
}

}  // namespace

TEST_CASE("export: a CRTBP solution's rows are its synodic states with each control set's thrust direction",
          "[export][crtbp]") {
  for (const std::string control : {"rsw", "synodic", "cartesian"}) {
    INFO(control);
    const json j = crtbp_file(control, 1);
    const sp::StateTable t = sp::crtbp_state_table(j, "dro.json", 1, 1e-12);
    const double L = j["constants"]["length_km"].get<double>(), T = j["constants"]["time_s"].get<double>();
    const double mu = j["constants"]["mu"].get<double>();
    const Eigen::Vector3d moon_km((1.0 - mu) * L, 0.0, 0.0);
    CHECK_FALSE(t.has_epochs);
    CHECK_FALSE(t.oem_refusal.empty());
    REQUIRE(t.rows.size() == 21);
    const auto& tr = j["trajectory"];
    for (std::size_t k = 0; k <= 20; ++k) {
      const sp::StateRow& row = t.rows[k];
      const auto x = tr[k]["x"].get<std::vector<double>>();
      CHECK(row.t_days == Approx(tr[k]["t_days"].get<double>()).margin(1e-12));
      for (int i = 0; i < 3; ++i) {
        CHECK(row.r_km[i] == Approx(x[static_cast<std::size_t>(i)] * L).margin(1e-9));
        CHECK(row.v_kms[i] == Approx(x[static_cast<std::size_t>(3 + i)] * L / T).margin(1e-15));
      }
      CHECK(row.mass_kg == Approx(tr[k]["mass_kg"].get<double>()).margin(1e-9));
      CHECK(row.stage == static_cast<int>(k));
      if (k == 20) {
        CHECK(std::isnan(row.throttle));
        CHECK(std::isnan(row.direction.x()));
        continue;
      }
      // The direction from the model's thrust acceleration against each control set's
      // own formula at the row's state (to rounding: |d| = 1).
      Eigen::Vector3d d;
      if (control == "cartesian") {
        const Eigen::Vector3d u(tr[k]["ux"].get<double>(), tr[k]["uy"].get<double>(), tr[k]["uz"].get<double>());
        CHECK(row.throttle == Approx(u.norm()).epsilon(1e-14));
        CHECK(std::isnan(row.alpha_rad));
        d = u.normalized();
      } else {
        const double th = tr[k]["throttle"].get<double>(), a = tr[k]["yaw_rad"].get<double>(),
                     b = tr[k]["pitch_rad"].get<double>();
        CHECK(row.throttle == th);
        CHECK(row.alpha_rad == a);
        CHECK(row.beta_rad == b);
        if (control == "rsw")  // eq. 2.10 about the Moon: R along r2, W along r2 x v (synodic v)
          d = sp::rsw_direction(row.r_km - moon_km, row.v_kms, a, b);
        else
          d = Eigen::Vector3d(std::cos(b) * std::cos(a), std::cos(b) * std::sin(a), std::sin(b));
      }
      if (k == 0 && control != "cartesian") {
        CHECK(row.direction.norm() == 0.0);  // throttle 0: no thrust, no direction
        continue;
      }
      CHECK((row.direction - d).norm() < 1e-12);
    }
    // An OEM needs epochs and an inertial frame: refused, naming the file and why.
    std::ostringstream os;
    CHECK_THROWS_WITH(sp::write_oem(os, t, "2026-01-01T00:00:00"),
                      Catch::Contains("dro.json") && Catch::Contains("no epochs"));
    CHECK(os.str().empty());
  }
}

TEST_CASE("export: a CRTBP coast has no thrust direction at any re-integrated row", "[export][crtbp]") {
  // Stage 0 of crtbp_file coasts (throttle 0; Cartesian u = 0.3, 0, 0.1 thrusts). Its
  // rows at 16 states inside the stage must say so: a direction of exactly zero, not
  // the normalised rounding residue of a zero acceleration.
  for (const std::string control : {"rsw", "synodic"}) {
    INFO(control);
    const sp::StateTable d = sp::crtbp_state_table(crtbp_file(control, 1), "dro.json", 16, 1e-12);
    for (int i = 0; i < 16; ++i) {
      INFO("row " << i);
      CHECK(d.rows[static_cast<std::size_t>(i)].throttle == 0.0);
      CHECK(d.rows[static_cast<std::size_t>(i)].direction.norm() == 0.0);
    }
  }
}

TEST_CASE("export: a CRTBP solution re-integrated per stage ends where its stage points do", "[export][crtbp]") {
  // 8 RK8 steps per stage in the file (0.11 d each), so that its stage points are the
  // flow to ~1e-13 and the comparison tests the re-integration, not the solve's steps.
  const json j = crtbp_file("rsw", 8);
  const sp::StateTable s = sp::crtbp_state_table(j, "dro.json", 1, 1e-12);
  const sp::StateTable d = sp::crtbp_state_table(j, "dro.json", 3, 1e-12);
  REQUIRE(d.rows.size() == 3 * 20 + 1);
  CHECK_THAT(d.provenance, Catch::Contains("rtol 1e-12, 3 per stage"));
  double worst = 0.0;
  for (std::size_t k = 0; k <= 20; ++k) {
    const sp::StateRow &a = s.rows[k], &b = d.rows[3 * k];
    CHECK(b.stage == static_cast<int>(k));
    CHECK(b.t_days == Approx(a.t_days).margin(1e-12));
    worst = std::max(worst, (a.r_km - b.r_km).norm());
  }
  INFO("largest position difference " << worst << " km");
  // Measured 6e-8 km: both are the flow to ~1e-12 relative, 0.4 million km from the origin.
  CHECK(worst < 1e-4);
  // Inside a stage the rows hold that stage's control, the direction at their own state.
  CHECK(d.rows[4].throttle == s.rows[1].throttle);
  CHECK((d.rows[4].direction - d.rows[3].direction).norm() > 0.0);
}
