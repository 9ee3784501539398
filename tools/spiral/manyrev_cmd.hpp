// `spiral solve`, `spiral verify` and `spiral search` for many-revolution configs and solutions
// (kind = "manyrev", thesis ch. 4).
#pragma once

#include "kinds.hpp"

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace spiral::tool {

// --stages sets the stages per revolution.
int run_solve_manyrev(const problems::ConfigDocument& doc, const SolveArgs& args);
// Exit 0 when the true ||psi|| is within args.max_psi, else 1.
int run_verify_manyrev(const nlohmann::json& j, const std::string& path, const VerifyArgs& args);
// `spiral search` with [search]: hops in the number of revolutions (manyrev_search.cpp).
int run_search_manyrev(const problems::ConfigDocument& doc, const SearchArgs& args);

}  // namespace spiral::tool
