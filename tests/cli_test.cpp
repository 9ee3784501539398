// The spiral program's handling of bad input: one clear message naming the
// key and value, exit code 2, and no output file written.
#include <catch2/catch.hpp>

#include "spiral_cli.hpp"

#include <spiral/kinds/rendezvous/solution.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace {
using spiral_test::Run;
Run run(const std::string& args, const fs::path& dir) { return spiral_test::run_spiral(args, dir); }
std::string base_config() {
  std::ifstream is(std::string(SPIRAL_SOURCE_DIR) + "/configs/earth_mars_2007.toml");
  std::stringstream ss;
  ss << is.rdbuf();
  return ss.str();
}
std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto pos = s.find(from);
  REQUIRE(pos != std::string::npos);
  return s.replace(pos, from.size(), to);
}
}  // namespace

TEST_CASE("spiral solve refuses bad configs with exit code 2 and writes nothing", "[cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_cli_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string cfg = base_config();
  struct Case {
    std::string name, text, must_mention;
  };
  const std::vector<Case> cases = {
      {"unknown key", replace(cfg, "isp_s = 2000.0", "isp_s = 2000.0\nisp = 3"), "spacecraft.isp"},
      {"missing field", replace(cfg, "thrust_n = 0.5\n", ""), "spacecraft.thrust_n"},
      {"wrong type", replace(cfg, "stages = 40 ", "stages = \"forty\" "), "transfer.stages"},
      {"negative mass", replace(cfg, "mass_kg = 1000.0", "mass_kg = -1000.0"), "-1000"},
      {"zero thrust", replace(cfg, "thrust_n = 0.5", "thrust_n = 0.0"), "spacecraft.thrust_n"},
      {"zero stages", replace(cfg, "stages = 40 ", "stages = 0 "), "transfer.stages"},
      {"unknown objective", replace(cfg, "stages = 40 ", "objective = \"fuel\"\nstages = 40 "),
       "transfer.objective = \"fuel\""},
      {"max steps below steps", replace(cfg, "stages = 40 ", "max_steps_per_stage = 0\nstages = 40 "),
       "transfer.max_steps_per_stage = 0"},
      {"steps beyond the bound", replace(cfg, "steps_per_stage = 1 ", "steps_per_stage = 100000 "),
       "transfer.steps_per_stage = 100000"},
      {"portfolio entry with an unknown option", cfg + "\n[portfolio.stiff]\npenalt = 100.0\n",
       "portfolio.stiff.penalt"},
      {"portfolio entry with a bad value", cfg + "\n[portfolio.stiff]\npenalty = -1.0\n", "portfolio.stiff.penalty"},
      {"portfolio concurrency 0", cfg + "\n[portfolio]\nconcurrent = 0\n", "portfolio.concurrent = 0"},
      {"portfolio disabled with entries", cfg + "\n[portfolio]\nenabled = false\n[portfolio.stiff]\npenalty = 100.0\n",
       "portfolio.enabled"},
      {"unknown problem kind", replace(cfg, "kind = \"rendezvous\"", "kind = \"flyby\""),
       "problem.kind = \"flyby\": unknown problem kind (known: rendezvous, manyrev, crtbp)"},
      {"a search config", replace(cfg, "kind = \"rendezvous\"", "kind = \"search\""),
       "problem.kind = \"search\": a search config: run it with `spiral search`"},
      {"a base that does not exist", "extends = \"no_such_base.toml\"\n" , "extends = \"no_such_base.toml\": cannot read"},
      {"epoch outside ephemeris",
       replace(replace(replace(cfg, "2007-04-10T12:00:00", "2150-04-10T12:00:00"), "position_km = [-140699693.0", "#"),
               "velocity_kms = [9.774596", "#"),
       "2150"},
  };
  for (const auto& c : cases) {
    INFO(c.name);
    const fs::path cp = dir / "bad.toml";
    std::ofstream(cp) << c.text;
    fs::remove(dir / "out.json");
    const Run r = run("solve bad.toml -o out.json --quiet", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find(c.must_mention) != std::string::npos);
    CHECK(r.err.find("config error") != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "out.json"));
  }
  SECTION("malformed JSON initial guess") {
    std::ofstream(dir / "good.toml") << cfg;
    std::ofstream(dir / "guess.json") << "{ not json";
    fs::remove(dir / "out.json");
    const Run r = run("solve good.toml --initial-guess guess.json -o out.json --quiet", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("guess.json") != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "out.json"));
  }
  SECTION("--stages 0") {
    std::ofstream(dir / "good.toml") << cfg;
    const Run r = run("solve good.toml --stages 0 -o out.json --quiet", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("--stages") != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "out.json"));
  }
  SECTION("verify of a solution whose mass runs out: not feasible, not an internal error") {
    // 1 kg at 0.5 N and 2000 s burns out in 0.46 days, within the first 8.7-day stage
    // at full throttle: the adaptive integration cannot pass m = 0.
    std::ofstream(dir / "good.toml") << cfg;
    REQUIRE(run("solve good.toml -o good.json --quiet", dir).code == 0);
    std::ifstream js(dir / "good.json");
    auto j = nlohmann::json::parse(js);
    j["spacecraft"]["mass_kg"] = 1.0;
    for (auto& row : j["trajectory"]) row["throttle"] = 1.0;
    std::ofstream(dir / "burnout.json") << j.dump();
    const Run r = run("verify burnout.json", dir);
    INFO(r.out << r.err);
    CHECK(r.code == 1);
    CHECK(r.out.find("the integration failed at stage 0") != std::string::npos);
    CHECK(r.out.find("NOT FEASIBLE") != std::string::npos);
  }
  SECTION("a JSON number beyond the range of a double is malformed JSON, not an internal error") {
    // nlohmann::json reports it as out_of_range, not parse_error (found by tests/fuzz/fuzz_solution).
    CHECK_THROWS_AS(spiral::problems::parse_json_text("{\"tof_days\": 1e400}", "x.json"),
                    spiral::problems::SolutionError);
    std::ofstream(dir / "huge.json") << "{\"format\": \"spiral-solution\", \"tof_days\": -1.6e606}";
    const Run v = run("verify huge.json", dir);
    CHECK(v.code == 2);
    CHECK(v.err.find("huge.json: malformed JSON") != std::string::npos);
    std::ofstream(dir / "good.toml") << cfg;
    fs::remove(dir / "out.json");
    const Run s = run("solve good.toml --initial-guess huge.json -o out.json --quiet", dir);
    CHECK(s.code == 2);
    CHECK(s.err.find("huge.json") != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "out.json"));
  }
  SECTION("verify of a file that is not a solution") {
    std::ofstream(dir / "other.json") << "{\"format\": \"something else\"}";
    const Run r = run("verify other.json", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("other.json") != std::string::npos);
    // A format that is not even a string is bad input too, not an internal error.
    std::ofstream(dir / "numeric.json") << "{\"format\": 3}";
    const Run n = run("verify numeric.json", dir);
    CHECK(n.code == 2);
    CHECK(n.err.find("numeric.json: not a Spiral solution file") != std::string::npos);
  }
  fs::remove_all(dir);
}

