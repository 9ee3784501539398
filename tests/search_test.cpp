// `spiral search` and `spiral archive` end to end (through the binary): a short
// basin-hopping search archives verified solutions, is reproducible with a seed
// and K = 1, loses no hop with K = 2, survives SIGKILL (archive consistent,
// --resume continues), stops cleanly on SIGINT, and refuses bad input with exit 2.
#include <catch2/catch.hpp>

#include "archive_fixtures.hpp"
#include "spiral_cli.hpp"

#include <spiral/archive/archive.hpp>
#include <spiral/io/config.hpp>
#include <spiral/kinds/rendezvous/search_config.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>

#include <nlohmann/json.hpp>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <sys/mount.h>
#include <sys/wait.h>
#include <thread>
#include <tuple>
#include <unistd.h>

namespace fs = std::filesystem;
namespace ar = spiral::archive;
namespace sp = spiral::problems;

namespace {

using spiral_test::Run;
using spiral_test::run_spiral;

std::string read_text(const fs::path& p) {
  std::ifstream is(p, std::ios::binary);
  std::stringstream ss;
  ss << is.rdbuf();
  return ss.str();
}

std::string replace(std::string s, const std::string& from, const std::string& to) {
  const auto pos = s.find(from);
  REQUIRE(pos != std::string::npos);
  return s.replace(pos, from.size(), to);
}

// The shipped search config made quick: 20 stages (2 RK8 steps each, so that the
// 10 km verification passes up to 600-day flights), K = 1, no wall-time stop.
std::string quick_config(int hops, int concurrency) {
  std::string s = read_text(fs::path(SPIRAL_SOURCE_DIR) / "configs/earth_mars_search.toml");
  s = replace(s, "stages = 40", "stages = 20");
  s = replace(s, "steps_per_stage = 1", "steps_per_stage = 2");
  s = replace(s, "max_hops = 1000", "max_hops = " + std::to_string(hops));
  s = replace(s, "minutes = 60.0\n", "");
  s = replace(s, "# concurrency = 2", "concurrency = " + std::to_string(concurrency));
  return s;
}

fs::path temp_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("spiral_search_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

void write_text(const fs::path& p, const std::string& s) {
  std::ofstream os(p, std::ios::binary);
  os << s;
}

std::vector<std::pair<std::int64_t, double>> hop_masses(const fs::path& db) {
  const auto a = ar::Archive::open(db, ar::OpenMode::read_only);
  ar::Filter f;
  f.order = ar::Order::id;
  f.with_solution_json = false;
  std::vector<std::pair<std::int64_t, double>> out;
  for (const auto& r : a.query(f)) out.emplace_back(r.hop, r.final_mass_kg);
  return out;
}

// Starts `spiral search` in the background (stdout and stderr to dir/bg.out;
// stdout to `stdout_fd` instead when given).
pid_t spawn_search(const fs::path& dir, const std::vector<std::string>& args, int stdout_fd = -1) {
  const pid_t pid = ::fork();
  REQUIRE(pid >= 0);
  if (pid == 0) {
    if (::chdir(dir.c_str()) != 0) ::_exit(127);
    const int fd = ::open("bg.out", O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
      ::dup2(stdout_fd >= 0 ? stdout_fd : fd, 1);
      ::dup2(fd, 2);
    }
    std::vector<char*> argv;
    std::string bin = SPIRAL_BINARY;
    argv.push_back(bin.data());
    std::vector<std::string> copy = args;
    for (auto& a : copy) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(bin.c_str(), argv.data());
    ::_exit(127);
  }
  return pid;
}

// Waits until the archive holds at least one solution (or 60 s pass).
bool wait_for_solution(const fs::path& db) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60)) {
    std::error_code ec;
    if (fs::exists(db, ec)) {
      try {
        const auto a = ar::Archive::open(db, ar::OpenMode::read_only);
        if (a.count() >= 1) return true;
      } catch (const std::exception&) {
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return false;
}

// Waits until `file` contains `text` (or `seconds` pass).
bool wait_for_text(const fs::path& file, const std::string& text, int seconds = 60) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(seconds)) {
    if (read_text(file).find(text) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

int wait_status(pid_t pid) {
  int st = 0;
  ::waitpid(pid, &st, 0);
  return st;
}

// The search's closing line, "search ...: run R <status>, W solution(s) archived
// (D duplicate(s) counted) in ...", and its last status line's "feasible N".
struct Closing {
  long written = -1, duplicates = -1, feasible = -1;
};
Closing closing_of(const std::string& out) {
  Closing c;
  const auto at = out.rfind("search ");
  if (at == std::string::npos) return c;
  std::sscanf(out.c_str() + out.find(", ", out.find(": run ", at)) + 2, "%ld solution(s) archived (%ld", &c.written,
              &c.duplicates);
  const auto f = out.rfind("feasible ", at);
  if (f != std::string::npos) std::sscanf(out.c_str() + f, "feasible %ld", &c.feasible);
  return c;
}

// Every verified result the search reported is in the archive: a row, or a
// duplicate counted in one.
void require_none_lost(const fs::path& db, const std::string& out) {
  INFO(out);
  const Closing c = closing_of(out);
  REQUIRE(c.feasible >= 1);
  const auto a = ar::Archive::open(db, ar::OpenMode::read_only);
  CHECK(a.integrity_check());
  ar::Filter f;
  f.with_solution_json = false;
  long rows = 0, dups = 0;
  for (const auto& r : a.query(f)) {
    ++rows;
    dups += r.duplicates;
  }
  CHECK(rows == c.written);
  CHECK(dups == c.duplicates);
  CHECK(rows + dups == c.feasible);
}

std::string with_status_every(std::string cfg, const std::string& seconds) {
  return replace(cfg, "status_seconds = 5.0", "status_seconds = " + seconds);
}

}  // namespace

TEST_CASE("search config: defaults and the synodic period", "[search]") {
  const std::string text = quick_config(8, 1);
  const sp::SearchConfig c = sp::parse_search_config(text, "quick.toml");
  CHECK(c.kind == "search");
  CHECK(c.stages == 20);
  CHECK(c.search.max_hops == 8);
  CHECK(c.search.minutes == 0.0);
  CHECK(c.search.concurrency == 1);
  CHECK(c.search.threads_per_solve == 1);
  CHECK(c.solver.threads == 1);
  CHECK(c.solver.max_iterations == 600);
  CHECK(c.search.synodic_period_days == Approx(779.9).margin(2.0));
  CHECK(c.window.tof_min_days == 150.0);
  CHECK(c.search.step_days == std::vector<double>{30.0, 30.0});
  const auto spec = sp::make_variable_time_spec(c);
  CHECK(spec.tf_max.jd() == Approx(c.window.departure_max.jd() + 600.0));
}

TEST_CASE("spiral search archives verified solutions, reproducibly with K = 1", "[search]") {
  const fs::path dir = temp_dir("short");
  write_text(dir / "s.toml", quick_config(6, 1));
  const Run r1 = run_spiral("search s.toml --archive a.db --quiet", dir);
  INFO(r1.err);
  REQUIRE(r1.code == 0);

  {
    const auto a = ar::Archive::open(dir / "a.db", ar::OpenMode::read_only);
    REQUIRE(a.integrity_check());
    const auto runs = a.runs();
    REQUIRE(runs.size() == 1);
    CHECK(runs[0].status == ar::RunStatus::finished);
    CHECK(runs[0].seed == 1);
    CHECK(runs[0].program_version == "0.1.0");
    CHECK(runs[0].config_text.find("kind = \"search\"") != std::string::npos);
    const auto recs = a.query();
    REQUIRE(recs.size() >= 1);
    std::set<std::int64_t> hops;
    for (const auto& rec : recs) {
      CHECK(hops.insert(rec.hop).second);
      CHECK(rec.hop >= 0);
      CHECK(rec.hop <= 6);
      CHECK(rec.tof_days >= 150.0 - 1e-6);
      CHECK(rec.tof_days <= 600.0 + 1e-6);
      CHECK(rec.tf_jd - rec.t0_jd == Approx(rec.tof_days).margin(1e-6));
      const auto j = nlohmann::json::parse(rec.solution_json);
      const sp::VerifyReport v = sp::verify_solution(j, "archived", 1e-12);
      CHECK(v.position_miss_km < 10.0);
      CHECK(v.velocity_miss_kms * 1e6 < 1.0);
      CHECK(v.final_mass_kg == Approx(rec.final_mass_kg).epsilon(1e-6));
      CHECK(rec.final_mass_kg > 600.0);
      CHECK(rec.final_mass_kg < 1000.0);
      if (rec.hop == 0) {
        CHECK(rec.perturbation == "initial");
      } else {
        CHECK(rec.perturbation == "pareto");
      }
    }
  }

  // `spiral archive export` writes a file that `spiral verify` accepts.
  {
    const auto a = ar::Archive::open(dir / "a.db", ar::OpenMode::read_only);
    const auto best = a.best();
    REQUIRE(best);
    const Run ex = run_spiral("archive export " + std::to_string(best->id) + " --archive a.db -o best.json", dir);
    REQUIRE(ex.code == 0);
    CHECK(run_spiral("verify best.json", dir).code == 0);
    CHECK(run_spiral("archive best --archive a.db", dir).code == 0);
    CHECK(run_spiral("archive list --archive a.db --tof-min 100 --limit 3", dir).code == 0);
    CHECK(run_spiral("archive show " + std::to_string(best->id) + " --archive a.db", dir).code == 0);
    CHECK(run_spiral("archive show 999999 --archive a.db", dir).code == 2);
  }

  // Same seed, K = 1: the same archived hops and masses.
  const Run r2 = run_spiral("search s.toml --archive b.db --quiet", dir);
  REQUIRE(r2.code == 0);
  CHECK(hop_masses(dir / "a.db") == hop_masses(dir / "b.db"));
  fs::remove_all(dir);
}

TEST_CASE("spiral search with K = 2 loses and duplicates no hop, and logs each hop once", "[search]") {
  const fs::path dir = temp_dir("k2");
  write_text(dir / "s.toml", quick_config(6, 2));
  const Run r = run_spiral("search s.toml --archive k2.db --quiet --hop-log hops.jsonl", dir);
  INFO(r.err);
  REQUIRE(r.code == 0);
  const auto a = ar::Archive::open(dir / "k2.db", ar::OpenMode::read_only);
  CHECK(a.integrity_check());
  const auto recs = a.query();
  REQUIRE(!recs.empty());
  std::set<std::int64_t> hops;
  for (const auto& rec : recs) {
    CHECK(hops.insert(rec.hop).second);
    CHECK(rec.hop <= 6);
    if (rec.parent_id) CHECK(a.get(*rec.parent_id).has_value());
  }
  // The hop log: one JSON line per hop, the initial solve (hop 0) included, in order;
  // every archived hop is a feasible line with its mass; the best never falls.
  std::ifstream log(dir / "hops.jsonl");
  std::string line;
  std::vector<nlohmann::json> lines;
  while (std::getline(log, line)) lines.push_back(nlohmann::json::parse(line));
  REQUIRE(lines.size() == 7);
  std::set<std::int64_t> feasible_hops;
  double best = 0.0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto& l = lines[i];
    CHECK(l.at("hop") == static_cast<int>(i));
    CHECK(l.at("rank") == 0);
    CHECK(l.at("start").at("w_days").size() == 2);
    CHECK(l.at("result").at("departure").get<std::string>().size() == 23);
    CHECK(l.at("accepted").is_boolean());
    if (l.at("feasible").get<bool>()) {
      feasible_hops.insert(static_cast<std::int64_t>(i));
      CHECK(l.at("result").at("final_mass_kg").get<double>() > 600.0);
    } else {
      CHECK(l.at("result").at("final_mass_kg").is_null());
    }
    if (!l.at("best_kg").is_null()) {
      CHECK(l.at("best_kg").get<double>() >= best);
      best = l.at("best_kg").get<double>();
    }
  }
  for (const auto& rec : recs) CHECK(feasible_hops.count(rec.hop) == 1);
  fs::remove_all(dir);
}

TEST_CASE("a search killed by SIGKILL leaves a consistent archive, and --resume continues", "[search]") {
  const fs::path dir = temp_dir("kill");
  write_text(dir / "s.toml", quick_config(500, 1));
  const pid_t pid = spawn_search(dir, {"search", "s.toml", "--archive", "k.db", "--quiet"});
  const bool got = wait_for_solution(dir / "k.db");
  ::kill(pid, SIGKILL);
  int st = 0;
  ::waitpid(pid, &st, 0);
  REQUIRE(got);
  CHECK(WIFSIGNALED(st));
  {
    const auto a = ar::Archive::open(dir / "k.db", ar::OpenMode::read_only);
    CHECK(a.integrity_check());
    CHECK(a.count() >= 1);
  }
  const Run r = run_spiral("search s.toml --archive k.db --resume --hops 2 --quiet --hop-log resumed.jsonl", dir);
  INFO(r.err);
  REQUIRE(r.code == 0);
  // The resumed run counts its hops from 0 again, the first a solve from run 1's best.
  {
    std::ifstream log(dir / "resumed.jsonl");
    std::string line;
    REQUIRE(std::getline(log, line));
    CHECK(nlohmann::json::parse(line).at("hop") == 0);
  }
  const auto a = ar::Archive::open(dir / "k.db", ar::OpenMode::read_only);
  CHECK(a.integrity_check());
  const auto runs = a.runs();
  REQUIRE(runs.size() == 2);
  CHECK(runs[0].status == ar::RunStatus::interrupted);
  CHECK(runs[1].status == ar::RunStatus::finished);
  ar::Filter f;
  f.run_id = runs[1].id;
  f.order = ar::Order::id;
  const auto resumed = a.query(f);
  // Its first row need not be hop 0's: a later hop that lands on the same optimum
  // (a duplicate, archive/) replaces the row when it is heavier.
  REQUIRE(!resumed.empty());
  REQUIRE(resumed[0].parent_id.has_value());
  CHECK(a.get(*resumed[0].parent_id)->run_id == runs[0].id);  // resumed from run 1's best
  fs::remove_all(dir);
}

TEST_CASE("SIGINT stops a search cleanly and marks the run interrupted", "[search]") {
  const fs::path dir = temp_dir("int");
  write_text(dir / "s.toml", quick_config(500, 1));
  const pid_t pid = spawn_search(dir, {"search", "s.toml", "--archive", "i.db", "--quiet"});
  const bool got = wait_for_solution(dir / "i.db");
  ::kill(pid, SIGINT);
  int st = 0;
  ::waitpid(pid, &st, 0);
  REQUIRE(got);
  REQUIRE(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 130);
  const auto a = ar::Archive::open(dir / "i.db", ar::OpenMode::read_only);
  CHECK(a.integrity_check());
  const auto runs = a.runs();
  REQUIRE(runs.size() == 1);
  CHECK(runs[0].status == ar::RunStatus::interrupted);
  fs::remove_all(dir);
}

TEST_CASE("spiral search refuses bad configs with exit code 2 and creates no archive", "[search]") {
  const fs::path dir = temp_dir("bad");
  const std::string cfg = quick_config(4, 1);
  struct Case {
    std::string name, text, must_mention;
  };
  const std::vector<Case> cases = {
      {"unknown key", replace(cfg, "seed = 1\n", "seed = 1\nsede = 2\n"), "search.sede"},
      {"tof_min > tof_max", replace(cfg, "tof_min_days = 150.0", "tof_min_days = 700.0"), "window.tof_min_days"},
      {"negative seed", replace(cfg, "seed = 1\n", "seed = -1\n"), "search.seed"},
      {"bad distribution", replace(cfg, "distribution = \"pareto\"", "distribution = \"gauss\""),
       "search.distribution"},
      {"wrong type", replace(cfg, "step_days = [30.0, 30.0]", "step_days = \"thirty\""), "search.step_days"},
      {"short step_days", replace(cfg, "step_days = [30.0, 30.0]", "step_days = [30.0]"), "search.step_days"},
      {"missing window end", replace(cfg, "departure_max = \"2010-12-31\"\n", ""), "window.departure_max"},
      {"window reversed", replace(cfg, "departure_max = \"2010-12-31\"", "departure_max = \"2006-12-31\""),
       "window.departure_max"},
      {"rho out of range", replace(cfg, "rho_time_hop = 0.2", "rho_time_hop = 1.5"), "search.rho_time_hop"},
      {"zero concurrency", replace(cfg, "concurrency = 1", "concurrency = 0"), "search.concurrency"},
      {"status_seconds beyond a day", replace(cfg, "status_seconds = 5.0", "status_seconds = 1e10"),
       "search.status_seconds"},
      {"threads_per_solve unbounded", replace(cfg, "threads_per_solve = 1", "threads_per_solve = 100000"),
       "search.threads_per_solve"},
      {"archive_queue zero", replace(cfg, "status_seconds = 5.0", "status_seconds = 5.0\narchive_queue = 0"),
       "search.archive_queue"},
      {"migration interval zero",
       replace(cfg, "status_seconds = 5.0", "status_seconds = 5.0\nmigration_every_hops = 0"),
       "search.migration_every_hops = 0"},
      {"unknown migration policy",
       replace(cfg, "status_seconds = 5.0", "status_seconds = 5.0\nmigration = \"star\""), "search.migration"},
      {"stages beyond the memory limit", replace(cfg, "stages = 20", "stages = 100000000"), "transfer.stages"},
      {"wrong kind", replace(cfg, "kind = \"search\"", "kind = \"rendezvous\""), "problem.kind"},
      {"missing guess file", replace(cfg, "throttle = 0.0", "throttle = 0.0\nfile = \"missing.json\""),
       "initial_guess.file"},
      {"guess outside window", replace(cfg, "tof_days = 348.79", "tof_days = 100.0"), "initial_guess.tof_days"},
  };
  for (const auto& c : cases) {
    SECTION(c.name) {
      write_text(dir / "bad.toml", c.text);
      const Run r = run_spiral("search bad.toml --archive bad.db", dir);
      INFO(r.err);
      CHECK(r.code == 2);
      CHECK(r.err.find(c.must_mention) != std::string::npos);
      CHECK(!fs::exists(dir / "bad.db"));
    }
  }
  SECTION("malformed initial-guess file") {
    write_text(dir / "garbage.json", "{not json");
    write_text(dir / "bad.toml", replace(cfg, "throttle = 0.0", "throttle = 0.0\nfile = \"garbage.json\""));
    const Run r = run_spiral("search bad.toml --archive bad.db", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("garbage.json") != std::string::npos);
    CHECK(!fs::exists(dir / "bad.db"));
  }
  SECTION("negative --seed") {
    write_text(dir / "ok.toml", cfg);
    const Run r = run_spiral("search ok.toml --archive bad.db --seed -3", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("--seed") != std::string::npos);
    CHECK(!fs::exists(dir / "bad.db"));
  }
  SECTION("archive in a missing directory") {
    write_text(dir / "ok.toml", cfg);
    const Run r = run_spiral("search ok.toml --archive no-such-dir/a.db", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("no-such-dir") != std::string::npos);
  }
  SECTION("--resume without an archive") {
    write_text(dir / "ok.toml", cfg);
    const Run r = run_spiral("search ok.toml --archive bad.db --resume", dir);
    CHECK(r.code == 2);
    CHECK(!fs::exists(dir / "bad.db"));
  }
  SECTION("a hop log in a missing directory") {
    write_text(dir / "ok.toml", cfg);
    const Run r = run_spiral("search ok.toml --archive bad.db --hop-log no-such-dir/h.jsonl", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("--hop-log = no-such-dir/h.jsonl") != std::string::npos);
    CHECK(!fs::exists(dir / "bad.db"));
  }
  fs::remove_all(dir);
}

TEST_CASE("spiral archive refuses a missing or foreign file and leaves it untouched", "[search]") {
  const fs::path dir = temp_dir("foreign");
  const std::string text = "not an archive\nat all\n";
  write_text(dir / "notes.txt", text);
  for (const std::string cmd : {"best", "list", "show 1", "export 1 -o out.json"}) {
    const Run r = run_spiral("archive " + cmd + " --archive notes.txt", dir);
    CHECK(r.code == 2);
    CHECK(!r.err.empty());
    CHECK(read_text(dir / "notes.txt") == text);
  }
  CHECK(!fs::exists(dir / "out.json"));
  const Run m = run_spiral("archive best --archive missing.db", dir);
  CHECK(m.code == 2);
  CHECK(m.err.find("missing.db") != std::string::npos);
  CHECK(!fs::exists(dir / "missing.db"));
  fs::remove_all(dir);
}

TEST_CASE("a search survives a client holding the archive's lock longer than its busy timeout", "[search][faults]") {
  const fs::path dir = temp_dir("lock");
  write_text(dir / "s.toml", with_status_every(quick_config(4, 1), "0.2"));
  const pid_t pid = spawn_search(dir, {"search", "s.toml", "--archive", "l.db"});
  REQUIRE(wait_for_solution(dir / "l.db"));
  {
    spiral_test::LockHolder lock(dir / "l.db");
    // Held until a verified result is waiting for it, then 1 s more (the search waits 0.25 s per try).
    const bool queued = wait_for_text(dir / "bg.out", "ARCHIVE BUSY");
    std::this_thread::sleep_for(std::chrono::seconds(1));
    lock.release();
    CHECK(queued);
  }
  const int st = wait_status(pid);
  const std::string out = read_text(dir / "bg.out");
  INFO(out);
  REQUIRE(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 0);
  require_none_lost(dir / "l.db", out);
  const auto a = ar::Archive::open(dir / "l.db", ar::OpenMode::read_only);
  CHECK(a.runs().at(0).status == ar::RunStatus::finished);
  fs::remove_all(dir);
}

TEST_CASE("a search whose archive stays locked gives up after archive_retry_minutes with exit 4", "[search][faults]") {
  const fs::path dir = temp_dir("giveup");
  // 1.2 s of refusals, then the search stops and says how many results were not archived.
  write_text(dir / "s.toml", replace(quick_config(500, 1), "status_seconds = 5.0",
                                     "status_seconds = 5.0\narchive_retry_minutes = 0.02"));
  const pid_t pid = spawn_search(dir, {"search", "s.toml", "--archive", "g.db", "--quiet"});
  REQUIRE(wait_for_solution(dir / "g.db"));
  spiral_test::LockHolder lock(dir / "g.db");
  const int st = wait_status(pid);
  lock.release();
  const std::string out = read_text(dir / "bg.out");
  INFO(out);
  REQUIRE(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 4);
  CHECK(out.find("verified solution(s) were not archived") != std::string::npos);
  const auto a = ar::Archive::open(dir / "g.db", ar::OpenMode::read_only);
  CHECK(a.integrity_check());
  CHECK(a.count() >= 1);
  fs::remove_all(dir);
}

namespace {
// A size-limited tmpfs mounted for one test, or nothing where mounting is not allowed.
struct SmallFileSystem {
  fs::path at;
  bool mounted = false;
  SmallFileSystem(const fs::path& where, const std::string& size) : at(where) {
    fs::create_directories(at);
    mounted = ::mount("tmpfs", at.c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0;
  }
  ~SmallFileSystem() {
    if (mounted) ::umount2(at.c_str(), MNT_DETACH);
  }
  SmallFileSystem(const SmallFileSystem&) = delete;
  SmallFileSystem& operator=(const SmallFileSystem&) = delete;
};

// Removes a test's directory when it goes out of scope, on every exit path.
struct RemovedAtEnd {
  fs::path dir;
  ~RemovedAtEnd() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

// Fills the file system holding `file` until a write fails (ENOSPC).
void fill(const fs::path& file) {
  const int fd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  REQUIRE(fd >= 0);
  const std::string block(4096, 'x');
  while (::write(fd, block.data(), block.size()) > 0) {
  }
  ::close(fd);
}
}  // namespace

TEST_CASE("a search on a full disk keeps searching and writes its queue once space returns", "[search][faults]") {
  const fs::path dir = temp_dir("full");
  const RemovedAtEnd cleanup{dir};  // declared first: removed after the tmpfs is unmounted
  SmallFileSystem small(dir / "mnt", "3m");
  if (!small.mounted) {
    WARN("skipped: cannot mount a size-limited tmpfs here (needs CAP_SYS_ADMIN): " << std::strerror(errno));
    return;
  }
  const fs::path db = small.at / "f.db";
  write_text(dir / "s.toml", with_status_every(quick_config(4, 1), "0.2"));
  const pid_t pid = spawn_search(dir, {"search", "s.toml", "--archive", db.string()});
  REQUIRE(wait_for_solution(db));
  fill(small.at / "filler");
  const bool full = wait_for_text(dir / "bg.out", "ARCHIVE FULL");
  std::this_thread::sleep_for(std::chrono::seconds(1));
  {
    const auto a = ar::Archive::open(db, ar::OpenMode::read_only);
    CHECK(a.integrity_check());  // intact while full
  }
  fs::remove(small.at / "filler");
  const int st = wait_status(pid);
  const std::string out = read_text(dir / "bg.out");
  INFO(out);
  CHECK(full);
  REQUIRE(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 0);
  require_none_lost(db, out);
  const auto a = ar::Archive::open(db, ar::OpenMode::read_only);
  CHECK(a.runs().at(0).status == ar::RunStatus::finished);
}

TEST_CASE("SIGTERM, SIGHUP and SIGINT with K = 2 stop a search cleanly, with 143, 129 and 130", "[search][faults]") {
  // With K = 2 the results of the batch that finished beside a cancelled solve are archived too.
  for (const auto& [sig, code, k] : {std::tuple{SIGTERM, 143, 1}, std::tuple{SIGHUP, 129, 1}, std::tuple{SIGINT, 130, 2}}) {
    INFO("signal " << sig << ", K = " << k);
    const fs::path dir = temp_dir("sig" + std::to_string(sig));
    write_text(dir / "s.toml", quick_config(500, k));
    const pid_t pid = spawn_search(dir, {"search", "s.toml", "--archive", "t.db"});
    REQUIRE(wait_for_solution(dir / "t.db"));
    const auto t0 = std::chrono::steady_clock::now();
    ::kill(pid, sig);
    const int st = wait_status(pid);
    const std::string out = read_text(dir / "bg.out");
    INFO(out);
    REQUIRE(WIFEXITED(st));
    CHECK(WEXITSTATUS(st) == code);
    CHECK(std::chrono::steady_clock::now() - t0 < std::chrono::seconds(20));
    require_none_lost(dir / "t.db", out);
    const auto a = ar::Archive::open(dir / "t.db", ar::OpenMode::read_only);
    CHECK(a.runs().at(0).status == ar::RunStatus::interrupted);
    fs::remove_all(dir);
  }
}

TEST_CASE("SIGINT abandons a CRTBP search's solve in flight and ends the run interrupted", "[search][faults][crtbp]") {
  const fs::path dir = temp_dir("crtbp_int");
  // DADDy's Lyapunov transfer on 600 stages: its cold start takes 25 s on one thread
  // (CHANGELOG.md), so a signal 2 s in lands inside the first solve.
  write_text(dir / "s.toml", "extends = \"" + std::string(SPIRAL_SOURCE_DIR) +
                                 "/configs/crtbp_daddy_lyapunov.toml\"\n[search]\nseed = 1\nmax_hops = 5\n");
  const pid_t pid = spawn_search(dir, {"search", "s.toml", "--archive", "c.db"});
  REQUIRE(wait_for_text(dir / "bg.out", "Spiral search over the controls"));
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const auto t0 = std::chrono::steady_clock::now();
  ::kill(pid, SIGINT);
  const int st = wait_status(pid);
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string out = read_text(dir / "bg.out");
  INFO(out);
  REQUIRE(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 130);
  // One DDP iteration on 600 stages takes about 13 ms; 5 s allows for a loaded machine and
  // a re-integration in flight, and is far below what is left of the 25-s solve.
  CHECK(waited < 5.0);
  CHECK_THAT(out, Catch::Contains("interrupted (SIGINT)"));
  const auto a = ar::Archive::open(dir / "c.db", ar::OpenMode::read_only);
  CHECK(a.integrity_check());
  CHECK(a.count() == 0);  // the abandoned solve is not a result
  CHECK(a.runs().at(0).status == ar::RunStatus::interrupted);
  fs::remove_all(dir);
}

TEST_CASE("a second SIGINT ends a search at once, and the next writer marks its run interrupted", "[search][faults]") {
  const fs::path dir = temp_dir("int2");
  write_text(dir / "s.toml", quick_config(500, 1));
  const pid_t pid = spawn_search(dir, {"search", "s.toml", "--archive", "i.db", "--quiet"});
  REQUIRE(wait_for_solution(dir / "i.db"));
  ::kill(pid, SIGINT);
  ::kill(pid, SIGINT);
  const int st = wait_status(pid);
  CHECK(((WIFSIGNALED(st) && WTERMSIG(st) == SIGINT) || (WIFEXITED(st) && WEXITSTATUS(st) == 130)));
  {
    const auto a = ar::Archive::open(dir / "i.db", ar::OpenMode::read_only);
    CHECK(a.integrity_check());
  }
  const Run r = run_spiral("search s.toml --archive i.db --resume --hops 1 --quiet", dir);
  INFO(r.err);
  CHECK(r.code == 0);
  const auto a = ar::Archive::open(dir / "i.db", ar::OpenMode::read_only);
  const auto runs = a.runs();
  REQUIRE(runs.size() == 2);
  CHECK(runs[0].status == ar::RunStatus::interrupted);
  CHECK(runs[1].status == ar::RunStatus::finished);
  fs::remove_all(dir);
}

TEST_CASE("a closed stdout (SIGPIPE) does not stop a search", "[search][faults]") {
  const fs::path dir = temp_dir("pipe");
  write_text(dir / "s.toml", with_status_every(quick_config(2, 1), "0.1"));
  int fds[2];
  REQUIRE(::pipe(fds) == 0);
  ::close(fds[0]);  // `| head` that has already exited
  const pid_t pid = spawn_search(dir, {"search", "s.toml", "--archive", "p.db"}, fds[1]);
  ::close(fds[1]);
  const int st = wait_status(pid);
  INFO(read_text(dir / "bg.out"));
  REQUIRE(WIFEXITED(st));
  CHECK(WEXITSTATUS(st) == 0);
  const auto a = ar::Archive::open(dir / "p.db", ar::OpenMode::read_only);
  CHECK(a.runs().at(0).status == ar::RunStatus::finished);
  CHECK(a.count() >= 1);
  fs::remove_all(dir);
}

TEST_CASE("an archive in a read-only directory is readable by an unprivileged user, and reads write nothing",
          "[search][faults]") {
  const fs::path dir = temp_dir("ro");
  write_text(dir / "s.toml", quick_config(1, 1));
  REQUIRE(run_spiral("search s.toml --archive a.db --quiet", dir).code == 0);
  fs::create_directories(dir / "out");
  fs::permissions(dir, fs::perms::owner_all | fs::perms::group_read | fs::perms::group_exec |
                           fs::perms::others_read | fs::perms::others_exec);
  fs::permissions(dir / "out", fs::perms::all);
  // As root, drop to `nobody`; as anyone else the directory is read-only already.
  std::string as;
  if (::geteuid() == 0) {
    if (std::system("setpriv --reuid=65534 --regid=65534 --clear-groups true") != 0) {
      WARN("skipped: cannot run as an unprivileged user (setpriv)");
      fs::remove_all(dir);
      return;
    }
    as = "setpriv --reuid=65534 --regid=65534 --clear-groups ";
  } else {
    fs::permissions(dir, fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                             fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
  }
  auto sh = [&](const std::string& args) {
    const std::string cmd = "cd '" + dir.string() + "' && " + as + "'" + SPIRAL_BINARY + "' " + args +
                            " >'" + (dir / "out" / "o.txt").string() + "' 2>&1";
    const int st = std::system(cmd.c_str());
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  };
  CHECK(sh("archive list --archive a.db") == 0);
  CHECK(sh("archive best --archive a.db") == 0);
  CHECK(sh("archive export 1 --archive a.db -o out/e.json") == 0);
  CHECK(!fs::exists(dir / "a.db-wal"));
  CHECK(!fs::exists(dir / "a.db-shm"));
  // A writer cannot work there: bad input, exit 2, naming the directory.
  CHECK(sh("search s.toml --archive a.db --hops 1 --quiet") == 2);
  CHECK(read_text(dir / "out" / "o.txt").find("not writable") != std::string::npos);
  CHECK(sh("search s.toml --archive new.db --hops 1 --quiet") == 2);
  CHECK(!fs::exists(dir / "a.db-wal"));
  CHECK(!fs::exists(dir / "a.db-shm"));
  fs::permissions(dir, fs::perms::owner_all);
  // An exported solution carries its run's config text again.
  const auto j = nlohmann::json::parse(read_text(dir / "out" / "e.json"));
  CHECK(j.at("config").get<std::string>().find("kind = \"search\"") != std::string::npos);
  // As root too: a read leaves no -wal or -shm.
  CHECK(run_spiral("archive list --archive a.db", dir).code == 0);
  CHECK(!fs::exists(dir / "a.db-wal"));
  CHECK(!fs::exists(dir / "a.db-shm"));
  fs::remove_all(dir);
}

TEST_CASE("spiral archive: bad filters and paths are bad input (exit 2)", "[search]") {
  const fs::path dir = temp_dir("filters");
  write_text(dir / "s.toml", quick_config(1, 1));
  // A file name, never an SQLite URI.
  REQUIRE(run_spiral("search s.toml --archive file:u.db --quiet", dir).code == 0);
  CHECK(fs::is_regular_file(dir / "file:u.db"));
  for (const std::string bad : {"--limit -1", "--limit 0", "--tof-min nan", "--tof-max inf", "--min-mass nan",
                                "--run 0"}) {
    const Run r = run_spiral("archive list --archive file:u.db " + bad, dir);
    INFO(bad << ": " << r.err);
    CHECK(r.code == 2);
    CHECK(r.err.find(bad.substr(0, bad.find(' '))) != std::string::npos);
  }
  CHECK(run_spiral("archive list --archive file:u.db --limit 1", dir).code == 0);
  CHECK(run_spiral("archive list --archive no-such-dir/a.db", dir).code == 2);
  fs::remove_all(dir);
}

TEST_CASE("spiral search --shard i/N searches its part of the window, and spiral archive merge joins the shards",
          "[search][merge]") {
  const fs::path dir = temp_dir("shard");
  write_text(dir / "s.toml", quick_config(2, 1));
  for (int i = 1; i <= 2; ++i) {
    const Run r = run_spiral("search s.toml --quiet --shard " + std::to_string(i) + "/2 --archive s" +
                                 std::to_string(i) + ".db",
                             dir);
    INFO(r.err);
    REQUIRE(r.code <= 1);  // 1: no feasible solution in that part (then nothing to check)
  }
  // The window of earth_mars_search.toml: departures 2007-01-01 to 2010-12-31 (TDB).
  const double lo = 2454101.5, hi = 2455561.5, mid = 0.5 * (lo + hi);
  std::size_t total = 0;
  for (int i = 1; i <= 2; ++i) {
    const auto a = ar::Archive::open(dir / ("s" + std::to_string(i) + ".db"), ar::OpenMode::read_only);
    const auto runs = a.runs();
    REQUIRE(runs.size() == 1);
    CHECK(runs[0].seed == static_cast<std::uint64_t>(i));  // seed 1 + i - 1
    CHECK(runs[0].notes.find("shard " + std::to_string(i) + "/2") != std::string::npos);
    for (const auto& rec : a.query()) {
      CHECK(rec.t0_jd >= (i == 1 ? lo : mid) - 1e-6);
      CHECK(rec.t0_jd <= (i == 1 ? mid : hi) + 1e-6);
    }
    total += static_cast<std::size_t>(a.count());
  }
  const Run m = run_spiral("archive merge s1.db s2.db -o all.db", dir);
  INFO(m.err);
  REQUIRE(m.code == 0);
  {
    const auto all = ar::Archive::open(dir / "all.db", ar::OpenMode::read_only);
    CHECK(all.integrity_check());
    CHECK(all.runs().size() == 2);
    CHECK(static_cast<std::size_t>(all.count()) == total);
  }
  // Again: nothing new. Bad input: exit 2, nothing written.
  CHECK(run_spiral("archive merge s1.db s2.db -o all.db", dir).out.find("0 solution(s) copied") != std::string::npos);
  write_text(dir / "notes.txt", "not an archive");
  for (const std::string& args : {std::string("archive merge s1.db notes.txt -o x.db"),
                                  std::string("archive merge s1.db missing.db -o x.db"),
                                  std::string("archive merge s1.db -o s1.db")}) {
    INFO(args);
    const Run r = run_spiral(args, dir);
    CHECK(r.code == 2);
    CHECK_FALSE(fs::exists(dir / "x.db"));
  }
  for (const char* text : {"3/2", "0/2", "1/0", "a/b", "2", "1/2/3"}) {
    const std::string shard = text;
    INFO(shard);
    const Run r = run_spiral("search s.toml --quiet --shard " + shard + " --archive bad.db", dir);
    CHECK(r.code == 2);
    CHECK(r.err.find("--shard = " + shard) != std::string::npos);
    CHECK_FALSE(fs::exists(dir / "bad.db"));
  }
  fs::remove_all(dir);
}
