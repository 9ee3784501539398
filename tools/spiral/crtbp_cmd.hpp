// `spiral solve` and `spiral verify` for CRTBP configs and solutions (kind = "crtbp",
// thesis ch. 7).
#pragma once

#include "kinds.hpp"

#include <nlohmann/json.hpp>
#include <string>

namespace spiral::tool {

int run_solve_crtbp(const problems::ConfigDocument& doc, const SolveArgs& args);
// Exit 0 when the re-integrated ||psi|| is within args.max_psi and the misses within
// args.max_position_km and args.max_velocity_mms, else 1.
int run_verify_crtbp(const nlohmann::json& j, const std::string& path, const VerifyArgs& args);

}  // namespace spiral::tool
