// Hybrid differential dynamic programming (Lantoine & Russell's HDDP as restated
// in the thesis, ch. 3): augmented Lagrangian with a constant penalty matrix,
// multi-phase with static parameters, trust-region quadratic subproblems with
// control bounds, and STMs/STTs computed in parallel over stages (sec. 4.2.4)
// only after an iterate is accepted.
#pragma once

#include <spiral/ddp/options.hpp>
#include <spiral/ddp/problem.hpp>

#include <iosfwd>
#include <memory>
#include <vector>

namespace spiral::ddp {

// Decision variables and states of one phase. Columns are stages.
struct PhaseTrajectory {
  MatrixXd x;       // nx x (N+1)
  MatrixXd u;       // nu x N
  VectorXd w;       // nw
  VectorXd lambda;  // nc, multipliers of psi_i (eq. 3.8)
};
using Trajectory = std::vector<PhaseTrajectory>;

// A trajectory with the controls, parameters and multipliers given and the
// states filled in by a forward pass of `problem` (eq. 3.6).
void forward_simulate(const Problem& problem, Trajectory& traj);
// A trajectory of the right sizes with the given controls in every stage,
// zero parameters and multipliers, states filled in.
Trajectory make_trajectory(const Problem& problem, const std::vector<VectorXd>& controls_per_phase,
                           const std::vector<VectorXd>& parameters_per_phase);

// Progress reports (cf. Ceres IterationCallback): the solver prints nothing itself.
class Observer {
 public:
  virtual ~Observer() = default;
  virtual void on_start(const Problem& problem, const Options& options) {}
  virtual void on_iteration(const IterationInfo& info) = 0;
  virtual void on_finish(const Summary& summary) {}
  // Polled once per iteration: true ends the solve with Termination::Cancelled (the
  // best accepted iterate stays in the trajectory). Must be cheap and thread-safe.
  [[nodiscard]] virtual bool should_stop() const { return false; }
};

// An IPOPT-like iteration table on a stream.
class TablePrinter final : public Observer {
 public:
  explicit TablePrinter(std::ostream& os, int header_every = 25) : os_(os), header_every_(header_every) {}
  void on_start(const Problem& problem, const Options& options) override;
  void on_iteration(const IterationInfo& info) override;
  void on_finish(const Summary& summary) override;

 private:
  std::ostream& os_;
  int header_every_;
  int rows_ = 0;
  double last_penalty_ = 0.0;
};

class Solver {
 public:
  Solver(const Problem& problem, Options options);
  ~Solver();
  Solver(const Solver&) = delete;
  Solver& operator=(const Solver&) = delete;

  // Minimizes from `traj` (controls, parameters and multipliers as the initial
  // guess; states are recomputed). On return `traj` holds the best accepted iterate.
  Summary solve(Trajectory& traj, Observer* observer = nullptr);

  // Bytes of preallocated per-stage storage (STMs, STTs, gains, trial states).
  [[nodiscard]] std::size_t storage_bytes() const;
  // The same figure for `problem` without allocating it.
  [[nodiscard]] static std::size_t storage_bytes(const Problem& problem);
  [[nodiscard]] int total_stages() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace spiral::ddp
