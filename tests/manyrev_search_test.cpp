// `spiral search` on a many-revolution config: hops in the number of revolutions
// (tools/spiral/manyrev_search.cpp) and `spiral archive pareto`, through the binary on
// the short test transfer (tests/data/manyrev_short_mee.toml, 5.5 revolutions, about
// 0.2-1 s per solve).
#include <catch2/catch.hpp>

#include "spiral/archive/archive.hpp"
#include "spiral_cli.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <unistd.h>

namespace fs = std::filesystem;
namespace ar = spiral::archive;
using spiral_test::Run;
using spiral_test::run_spiral;

namespace {

std::string short_config(const std::string& search) {
  std::ifstream is(fs::path(SPIRAL_SOURCE_DIR) / "tests/data/manyrev_short_mee.toml");
  std::stringstream ss;
  ss << is.rdbuf();
  return ss.str() + "\n[search]\n" + search;
}

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("spiral_revsearch_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write_text(const fs::path& p, const std::string& s) { std::ofstream(p) << s; }

constexpr const char* kSearch =
    "seed = 3\nmax_hops = 6\nrevolutions = [4.5, 8.5]\nrevolution_step = 0.5\nstep_revolutions = 1.0\n";

}  // namespace

TEST_CASE("spiral search hops in the number of revolutions and archives each optimum with it", "[search][manyrev]") {
  const fs::path dir = temp_dir("hops");
  write_text(dir / "s.toml", short_config(kSearch));
  const Run r = run_spiral("search s.toml --archive r.db", dir);
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  const auto a = ar::Archive::open(dir / "r.db", ar::OpenMode::read_only);
  ar::Filter f;
  f.order = ar::Order::id;
  const auto rows = a.query(f);
  std::set<double> revs;
  for (const auto& x : rows) {
    REQUIRE(x.revolutions);
    revs.insert(*x.revolutions);
    // On the grid 4.5 + k 0.5, in the range.
    CHECK(*x.revolutions >= 4.5);
    CHECK(*x.revolutions <= 8.5);
    CHECK(std::abs((*x.revolutions - 4.5) / 0.5 - std::round((*x.revolutions - 4.5) / 0.5)) < 1e-9);
    // The archived solution is the one of that many revolutions, and it verifies.
    const auto full = a.get(x.id);
    const auto j = nlohmann::json::parse(full->solution_json);
    CHECK(j.at("problem").at("revolutions").get<double>() == *x.revolutions);
    CHECK_FALSE(j.contains("config"));  // the run holds it
    CHECK(j.at("tof_days").get<double>() == Approx(x.tof_days).epsilon(1e-12));
  }
  CHECK(revs.size() >= 3);  // six hops, each to another N_rev than its incumbent's
  CHECK(revs.count(5.5) == 1);  // the first solve: transfer.revolutions
  CHECK(a.runs().at(0).status == ar::RunStatus::finished);

  // Reproducible: the same seed archives the same revolutions and masses.
  const Run r2 = run_spiral("search s.toml --archive r2.db --quiet", dir);
  REQUIRE(r2.code == 0);
  const auto b = ar::Archive::open(dir / "r2.db", ar::OpenMode::read_only);
  const auto rows2 = b.query(f);
  REQUIRE(rows2.size() == rows.size());
  for (std::size_t i = 0; i < rows.size(); ++i) {
    CHECK(*rows2[i].revolutions == *rows[i].revolutions);
    CHECK(rows2[i].final_mass_kg == Approx(rows[i].final_mass_kg).epsilon(1e-12));
    CHECK(rows2[i].duplicates == rows[i].duplicates);
  }

  SECTION("spiral archive pareto prints the non-dominated set") {
    const Run p = run_spiral("archive pareto --archive r.db -o front.json", dir);
    INFO(p.out << p.err);
    REQUIRE(p.code == 0);
    std::ifstream is(dir / "front.json");
    const auto front = nlohmann::json::parse(is);
    REQUIRE(front.size() >= 1);
    // Each front point is dominated by no archived optimum, and each archived optimum
    // off the front is dominated by a front point.
    auto dominates = [](double m1, double t1, double m2, double t2) {
      return m1 >= m2 && t1 <= t2 && (m1 > m2 || t1 < t2);
    };
    std::set<std::int64_t> on;
    for (const auto& q : front) {
      on.insert(q.at("id").get<std::int64_t>());
      CHECK(q.at("propellant_kg").get<double>() > 0);
      for (const auto& x : rows)
        CHECK_FALSE(dominates(x.final_mass_kg, x.tof_days, q.at("final_mass_kg").get<double>(),
                              q.at("tof_days").get<double>()));
    }
    for (const auto& x : rows) {
      if (on.count(x.id)) continue;
      bool dominated = false;
      for (const auto& q : front)
        dominated = dominated || dominates(q.at("final_mass_kg").get<double>(), q.at("tof_days").get<double>(),
                                           x.final_mass_kg, x.tof_days);
      CHECK(dominated);
    }
    CHECK(p.out.find("non-dominated") != std::string::npos);
  }
  fs::remove_all(dir);
}

TEST_CASE("spiral search refuses an impossible revolution search with exit 2", "[search][manyrev]") {
  const fs::path dir = temp_dir("bad");
  struct Case {
    const char* name;
    std::string search;
    const char* must_mention;
  };
  const std::vector<Case> cases{
      {"reversed range", "seed = 1\nmax_hops = 2\nrevolutions = [8.5, 4.5]\n", "search.revolutions"},
      {"range without the config's revolutions", "seed = 1\nmax_hops = 2\nrevolutions = [6.0, 8.0]\n",
       "search.revolutions"},
      {"step of a fraction of a stage", "seed = 1\nmax_hops = 2\nrevolutions = [4.5, 8.5]\nrevolution_step = 0.01\n",
       "search.revolution_step"},
      {"zero step scale", "seed = 1\nmax_hops = 2\nrevolutions = [4.5, 8.5]\nstep_revolutions = 0\n",
       "search.step_revolutions"},
      {"unknown key", "seed = 1\nmax_hops = 2\nrevolutions = [4.5, 8.5]\nrevolution_stp = 1\n", "revolution_stp"},
      {"no stop criterion", "seed = 1\nrevolutions = [4.5, 8.5]\n", "search.max_hops"},
  };
  for (const auto& c : cases) {
    SECTION(c.name) {
      write_text(dir / "bad.toml", short_config(c.search));
      const Run r = run_spiral("search bad.toml --archive bad.db", dir);
      INFO(r.err);
      CHECK(r.code == 2);
      CHECK(r.err.find(c.must_mention) != std::string::npos);
      CHECK_FALSE(fs::exists(dir / "bad.db"));
    }
  }
  SECTION("--shard") {
    write_text(dir / "ok.toml", short_config(kSearch));
    const Run r = run_spiral("search ok.toml --archive bad.db --shard 1/2", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("--shard") != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "bad.db"));
  }
  fs::remove_all(dir);
}

