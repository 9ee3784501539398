// Self-contained JSON solution files of the rendezvous kind (format "spiral-solution"):
// everything needed to re-propagate a solution without the config (units, frame,
// constants, epochs as TDB Julian dates and ISO strings, states and controls at every
// stage), and the independent verification.
#pragma once

#include <spiral/io/json.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>

#include <nlohmann/json.hpp>
#include <string>

namespace spiral::problems {

nlohmann::json solution_to_json(const RendezvousProblem& problem, const ddp::PhaseTrajectory& traj,
                                const ddp::Summary& summary, const std::string& config_text);

// Whether a JSON document is a rendezvous solution (format "spiral-solution").
bool is_rendezvous_solution(const nlohmann::json& j);
// The problem a solution file describes.
RendezvousSpec spec_from_json(const nlohmann::json& j, const std::string& source);

// Controls and multipliers of a solution as an initial guess for `problem`;
// controls are resampled (piecewise constant in time) when the stage counts differ.
ddp::PhaseTrajectory guess_from_json(const nlohmann::json& j, const std::string& source,
                                     const RendezvousProblem& problem);

// The feasibility gate of `spiral verify`, `spiral solve` and the search: the adaptive
// re-integration must end within these of the target.
inline constexpr double kVerifyMaxPositionKm = 10.0;
inline constexpr double kVerifyMaxVelocityMms = 1.0;

struct VerifyReport {
  double position_miss_km = 0.0;
  double velocity_miss_kms = 0.0;
  double final_mass_kg = 0.0;
  double claimed_final_mass_kg = 0.0;
  long steps = 0;
  double rtol = 0.0;
  // Non-empty when the adaptive integration could not finish (e.g. a mass driven
  // through zero): the misses are then infinite and the solution is not feasible.
  std::string integration_error;
};
// Re-propagates the solution's controls from its departure state with the
// adaptive RK8(7) at `rtol`, independent of the fixed-step transition used in
// the solve, and returns the true terminal miss from the target state.
VerifyReport verify_solution(const nlohmann::json& j, const std::string& source, double rtol = 1e-12);

}  // namespace spiral::problems