TEST_CASE("spiral solve then verify round trip", "[cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_cli_rt_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ofstream(dir / "em.toml") << base_config();
  const Run s = run("solve em.toml -o em.json --quiet", dir);
  INFO(s.err);
  REQUIRE(s.code == 0);
  REQUIRE(fs::exists(dir / "em.json"));
  const Run v = run("verify em.json", dir);
  CHECK(v.code == 0);

  // Stage counts are range-checked and matched against the trajectory before anything is allocated.
  nlohmann::json j;
  std::ifstream(dir / "em.json") >> j;
  for (const auto& [stages, mention] : {std::pair{nlohmann::json(4294967336ULL), std::string("'stages' = 4294967336")},
                                        std::pair{nlohmann::json(50'000'000), std::string("'trajectory' has 41")},
                                        std::pair{nlohmann::json(-3), std::string("stages")}}) {
    j["stages"] = stages;
    std::ofstream(dir / "huge.json") << j.dump();
    const auto t0 = std::chrono::steady_clock::now();
    const Run h = run("verify huge.json", dir);
    INFO(h.err);
    CHECK(h.code == 2);
    CHECK(h.err.find(mention) != std::string::npos);
    CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10));
  }

  // A solution the dynamics cannot re-integrate (a zero radius, an absurd thrust) is not
  // feasible, not an internal error (found by fuzzing).
  for (const auto& [name, edit] :
       {std::pair<std::string, void (*)(nlohmann::json&)>{"zero state", [](nlohmann::json& k) {
          k["departure"]["state_km"] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
        }},
        {"1e30 N", [](nlohmann::json& k) { k["spacecraft"]["thrust_n"] = 1e30; }}}) {
    INFO(name);
    nlohmann::json k;
    std::ifstream(dir / "em.json") >> k;
    edit(k);
    std::ofstream(dir / "odd.json") << k.dump();
    const Run o = run("verify odd.json", dir);
    INFO(o.out << o.err);
    CHECK(o.code == 1);
    CHECK(o.out.find("the integration failed at stage 0") != std::string::npos);
    CHECK(o.out.find("NOT FEASIBLE") != std::string::npos);
  }
  fs::remove_all(dir);
}