TEST_CASE("a revolution search writes a hop log and resumes from its archive without solving again",
          "[search][manyrev]") {
  const fs::path dir = temp_dir("log");
  write_text(dir / "s.toml", short_config(kSearch));
  const Run r = run_spiral("search s.toml --archive r.db --hop-log hops.jsonl --quiet", dir);
  INFO(r.out << r.err);
  REQUIRE(r.code == 0);
  auto read_lines = [&](const fs::path& p) {
    std::vector<nlohmann::json> v;
    std::ifstream is(p);
    for (std::string line; std::getline(is, line);) v.push_back(nlohmann::json::parse(line));
    return v;
  };
  const auto a = ar::Archive::open(dir / "r.db", ar::OpenMode::read_only);
  const auto lines = read_lines(dir / "hops.jsonl");
  REQUIRE(lines.size() == 7);  // the first solve and six hops
  double best = 0.0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto& l = lines[i];
    INFO(l.dump());
    CHECK(l.at("kind") == "hop");
    CHECK(l.at("rank") == 0);
    CHECK(l.at("hop").get<int>() == static_cast<int>(i));
    // The first solve starts from the config's first iterate, each hop from an incumbent.
    CHECK(l.at("start").at("revolutions").is_null() == (i == 0));
    const auto& res = l.at("result");
    if (l.at("feasible").get<bool>()) {
      // Each feasible line names the archive row of its N_rev and mass.
      const auto row = a.get(l.at("archive_id").get<std::int64_t>());
      REQUIRE(row);
      CHECK(*row->revolutions == res.at("revolutions").get<double>());
      CHECK(row->final_mass_kg == res.at("final_mass_kg").get<double>());
      CHECK(res.at("verify_psi").get<double>() <= 1e-7);
      best = std::max(best, res.at("final_mass_kg").get<double>());
    }
    // best_kg is the heaviest feasible result so far.
    CHECK(l.at("best_kg").get<double>() == best);
  }

  // --resume: the first "solve" is the archive's heaviest solution, re-verified, not
  // solved again (0 iterations, nothing archived for it); the hops start from it.
  ar::Filter f;
  f.order = ar::Order::final_mass_desc;
  f.limit = 1;
  const auto heaviest = a.query(f).at(0);
  const Run r2 = run_spiral("search s.toml --archive r.db --hop-log hops2.jsonl --resume --hops 2", dir);
  INFO(r2.out << r2.err);
  REQUIRE(r2.code == 0);
  CHECK(r2.out.find("resumed from solution " + std::to_string(heaviest.id)) != std::string::npos);
  const auto l2 = read_lines(dir / "hops2.jsonl");
  REQUIRE(l2.size() == 3);
  CHECK(l2[0].at("result").at("iterations") == 0);
  CHECK(l2[0].at("archive_id").get<std::int64_t>() == heaviest.id);
  CHECK(l2[0].at("result").at("revolutions").get<double>() == *heaviest.revolutions);
  CHECK(l2[1].at("start").at("revolutions").get<double>() == *heaviest.revolutions);
  const auto b = ar::Archive::open(dir / "r.db", ar::OpenMode::read_only);
  ar::Filter run2;
  run2.run_id = 2;
  for (const auto& x : b.query(run2)) {
    CHECK(x.hop > 0);  // the resumed start is not archived again
    if (x.hop == 1) CHECK(x.parent_id == heaviest.id);  // hop 1 starts from it
  }
  CHECK(b.runs().size() == 2);
  fs::remove_all(dir);
}
