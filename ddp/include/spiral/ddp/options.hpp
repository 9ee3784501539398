// Options and outcome of a DDP solve, as plain structs (cf. Ceres Solver::Options
// and Summary). Defaults are those used for the thesis' Earth-Mars case.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace spiral::ddp {

struct Options {
  int max_iterations = 2000;
  double time_limit_s = 0.0;              // 0: none
  double feasibility_tolerance = 1e-8;    // on ||psi|| (problem units), sec. 3.7
  double optimality_tolerance = 1e-9;     // on |ER_0,0| (eq. 3.39), sec. 3.7
  // Trust region (eq. 3.38, 3.40): radius on ||D du||, ||D dlambda||, ||D dw||.
  double trust_region_initial = 0.1;
  double trust_region_min = 1e-10;
  double trust_region_max = 10.0;
  double trust_region_kappa = 0.5;        // kappa of eq. 3.40
  double trust_region_epsilon = 0.5;      // epsilon_1 of eq. 3.40: accept rho in [1-eps, 1+eps]
  // Acceptance measures |dJ - ER| against max(|ER|, model_error_floor * S),
  // S the sum of the absolute predicted changes (control decreases and
  // multiplier increases); 1 judges against S alone.
  double model_error_floor = 1.0;
  // A trial with ||psi|| above max_constraint_growth x max(||psi||, 100 x
  // feasibility_tolerance) is rejected; 0 disables.
  double max_constraint_growth = 0.0;
  // Penalty matrix Sigma (eq. 3.8), diagonal; one entry per constraint, or one
  // entry used for all. Held constant over the iterations (sec. 3.4).
  std::vector<double> penalty = {1.0};
  // Penalty update, as the method of multipliers does between its outer
  // iterations (Bertsekas 1982, sec. 2.2; Conn, Gould & Toint's LANCELOT):
  // every penalty_check_iterations accepted iterations, if ||psi|| is above the
  // feasibility tolerance and has not fallen below penalty_decrease times its
  // value at the previous check, every entry of Sigma is multiplied by
  // penalty_growth, up to penalty_max. penalty_growth = 1 holds Sigma
  // constant, as the thesis does (sec. 3.4). Why: with Sigma too small for
  // the problem's scaling the multipliers grow for hundreds of iterations
  // while ||psi|| stalls; with it too large the first steps are tiny. The
  // test is for stagnation (under 10 % in 50 accepted iterations), not for
  // slow progress: asking for halving raised Sigma to 1e6 on an Earth-Mars
  // solve that was converging, which then crawled; checking every 25 did the
  // same to TOPS P3 (CHANGELOG.md).
  double penalty_growth = 10.0;
  double penalty_max = 1e6;
  // Warm starts: when the first iterate already meets the constraints to 100 x
  // feasibility_tolerance, every entry of Sigma starts at max(entry,
  // warm_start_penalty); 0 leaves Sigma as given. A first iterate that meets the
  // constraints but brings no multipliers (or another optimum's) is not an AL
  // stationary point, and a small Sigma lets the first steps trade the constraints for
  // cost: DADDy's Lyapunov solution (||psi|| 1.6e-7 in Spiral's CRTBP) solved from at
  // Sigma = 1 went to ||psi|| 8e-4 and ended 5.8 g lighter than it started, at Sigma =
  // 1e4 it was polished in 90 iterations to 0.4 g heavier (CHANGELOG.md).
  double warm_start_penalty = 0.0;
  double penalty_decrease = 0.9;
  int penalty_check_iterations = 50;
  // Local infeasibility: this many consecutive checks without that decrease
  // while Sigma is at penalty_max end the solve (Termination::LocallyInfeasible):
  // the iterate is then near a stationary point of the constraint violation.
  // Not below ||psi|| = sqrt(feasibility_tolerance): that close, a stall is the
  // endgame's, and the solve goes on to its iteration limit.
  int infeasibility_checks = 2;
  // Trust-region scaling D = diag(control_scaling) of the stage controls
  // (eq. 3.38: ||D du|| <= Delta); one entry per control or one for all;
  // empty is the identity. The thesis scales the throttle by its maximum and
  // the steering angles by 1/pi (eq. 7.7) so that the angles may take
  // larger steps.
  std::vector<double> control_scaling;
  // OpenMP threads for the STM sweep. 0 chooses from the problem's size: the
  // first sweep runs on one thread and is timed, and later sweeps use at most
  // omp_get_max_threads() threads with at least parallel_work_per_thread_s
  // seconds of that work each (one thread below it). Why: a parallel region
  // costs a wake-up of every thread, up to a scheduler time slice on a busy
  // machine; the 40-stage Earth-Mars sweep (about 1 ms) gains nothing from a
  // second thread and lost up to 5x with one.
  int threads = 0;
  double parallel_work_per_thread_s = 2e-3;
  // Upper bound of the threads chosen with threads = 0; 0: omp_get_max_threads().
  // Set by callers that run several solves at once (a portfolio) to share the cores.
  int max_threads = 0;
  bool update_multipliers = true;         // eq. 3.33
  // Trust radius of the multiplier step (eq. 3.33, TRQP(-J_l, -J_ll, D) of
  // sec. 3.6): min(Delta, multiplier_step_cap * ||2 Sigma psi||), i.e. at most
  // this multiple of the first-order method-of-multipliers step; 0 leaves it
  // at Delta. Why: J_ll is assembled from the trust-region-shifted control
  // Hessians, so while the control steps are limited it underestimates the
  // controls' response and overestimates the multiplier step. With 400
  // Earth-Mars stages an uncapped step makes lambda and psi oscillate for
  // thousands of iterations; a cap of 2-8 converges in about 400 (40 stages
  // are unaffected: 169 iterations either way).
  double multiplier_step_cap = 4.0;
  int max_stall_iterations = 50;          // consecutive rejected iterations at the minimum radius
  // Bound on the feedback gains (eq. 3.15 B, C, D; 3.33 C; 3.36 B-D) in
  // nondimensional units: curvature of a gain's Hessian is floored at
  // ||J_ur|| / max_feedback_gain. Unbounded gains along directions with little
  // curvature but strong coupling (steering on thrust arcs) make the cost-to-go
  // Hessian grow geometrically upstream; 0 disables the bound.
  double max_feedback_gain = 100.0;
  // false: the bound applies to a control or parameter gain only along
  // directions where the stage's quadratic model in the states and parameters
  // is not convex, in the plane of the direction and its coupling (solver.cpp,
  // solve_gains); there full feedback cannot bend the cost-to-go downward, and
  // bounding it starves stiff stage terms (an apsis penalty holding stages at
  // their bound crawls in rejected steps). Multiplier gains stay bounded. The
  // many-revolution kind's default with apsis bounds; elsewhere (the CRTBP's
  // cold starts, the Mars transfer's eclipse-duration penalty) the bound on
  // every gain converges where this stalls or needs more iterations
  // (CHANGELOG.md).
  bool bound_convex_gains = true;

