// `spiral solve` and `spiral verify` for many-revolution configs and solutions
// (kind = "manyrev", thesis ch. 4).
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace spiral::tool {

int run_solve_manyrev(const std::string& config_path, std::optional<int> stages_per_rev, const std::string& guess_path,
                      const std::string& output_path, bool quiet);
// Exit 0 when the true ||psi|| is within max_psi, else 1.
int run_verify_manyrev(const nlohmann::json& j, const std::string& path, double rtol, double max_psi);

}  // namespace spiral::tool