TEST_CASE("stage counts beyond the memory limit are refused before they are allocated", "[cli]") {
  const fs::path dir = fs::temp_directory_path() / ("spiral_cli_mem_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const std::string cfg = base_config();
  std::ofstream(dir / "huge.toml") << replace(cfg, "stages = 40 ", "stages = 1000000000 ");
  std::ofstream(dir / "good.toml") << cfg;
  const auto t0 = std::chrono::steady_clock::now();
  const Run r = run("solve huge.toml -o out.json --quiet", dir);
  INFO(r.err);
  CHECK(r.code == 2);
  CHECK(r.err.find("transfer.stages = 1000000000") != std::string::npos);
  CHECK(r.err.find("memory limit") != std::string::npos);
  CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(10));
  const Run o = run("solve good.toml --stages 100000000 -o out.json --quiet", dir);
  CHECK(o.code == 2);
  CHECK(o.err.find("--stages") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "out.json"));

  // The limit can be set (and a malformed one is bad input naming the variable).
  ::setenv("SPIRAL_MEMORY_LIMIT", "64K", 1);
  const Run small = run("solve good.toml -o out.json --quiet", dir);
  ::setenv("SPIRAL_MEMORY_LIMIT", "lots", 1);
  const Run bad = run("solve good.toml -o out.json --quiet", dir);
  ::unsetenv("SPIRAL_MEMORY_LIMIT");
  CHECK(small.code == 2);
  CHECK(small.err.find("SPIRAL_MEMORY_LIMIT = 64K") != std::string::npos);
  CHECK(bad.code == 2);
  CHECK(bad.err.find("SPIRAL_MEMORY_LIMIT = lots") != std::string::npos);
  CHECK_FALSE(fs::exists(dir / "out.json"));
  fs::remove_all(dir);
}

