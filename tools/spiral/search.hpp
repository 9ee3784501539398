// `spiral search` (monotonic basin hopping over departure/arrival dates, results in
// an SQLite archive) and `spiral archive` (query the archive).
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

namespace spiral::tool {

// Bad command-line input: exit status 2.
struct ToolBadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

inline constexpr const char* kProgramVersion = "0.1.0";

struct SearchArgs {
  std::string config;
  std::optional<double> minutes;
  std::optional<int> hops;
  std::optional<std::int64_t> seed;
  std::string archive;  // "" = from the config
  bool resume = false;
  bool quiet = false;
};
// Exit status: 0 finished with a feasible solution, 1 finished without one,
// 130 interrupted by SIGINT (the run is marked 'interrupted').
int run_search(const SearchArgs& args);

struct ArchiveArgs {
  std::string action;  // best | list | show | export
  std::string archive = "spiral.db";
  std::int64_t id = 0;
  std::string output;  // export: "" = stdout
  std::optional<std::int64_t> run;
  std::string departure_from, departure_to;  // ISO dates (TDB)
  std::optional<double> tof_min, tof_max, min_mass;
  std::optional<std::size_t> limit;
};
int run_archive(const ArchiveArgs& args);

}  // namespace spiral::tool
