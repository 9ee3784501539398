// Tests of the SQLite solution archive: round trips, refusal of foreign
// files without touching them, filters, refusal of non-finite values, a
// simulated full disk, SIGKILL mid-insert, and concurrent writers.
#include <catch2/catch.hpp>

#include <sqlite3.h>
#include <fcntl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <latch>
#include <limits>
#include <set>
#include <sstream>
#include <thread>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "archive_fixtures.hpp"
#include "spiral/archive/archive.hpp"

namespace fs = std::filesystem;
using namespace spiral::archive;
using Kind = ArchiveError::Kind;
using spiral_test::error_of;
using spiral_test::make_record;
using spiral_test::make_run;
using spiral_test::raw_exec;
using spiral_test::read_bytes;
using spiral_test::TempDir;
using spiral_test::write_bytes;

namespace {

bool read_full(int fd, void* buf, std::size_t n) {
  auto* p = static_cast<char*>(buf);
  while (n > 0) {
    const ssize_t got = read(fd, p, n);
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) return false;
    p += got;
    n -= static_cast<std::size_t>(got);
  }
  return true;
}

bool write_full(int fd, const void* buf, std::size_t n) {
  const auto* p = static_cast<const char*>(buf);
  while (n > 0) {
    const ssize_t put = write(fd, p, n);
    if (put < 0 && errno == EINTR) continue;
    if (put <= 0) return false;
    p += put;
    n -= static_cast<std::size_t>(put);
  }
  return true;
}

void require_refused_unchanged(const fs::path& p, Kind expected, const std::string& message_part) {
  const std::string before = read_bytes(p);
  for (auto mode : {OpenMode::open_or_create, OpenMode::open_existing, OpenMode::read_only,
                    OpenMode::create_new}) {
    const auto e = error_of([&] { (void)Archive::open(p, mode); });
    REQUIRE(e);
    INFO(e->what());
    CHECK(e->kind() == (mode == OpenMode::create_new ? Kind::already_exists : expected));
    if (mode != OpenMode::create_new) CHECK(std::string(e->what()).find(message_part) != std::string::npos);
    CHECK(read_bytes(p) == before);
  }
}

}  // namespace

TEST_CASE("archive: a full record survives close and reopen unchanged", "[archive]") {
  TempDir dir;
  const auto path = dir.path / "a.db";
  // Irregular spacing, key order, escapes and a double needing 17 digits:
  // the archive must store the text itself, not a re-serialization.
  const std::string json_text =
      "{ \"z\": [1.0000000000000002, -0.0, 3e-310],\n  \"a\":{\"name\":\"\\u03c8 \xE2\x80\x96\",\"n\":null} }";
  RunInfo run = make_run("first run");
  run.seed = std::numeric_limits<std::uint64_t>::max();  // the top bit must survive the int64 column
  SolutionRecord first = make_record(0, 0);
  first.solution_json = json_text;
  SolutionRecord second = make_record(0, 7);
  second.created_at = "2024-03-01T10:20:30.456Z";
  second.synodic_hop = true;
  second.perturbation = "cauchy";
  std::int64_t run_id = 0;
  {
    auto a = Archive::open(path, OpenMode::create_new);
    run_id = a.begin_run(run);
    first.run_id = second.run_id = run_id;
    first.id = a.insert_solution(first);
    second.parent_id = first.id;
    second.id = a.insert_solution(second);
    a.end_run(run_id, RunStatus::finished);
  }
  auto a = Archive::open(path, OpenMode::open_existing);
  CHECK(a.count() == 2);
  CHECK(a.integrity_check());

  auto got1 = a.get(first.id);
  REQUIRE(got1);
  CHECK_FALSE(got1->created_at.empty());
  first.created_at = got1->created_at;  // filled in by the archive
  CHECK(*got1 == first);
  CHECK(got1->solution_json == json_text);
  CHECK(nlohmann::json::parse(got1->solution_json).dump() == nlohmann::json::parse(json_text).dump());
  CHECK_FALSE(got1->parent_id);

  auto got2 = a.get(second.id);
  REQUIRE(got2);
  CHECK(*got2 == second);
  CHECK(got2->parent_id == first.id);
  CHECK_FALSE(a.get(second.id + 100));

  auto r = a.get_run(run_id);
  REQUIRE(r);
  CHECK(r->config_text == run.config_text);
  CHECK(r->seed == run.seed);
  CHECK(r->program_version == run.program_version);
  CHECK(r->notes == run.notes);
  CHECK(r->status == RunStatus::finished);
  CHECK(r->ended_at);
  CHECK_FALSE(r->started_at.empty());
  CHECK_FALSE(r->hostname.empty());
  CHECK(r->pid == static_cast<std::int64_t>(getpid()));
  CHECK(a.runs().size() == 1);
}

TEST_CASE("archive: another schema version is refused and the file left unchanged", "[archive]") {
  TempDir dir;
  // URI metacharacters in the name: the check must still find the file.
  const auto path = dir.path / "v99 ?#%.db";
  {
    auto a = Archive::open(path);
    auto run = a.begin_run(make_run());
    a.insert_solution(make_record(run, 0));
    a.end_run(run, RunStatus::finished);
  }
  raw_exec(path, "UPDATE meta SET value = '99' WHERE key = 'schema_version'");
  REQUIRE_FALSE(fs::exists(dir.path / "v99 ?#%.db-wal"));  // checkpointed and removed by the last close
  require_refused_unchanged(path, Kind::incompatible_version, "schema version 99");
  // Checked without leaving WAL side files behind the refused file.
  CHECK_FALSE(fs::exists(dir.path / "v99 ?#%.db-wal"));
  CHECK_FALSE(fs::exists(dir.path / "v99 ?#%.db-shm"));
}

