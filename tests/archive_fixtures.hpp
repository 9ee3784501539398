// Shared by the archive, queue and search tests: a temporary directory, SQL
// through a plain SQLite connection and a lock held by one (as a foreign
// program would), and deterministic runs and records.
#pragma once

#include <catch2/catch.hpp>

#include <sqlite3.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "spiral/archive/archive.hpp"

namespace spiral_test {

namespace fs = std::filesystem;
using spiral::archive::ArchiveError;
using spiral::archive::RunInfo;
using spiral::archive::SolutionRecord;

struct TempDir {
  fs::path path;
  TempDir() {
    std::string t = (fs::temp_directory_path() / "spiral_archive_XXXXXX").string();
    REQUIRE(mkdtemp(t.data()) != nullptr);
    path = t;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

inline std::string read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

inline void write_bytes(const fs::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary);
  out << bytes;
}

// Runs SQL through a plain SQLite connection, as a foreign program would.
inline void raw_exec(const fs::path& p, const std::string& sql) {
  sqlite3* db = nullptr;
  REQUIRE(sqlite3_open(p.c_str(), &db) == SQLITE_OK);
  char* err = nullptr;
  const int rc = sqlite3_exec(db, sql.c_str(), nullptr, nullptr, &err);
  const std::string msg = err ? err : "";
  sqlite3_free(err);
  sqlite3_close(db);
  INFO(msg);
  REQUIRE(rc == SQLITE_OK);
}

template <class F>
std::optional<ArchiveError> error_of(F&& f) {
  try {
    f();
  } catch (const ArchiveError& e) {
    return e;
  }
  return std::nullopt;
}

inline RunInfo make_run(std::string notes = "") {
  RunInfo r;
  r.config_text = "[problem]\nname = \"earth-mars\"\n# ψ ≤ 1e-8\n";
  r.seed = 42;
  r.program_version = "0.1.0-test";
  r.notes = std::move(notes);
  return r;
}

// A deterministic record for hop i, so a reader can check a row in full.
inline SolutionRecord make_record(std::int64_t run, std::int64_t i) {
  static const char* kinds[] = {"initial", "pareto", "cauchy", "uniform", "restart"};
  SolutionRecord r;
  r.run_id = run;
  r.hop = i;
  r.wall_time_s = 0.5 * static_cast<double>(i);
  r.final_mass_kg = 1000.0 + 0.25 * static_cast<double>(i);
  r.objective = -r.final_mass_kg;
  r.t0_jd = 2460000.5 + static_cast<double>(i);
  r.tof_days = 200.0 + 0.5 * static_cast<double>(i);
  r.tf_jd = r.t0_jd + r.tof_days;
  r.constraint_norm = 1e-9 * static_cast<double>(1 + i);
  r.ddp_iterations = 40 + i % 13;
  r.solve_time_s = 1.5 + 0.001 * static_cast<double>(i);
  r.perturbation = kinds[i % 5];
  r.synodic_hop = i % 3 == 0;
  nlohmann::json j = {{"hop", i}, {"controls", std::vector<double>(16, 0.1 * static_cast<double>(i))},
                      {"label", "sol-" + std::to_string(i)}};
  r.solution_json = j.dump();
  return r;
}

// A foreign client holding the write lock (BEGIN EXCLUSIVE) until release().
class LockHolder {
 public:
  explicit LockHolder(const fs::path& p) {
    REQUIRE(sqlite3_open(p.c_str(), &db_) == SQLITE_OK);
    sqlite3_busy_timeout(db_, 10'000);  // a writer's transaction may be in progress
    REQUIRE(sqlite3_exec(db_, "BEGIN EXCLUSIVE", nullptr, nullptr, nullptr) == SQLITE_OK);
  }
  void release() {
    if (!db_) return;
    sqlite3_exec(db_, "COMMIT", nullptr, nullptr, nullptr);
    sqlite3_close(db_);
    db_ = nullptr;
  }
  ~LockHolder() { release(); }
  LockHolder(const LockHolder&) = delete;
  LockHolder& operator=(const LockHolder&) = delete;

 private:
  sqlite3* db_ = nullptr;
};

}  // namespace spiral_test
