// Double-integrator problems for the DDP core, shared by tests/ddp_test.cpp and
// tools/bench/bench_path_penalty.cpp: the transition of a double integrator and a rest-to-
// rest transfer with a speed limit by the quadratic path penalty of eq. 6.2.
#pragma once

#include <spiral/ddp/problem.hpp>
#include <spiral/ddp/solver.hpp>

#include <Eigen/Core>

#include <vector>

namespace spiral::ddp::toys {

// Double integrator x = [p, v], exact zero-order-hold discretization with step h:
// x+ = F x + B u. Stage cost 0.5 * h * u^2.
struct DoubleIntegrator {
  double h;
  Eigen::Matrix2d F() const { return (Eigen::Matrix2d() << 1, h, 0, 1).finished(); }
  Eigen::Vector2d B() const { return Eigen::Vector2d(0.5 * h * h, h); }
  // The transition with its STM (d x+ / d [x, u, w]) and STT (zero).
  void step(const VectorXd& x, const VectorXd& u, Eigen::Ref<VectorXd> xn) const { xn = F() * x + B() * u[0]; }
  void step(const VectorXd& x, const VectorXd& u, TransitionOut& out) const {
    out.x_next = F() * x + B() * u[0];
    out.stm.setZero();
    out.stm.leftCols(2) = F();
    out.stm.col(2) = B();
    out.stt.setZero();
  }
};

// A problem on the double integrator di, with a stage cost.
class DoubleIntegratorProblem : public Problem {
 public:
  DoubleIntegrator di{0.2};
  void transition(int, int, const VectorXd& x, const VectorXd& u, const VectorXd&,
                  Eigen::Ref<VectorXd> xn) const override {
    di.step(x, u, xn);
  }
  void transition_derivatives(int, int, const VectorXd& x, const VectorXd& u, const VectorXd&,
                              TransitionOut& out) const override {
    di.step(x, u, out);
  }
  bool has_stage_cost(int) const override { return true; }
};

// Rest to rest over [0, 1] in N stages with a speed limit by the quadratic penalty of eq.
// 6.2: x = [p, v], x+ = F x + B u, x_N = [1, 0] (psi), L_k = 0.5 h u^2 + c max(0, v_k -
// v_max)^2. The unlimited optimum peaks at v = 1.5; with v_max = 1.2 about half of the
// stages ride the limit, each of whose curvature jumps from 0 to 2c at v_max.
class SpeedLimitToy final : public DoubleIntegratorProblem {
 public:
  int N = 60;
  double c = 1e4, v_max = 1.2;
  // N stages over [0, 1] (step di.h = 1/N), weight c, limit v_max.
  SpeedLimitToy() : SpeedLimitToy(60, 1e4, 1.2) {}
  SpeedLimitToy(int n, double weight, double limit) : N(n), c(weight), v_max(limit) { di.h = 1.0 / n; }
  int num_phases() const override { return 1; }
  PhaseDims dims(int) const override { return PhaseDims{2, 1, 0, 2, N}; }
  void initial_state(int, const VectorXd& w, VectorExpansion& out, bool) const override {
    out.resize(2, static_cast<int>(w.size()));
  }
  void stage_cost(int, int, const VectorXd& x, const VectorXd& u, const VectorXd&, ScalarExpansion& out,
                  bool derivs) const override {
    out.resize(3);
    const double g = x[1] - v_max;
    const double h = di.h;
    out.value = 0.5 * h * u[0] * u[0] + (g > 0.0 ? c * g * g : 0.0);
    if (derivs) {
      out.grad[2] = h * u[0];
      out.hess(2, 2) = h;
      if (g > 0.0) {
        out.grad[1] = 2.0 * c * g;
        out.hess(1, 1) = 2.0 * c;
      }
    }
  }
  void phase_objective(int, const VectorXd& y, ScalarExpansion& out, bool) const override {
    out.resize(static_cast<int>(y.size()));
  }
  void phase_constraints(int, const VectorXd& y, VectorExpansion& out, bool derivs) const override {
    out.resize(2, static_cast<int>(y.size()));
    out.value << y[0] - 1.0, y[1];
    if (derivs) out.jac.block(0, 0, 2, 2).setIdentity();
  }
};

// Tight settings from a unit first radius and Sigma = 10 (the bounded-control and
// path-penalty tests, bench_path_penalty), and a solve from zero controls and nw zero parameters.
inline Options tight_options(int max_iterations) {
  Options o;
  o.trust_region_initial = 1.0;
  o.penalty = {10.0};
  o.feasibility_tolerance = 1e-9;
  o.optimality_tolerance = 1e-12;
  o.max_iterations = max_iterations;
  return o;
}
inline Summary solve_from_zero(const Problem& p, int nw, const Options& o, Trajectory& t) {
  std::vector<VectorXd> u{VectorXd::Zero(1)}, w{VectorXd::Zero(nw)};
  t = make_trajectory(p, u, w);
  Solver s(p, o);
  return s.solve(t);
}

}  // namespace spiral::ddp::toys
