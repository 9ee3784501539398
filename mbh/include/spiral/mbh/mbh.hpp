// Monotonic basin hopping (thesis sec. 3.9.2, Algorithm 1), generic over a
// user-supplied local solver. Knows nothing about astrodynamics or DDP.
//
// Determinism: every random number is drawn on the coordinating thread (the
// thread calling run()) from one boost::random::mt19937_64 seeded by
// Options::seed. With concurrency == 1 a run is exactly reproducible (given a
// deterministic local solver and no wall-time stop): the reproducible mode.
// With concurrency K > 1 the schedule is steady-state: K solves are in flight,
// and whenever one finishes its hop is processed and the next start point is
// drawn from the incumbent of that moment. Which incumbent a hop starts from
// then depends on which solves finish first, so such a run is not
// reproducible; hops are numbered in the order they finish.
#pragma once

#include "spiral/mbh/distributions.hpp"

#include <Eigen/Dense>

#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace spiral::mbh {

// Start point of a local solve: decision vector plus an opaque payload (e.g.
// controls and multipliers carried through a hop, sec. 3.9.2).
struct Candidate {
  Eigen::VectorXd x;
  std::shared_ptr<const void> payload;
};

struct LocalResult {
  Eigen::VectorXd x;
  double objective = std::numeric_limits<double>::infinity();
  double constraint_norm = std::numeric_limits<double>::infinity();  // ||psi||
  bool feasible = false;
  std::shared_ptr<const void> payload;
  int iterations = 0;
  double seconds = 0.0;
  // Set by run() when the solver threw: what() of the exception (the hop is
  // then infeasible). Errors are counted, reported in the events and end the
  // run after Options::max_solver_errors; they are never silently dropped.
  std::string error;
};

// Must be thread-safe when Options::concurrency > 1. An exception thrown by
// the solver (std::bad_alloc included) is caught: the hop is infeasible and
// its result carries the error.
using LocalSolve = std::function<LocalResult(const Candidate& start)>;

// Initial: first solve done. HopResult: every hop, in hop order, exactly once.
// Improvement: a feasible point became x_current (Algorithm 1 "save x* to
// archive"; without restarts this is exactly a new best). Restart: a random
// restart point was drawn (its solve follows as a HopResult with restart set;
// its hop field counts the hops started so far, which with K > 1 need not be
// the number the HopResult gets).
// Status: every status_every_hops hops and once at the end (with stop_reason).
// Immigration: a point from another island (Options::immigrate), accepted or not; its
// hop field is the number of hops processed so far. Not an Improvement: the island it
// came from has already saved it.
enum class EventKind { Initial, HopResult, Improvement, Restart, Status, Immigration };
enum class StopReason { None, MaxHops, MaxSeconds, MaxHopsWithoutImprovement, Requested, SolverErrors };

struct Event {
  EventKind kind = EventKind::Status;
  int hop = 0;                 // 0 = initial solve, hops are numbered 1, 2, ...
  Candidate start;             // start point of the solve (Initial/HopResult/Restart)
  LocalResult result;          // sanitized result (Initial/HopResult/Improvement)
  bool accepted = false;       // became x_current (HopResult)
  bool time_hopped = false;    // at least one time variable shifted (HopResult)
  bool restart = false;        // this hop started from a random restart point
  bool have_feasible = false;  // a feasible point is known
  double best_objective = std::numeric_limits<double>::infinity();
  double elapsed_seconds = 0.0;
  StopReason stop_reason = StopReason::None;  // final Status event
  std::string message;
};

struct Options {
  // Bounds per variable (size n; +/-infinity allowed unless restarts are on).
  Eigen::VectorXd lower, upper;
  // Which variables are perturbed (size n, or empty = all).
  std::vector<bool> perturb_mask;
  // Per-variable step scale (size n, or empty = all ones).
  Eigen::VectorXd step_scale;
  StepDistribution distribution = StepDistribution::Pareto;
  double pareto_alpha = 1.5;
  bool random_sign = true;   // otherwise steps are always in the + direction
  bool clip_to_bounds = true;

  // Time hop (Algorithm 1 inner for-loop): each listed time variable is shifted
  // by +/- time_hop_period (equal probability) with probability rho_time_hop,
  // applied after the random perturbation and before clipping. When
  // time_hop_together is set, one draw decides for all time variables and they
  // share the same shift (keeps times of flight fixed).
  std::vector<int> time_indices;
  double rho_time_hop = 0.2;
  double time_hop_period = 0.0;
  bool time_hop_together = false;

