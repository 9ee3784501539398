// `spiral solve`, `spiral verify` and `spiral search` for many-revolution configs and solutions
// (kind = "manyrev", thesis ch. 4).
#pragma once

#include "kinds.hpp"

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace spiral::tool {

// `spiral verify`'s judgement of a many-revolution solution, which `spiral solve` and
// `spiral search` apply before calling one feasible: the re-integration in the anomaly
// domain at the kind's rtol 1e-11 / 100, ||psi|| within the default --max-psi.
inline constexpr double kManyRevReintegrationRtol = 1e-13;
inline constexpr double kManyRevReintegrationMaxPsi = 1e-7;
struct ManyRevReintegration {
  double psi_norm = 0.0;  // the true ||psi||, when error is empty
  std::string error;      // what made the re-integration fail
  [[nodiscard]] bool feasible() const { return error.empty() && psi_norm <= kManyRevReintegrationMaxPsi; }
  // "||psi|| 1.234e-05", or the error.
  [[nodiscard]] std::string describe() const;
};
// `what` names the solution in an error.
ManyRevReintegration reintegrate_manyrev(const nlohmann::json& solution, const std::string& what);

// --stages sets the stages per revolution.
int run_solve_manyrev(const problems::ConfigDocument& doc, const SolveArgs& args);
// Exit 0 when the true ||psi|| is within args.max_psi, else 1.
int run_verify_manyrev(const nlohmann::json& j, const std::string& path, const VerifyArgs& args);
// `spiral search` with [search]: hops in the number of revolutions (manyrev_search.cpp).
int run_search_manyrev(const problems::ConfigDocument& doc, const SearchArgs& args);

}  // namespace spiral::tool
