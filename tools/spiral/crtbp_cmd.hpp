// `spiral solve` and `spiral verify` for CRTBP configs and solutions (kind = "crtbp",
// thesis ch. 7).
#pragma once

#include "kinds.hpp"

#include <spiral/ddp/options.hpp>
#include <spiral/kinds/crtbp/crtbp.hpp>
#include <spiral/kinds/crtbp/solution.hpp>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <memory>
#include <string>
#include <vector>

namespace spiral::tool {

// The re-integration gate of a CRTBP solve and search: an adaptive RK8(7) at rtol
// kCrtbpSolveRtol to ||psi|| <= kCrtbpSolveMaxPsi, the thesis' feasibility tolerance (sec.
// 7.3), also `spiral verify`'s default --max-psi.
inline constexpr double kCrtbpSolveRtol = 1e-12;
inline constexpr double kCrtbpSolveMaxPsi = 1e-7;
inline bool reintegrates(const problems::CrtbpVerifyReport& v) {
  return v.integration_error.empty() && v.psi_norm <= kCrtbpSolveMaxPsi;
}

int run_solve_crtbp(const problems::ConfigDocument& doc, const SolveArgs& args);

// One CRTBP solve as `spiral solve` runs it, silent: from `from` (a solution: its
// controls, multipliers, t_f and tau, and for several phases their durations and later
// initial states; `controls`, 3 x stages per phase, replacing its controls when given)
// through the attempts and the re-solves with more RK8 steps, or, with `from` null, from
// the config's first iterate with mesh sequencing (one phase) and the energy-to-fuel
// fallback too. `observer` (may be null) observes every DDP solve: the search's stop
// throws from it (search::StopObserver), which abandons the whole solve. The solution
// JSON has no config text. For the search (crtbp_search.cpp).
struct CrtbpSolveOutcome {
  nlohmann::json solution;
  ddp::Summary summary;
  bool converged = false;
  bool verified = false;      // converged, and re-integrates (adaptive RK8(7), rtol 1e-12) to ||psi|| <= 1e-7
  double verified_psi = 0.0;  // that re-integration's ||psi|| (NaN when not converged)
};
CrtbpSolveOutcome solve_crtbp_transfer(const problems::CrtbpConfig& cfg, const nlohmann::json* from,
                                       const std::vector<Eigen::MatrixXd>* controls, ddp::Observer* observer);
// The stages of each phase (one entry for a single-phase transfer): of a config, and of a
// solution file.
std::vector<int> crtbp_stage_counts(const problems::CrtbpConfig& cfg);
std::vector<int> crtbp_stage_counts(const nlohmann::json& solution);
// The config's problem: CrtbpTransferProblem for one phase, CrtbpMultiPhaseProblem for several.
std::unique_ptr<ddp::Problem> crtbp_problem(const problems::CrtbpConfig& cfg);
// A solution's controls per phase (3 x stages each) for the config's transfer
// (crtbp_guess_from_json: SolutionError when its phases differ).
std::vector<Eigen::MatrixXd> crtbp_controls(const problems::CrtbpConfig& cfg, const nlohmann::json& solution,
                                            const std::string& source);
// `spiral search` on a CRTBP config with a [search] table (crtbp_search.cpp).
int run_search_crtbp(const problems::ConfigDocument& doc, const SearchArgs& args);
// Exit 0 when the re-integrated ||psi|| is within args.max_psi and the misses within
// args.max_position_km and args.max_velocity_mms, else 1.
int run_verify_crtbp(const nlohmann::json& j, const std::string& path, const VerifyArgs& args);

}  // namespace spiral::tool