TEST_CASE("spiral solve: [transfer] objective = \"time\" gives a shorter, verified transfer", "[cli]") {
  // The 2007 Earth-Mars case from ERFA states, penalty 10 and radius 0.1, from full
  // throttle: measured 288.13 days (the fixed-time case flies 348.79 days).
  const fs::path dir = fs::temp_directory_path() / ("spiral_cli_mt_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ifstream is(std::string(SPIRAL_SOURCE_DIR) + "/configs/earth_mars_2007_erfa.toml");
  std::stringstream ss;
  ss << is.rdbuf();
  std::string cfg = replace(ss.str(), "stages = 40", "objective = \"time\"\ntof_max_days = 700.0\nstages = 40");
  cfg = replace(cfg, "throttle = 0.0", "throttle = 1.0");
  std::ofstream(dir / "mt.toml") << cfg;
  const Run s = run("solve mt.toml -o mt.json --quiet", dir);
  INFO(s.out << s.err);
  REQUIRE(s.code == 0);
  const auto at = s.out.find("minimum time of flight ");
  REQUIRE(at != std::string::npos);
  const double tof_days = std::stod(s.out.substr(at + 23));
  CHECK(tof_days < 340.0);
  CHECK(tof_days > 200.0);
  std::ifstream js(dir / "mt.json");
  std::stringstream j;
  j << js.rdbuf();
  CHECK(j.str().find("\"transfer_objective\": \"time\"") != std::string::npos);
  const Run v = run("verify mt.json", dir);
  INFO(v.out);
  CHECK(v.code == 0);
  fs::remove_all(dir);
}

TEST_CASE("spiral solve: a converged solution that does not re-integrate is solved again with more steps", "[cli]") {
  // EMB -> Venus, 2022-04-12, 394.2 days (robustness case c05), 40 stages of one RK8
  // step, library defaults: it converges to 475.52 kg, but an adaptive RK8(7) misses
  // Venus by 6.8 km and 2.4 mm/s (measured; the limits are 10 km and 1 mm/s). Solved
  // again from there with two steps per stage it re-integrates to 0.2 km.
  const fs::path dir = fs::temp_directory_path() / ("spiral_cli_refine_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::ifstream is(std::string(SPIRAL_SOURCE_DIR) + "/configs/earth_mars_2007_erfa.toml");
  std::stringstream ss;
  ss << is.rdbuf();
  std::string cfg = ss.str();
  cfg.erase(cfg.find("[solver]"));  // library defaults
  cfg = replace(cfg, "2007-04-10T12:00:00", "2022-04-12T00:00:00");
  cfg = replace(cfg, "tof_days = 348.79", "tof_days = 394.2");
  cfg = replace(cfg, "body = \"mars\"", "body = \"venus\"");
  SECTION("by default: solved again with two steps per stage, and verified") {
    std::ofstream(dir / "c05.toml") << cfg;
    const Run s = run("solve c05.toml -o c05.json --quiet", dir);
    INFO(s.out << s.err);
    REQUIRE(s.code == 0);
    CHECK(s.out.find("solving again from this solution with 2") != std::string::npos);
    CHECK(s.err.find("does not re-integrate") == std::string::npos);
    std::ifstream js(dir / "c05.json");
    const auto j = nlohmann::json::parse(js);
    CHECK(j["steps_per_stage"].get<int>() == 2);
    CHECK(j["final_mass_kg"].get<double>() > 470.0);
    const Run v = run("verify c05.json", dir);
    INFO(v.out);
    CHECK(v.code == 0);
  }
  SECTION("max_steps_per_stage = steps_per_stage, no portfolio: a warning instead") {
    // Without the portfolio: its scaled_angles entry converges elsewhere (359.98 kg) and verifies.
    std::ofstream(dir / "c05.toml") << replace(cfg, "steps_per_stage = 1", "steps_per_stage = 1\nmax_steps_per_stage = 1") +
                                           "\n[portfolio]\nenabled = false\n";
    const Run s = run("solve c05.toml -o c05.json --quiet", dir);
    INFO(s.out << s.err);
    CHECK(s.code == 0);
    CHECK(s.out.find("solving again") == std::string::npos);
    CHECK(s.err.find("does not re-integrate") != std::string::npos);
    CHECK(s.err.find("transfer.max_steps_per_stage (now 1)") != std::string::npos);
    CHECK(run("verify c05.json", dir).code == 1);
  }
  fs::remove_all(dir);
}

TEST_CASE("spiral solve: the portfolio keeps the first entry that converges and re-integrates", "[cli][portfolio]") {
  // [solver] stops after 5 iterations (fails); of the entries, "short" also fails
  // and "enough" converges (the 2007 Earth-Mars case needs 67 iterations): it is kept,
  // at the mass [solver] alone reaches with enough iterations (603.3339 kg). "later"
  // converges too (if it runs before "enough" is done) but comes after it: not kept.
  const fs::path dir = fs::temp_directory_path() / ("spiral_cli_portfolio_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  std::string cfg = replace(base_config(), "max_iterations = 1000", "max_iterations = 5");
  cfg += "\n[portfolio]\nconcurrent = 2\n[portfolio.short]\nmax_iterations = 6\n[portfolio.enough]\n"
         "max_iterations = 1000\n[portfolio.later]\nmax_iterations = 2000\n";
  std::ofstream(dir / "pf.toml") << cfg;
  const Run s = run("solve pf.toml -o pf.json", dir);
  INFO(s.out << s.err);
  REQUIRE(s.code == 0);
  CHECK(s.out.find("portfolio: [solver], then short, enough, later ([portfolio]); 2 at a time") != std::string::npos);
  CHECK(s.out.find("* enough") != std::string::npos);
  std::ifstream js(dir / "pf.json");
  const auto j = nlohmann::json::parse(js);
  CHECK(j["portfolio"]["kept"] == "enough");
  CHECK(j["portfolio"]["attempts"][0]["termination"] == "iteration_limit");
  CHECK(j["portfolio"]["attempts"][1]["termination"] == "iteration_limit");
  CHECK(j["portfolio"]["attempts"][3]["kept"] == false);
  CHECK(j["final_mass_kg"].get<double>() == Approx(603.3339).margin(1e-3));
  CHECK(run("verify pf.json", dir).code == 0);

  SECTION("none converges: the attempt nearest a solution is kept, not attempt 0's") {
    // [solver] stops after 3 iterations, "far" after 2 and "near" after 40, all short of
    // the 67 the case needs: "near" ends with the smallest ||psi|| and is written.
    std::string c = replace(base_config(), "max_iterations = 1000", "max_iterations = 3");
    c += "\n[portfolio]\nconcurrent = 2\n[portfolio.far]\nmax_iterations = 2\n[portfolio.near]\nmax_iterations = 40\n";
    std::ofstream(dir / "none.toml") << c;
    const Run r = run("solve none.toml -o none.json", dir);
    INFO(r.out << r.err);
    CHECK(r.code == 1);
    std::ifstream is(dir / "none.json");
    const auto jn = nlohmann::json::parse(is);
    CHECK(jn["portfolio"]["kept"] == "near");
    std::ofstream(dir / "three.toml") << replace(base_config(), "max_iterations = 1000", "max_iterations = 3") +
                                             "\n[portfolio]\nenabled = false\n";
    REQUIRE(run("solve three.toml -o three.json", dir).code == 1);
    std::ifstream it(dir / "three.json");
    const auto j3 = nlohmann::json::parse(it);
    CHECK(jn["constraint_norm"].get<double>() < j3["constraint_norm"].get<double>());
  }
  SECTION("enabled = false: [solver] alone, which fails") {
    std::ofstream(dir / "off.toml") << replace(base_config(), "max_iterations = 1000", "max_iterations = 5") +
                                           "\n[portfolio]\nenabled = false\n";
    const Run off = run("solve off.toml -o off.json", dir);
    CHECK(off.code == 1);
    CHECK(off.out.find("portfolio") == std::string::npos);
  }
  fs::remove_all(dir);
}
