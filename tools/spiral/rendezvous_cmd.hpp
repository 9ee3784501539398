// `spiral solve` and `spiral verify` for rendezvous configs and solutions (kind = "rendezvous"): the [solver] settings
// and the [portfolio] alternatives, each refined until it re-integrates.
#pragma once

#include "kinds.hpp"

#include <optional>
#include <string>

namespace spiral::tool {

// Exit 0 when a solution converged (and, unless every attempt failed to, verified), 1
// when none converged. Bad input throws (ConfigError, SolutionError, ToolBadInput).
int run_solve_rendezvous(const problems::ConfigDocument& doc, const SolveArgs& args);
// Exit 0 when the re-integrated miss is within the limits, else 1.
int run_verify_rendezvous(const nlohmann::json& j, const std::string& path, const VerifyArgs& args);

}  // namespace spiral::tool