TEST_CASE("archive: files that are not SQLite are refused and left unchanged", "[archive]") {
  TempDir dir;
  SECTION("a short text file") {
    write_bytes(dir.path / "t.txt", "[problem]\nname = 1\n");
    require_refused_unchanged(dir.path / "t.txt", Kind::not_an_archive, "not an SQLite database");
  }
  SECTION("a text file longer than an SQLite header") {
    write_bytes(dir.path / "t.txt", std::string(5000, 'x'));
    require_refused_unchanged(dir.path / "t.txt", Kind::not_an_archive, "not an SQLite database");
  }
  SECTION("an empty file") {
    write_bytes(dir.path / "e.db", "");
    require_refused_unchanged(dir.path / "e.db", Kind::not_an_archive, "empty");
    CHECK(fs::file_size(dir.path / "e.db") == 0);
  }
  SECTION("Spiral's header over a corrupt body") {
    const auto good = dir.path / "good.db";
    { auto a = Archive::open(good); }
    std::string bytes = read_bytes(good).substr(0, 100) + std::string(8000, '\x5a');
    write_bytes(dir.path / "bad.db", bytes);
    const std::string before = read_bytes(dir.path / "bad.db");
    for (auto mode : {OpenMode::open_or_create, OpenMode::open_existing, OpenMode::read_only}) {
      const auto e = error_of([&] { (void)Archive::open(dir.path / "bad.db", mode); });
      REQUIRE(e);
      CHECK(read_bytes(dir.path / "bad.db") == before);
    }
  }
  // Nothing may have been created beside the refused files.
  for (const auto& entry : fs::directory_iterator(dir.path)) {
    const auto name = entry.path().filename().string();
    CHECK(name.find("-journal") == std::string::npos);
  }
}

TEST_CASE("archive: a foreign SQLite database is refused and left unchanged", "[archive]") {
  TempDir dir;
  const auto path = dir.path / "foreign.db";
  SECTION("no application id") {
    raw_exec(path, "PRAGMA journal_mode = WAL; CREATE TABLE runs (id INTEGER); INSERT INTO runs VALUES (1);");
    require_refused_unchanged(path, Kind::not_an_archive, "not a Spiral archive");
    // Refused from the header alone: SQLite never opened it, made no WAL.
    CHECK_FALSE(fs::exists(dir.path / "foreign.db-wal"));
    CHECK_FALSE(fs::exists(dir.path / "foreign.db-shm"));
  }
  SECTION("Spiral's application id but no meta table") {
    raw_exec(path, "PRAGMA journal_mode = WAL; PRAGMA application_id = " + std::to_string(kApplicationId) +
                       "; CREATE TABLE solutions (x);");
    require_refused_unchanged(path, Kind::not_an_archive, "no meta table");
    CHECK_FALSE(fs::exists(dir.path / "foreign.db-wal"));
    CHECK_FALSE(fs::exists(dir.path / "foreign.db-shm"));
  }
}

TEST_CASE("archive: open modes", "[archive]") {
  TempDir dir;
  const auto path = dir.path / "m.db";
  for (auto mode : {OpenMode::open_existing, OpenMode::read_only}) {
    const auto e = error_of([&] { (void)Archive::open(path, mode); });
    REQUIRE(e);
    CHECK(e->kind() == Kind::not_found);
    CHECK_FALSE(fs::exists(path));
  }
  std::int64_t id = 0;
  {
    auto a = Archive::open(path, OpenMode::create_new);
    auto run = a.begin_run(make_run());
    id = a.insert_solution(make_record(run, 3));
    a.end_run(run, RunStatus::finished);
  }
  const auto e = error_of([&] { (void)Archive::open(path, OpenMode::create_new); });
  REQUIRE(e);
  CHECK(e->kind() == Kind::already_exists);

  auto ro = Archive::open(path, OpenMode::read_only);
  CHECK(ro.read_only());
  CHECK(ro.count() == 1);
  CHECK(ro.get(id));
  const auto w = error_of([&] { ro.insert_solution(make_record(1, 4)); });
  REQUIRE(w);
  CHECK(w->kind() == Kind::read_only);
  CHECK(error_of([&] { ro.begin_run(make_run()); }));
  CHECK(ro.count() == 1);
}

