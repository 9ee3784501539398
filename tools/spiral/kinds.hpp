// The problem kinds `spiral solve`, `spiral verify`, `spiral export` and `spiral search` know, in one
// registry: a config's [problem] kind, or a solution file's "format", chooses the entry.
// A new kind is its command file (solve and verify), its state table, and one line in
// kinds.cpp.
#pragma once

#include "search.hpp"

#include <spiral/io/config.hpp>
#include <spiral/io/state_table.hpp>

#include <nlohmann/json.hpp>

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace spiral::ddp {
class Observer;
}

namespace spiral::tool {

struct SolveArgs {
  std::optional<int> stages;  // --stages
  std::string guess_path;     // --initial-guess, "" when none
  std::string output_path;    // --output
  bool quiet = false;         // --quiet
  bool silent = false;        // no messages either (the solves of a search)
  ddp::Observer* observer = nullptr;  // every DDP solve's observer instead of the table (a search's stop)
};

struct VerifyArgs {
  double rtol = 0;             // --rtol, or the kind's default_verify_rtol
  double max_position_km = 0;  // --max-position-km
  double max_velocity_mms = 0; // --max-velocity-mms
  double max_psi = 0;          // --max-psi
};

struct ProblemKind {
  std::string_view name;         // [problem] kind
  std::string_view description;  // for messages
  // `spiral solve`: exit 0 converged (and verified), 1 not; bad input throws.
  int (*solve)(const problems::ConfigDocument& doc, const SolveArgs& args);
  double default_verify_rtol;    // `spiral verify` without --rtol
  // Whether a solution JSON is this kind's.
  bool (*owns_solution)(const nlohmann::json& j);
  // `spiral verify`: exit 0 feasible, 1 not; bad input throws.
  int (*verify)(const nlohmann::json& j, const std::string& path, const VerifyArgs& args);
  // `spiral export`: the solution as states in time (io/state_table.hpp), at its stage
  // boundaries (per_stage = 1) or re-integrated at `rtol`, per_stage rows per stage.
  problems::StateTable (*states)(const nlohmann::json& j, const std::string& path, int per_stage, double rtol);
  // `spiral search` on a config of this kind (nullptr: the kind has none; the date
  // search has its own kind, "search"). Exit codes as run_search's.
  int (*search)(const problems::ConfigDocument& doc, const SearchArgs& args) = nullptr;
};

const std::vector<ProblemKind>& problem_kinds();
// "a.toml", or "a.toml (extends b.toml, c.toml)" for the iteration header.
std::string describe_config(const problems::ConfigDocument& doc);
// The kind of a config document; ConfigError on problem.kind, naming the known kinds,
// when it names none of them.
const ProblemKind& kind_of_config(const problems::ConfigDocument& doc);
// The kind of a solution file; when none claims it, the rendezvous kind, whose reader
// then refuses the file naming the field it expected.
const ProblemKind& kind_of_solution(const nlohmann::json& j);

}  // namespace spiral::tool