  // Stop criteria, checked before each hop starts. A hop that has started is
  // always finished and processed (none is lost), so with K > 1 the wall-time,
  // no-improvement, error and stop_requested criteria may overshoot by up to
  // K - 1 hops (and one solve time). max_hops is exact.
  int max_hops = 100;                       // < 0: unlimited
  double max_seconds = std::numeric_limits<double>::infinity();
  // < 0: disabled. Counts consecutive hops without an Algorithm-1 acceptance
  // (feasible J decrease, or ||psi|| decrease while infeasible).
  int max_hops_without_improvement = -1;

  // Restart from a uniform random point in the bounds after this many
  // consecutive non-accepted hops (<= 0: disabled). The restart result becomes
  // x_current unconditionally; the best feasible point is kept.
  int restart_after_failures = 0;

  std::uint64_t seed = 0;
  // K solves at once, in a tbb::task_arena of K worker slots (run() asks TBB
  // for K workers for its duration; a lower max_allowed_parallelism set by the
  // application with its own tbb::global_control still limits them).
  int concurrency = 1;

  // Stop starting hops when this returns true (StopReason::Requested), e.g.
  // on a signal. Called on the coordinating thread; a solver may watch the
  // same condition to abandon a solve in flight.
  std::function<bool()> stop_requested;
  // Stop once this many solves have thrown (StopReason::SolverErrors; 0 acts as 1); < 0: never.
  int max_solver_errors = 10;
  // Result::history keeps the most recent hops only, at most this many.
  std::size_t history_limit = 10'000;

  // Islands (the island model: several run()s, e.g. one per MPI rank, that trade
  // incumbents). Every migrate_every_hops processed hops (> 0), `emigrate` is given
  // x_current when it is feasible. After every processed hop `immigrate` is polled:
  // each point it returns is sanitized and replaces x_current when Algorithm 1 would
  // accept it (feasible, and J below x_current's or x_current infeasible), and becomes
  // the best when it is better; it then counts as an improvement for the stall and
  // restart counters. Both are called on the coordinating thread, and a run that
  // receives immigrants is not reproducible.
  int migrate_every_hops = 0;
  std::function<void(const LocalResult& incumbent)> emigrate;
  std::function<std::vector<LocalResult>()> immigrate;

  int status_every_hops = 0;  // > 0: Status event every N hops (always a final one)
  // Called only from the coordinating thread (the caller of run()).
  std::function<void(const Event&)> on_event;
};

struct HopRecord {
  int hop = 0;
  bool restart = false;
  bool time_hopped = false;
  Eigen::VectorXd start;
  Eigen::VectorXd x;
  double objective = 0.0;
  double constraint_norm = 0.0;
  bool feasible = false;
  bool accepted = false;
  bool improved_best = false;
  int iterations = 0;
  double seconds = 0.0;
};

struct Result {
  bool found_feasible = false;
  LocalResult best;      // best feasible point (meaningful iff found_feasible)
  LocalResult current;   // final x_current
  // The most recent hops in order (the initial solve is hop 0), at most
  // Options::history_limit; history_dropped older ones were discarded.
  std::vector<HopRecord> history;
  std::size_t history_dropped = 0;
  int solver_errors = 0;           // solves that threw
  std::string last_solver_error;   // what() of the last one
  int hops = 0;
  int restarts = 0;
  int immigrants = 0;           // points received from other islands
  int immigrants_accepted = 0;  // of which became x_current
  int emigrations = 0;          // incumbents given to emigrate
  StopReason stop_reason = StopReason::None;
  double elapsed_seconds = 0.0;
};

// One perturbation of x (Algorithm 1: perturb, then time hop, then clip).
struct Perturbation {
  Eigen::VectorXd x;          // final start point (clipped if enabled)
  Eigen::VectorXd unclipped;  // x_current + step + time_shift
  Eigen::VectorXd step;       // random step (zero on masked-out variables)
  Eigen::VectorXd time_shift; // 0 or +/- period on time variables, else 0
  bool time_hopped = false;
};

// Throws std::invalid_argument on inconsistent options for dimension n.
void validate(const Options& opt, Eigen::Index n);

// Draw order (fixed): for each perturbed variable i ascending: magnitude, then
// sign (if random_sign); then for each time variable (or once if together):
// uniform for the hop decision, then a sign if hopping.
Perturbation perturb(const Eigen::VectorXd& x, const Options& opt, Rng& rng);

// Non-finite objective / constraint norm / x => infeasible (norm -> +inf when
// non-finite).
LocalResult sanitize(LocalResult r);

// Run Algorithm 1 from `initial`.
Result run(const LocalSolve& solve, const Candidate& initial, const Options& opt);

}  // namespace spiral::mbh
