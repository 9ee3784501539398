// Multi-phase CRTBP transfers (thesis sec. 7.3.3-7.3.6, eq. 7.5-7.6, 7.9): the phases of
// CrtbpSpec::phases in sequence, each with RSW thrust about the Moon on its own stages,
//   x_{0,0} = the departure state,     x_{i,0} = Gamma_i(w_i) = w_i's last 7 entries (eq. 7.5)
//   psi_i = x_{i,N_i} - x_{i+1,0}  (position, velocity and mass, Sigma = I7; eq. 7.6d)
//   psi_{M-1} = x_f - x_t(tau),  phi_{M-1} = -m_f,  phi_i = 0                (eq. 7.6)
// with w_i = [dt_i (a free duration), tau (a free target phase, last phase only), x_{i,0}
// (i > 0)] (eq. 7.9, with each phase's own duration: the thesis' "t_f" of its second
// phase is that phase's duration, which its 27.0 days of flight confirm). The first
// iterate may be discontinuous between phases (the thesis starts the later phases on
// the target state).
#pragma once

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/crtbp/crtbp.hpp>
#include <spiral/phase/multi_phase.hpp>

#include <vector>

namespace spiral::problems {

class CrtbpMultiPhaseProblem final : public MultiIntegratedPhase {
 public:
  static constexpr int nx = kCrtbpNx, nu = kCrtbpNu;

  // `spec.phases` must hold two or more phases.
  explicit CrtbpMultiPhaseProblem(const CrtbpSpec& spec);

  [[nodiscard]] const CrtbpSpec& spec() const { return spec_; }
  [[nodiscard]] const Units& units() const { return units_; }
  [[nodiscard]] const CrtbpVec6& departure_nd() const { return x0_; }
  [[nodiscard]] const CrtbpVec6& target_nd() const { return xt_; }
  [[nodiscard]] const StageCost<kCrtbpNx, kCrtbpNu>& path_cost() const { return cost_; }
  // The phase's free time variables (duration, and tau for the last) before its state.
  [[nodiscard]] int time_variables(int i) const;
  // The first iterate: every phase's constant controls, w at the spec's values (the
  // later phases' initial states as CrtbpPhaseSpec says, with m = m_0), zero multipliers.
  [[nodiscard]] ddp::Trajectory first_iterate() const;
  // The duration of each phase (days) and the target phase at w.
  [[nodiscard]] std::vector<double> phase_durations_days(const ddp::Trajectory& t) const;
  [[nodiscard]] double target_phase_days(const ddp::Trajectory& t) const;

  ddp::PhaseDims dims(int i) const override;
  void initial_state(int i, const ddp::VectorXd& w, ddp::VectorExpansion& out, bool derivs) const override;
  [[nodiscard]] bool has_stage_cost(int) const override { return cost_.active(); }
  void stage_cost(int i, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w,
                  ddp::ScalarExpansion& out, bool derivs) const override;
  void phase_objective(int i, const ddp::VectorXd& y, ddp::ScalarExpansion& out, bool derivs) const override;
  void phase_constraints(int i, const ddp::VectorXd& y, ddp::VectorExpansion& out, bool derivs) const override;
  void parameter_bounds(int i, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const override;
  // The identity but for a later phase's initial mass: spec.mass_parameter_scaling.
  void parameter_scaling(int i, Eigen::Ref<ddp::VectorXd> d) const override;

 private:
  [[nodiscard]] int last() const { return static_cast<int>(spec_.phases.size()) - 1; }
  CrtbpSpec spec_;
  Units units_;
  CrtbpVec6 x0_, xt_;
  StageCost<kCrtbpNx, kCrtbpNu> cost_;
};

}  // namespace spiral::problems