  // Empty when valid; otherwise a message naming the option and its value.
  [[nodiscard]] std::string validate() const;
};

enum class Termination { Converged, IterationLimit, TimeLimit, Stalled, NumericalFailure, LocallyInfeasible, Cancelled };
const char* to_string(Termination t);

struct IterationInfo {
  int iteration = 0;
  double cost = 0.0;            // augmented Lagrangian J (eq. 3.9)
  double objective = 0.0;       // sum of phi_i
  double constraint_norm = 0.0; // ||psi||
  double expected_reduction = 0.0;
  double ratio = 0.0;           // rho (eq. 3.39)
  double trust_region = 0.0;    // Delta
  double penalty = 0.0;         // largest entry of Sigma
  bool accepted = false;
  double seconds = 0.0;         // since the start of the solve
};

struct Summary {
  Termination termination = Termination::NumericalFailure;
  std::string message;
  int iterations = 0;
  int accepted_iterations = 0;
  double objective = 0.0;
  double cost = 0.0;
  double constraint_norm = 0.0;
  std::vector<Eigen::VectorXd> multipliers;  // lambda_i per phase
  double penalty = 0.0;           // largest entry of Sigma at the end
  int penalty_updates = 0;        // times Sigma was raised
  int sweep_threads = 0;          // threads of the last STM sweep
  double total_seconds = 0.0;
  double stm_seconds = 0.0;       // STM/STT sweeps
  double backward_seconds = 0.0;  // backward sweeps
  double forward_seconds = 0.0;   // forward passes
  [[nodiscard]] bool converged() const { return termination == Termination::Converged; }
  [[nodiscard]] std::string brief_report() const;
};

// The options of a solve again from `last`'s solution on (nearly) the same problem (a
// finer integration, a smaller mass leak): `options` with Sigma resumed where `last`
// ended (warm_start_penalty, never below the one `options` sets).
[[nodiscard]] Options resumed_options(const Options& options, const Summary& last);

}  // namespace spiral::ddp
