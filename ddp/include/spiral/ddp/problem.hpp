// The discrete multi-phase optimal control problem that the DDP solver
// minimizes (thesis eq. 3.6-3.10). The solver knows nothing of what the
// states mean: a problem supplies, for each phase i with N_i stages,
//   x_{i,k+1} = f_{i,k}(x_{i,k}, u_{i,k}, w_i)        transition (eq. 3.6)
//   x_{i,0}   = Gamma_i(w_i)                          initial function (eq. 3.6)
//   L_{i,k}(x_{i,k}, u_{i,k}, w_i)                    stage cost (eq. 3.9)
//   phi_i(y_i), psi_i(y_i)                            objective and constraints (eq. 3.10)
// where y_i = [x_{i,N_i}, w_i, x_{i+1,0}, w_{i+1}] links phase i to phase i+1
// (for the last phase y = [x_{N}, w]). First and second derivatives of each
// are supplied on request; the transition's derivatives are the first- and
// second-order state transition matrices of the augmented state
// z = [x, u, w] (eq. 3.20-3.21), and must be the exact derivatives of the
// discrete map the forward pass evaluates.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <string>
#include <vector>

namespace spiral::ddp {

using Eigen::MatrixXd;
using Eigen::VectorXd;

struct PhaseDims {
  int nx = 0;      // state
  int nu = 0;      // control per stage
  int nw = 0;      // static parameters of the phase
  int nc = 0;      // phase constraints psi_i
  int stages = 0;  // N_i
  [[nodiscard]] int nz() const { return nx + nu + nw; }
};

// Where a problem writes a stage transition and its STM and STT. The views
// point into the solver's preallocated per-stage storage.
//   stm(i, a)            = d x_{k+1}^i / d z^a          (nx x nz)
//   stt[i](a, b)         = d2 x_{k+1}^i / d z^a d z^b   (nx blocks of nz x nz)
struct TransitionOut {
  Eigen::Map<VectorXd> x_next;
  Eigen::Map<MatrixXd> stm;
  Eigen::Map<MatrixXd> stt;  // nz x (nx*nz): block i is stt.middleCols(i*nz, nz)
  [[nodiscard]] auto stt_block(int i, int nz) { return stt.middleCols(i * nz, nz); }
};

// Value, gradient and Hessian of a scalar function.
struct ScalarExpansion {
  double value = 0.0;
  VectorXd grad;
  MatrixXd hess;
  void resize(int n) {
    value = 0.0;
    grad.setZero(n);
    hess.setZero(n, n);
  }
};

// Value, Jacobian and per-component Hessians of a vector function.
struct VectorExpansion {
  VectorXd value;
  MatrixXd jac;
  std::vector<MatrixXd> hess;
  void resize(int m, int n) {
    value.setZero(m);
    jac.setZero(m, n);
    hess.assign(static_cast<std::size_t>(m), MatrixXd::Zero(n, n));
  }
};

class Problem {
 public:
  virtual ~Problem() = default;

  [[nodiscard]] virtual int num_phases() const = 0;
  [[nodiscard]] virtual PhaseDims dims(int phase) const = 0;

  // x_{i,0} = Gamma_i(w_i), with derivatives when `derivs` is true
  // (out.value is x0, out.jac is Gamma_w, out.hess[j] is Gamma_ww of x0^j).
  virtual void initial_state(int phase, const VectorXd& w, VectorExpansion& out, bool derivs) const = 0;

  // The forward pass' transition, states only.
  virtual void transition(int phase, int k, const VectorXd& x, const VectorXd& u, const VectorXd& w,
                          Eigen::Ref<VectorXd> x_next) const = 0;
  // The same transition with its STM and STT. Called concurrently for
  // different stages from OpenMP threads: it must be thread-safe.
  virtual void transition_derivatives(int phase, int k, const VectorXd& x, const VectorXd& u,
                                      const VectorXd& w, TransitionOut& out) const = 0;

  // Stage cost L_{i,k} (eq. 3.9) over z = [x, u, w]; absent by default.
  [[nodiscard]] virtual bool has_stage_cost(int phase) const { return false; }
  virtual void stage_cost(int phase, int k, const VectorXd& x, const VectorXd& u, const VectorXd& w,
                          ScalarExpansion& out, bool derivs) const {}

  // phi_i and psi_i of y_i = [x_{i,N}, w_i, x_{i+1,0}, w_{i+1}] (eq. 3.10).
  virtual void phase_objective(int phase, const VectorXd& y, ScalarExpansion& out, bool derivs) const = 0;
  virtual void phase_constraints(int phase, const VectorXd& y, VectorExpansion& out, bool derivs) const = 0;

  // Controls that have no effect on stage k's transition at u (the steering
  // angles of a coasting stage) get no gradient, so the solver would never
  // move them, yet they can decide whether the other controls (the throttle)
  // have a descent direction. The forward pass offers every trial control
  // here, with x the trial state x_k and vx_next the gradient V_x of the
  // nominal's cost-to-go at x_{k+1} (eq. 3.17b); a problem may set such idle
  // controls, leaving the transition and the stage cost unchanged, and
  // returns true if it did. Default: no change.
  virtual bool orient_idle_controls(int phase, int k, const VectorXd& x, const VectorXd& w,
                                    const Eigen::Ref<const VectorXd>& vx_next, Eigen::Ref<VectorXd> u) const {
    return false;
  }

  // Bounds on controls (sec. 6: throttle in [0, 1]) and parameters.
  virtual void control_bounds(int phase, int k, Eigen::Ref<VectorXd> lower, Eigen::Ref<VectorXd> upper) const {
    lower.setConstant(-std::numeric_limits<double>::infinity());
    upper.setConstant(std::numeric_limits<double>::infinity());
  }
  virtual void parameter_bounds(int phase, Eigen::Ref<VectorXd> lower, Eigen::Ref<VectorXd> upper) const {
    lower.setConstant(-std::numeric_limits<double>::infinity());
    upper.setConstant(std::numeric_limits<double>::infinity());
  }
  // Trust-region scaling D of the phase's parameter step (eq. 3.38 applied to dw in
  // eq. 3.37: ||D dw|| <= Delta), positive entries. Default: the identity, as the
  // thesis has it "unless otherwise noted" (sec. 7.3; sec. 7.3.6 reduces the entry of
  // a phase's initial mass tenfold, so that it takes larger steps).
  virtual void parameter_scaling(int phase, Eigen::Ref<VectorXd> d) const { d.setOnes(); }
};

}  // namespace spiral::ddp
