// `spiral solve` for rendezvous configs (kind = "rendezvous"): the [solver] settings
// and the [portfolio] alternatives, each refined until it re-integrates.
#pragma once

#include <optional>
#include <string>

namespace spiral::tool {

// Exit 0 when a solution converged (and, unless every attempt failed to, verified), 1
// when none converged. Bad input throws (ConfigError, SolutionError, ToolBadInput).
int run_solve_rendezvous(const std::string& config_path, std::optional<int> stages, const std::string& guess_path,
                         const std::string& output_path, bool quiet);

}  // namespace spiral::tool