TEST_CASE("archive: filters and ordering match a brute-force selection", "[archive]") {
  TempDir dir;
  auto a = Archive::open(dir.path / "f.db");
  const auto run_a = a.begin_run(make_run("A"));
  const auto run_b = a.begin_run(make_run("B"));
  std::vector<SolutionRecord> all;
  for (int i = 0; i < 40; ++i) {
    auto r = make_record(i % 2 ? run_b : run_a, i);
    r.t0_jd = 2460000.5 + 10.0 * i;
    r.tof_days = 100.0 + 37.0 * (i % 7);
    r.tf_jd = r.t0_jd + r.tof_days;
    r.final_mass_kg = 1000.0 + 3.5 * ((i * 7919) % 23);  // repeats, so ties are exercised
    r.objective = static_cast<double>((i * 31) % 17) + 0.01 * i;
    r.id = a.insert_solution(r);
    r.created_at = a.get(r.id)->created_at;
    all.push_back(r);
  }

  auto expect = [&](const Filter& f) {
    std::vector<SolutionRecord> out;
    for (const auto& r : all) {
      if (f.run_id && r.run_id != *f.run_id) continue;
      if (f.t0_jd.min && r.t0_jd < *f.t0_jd.min) continue;
      if (f.t0_jd.max && r.t0_jd > *f.t0_jd.max) continue;
      if (f.tof_days.min && r.tof_days < *f.tof_days.min) continue;
      if (f.tof_days.max && r.tof_days > *f.tof_days.max) continue;
      if (f.min_mass_kg && r.final_mass_kg < *f.min_mass_kg) continue;
      out.push_back(r);
    }
    auto key = [&](const SolutionRecord& r) {
      switch (f.order) {
        case Order::objective: return r.objective;
        case Order::final_mass_desc: return -r.final_mass_kg;
        case Order::departure: return r.t0_jd;
        case Order::tof: return r.tof_days;
        case Order::id: return static_cast<double>(r.id);
      }
      return 0.0;
    };
    std::stable_sort(out.begin(), out.end(), [&](const auto& x, const auto& y) { return key(x) < key(y); });
    if (f.limit && out.size() > *f.limit) out.resize(*f.limit);
    return out;
  };
  auto check = [&](const Filter& f) {
    const auto got = a.query(f);
    const auto want = expect(f);
    CHECK(got == want);
    Filter unlimited = f;  // count ignores limit
    unlimited.limit.reset();
    CHECK(a.count(f) == static_cast<std::int64_t>(expect(unlimited).size()));
    return got.size();
  };

  for (auto order : {Order::objective, Order::final_mass_desc, Order::departure, Order::tof, Order::id}) {
    Filter f;
    f.order = order;
    CHECK(check(f) == all.size());
  }

  SECTION("best by final mass and by objective") {
    Filter f;
    f.order = Order::final_mass_desc;
    const auto best = a.best(f);
    REQUIRE(best);
    const double max_mass =
        std::max_element(all.begin(), all.end(), [](auto& x, auto& y) { return x.final_mass_kg < y.final_mass_kg; })
            ->final_mass_kg;
    CHECK(best->final_mass_kg == max_mass);
    CHECK(*best == expect(f).front());  // lowest id among equal masses
    const auto best_obj = a.best();
    REQUIRE(best_obj);
    for (const auto& r : all) CHECK(best_obj->objective <= r.objective);
  }
  SECTION("departure window, inclusive bounds") {
    Filter f;
    f.t0_jd = {all[5].t0_jd, all[12].t0_jd};
    f.order = Order::departure;
    CHECK(check(f) == 8);
  }
  SECTION("TOF range") {
    Filter f;
    f.tof_days = {137.0, 211.0};
    f.order = Order::tof;
    CHECK(check(f) > 0);
    for (const auto& r : a.query(f)) CHECK((r.tof_days >= 137.0 && r.tof_days <= 211.0));
  }
  SECTION("minimum mass") {
    Filter f;
    f.min_mass_kg = 1040.0;
    CHECK(check(f) > 0);
    CHECK(check(f) < all.size());
  }
  SECTION("run, window, mass and limit combined") {
    Filter f;
    f.run_id = run_b;
    f.t0_jd.min = all[4].t0_jd;
    f.min_mass_kg = 1020.0;
    f.order = Order::final_mass_desc;
    f.limit = 3;
    CHECK(check(f) == 3);
    f.limit.reset();
    CHECK(check(f) > 3);
  }
  SECTION("listing without the solution documents") {
    Filter f;
    f.with_solution_json = false;
    f.order = Order::id;
    const auto got = a.query(f);
    REQUIRE(got.size() == all.size());
    for (std::size_t i = 0; i < got.size(); ++i) {
      CHECK(got[i].solution_json.empty());
      auto r = all[i];
      r.solution_json.clear();
      CHECK(got[i] == r);
    }
  }
  SECTION("no match, and a NaN bound") {
    Filter f;
    f.min_mass_kg = 1e9;
    CHECK_FALSE(a.best(f));
    CHECK(a.count(f) == 0);
    f.min_mass_kg = std::nan("");
    CHECK(error_of([&] { (void)a.query(f); }));
  }
}

TEST_CASE("archive: NaN and Inf never reach the archive", "[archive]") {
  TempDir dir;
  const auto path = dir.path / "n.db";
  auto a = Archive::open(path);
  const auto run = a.begin_run(make_run());
  a.insert_solution(make_record(run, 0));
  const std::pair<const char*, double SolutionRecord::*> fields[] = {
      {"wall_time_s", &SolutionRecord::wall_time_s},   {"objective", &SolutionRecord::objective},
      {"final_mass_kg", &SolutionRecord::final_mass_kg}, {"t0_jd", &SolutionRecord::t0_jd},
      {"tf_jd", &SolutionRecord::tf_jd},               {"tof_days", &SolutionRecord::tof_days},
      {"constraint_norm", &SolutionRecord::constraint_norm}, {"solve_time_s", &SolutionRecord::solve_time_s}};
  const double bad[] = {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
                        -std::numeric_limits<double>::infinity()};
  for (const auto& [name, field] : fields) {
    for (double v : bad) {
      auto r = make_record(run, 1);
      r.*field = v;
      const auto e = error_of([&] { a.insert_solution(r); });
      REQUIRE(e);
      INFO(e->what());
      CHECK(e->kind() == Kind::invalid_record);
      CHECK(std::string(e->what()).find(name) != std::string::npos);  // refused before SQLite, by name
    }
  }
  CHECK(a.count() == 1);
  CHECK(a.integrity_check());

  // The schema refuses them too, should another program write to the file.
  sqlite3* db = nullptr;
  REQUIRE(sqlite3_open(path.c_str(), &db) == SQLITE_OK);
  sqlite3_busy_timeout(db, 5000);
  sqlite3_stmt* s = nullptr;
  REQUIRE(sqlite3_prepare_v2(db,
                             "INSERT INTO solutions (run_id, hop, wall_time_s, objective, final_mass_kg, t0_jd, "
                             "tf_jd, tof_days, constraint_norm, ddp_iterations, solve_time_s, perturbation, "
                             "synodic_hop, created_at, solution_json) VALUES (?1, 0, 0, ?2, 1, 1, 2, 1, 0, 0, 0, "
                             "'initial', 0, 'now', '{}')",
                             -1, &s, nullptr) == SQLITE_OK);
  auto raw_insert = [&](double objective) {
    sqlite3_reset(s);
    sqlite3_bind_int64(s, 1, run);
    sqlite3_bind_double(s, 2, objective);
    return sqlite3_step(s);
  };
  CHECK(raw_insert(std::numeric_limits<double>::infinity()) == SQLITE_CONSTRAINT);
  CHECK(raw_insert(-std::numeric_limits<double>::infinity()) == SQLITE_CONSTRAINT);
  CHECK(raw_insert(std::numeric_limits<double>::quiet_NaN()) == SQLITE_CONSTRAINT);
  CHECK(raw_insert(-123.5) == SQLITE_DONE);  // the same statement is otherwise valid
  sqlite3_finalize(s);
  sqlite3_close(db);
  CHECK(a.count() == 2);
}

