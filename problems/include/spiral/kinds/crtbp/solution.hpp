// Self-contained JSON solution files of the CRTBP kind (format "spiral-crtbp-solution"):
// the system's constants, the spacecraft, the orbits and phases the boundary states come
// from, states (nondimensional, synodic) and controls at every stage, and the
// independent verification by adaptive re-integration in the CRTBP.
#pragma once

#include <spiral/io/json.hpp>
#include <spiral/io/state_table.hpp>
#include <spiral/kinds/crtbp/crtbp.hpp>

#include <nlohmann/json.hpp>
#include <string>

namespace spiral::problems {

nlohmann::json crtbp_solution_to_json(const CrtbpTransferProblem& problem, const ddp::PhaseTrajectory& traj,
                                      const ddp::Summary& summary, const std::string& config_text);

bool is_crtbp_solution(const nlohmann::json& j);
CrtbpSpec crtbp_spec_from_json(const nlohmann::json& j, const std::string& source);
// Controls and multipliers of a CRTBP solution as a first iterate for `problem`; the
// controls are resampled piecewise constant in time when the stage counts differ.
ddp::PhaseTrajectory crtbp_guess_from_json(const nlohmann::json& j, const std::string& source,
                                           const CrtbpTransferProblem& problem);

struct CrtbpVerifyReport {
  double rtol = 0.0;
  long steps = 0;
  double psi_norm = 0.0;             // true ||x_f - x_t||, nondimensional (eq. 7.4b)
  double position_miss_km = 0.0;
  double velocity_miss_kms = 0.0;
  double final_mass_kg = 0.0;
  double claimed_final_mass_kg = 0.0;
  double claimed_psi_norm = 0.0;
  double min_earth_distance_km = 0.0;  // over the adaptive steps
  double min_moon_distance_km = 0.0;
  std::string integration_error;     // non-empty when the integration failed
};
// Re-propagates the solution's controls from its departure state with the adaptive
// RK8(7) at `rtol`, stage by stage, independent of the fixed-step map of the solve.
CrtbpVerifyReport verify_crtbp_solution(const nlohmann::json& j, const std::string& source, double rtol = 1e-12);

// `spiral export`: refused for now with a SolutionError saying why (the synodic frame
// rotates and the problem has no epochs, which OEM and the CSV's epochs need).
StateTable crtbp_state_table(const nlohmann::json& j, const std::string& source, int per_stage, double rtol);

}  // namespace spiral::problems
