// Self-contained JSON solution files of the CRTBP kind (format "spiral-crtbp-solution"):
// the system's constants, the spacecraft, the orbits and phases the boundary states come
// from, states (nondimensional, synodic) and controls at every stage, and the
// independent verification by adaptive re-integration in the CRTBP.
#pragma once

#include <spiral/io/json.hpp>
#include <spiral/io/state_table.hpp>
#include <spiral/kinds/crtbp/crtbp.hpp>
#include <spiral/kinds/crtbp/multi_phase.hpp>

#include <nlohmann/json.hpp>
#include <string>

namespace spiral::problems {

nlohmann::json crtbp_solution_to_json(const CrtbpTransferProblem& problem, const ddp::PhaseTrajectory& traj,
                                      const ddp::Summary& summary, const std::string& config_text);
// A multi-phase solution: the same format, the phases' stages one after the other in
// 'trajectory' (each row's t_days from the departure; a row that starts a phase holds
// that phase's initial state), and 'phases' with each phase's stages, duration, first
// stage and initial state (its discontinuity from the previous phase's end is psi_i).
nlohmann::json crtbp_solution_to_json(const CrtbpMultiPhaseProblem& problem, const ddp::Trajectory& traj,
                                      const ddp::Summary& summary, const std::string& config_text);

bool is_crtbp_solution(const nlohmann::json& j);
CrtbpSpec crtbp_spec_from_json(const nlohmann::json& j, const std::string& source);
// Controls and multipliers of a CRTBP solution as a first iterate for `problem`; the
// controls are resampled piecewise constant in time when the stage counts differ.
ddp::PhaseTrajectory crtbp_guess_from_json(const nlohmann::json& j, const std::string& source,
                                           const CrtbpTransferProblem& problem);
// The same for a multi-phase problem, from a solution with the same phases and stage
// counts (SolutionError otherwise): controls, durations, target phase and the later
// phases' initial states as the file has them.
ddp::Trajectory crtbp_guess_from_json(const nlohmann::json& j, const std::string& source,
                                      const CrtbpMultiPhaseProblem& problem);

struct CrtbpVerifyReport {
  double rtol = 0.0;
  long steps = 0;
  double psi_norm = 0.0;             // true ||psi|| of all phases, nondimensional (eq. 7.4b, 7.6)
  double continuity_norm = 0.0;      // its inter-phase part (0 for one phase)
  double position_miss_km = 0.0;
  double velocity_miss_kms = 0.0;
  double final_mass_kg = 0.0;
  double claimed_final_mass_kg = 0.0;
  double claimed_psi_norm = 0.0;
  double min_earth_distance_km = 0.0;  // over the adaptive steps
  double min_moon_distance_km = 0.0;
  double max_thrust_norm = 0.0;      // Cartesian controls: the largest |u| of the stages
  std::string integration_error;     // non-empty when the integration failed
};
// Re-propagates the solution's controls from its departure state with the adaptive
// RK8(7) at `rtol`, stage by stage over the rows' times (through every phase, whatever
// their initial states say), independent of the fixed-step map of the solve.
CrtbpVerifyReport verify_crtbp_solution(const nlohmann::json& j, const std::string& source, double rtol = 1e-12);

// `spiral export`: the solution's states in the synodic frame, in km and km/s, with days
// since departure in place of epochs (the CRTBP has none), the stage controls and the
// unit thrust direction in the synodic frame at each row (the direction of the model's
// own thrust acceleration, whatever the control set). per_stage 1: the rows are the
// file's stage points; more: its controls re-integrated by adaptive RK8(7) at rtol,
// per_stage rows a stage, each phase from its own initial state. An OEM is refused
// (oem_refusal: no epochs, no inertial frame). SolutionError for a malformed file,
// ReintegrationFailure if the integration cannot end.
StateTable crtbp_state_table(const nlohmann::json& j, const std::string& source, int per_stage, double rtol);

}  // namespace spiral::problems