TEST_CASE("archive: malformed records are refused", "[archive]") {
  TempDir dir;
  auto a = Archive::open(dir.path / "bad.db");
  const auto run = a.begin_run(make_run());
  auto refused = [&](auto&& mutate) {
    auto r = make_record(run, 1);
    mutate(r);
    const auto e = error_of([&] { a.insert_solution(r); });
    REQUIRE(e);
    INFO(e->what());
    CHECK(e->kind() == Kind::invalid_record);
  };
  refused([](SolutionRecord& r) { r.solution_json = "{\"x\": [1, 2"; });
  refused([](SolutionRecord& r) { r.solution_json = ""; });
  refused([](SolutionRecord& r) { r.solution_json = "{\"x\": 1e999}"; });
  refused([](SolutionRecord& r) { r.hop = -1; });
  refused([](SolutionRecord& r) { r.ddp_iterations = -3; });
  refused([](SolutionRecord& r) { r.constraint_norm = -1e-3; });
  refused([](SolutionRecord& r) { r.run_id = 999; });     // no such run
  refused([](SolutionRecord& r) { r.parent_id = 999; });  // no such parent
  CHECK(a.count() == 0);
  CHECK(a.integrity_check());
  CHECK(a.insert_solution(make_record(run, 1)) > 0);
}

TEST_CASE("archive: a full disk fails one insert cleanly", "[archive]") {
  TempDir dir;
  const auto path = dir.path / "full.db";
  auto a = Archive::open(path);
  const auto run = a.begin_run(make_run());
  for (int i = 0; i < 10; ++i) a.insert_solution(make_record(run, i));
  Filter all;
  all.order = Order::id;
  const auto before = a.query(all);

  // No room beyond the current pages: a 200 kB solution cannot fit.
  const auto size = a.size_bytes();
  CHECK(a.set_size_limit(size) == size);
  auto big = make_record(run, 10);
  big.solution_json = nlohmann::json{{"blob", std::string(200'000, 'q')}}.dump();
  const auto e = error_of([&] { a.insert_solution(big); });
  REQUIRE(e);
  INFO(e->what());
  CHECK(e->kind() == Kind::disk_full);
  CHECK((e->sqlite_code() & 0xff) == SQLITE_FULL);

  CHECK(a.count() == 10);
  CHECK(a.query(all) == before);
  CHECK(a.integrity_check());

  // Space again: the archive is usable and the next insert lands.
  CHECK(a.set_size_limit(std::nullopt) > size);
  const auto id = a.insert_solution(big);
  CHECK(a.count() == 11);
  CHECK(a.get(id)->solution_json == big.solution_json);
  a.end_run(run, RunStatus::finished);

  auto b = Archive::open(path, OpenMode::open_existing);
  CHECK(b.count() == 11);
  CHECK(b.integrity_check());
}

TEST_CASE("archive: SIGKILL during inserts leaves only complete rows", "[archive][process]") {
  TempDir dir;
  const auto path = dir.path / "killed.db";
  int started[2];
  REQUIRE(pipe(started) == 0);
  std::fflush(nullptr);
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    close(started[0]);
    try {
      auto a = Archive::open(path, OpenMode::create_new);  // a fresh archive, made by the child
      const auto run = a.begin_run(make_run("killed"));
      std::optional<std::int64_t> parent;
      for (std::int64_t i = 0;; ++i) {
        auto r = make_record(run, i);
        r.parent_id = parent;
        parent = a.insert_solution(r);
        if (i == 0 && !write_full(started[1], "x", 1)) _exit(3);
      }
    } catch (...) {
      _exit(2);
    }
  }
  close(started[1]);
  char c = 0;
  const bool child_started = read_full(started[0], &c, 1);
  close(started[0]);
  if (child_started) std::this_thread::sleep_for(std::chrono::milliseconds(200));
  kill(child, SIGKILL);
  int status = 0;
  REQUIRE(waitpid(child, &status, 0) == child);
  REQUIRE(child_started);
  REQUIRE(WIFSIGNALED(status));
  CHECK(WTERMSIG(status) == SIGKILL);
  CHECK(fs::exists(dir.path / "killed.db-wal"));  // the child never closed: recovery comes from the WAL

  auto a = Archive::open(path, OpenMode::open_existing);
  CHECK(a.integrity_check());
  Filter f;
  f.order = Order::id;
  const auto rows = a.query(f);
  REQUIRE(rows.size() >= 2);
  const auto run = rows.front().run_id;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    // Hops 0..n-1 without a gap, each row exactly what the child wrote.
    auto want = make_record(run, static_cast<std::int64_t>(i));
    want.id = rows[i].id;
    want.created_at = rows[i].created_at;
    if (i > 0) want.parent_id = rows[i - 1].id;
    CHECK(rows[i] == want);
    CHECK_FALSE(rows[i].created_at.empty());
    CHECK_NOTHROW(nlohmann::json::parse(rows[i].solution_json));
  }
  REQUIRE(a.get_run(run)->status == RunStatus::running);
  CHECK(a.mark_stale_runs() == 1);
  const auto r = a.get_run(run);
  CHECK(r->status == RunStatus::interrupted);
  CHECK(r->ended_at == rows.back().created_at);  // last sign of life
  CHECK(a.mark_stale_runs() == 0);
}

TEST_CASE("archive: a second process opens and writes while another writes", "[archive][process]") {
  TempDir dir;
  const auto path = dir.path / "shared.db";
  { auto a = Archive::open(path, OpenMode::create_new); }
  int started[2], stop[2];
  REQUIRE(pipe(started) == 0);
  REQUIRE(pipe(stop) == 0);
  std::fflush(nullptr);
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    close(started[0]);
    close(stop[1]);
    int code = 0;
    try {
      auto a = Archive::open(path, OpenMode::open_existing);
      const std::int64_t run = a.begin_run(make_run("child"));
      // Signal only after the first row is in, so that the interleaving the
      // test checks does not depend on how the two processes are scheduled.
      a.insert_solution(make_record(run, 0));
      if (!write_full(started[1], &run, sizeof run)) _exit(3);
      fcntl(stop[0], F_SETFL, O_NONBLOCK);
      std::int64_t n = 1;
      for (bool stopping = false;;) {
        char c;
        stopping = stopping || read(stop[0], &c, 1) == 1;
        a.insert_solution(make_record(run, n++));
        if (stopping) break;
        // Paced like a solver: SQLite's busy wait is not fair, and a writer
        // that never pauses could starve the other past its timeout.
        std::this_thread::sleep_for(std::chrono::milliseconds(1));  // one row after the parent finished: the writes interleave
      }
      a.end_run(run, RunStatus::finished);
      if (!write_full(started[1], &n, sizeof n)) code = 3;
    } catch (const std::exception& e) {
      std::fprintf(stderr, "child: %s\n", e.what());
      code = 2;
    }
    _exit(code);
  }
  close(started[1]);
  close(stop[0]);
  std::int64_t child_run = 0;
  REQUIRE(read_full(started[0], &child_run, sizeof child_run));

  std::vector<std::int64_t> mine;
  std::int64_t my_run = 0;
  {
    auto a = Archive::open(path, OpenMode::open_existing);  // while the child holds it open and writes
    my_run = a.begin_run(make_run("parent"));
    for (int i = 0; i < 40; ++i) {
      mine.push_back(a.insert_solution(make_record(my_run, i)));
      (void)a.count();
    }
    a.end_run(my_run, RunStatus::finished);
  }
  REQUIRE(write_full(stop[1], "x", 1));
  close(stop[1]);
  std::int64_t child_rows = 0;
  const bool got_count = read_full(started[0], &child_rows, sizeof child_rows);
  close(started[0]);
  int status = 0;
  REQUIRE(waitpid(child, &status, 0) == child);
  REQUIRE(WIFEXITED(status));
  CHECK(WEXITSTATUS(status) == 0);
  REQUIRE(got_count);

  auto a = Archive::open(path, OpenMode::read_only);
  CHECK(a.integrity_check());
  Filter f;
  f.run_id = child_run;
  f.order = Order::id;
  const auto theirs = a.query(f);
  CHECK(static_cast<std::int64_t>(theirs.size()) == child_rows);
  f.run_id = my_run;
  CHECK(a.count(f) == 40);
  CHECK(a.count() == child_rows + 40);
  REQUIRE(!theirs.empty());
  CHECK(theirs.front().id < mine.front());
  CHECK(theirs.back().id > mine.back());
  CHECK(a.get_run(child_run)->status == RunStatus::finished);
}

