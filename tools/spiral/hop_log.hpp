// The machine-readable hop log of `spiral search --hop-log FILE`: one JSON object per
// line, appended and flushed per line, so that a reader (tail -f, jq) sees every hop as
// it ends and a killed search leaves whole lines. Each search writes its own fields:
//
// The date search (search.cpp), per hop:
//   time_s, rank (the island; 0 without mpirun), kind ("hop"), hop, restart, time_hopped,
//   start {departure, arrival, w_days}, result {departure, arrival, w_days, iterations,
//   seconds, constraint_norm, final_mass_kg, tof_days, error}, feasible, accepted,
//   archive_id (null when not archived or still queued), best_kg (null before the first).
// Dates are TDB; w_days are the decision vector, days since the departure window opens.
//
// The revolution search (manyrev_search.cpp), per hop: time_s, rank (0), kind ("hop"),
//   hop, restart, start {revolutions: the warm start's, null for the first solve},
//   result {revolutions, iterations, seconds,
//   constraint_norm, final_mass_kg, propellant_kg, tof_days, verify_psi, error},
//   feasible, accepted, archive_id, best_kg (as above).
//
// A write that fails (a full disk) stops the log with one message; the search goes on.
#pragma once

#include "search.hpp"

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>
#include <unistd.h>

namespace spiral::tool {

class HopLog {
 public:
  HopLog() = default;
  HopLog(const HopLog&) = delete;
  HopLog& operator=(const HopLog&) = delete;
  ~HopLog() {
    if (f_) std::fclose(f_);
  }
  // Checks before anything is written that the file can be created or appended to.
  static void check_path(const std::string& path) {
    namespace fs = std::filesystem;
    const fs::path p(path);
    std::error_code ec;
    if (fs::is_directory(p, ec)) throw ToolBadInput(fmt::format("--hop-log = {}: is a directory", path));
    const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
    if (!fs::is_directory(dir, ec))
      throw ToolBadInput(fmt::format("--hop-log = {}: directory {} does not exist", path, dir.string()));
    if (::access(fs::exists(p, ec) ? p.c_str() : dir.c_str(), W_OK) != 0)
      throw ToolBadInput(fmt::format("--hop-log = {}: not writable", path));
  }
  void open(const std::string& path) { path_ = path; }
  void write(const nlohmann::json& line) {
    if (path_.empty() || failed_) return;
    if (!f_ && !(f_ = std::fopen(path_.c_str(), "a"))) return fail();
    const std::string text = line.dump() + "\n";
    if (std::fputs(text.c_str(), f_) < 0 || std::fflush(f_) != 0) fail();
  }

 private:
  void fail() {
    failed_ = true;
    fmt::print(stderr, "spiral: --hop-log {}: cannot write ({}); the hop log stops here, the search goes on\n", path_,
               std::strerror(errno));
  }
  std::string path_;
  std::FILE* f_ = nullptr;
  bool failed_ = false;
};

}  // namespace spiral::tool
