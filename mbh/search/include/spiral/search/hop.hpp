// The date search's hop (thesis sec. 3.9.2, Algorithm 1, over w = [t0, tf] of the
// variable-time rendezvous of sec. 3.9.1): one DDP solve from a candidate's dates and
// its parent's trajectory, and the feasibility criteria a result must meet before it is
// archived. `spiral search` runs mbh::run with a HopSolver as its local solve.
//
// A hop's result is feasible when the DDP solve converged with ||psi|| <= the solver's
// feasibility tolerance, every value is finite, the time of flight lies in
// [tof_min, tof_max], and an independent re-propagation (problems::verify_solution,
// adaptive RK8(7) at rtol 1e-12) of the equivalent fixed-date solution misses the target
// by less than kVerifyMaxPositionKm and kVerifyMaxVelocityMms (kinds/rendezvous/solution.hpp), the
// limits of `spiral verify`. The DDP box bounds t0 and tf separately: a solve that ends
// with a time of flight outside the window is solved again from there in a box of at most
// +/- 1 day around its t0 whose every point has an admissible time of flight.
#pragma once

#include <spiral/archive/queue.hpp>
#include <spiral/ddp/options.hpp>
#include <spiral/ddp/problem.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/mbh/mbh.hpp>
#include <spiral/kinds/rendezvous/rendezvous_tv.hpp>

#include <nlohmann/json.hpp>

#include <functional>
#include <memory>
#include <string>

namespace spiral::search {

// What a hop carries from solve to solve (mbh's payload): the trajectory, and for a
// feasible result what the archive records.
struct HopPayload {
  ddp::Trajectory traj;
  bool feasible = false;
  double final_mass_kg = 0.0, t0_jd = 0.0, tf_jd = 0.0, tof_days = 0.0;
  std::string solution_json;  // the fixed-date solution with its verification, no config text
  // The archive id once written; set and read on the coordinating thread only.
  mutable std::shared_ptr<const archive::Ticket> ticket;
  // Which island's hop found it (rank, hop), for the parent links of a distributed
  // search; -1 until known. Set and read on the coordinating thread only.
  mutable int origin_rank = -1;
  mutable long long origin_hop = -1;
};

// Abandons a DDP solve of a search at its next iteration once `stop` says so, by throwing
// SolveAbandoned (the search's solve catches it and reports the hop as not a result).
struct SolveAbandoned {};
class StopObserver final : public ddp::Observer {
 public:
  explicit StopObserver(std::function<bool()> stop) : stop_(std::move(stop)) {}
  void on_iteration(const ddp::IterationInfo&) override {
    if (stop_ && stop_()) throw SolveAbandoned{};
  }

 private:
  std::function<bool()> stop_;
};

// The typed payload of a candidate or a result (nullptr when it has none).
const HopPayload* payload_of(const mbh::Candidate& c);
const HopPayload* payload_of(const mbh::LocalResult& r);

// Days since the problem's reference epoch <-> the nondimensional times w.
Eigen::VectorXd w_of_days(const problems::VariableTimeRendezvousProblem& p, const Eigen::VectorXd& days);
Eigen::VectorXd days_of_w(const problems::VariableTimeRendezvousProblem& p, const Eigen::VectorXd& w);

// A first trajectory of the problem at dates w from a solution JSON's controls and
// multipliers (SolutionError when they do not fit the problem).
ddp::Trajectory trajectory_from_json(const problems::VariableTimeRendezvousProblem& p, const nlohmann::json& j,
                                     const std::string& source, const Eigen::VectorXd& w);

// mbh's local solve for the date search. Thread-safe: each call builds its own solvers.
struct HopSolver {
  const problems::VariableTimeRendezvousProblem* problem = nullptr;
  ddp::Options solver;
  std::string config_text;  // given to solution_to_json, then left out of the JSON
  double tof_min = 0.0, tof_max = 0.0;  // days
  double span = 0.0;                    // departure window length, days
  std::shared_ptr<const HopPayload> fallback;  // the trajectory of starts without a payload
  // Polled before the solve and at every DDP iteration; true abandons the solve, which
  // then returns iterations = -1 (not a result; mbh's caller skips it).
  std::function<bool()> stop;
  // Writes every solve and verification to stderr (SPIRAL_SEARCH_TRACE).
  bool trace = false;

  mbh::LocalResult operator()(const mbh::Candidate& c) const;
};

}  // namespace spiral::search