TEST_CASE("archive: two writer threads lose and duplicate no rows", "[archive]") {
  TempDir dir;
  const auto path = dir.path / "threads.db";
  { auto a = Archive::open(path, OpenMode::create_new); }
  constexpr int kRows = 150;
  std::latch go(2);
  std::vector<std::int64_t> ids[2];
  std::int64_t runs[2] = {0, 0};
  std::exception_ptr errors[2];
  auto writer = [&](int t) {
    try {
      auto a = Archive::open(path, OpenMode::open_existing);  // one connection per thread
      runs[t] = a.begin_run(make_run("thread " + std::to_string(t)));
      go.arrive_and_wait();
      for (int i = 0; i < kRows; ++i) ids[t].push_back(a.insert_solution(make_record(runs[t], i)));
      a.end_run(runs[t], RunStatus::finished);
    } catch (...) {
      errors[t] = std::current_exception();
      go.count_down();
    }
  };
  std::thread t0(writer, 0), t1(writer, 1);
  t0.join();
  t1.join();
  for (auto& e : errors) {
    if (e) {
      try {
        std::rethrow_exception(e);
      } catch (const std::exception& x) {
        FAIL(x.what());
      }
    }
  }
  auto a = Archive::open(path, OpenMode::open_existing);
  CHECK(a.count() == 2 * kRows);
  std::set<std::int64_t> unique(ids[0].begin(), ids[0].end());
  unique.insert(ids[1].begin(), ids[1].end());
  CHECK(unique.size() == 2 * kRows);
  Filter f;
  f.order = Order::id;
  std::set<std::int64_t> stored;
  for (const auto& r : a.query(f)) stored.insert(r.id);
  CHECK(stored == unique);
  for (int t = 0; t < 2; ++t) {
    Filter g;
    g.run_id = runs[t];
    g.order = Order::id;
    const auto rows = a.query(g);
    REQUIRE(rows.size() == kRows);
    for (int i = 0; i < kRows; ++i) {
      CHECK(rows[i].id == ids[t][i]);
      CHECK(rows[i].hop == i);
    }
  }
  CHECK(a.integrity_check());
}

