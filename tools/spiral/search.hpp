// `spiral search` (monotonic basin hopping over departure/arrival dates, results in
// an SQLite archive) and `spiral archive` (query the archive).
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace spiral::tool {

// Bad command-line input: exit status 2.
struct ToolBadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// The archive stayed busy or full for longer than search.archive_retry_minutes:
// exit status kExitArchiveUnwritable.
struct ToolArchiveUnwritable : std::runtime_error {
  using std::runtime_error::runtime_error;
};
inline constexpr int kExitArchiveUnwritable = 4;

inline constexpr const char* kProgramVersion = "0.1.0";

struct SearchArgs {
  std::string config;
  std::optional<double> minutes;
  std::optional<int> hops;
  std::optional<std::int64_t> seed;
  std::string archive;  // "" = from the config
  bool resume = false;
  bool quiet = false;
  // --hop-log FILE: one JSON object per line for every hop (appended; "" = none).
  std::string hop_log;
  // --shard i/N: the i-th of N equal parts of the departure window, seed + i - 1.
  std::string shard;
};
// Exit status: 0 finished with a feasible solution, 1 finished without one,
// 2 bad input, 3 internal error (also: kMaxSolverErrors solves threw),
// 4 the archive stayed unwritable (busy or full) beyond search.archive_retry_minutes,
// 128 + the signal when stopped by SIGINT (130), SIGTERM (143) or SIGHUP (129)
// (the run is marked 'interrupted').
int run_search(const SearchArgs& args);
// --minutes, --hops and --seed in range (ToolBadInput naming the flag and the value);
// every search checks them before it opens its archive or solves anything.
void check_search_args(const SearchArgs& args);

struct ArchiveArgs {
  std::string action;  // best | list | show | export | merge
  std::vector<std::string> sources;  // merge: the archives to merge (into `output`)
  std::string archive = "spiral.db";
  std::int64_t id = 0;
  std::string output;  // export: "" = stdout
  std::optional<std::int64_t> run;
  std::string departure_from, departure_to;  // ISO dates (TDB)
  std::optional<double> tof_min, tof_max, min_mass;
  std::optional<std::int64_t> limit;  // >= 1 (checked: CLI11 would wrap -1 into a size_t)
};
int run_archive(const ArchiveArgs& args);

}  // namespace spiral::tool