TEST_CASE("archive: writers racing to create the same archive all get it", "[archive]") {
  TempDir dir;
  const auto path = dir.path / "race.db";
  constexpr int kOpeners = 4;
  std::latch go(kOpeners);
  std::atomic<int> created_new{0}, refused_new{0};
  std::exception_ptr errors[kOpeners];
  auto opener = [&](int t) {
    try {
      go.arrive_and_wait();
      // Half insist on a new file, half take whatever is there.
      const auto mode = t % 2 ? OpenMode::create_new : OpenMode::open_or_create;
      std::optional<Archive> a;
      try {
        a.emplace(Archive::open(path, mode));
        if (mode == OpenMode::create_new) ++created_new;
      } catch (const ArchiveError& e) {
        if (mode != OpenMode::create_new || e.kind() != Kind::already_exists) throw;
        ++refused_new;
        a.emplace(Archive::open(path, OpenMode::open_existing));
      }
      const auto run = a->begin_run(make_run("racer " + std::to_string(t)));
      a->insert_solution(make_record(run, t));
      a->end_run(run, RunStatus::finished);
    } catch (...) {
      errors[t] = std::current_exception();
    }
  };
  std::vector<std::thread> threads;
  for (int t = 0; t < kOpeners; ++t) threads.emplace_back(opener, t);
  for (auto& t : threads) t.join();
  for (auto& e : errors) {
    if (e) {
      try {
        std::rethrow_exception(e);
      } catch (const std::exception& x) {
        FAIL(x.what());
      }
    }
  }
  CHECK(created_new + refused_new == kOpeners / 2);
  CHECK(created_new <= 1);  // at most one create_new saw no file
  auto a = Archive::open(path, OpenMode::open_existing);
  CHECK(a.count() == kOpeners);
  CHECK(a.runs().size() == kOpeners);
  CHECK(a.integrity_check());
  for (const auto& entry : fs::directory_iterator(dir.path))  // no half-made archive left behind
    CHECK(entry.path().filename().string().find(".creating-") == std::string::npos);
}

TEST_CASE("archive: export of one record as JSON", "[archive]") {
  TempDir dir;
  auto a = Archive::open(dir.path / "x.db");
  auto info = make_run("export");
  info.seed = 0x8000000000000001ULL;
  const auto run = a.begin_run(info);
  const auto r0 = make_record(run, 0);
  const auto id0 = a.insert_solution(r0);
  auto r1 = make_record(run, 1);
  r1.parent_id = id0;
  const auto id1 = a.insert_solution(r1);

  const auto j = a.export_json(id1);
  CHECK(j.at("id") == id1);
  CHECK(j.at("run_id") == run);
  CHECK(j.at("parent_id") == id0);
  CHECK(j.at("final_mass_kg").get<double>() == r1.final_mass_kg);
  CHECK(j.at("t0_jd").get<double>() == r1.t0_jd);
  CHECK(j.at("perturbation") == r1.perturbation);
  CHECK(j.at("synodic_hop") == r1.synodic_hop);
  CHECK(j.at("solution") == nlohmann::json::parse(r1.solution_json));
  CHECK(j.at("run").at("seed").get<std::uint64_t>() == info.seed);
  CHECK(j.at("run").at("config_text") == info.config_text);
  CHECK(j.at("run").at("status") == "running");
  CHECK(a.export_json(id0).at("parent_id").is_null());
  const auto e = error_of([&] { (void)a.export_json(id1 + 5); });
  REQUIRE(e);
  CHECK(e->kind() == Kind::not_found);
}

TEST_CASE("archive: calendar dates and the CLI table", "[archive]") {
  CHECK(jd_to_iso_date(2451545.0) == "2000-01-01");  // J2000, noon
  CHECK(jd_to_iso_date(2451544.5) == "2000-01-01");  // its midnight
  CHECK(jd_to_iso_date(2451544.49) == "1999-12-31");
  CHECK(jd_to_iso_date(2451603.5) == "2000-02-29");  // leap day of a /400 year
  CHECK(jd_to_iso_date(2451604.5) == "2000-03-01");
  CHECK(jd_to_iso_date(2415078.5) == "1900-02-28");  // 1900 is not a leap year
  CHECK(jd_to_iso_date(2415079.5) == "1900-03-01");
  CHECK(jd_to_iso_date(2440587.5) == "1970-01-01");
  CHECK(jd_to_iso_date(2460000.5) == "2023-02-25");
  CHECK(jd_to_iso_date(2299160.5) == "1582-10-15");  // first Gregorian day
  CHECK(jd_to_iso_date(std::nan("")).rfind("JD", 0) == 0);

  auto r1 = make_record(3, 0);
  r1.id = 7;
  auto r2 = make_record(3, 123);
  r2.id = 12345;
  r2.final_mass_kg = 987.6543;
  r2.t0_jd = 2460000.5;
  r2.tf_jd = 2460300.5;
  r2.tof_days = 300.0;
  r2.constraint_norm = 3.2e-9;
  r2.ddp_iterations = 57;
  r2.wall_time_s = 3600.25;
  const auto table = format_table({r1, r2});
  std::vector<std::string> lines;
  std::istringstream in(table);
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  REQUIRE(lines.size() == 4);
  auto width = [](const std::string& s) {
    return std::count_if(s.begin(), s.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; });
  };
  for (const auto& l : lines) CHECK(width(l) == width(lines[0]));  // aligned
  CHECK(lines[0].find("final mass kg") != std::string::npos);
  CHECK(lines[0].find("‖ψ‖") != std::string::npos);
  CHECK(lines[0].find("found at (s)") != std::string::npos);
  CHECK(lines[1].find_first_not_of("- ") == std::string::npos);
  CHECK(lines[3].rfind("12345  ", 0) == 0);
  CHECK(lines[2].rfind("    7  ", 0) == 0);  // ids right-aligned
  for (const char* cell : {"987.654", "2023-02-25", "2023-12-22", "300.00", "3.20e-09", "57", "3600.2"})
    CHECK(lines[3].find(cell) != std::string::npos);

  const auto custom = format_table({r2}, [](double jd) { return "D" + std::to_string(static_cast<int>(jd)); });
  CHECK(custom.find("D2460000") != std::string::npos);
  CHECK(custom.find("2023-02-25") == std::string::npos);
  CHECK(format_table({}).find("departure") != std::string::npos);
  // The island and N_rev columns appear only when a record has them.
  CHECK(lines[0].find("island") == std::string::npos);
  CHECK(lines[0].find("N_rev") == std::string::npos);
  auto r3 = r2;
  r3.rank = 2;
  r3.revolutions = 248.5;
  const auto more = format_table({r1, r3});
  const auto head = more.substr(0, more.find('\n'));
  CHECK(head.find("island") != std::string::npos);
  CHECK(head.find("N_rev") != std::string::npos);
  CHECK(more.find("248.5") != std::string::npos);
}

TEST_CASE("archive: move-only handle, and runs left open are marked interrupted", "[archive]") {
  static_assert(!std::is_copy_constructible_v<Archive>);
  static_assert(!std::is_copy_assignable_v<Archive>);
  static_assert(std::is_nothrow_move_constructible_v<Archive>);
  static_assert(std::is_nothrow_move_assignable_v<Archive>);
  TempDir dir;
  const auto path = dir.path / "mv.db";
  std::int64_t open_run = 0, done_run = 0;
  {
    auto a = Archive::open(path);
    auto b = std::move(a);
    const auto e = error_of([&] { (void)a.count(); });  // NOLINT(bugprone-use-after-move): on purpose
    REQUIRE(e);
    CHECK(e->kind() == Kind::usage);
    open_run = b.begin_run(make_run("never ended"));
    done_run = b.begin_run(make_run("ended"));
    b.end_run(done_run, RunStatus::failed);
    const auto bad = error_of([&] { b.end_run(done_run + 100, RunStatus::finished); });
    REQUIRE(bad);
    CHECK(bad->kind() == Kind::not_found);
    CHECK(error_of([&] { b.end_run(done_run, RunStatus::running); }));
    b.insert_solution(make_record(open_run, 0));
  }
  auto a = Archive::open(path);
  CHECK(a.get_run(open_run)->status == RunStatus::interrupted);  // by b's destructor
  CHECK(a.get_run(done_run)->status == RunStatus::failed);
}

TEST_CASE("archive: only runs of dead processes on this host are stale", "[archive][process]") {
  TempDir dir;
  const auto path = dir.path / "stale.db";
  auto keeper = Archive::open(path);
  const auto live = keeper.begin_run(make_run("this process, another handle"));

  std::fflush(nullptr);
  const pid_t child = fork();
  REQUIRE(child >= 0);
  if (child == 0) _exit(0);
  REQUIRE(waitpid(child, nullptr, 0) == child);  // reaped: the pid names no process now
  char host[256] = {};
  REQUIRE(gethostname(host, sizeof host - 1) == 0);
  const auto insert = [&](const std::string& hostname) {
    raw_exec(path, "INSERT INTO runs (config_text, seed, program_version, started_at, status, hostname, pid) "
                   "VALUES ('', 1, 'x', '2024-01-01T00:00:00.000Z', 'running', '" + hostname + "', " +
                   std::to_string(child) + ")");
  };
  insert(host);
  insert("some-other-host.invalid");  // its liveness cannot be known here

  auto a = Archive::open(path);
  CHECK(a.mark_stale_runs() == 1);
  const auto runs = a.runs();
  REQUIRE(runs.size() == 3);
  CHECK(runs[0].status == RunStatus::running);
  CHECK(runs[1].status == RunStatus::interrupted);
  CHECK(runs[1].ended_at == runs[1].started_at);  // no solution: last sign of life is its start
  CHECK(runs[2].status == RunStatus::running);
  keeper.end_run(live, RunStatus::finished);
  CHECK(a.get_run(live)->status == RunStatus::finished);
}

TEST_CASE("archive: a version-1 archive is read as it is and migrated by the first writer", "[archive]") {
  TempDir dir;
  const auto path = dir.path / "v1.db";
  // The version-1 layout is version 3 without the duplicates and rank columns;
  // its solutions repeated their run's config text.
  {
    auto a = Archive::open(path);
    auto info = make_run();
    info.config_text = "CFG";
    const auto run = a.begin_run(info);
    auto r = make_record(run, 0);
    r.solution_json = R"({"config":"CFG","x":1})";
    a.insert_solution(r);
    a.end_run(run, RunStatus::finished);
  }
  raw_exec(path, "ALTER TABLE solutions DROP COLUMN duplicates; ALTER TABLE solutions DROP COLUMN rank; "
                 "ALTER TABLE solutions DROP COLUMN revolutions; "
                 "UPDATE meta SET value = '1' WHERE key = 'schema_version'");
  {
    const auto ro = Archive::open(path, OpenMode::read_only);
    REQUIRE(ro.count() == 1);
    CHECK(ro.get(1)->duplicates == 0);
    CHECK(ro.query().size() == 1);
    CHECK(nlohmann::json::parse(ro.get(1)->solution_json).at("config") == "CFG");
  }
  {
    auto w = Archive::open(path);
    const auto r = w.get(1);
    REQUIRE(r);
    CHECK(r->duplicates == 0);
    CHECK(nlohmann::json::parse(r->solution_json) == nlohmann::json{{"x", 1}});  // stored once, in runs
    CHECK(w.integrity_check());
    CHECK(w.insert_or_count(make_record(1, 5)).duplicate == false);
  }
  const auto ro = Archive::open(path, OpenMode::read_only);
  CHECK(ro.count() == 2);
}

TEST_CASE("archive: a version-2 archive (no rank) is read as it is and migrated by the first writer", "[archive]") {
  TempDir dir;
  const auto path = dir.path / "v2.db";
  {
    auto a = Archive::open(path);
    const auto run = a.begin_run(make_run());
    a.insert_solution(make_record(run, 0));
    a.end_run(run, RunStatus::finished);
  }
  raw_exec(path, "ALTER TABLE solutions DROP COLUMN rank; ALTER TABLE solutions DROP COLUMN revolutions; "
                 "UPDATE meta SET value = '2' WHERE key = 'schema_version'");
  {
    const auto ro = Archive::open(path, OpenMode::read_only);
    REQUIRE(ro.count() == 1);
    CHECK(ro.get(1)->rank == 0);
    CHECK_FALSE(ro.get(1)->revolutions);
  }
  {
    auto w = Archive::open(path);
    CHECK(w.get(1)->rank == 0);
    CHECK(w.integrity_check());
    auto r = make_record(1, 5);
    r.rank = 3;
    r.revolutions = 248.5;
    r.t0_jd += 100.0;  // not a duplicate of the first
    const auto id = w.insert_solution(r);
    CHECK(w.get(id)->rank == 3);
    CHECK(w.get(id)->revolutions == 248.5);
    CHECK_FALSE(w.get(1)->revolutions);
    auto nan_revs = make_record(1, 7);
    nan_revs.revolutions = -1.0;
    CHECK_THROWS_AS(w.insert_solution(nan_revs), ArchiveError);
    auto bad = make_record(1, 6);
    bad.rank = -1;
    CHECK_THROWS_AS(w.insert_solution(bad), ArchiveError);
  }
  const auto ro = Archive::open(path, OpenMode::read_only);
  CHECK(ro.count() == 2);
}

TEST_CASE("archive: near-identical optima of a run are counted, not stored twice, the heaviest kept", "[archive]") {
  TempDir dir;
  auto a = Archive::open(dir.path / "dup.db");
  const auto run = a.begin_run(make_run());
  const auto other = a.begin_run(make_run());
  const auto r0 = make_record(run, 0);
  const auto first = a.insert_or_count(r0);
  CHECK_FALSE(first.duplicate);
  auto near = make_record(run, 7);
  near.t0_jd = r0.t0_jd + 5e-4;
  near.tf_jd = r0.tf_jd - 5e-4;
  near.final_mass_kg = r0.final_mass_kg + 5e-4;
  for (int i = 0; i < 3; ++i) {
    const auto d = a.insert_or_count(near);
    CHECK(d.duplicate);
    CHECK(d.id == first.id);
  }
  CHECK(a.get(first.id)->duplicates == 3);
  // `near` is 0.5 g heavier than r0: the row holds it now, with r0's id, run and parent.
  {
    const auto row = a.get(first.id);
    CHECK(row->final_mass_kg == near.final_mass_kg);
    CHECK(row->hop == 7);
    CHECK(row->solution_json == near.solution_json);
    CHECK(row->t0_jd == near.t0_jd);
    CHECK(row->run_id == run);
  }
  // A lighter duplicate is only counted: the row keeps the heaviest.
  auto lighter = make_record(run, 9);
  lighter.t0_jd = r0.t0_jd;
  lighter.tf_jd = r0.tf_jd;
  lighter.final_mass_kg = near.final_mass_kg - 8e-4;
  const auto l = a.insert_or_count(lighter);
  CHECK(l.duplicate);
  CHECK(l.id == first.id);
  CHECK(a.get(first.id)->duplicates == 4);
  CHECK(a.get(first.id)->hop == 7);
  CHECK(a.get(first.id)->final_mass_kg == near.final_mass_kg);
  auto far = near;
  far.final_mass_kg = r0.final_mass_kg + 0.1;  // another optimum at the same dates
  CHECK_FALSE(a.insert_or_count(far).duplicate);
  auto elsewhere = near;
  elsewhere.run_id = other;  // other runs keep their own rows
  CHECK_FALSE(a.insert_or_count(elsewhere).duplicate);
  CHECK(a.count() == 3);
  CHECK(a.export_json(first.id).at("duplicates") == 4);
  CHECK(error_of([&] { a.insert_or_count(near, DuplicateTolerance{-1.0, 0.0}); }));
}

TEST_CASE("archive: reads create no file, and names are never URIs", "[archive]") {
  TempDir dir;
  // A name SQLite would take as a URI if it were handed over as it is.
  const auto path = dir.path / "file:u.db?mode=memory";
  {
    auto a = Archive::open(path);
    const auto run = a.begin_run(make_run());
    a.insert_solution(make_record(run, 0));
    a.end_run(run, RunStatus::finished);
  }
  REQUIRE(fs::is_regular_file(path));
  const auto before = read_bytes(path);
  {
    const auto ro = Archive::open(path, OpenMode::read_only);
    CHECK(ro.count() == 1);
    CHECK(ro.integrity_check());
    CHECK_FALSE(fs::exists(dir.path / "file:u.db?mode=memory-wal"));
    CHECK_FALSE(fs::exists(dir.path / "file:u.db?mode=memory-shm"));
  }
  CHECK(read_bytes(path) == before);
  CHECK_FALSE(fs::exists(dir.path / "file:u.db?mode=memory-wal"));
  CHECK_FALSE(fs::exists(dir.path / "file:u.db?mode=memory-shm"));

  // While a writer is open (a -wal file exists) a reader sees its commits.
  auto w = Archive::open(path);
  const auto run = w.begin_run(make_run());
  w.insert_solution(make_record(run, 1));
  const auto ro = Archive::open(path, OpenMode::read_only);
  CHECK(ro.count() == 2);

  // A writer needs a directory that exists.
  const auto e = error_of([&] { (void)Archive::open(dir.path / "no-such-dir" / "a.db"); });
  REQUIRE(e);
  CHECK(e->kind() == Kind::not_found);
}
