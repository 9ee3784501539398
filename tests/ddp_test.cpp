// DDP core on problems with known solutions: a linear-quadratic problem must
// converge in one iteration (thesis sec. 3.5.1: the quadratic model is exact),
// and a two-phase problem with static parameters, linking constraints and a
// nonlinear initial function must reach the optimum found independently by a
// dense KKT solve and a golden-section search over the parameter.
#include <catch2/catch.hpp>

#include <spiral/ddp/solver.hpp>

#include "double_integrator_toys.hpp"

#include <Eigen/Dense>
#include <cmath>

using namespace spiral::ddp;
using namespace spiral::ddp::toys;

namespace {

// Two phases (or one): phase 0 starts at Gamma_0(w0) = [w0, c sin(w0)] (nonlinear
// when c != 0); phase 1 starts at Gamma_1(w1) = w1 (two parameters). psi_0 links
// the phases (x_{1,0} - x_{0,N}), psi_1 = x_{1,N} - target. phi_0 = 0.5 k (w0 - a)^2.
class TwoPhaseToy final : public DoubleIntegratorProblem {
 public:
  int N0 = 6, N1 = 5;
  double h = 0.2, c = 0.0, k = 3.0, a = 0.4;
  Eigen::Vector2d target{1.0, 0.0};
  bool two_phases = true;
  Eigen::Vector2d w1_scaling{1.0, 1.0};  // Problem::parameter_scaling of phase 1's w

  int num_phases() const override { return two_phases ? 2 : 1; }
  PhaseDims dims(int i) const override {
    if (!two_phases) return PhaseDims{2, 1, 1, 2, N0};
    return i == 0 ? PhaseDims{2, 1, 1, 2, N0} : PhaseDims{2, 1, 2, 2, N1};
  }
  void parameter_scaling(int i, Eigen::Ref<VectorXd> d) const override {
    if (i == 1) d = w1_scaling;
    else d.setOnes();
  }
  void initial_state(int i, const VectorXd& w, VectorExpansion& out, bool derivs) const override {
    const int nw = static_cast<int>(w.size());
    out.resize(2, nw);
    if (i == 0) {
      out.value << w[0], c * std::sin(w[0]);
      if (derivs) {
        out.jac << 1.0, c * std::cos(w[0]);
        out.hess[1](0, 0) = -c * std::sin(w[0]);
      }
    } else {
      out.value = w;
      if (derivs) out.jac.setIdentity();
    }
  }
  void stage_cost(int, int, const VectorXd&, const VectorXd& u, const VectorXd& w, ScalarExpansion& out,
                  bool derivs) const override {
    const int nz = 3 + static_cast<int>(w.size());
    out.resize(nz);
    out.value = 0.5 * h * u[0] * u[0];
    if (derivs) {
      out.grad[2] = h * u[0];
      out.hess(2, 2) = h;
    }
  }
  void phase_objective(int i, const VectorXd& y, ScalarExpansion& out, bool derivs) const override {
    out.resize(static_cast<int>(y.size()));
    if (i == 0) {
      const double d = y[2] - a;  // y = [x_N (2), w0, ...]
      out.value = 0.5 * k * d * d;
      if (derivs) {
        out.grad[2] = k * d;
        out.hess(2, 2) = k;
      }
    }
  }
  void phase_constraints(int i, const VectorXd& y, VectorExpansion& out, bool derivs) const override {
    out.resize(2, static_cast<int>(y.size()));
    if (i == 0 && two_phases) {
      // y = [x_{0,N} (2), w0 (1), x_{1,0} (2), w1 (2)]
      out.value = y.segment(3, 2) - y.head(2);
      out.jac.block(0, 0, 2, 2) = -Eigen::Matrix2d::Identity();
      out.jac.block(0, 3, 2, 2) = Eigen::Matrix2d::Identity();
    } else {
      out.value = y.head(2) - target;
      out.jac.block(0, 0, 2, 2) = Eigen::Matrix2d::Identity();
    }
  }
};

// Independent reference: for fixed w0 the rest is an equality-constrained QP in
// v = [u0 (N0), w1 (2), u1 (N1)] solved by its dense KKT system; w0 by golden section.
double toy_inner(const TwoPhaseToy& p, double w0, Eigen::VectorXd* v_out = nullptr) {
  const Eigen::Matrix2d F = p.di.F();
  const Eigen::Vector2d B = p.di.B();
  const Eigen::Vector2d x0(w0, p.c * std::sin(w0));
  const int N0 = p.N0, N1 = p.two_phases ? p.N1 : 0;
  const int n = N0 + (p.two_phases ? 2 + N1 : 0);
  // x_{0,N} = F^N0 x0 + sum_j F^(N0-1-j) B u_j
  Eigen::MatrixXd M0(2, N0);
  Eigen::Matrix2d Fp = Eigen::Matrix2d::Identity();
  for (int j = N0 - 1; j >= 0; --j) {
    M0.col(j) = Fp * B;
    Fp = Fp * F;
  }
  const Eigen::Vector2d free0 = Fp * x0;
  Eigen::MatrixXd H = Eigen::MatrixXd::Zero(n, n);
  for (int j = 0; j < N0; ++j) H(j, j) = p.h;
  Eigen::MatrixXd E;
  Eigen::VectorXd e;
  if (p.two_phases) {
    Eigen::MatrixXd M1(2, N1);
    Eigen::Matrix2d Fq = Eigen::Matrix2d::Identity();
    for (int j = N1 - 1; j >= 0; --j) {
      M1.col(j) = Fq * B;
      Fq = Fq * F;
    }
    for (int j = 0; j < N1; ++j) H(N0 + 2 + j, N0 + 2 + j) = p.h;
    E = Eigen::MatrixXd::Zero(4, n);
    e.resize(4);
    // w1 - x_{0,N} = 0
    E.block(0, 0, 2, N0) = -M0;
    E.block(0, N0, 2, 2).setIdentity();
    e.head(2) = free0;
    // F^N1 w1 + M1 u1 = target
    E.block(2, N0, 2, 2) = Fq;
    E.block(2, N0 + 2, 2, N1) = M1;
    e.tail(2) = p.target;
  } else {
    E = M0;
    e = p.target - free0;
  }
  const int m = static_cast<int>(E.rows());
  Eigen::MatrixXd K = Eigen::MatrixXd::Zero(n + m, n + m);
  K.topLeftCorner(n, n) = H;
  K.topRightCorner(n, m) = E.transpose();
  K.bottomLeftCorner(m, n) = E;
  Eigen::VectorXd rhs(n + m);
  rhs << Eigen::VectorXd::Zero(n), e;
  const Eigen::VectorXd sol = K.fullPivLu().solve(rhs);
  const Eigen::VectorXd v = sol.head(n);
  if (v_out) *v_out = v;
  return 0.5 * v.dot(H * v) + 0.5 * p.k * (w0 - p.a) * (w0 - p.a);
}

double toy_reference_w0(const TwoPhaseToy& p) {
  double lo = -3.0, hi = 3.0;
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  for (int it = 0; it < 200; ++it) {
    const double m1 = hi - g * (hi - lo), m2 = lo + g * (hi - lo);
    if (toy_inner(p, m1) < toy_inner(p, m2)) hi = m2; else lo = m1;
  }
  return 0.5 * (lo + hi);
}

Trajectory toy_guess(const TwoPhaseToy& p) {
  std::vector<VectorXd> u, w;
  u.push_back(VectorXd::Zero(1));
  w.push_back(VectorXd::Constant(1, -0.5));
  if (p.two_phases) {
    u.push_back(VectorXd::Zero(1));
    w.push_back(VectorXd::Zero(2));
  }
  return make_trajectory(p, u, w);
}

// x+ = x + b_k u_k from x_0 = 0 over two stages, b = (2, 1), u_0 in [0, 1], u_1 in
// [0, 10]; J = -c u_0 + (x_2 - target)^2: linear dynamics and a quadratic cost, so the
// model of a step is exact for the law the forward pass applies unless it clips a
// control (the two bound-feedback tests below).
struct TwoStageBoxToy final : public Problem {
  double c = 1.0, target = 1.0;
  TwoStageBoxToy(double c_, double target_) : c(c_), target(target_) {}
  int num_phases() const override { return 1; }
  PhaseDims dims(int) const override { return PhaseDims{1, 1, 0, 0, 2}; }
  void initial_state(int, const VectorXd& w, VectorExpansion& out, bool) const override {
    out.resize(1, static_cast<int>(w.size()));
  }
  static double b(int k) { return k == 0 ? 2.0 : 1.0; }
  void transition(int, int k, const VectorXd& x, const VectorXd& u, const VectorXd&,
                  Eigen::Ref<VectorXd> xn) const override {
    xn[0] = x[0] + b(k) * u[0];
  }
  void transition_derivatives(int, int k, const VectorXd& x, const VectorXd& u, const VectorXd&,
                              TransitionOut& out) const override {
    out.x_next[0] = x[0] + b(k) * u[0];
    out.stm.setZero();
    out.stm(0, 0) = 1.0;
    out.stm(0, 1) = b(k);
    out.stt.setZero();
  }
  bool has_stage_cost(int) const override { return true; }
  void stage_cost(int, int k, const VectorXd&, const VectorXd& u, const VectorXd&, ScalarExpansion& out,
                  bool derivs) const override {
    out.resize(2);
    if (k != 0) return;
    out.value = -c * u[0];
    if (derivs) out.grad[1] = -c;
  }
  void phase_objective(int, const VectorXd& y, ScalarExpansion& out, bool derivs) const override {
    out.resize(static_cast<int>(y.size()));
    const double d = y[0] - target;
    out.value = d * d;
    if (derivs) {
      out.grad[0] = 2.0 * d;
      out.hess(0, 0) = 2.0;
    }
  }
  void phase_constraints(int, const VectorXd& y, VectorExpansion& out, bool) const override {
    out.resize(0, static_cast<int>(y.size()));
  }
  void control_bounds(int, int k, Eigen::Ref<VectorXd> lo, Eigen::Ref<VectorXd> hi) const override {
    lo[0] = 0.0;
    hi[0] = k == 0 ? 1.0 : 10.0;
  }
};

// Every iteration's record, for tests that check rho step by step.
struct IterationLog final : public Observer {
  std::vector<IterationInfo> it;
  void on_iteration(const IterationInfo& info) override { it.push_back(info); }
};

}  // namespace

TEST_CASE("linear-quadratic problem converges in one DDP iteration (sec. 3.5.1)", "[ddp]") {
  // Single phase with the start position w0 as a static parameter: dynamics,
  // costs and constraints are linear-quadratic, so the quadratic model is exact
  // and the first full step (trust region wide open) lands on the optimum; the
  // next backward sweep expects no reduction.
  TwoPhaseToy p;
  p.two_phases = false;
  p.N0 = 8;
  Options o;
  o.trust_region_initial = 1e6;
  o.trust_region_max = 1e6;
  o.penalty = {1.0};
  o.feasibility_tolerance = 1e-10;
  o.optimality_tolerance = 1e-14;
  Trajectory t = toy_guess(p);
  Solver s(p, o);
  const Summary sum = s.solve(t);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  CHECK(sum.accepted_iterations == 1);
  // The same with a scaled trust region (eq. 3.38, D = 0.2 and 5): the one
  // exact step needs gains mapped correctly out of the D-scaled coordinates.
  for (double d : {0.2, 5.0}) {
    Options od = o;
    od.control_scaling = {d};
    Trajectory td = toy_guess(p);
    Solver sd(p, od);
    const Summary sumd = sd.solve(td);
    INFO("d = " << d << ": " << sumd.brief_report());
    REQUIRE(sumd.converged());
    CHECK(sumd.accepted_iterations == 1);
    for (int j = 0; j < p.N0; ++j) CHECK(td[0].u(0, j) == Approx(t[0].u(0, j)).margin(1e-8));
  }
  CHECK(sum.constraint_norm < 1e-10);
  const double w0 = toy_reference_w0(p);
  Eigen::VectorXd v;
  toy_inner(p, w0, &v);
  CHECK(t[0].w[0] == Approx(w0).margin(1e-8));
  for (int j = 0; j < p.N0; ++j) CHECK(t[0].u(0, j) == Approx(v[j]).margin(1e-8));
}

TEST_CASE("two-phase problem with static parameters reaches the known optimum", "[ddp]") {
  // Also with a scaled control trust region (eq. 3.38, D = 0.2 and 5) and a scaled
  // parameter one (phase 1's w: D = diag(0.1, 1) and diag(1, 10)): D shapes the trust
  // region and so the path, never the stationary point.
  struct Case {
    double c;
    std::vector<double> scaling;
    Eigen::Vector2d wscale{1.0, 1.0};
  };
  for (const Case& cs : {Case{0.0, {}}, Case{0.8, {}}, Case{0.8, {0.2}}, Case{0.8, {5.0}},
                         Case{0.8, {}, {0.1, 1.0}}, Case{0.8, {}, {1.0, 10.0}}}) {
    TwoPhaseToy p;
    p.c = cs.c;
    p.w1_scaling = cs.wscale;
    Options o;
    o.trust_region_initial = 1.0;
    o.trust_region_max = 100.0;
    o.penalty = {10.0};
    o.feasibility_tolerance = 1e-10;
    o.optimality_tolerance = 1e-13;
    o.max_iterations = 300;
    o.control_scaling = cs.scaling;
    Trajectory t = toy_guess(p);
    Solver s(p, o);
    const Summary sum = s.solve(t);
    INFO("c = " << cs.c << ", D = " << (cs.scaling.empty() ? 1.0 : cs.scaling[0]) << ", D_w = "
                << cs.wscale.transpose() << ": " << sum.brief_report());
    REQUIRE(sum.converged());
    const double w0 = toy_reference_w0(p);
    Eigen::VectorXd v;
    const double jref = toy_inner(p, w0, &v);
    // Golden section to 200 iterations pins w0 to ~1e-12; the DDP optimum must
    // agree to the accuracy its tolerances allow (1e-7 on the parameter).
    CHECK(t[0].w[0] == Approx(w0).margin(1e-7));
    CHECK(sum.objective == Approx(jref).epsilon(1e-8));
    for (int j = 0; j < p.N0; ++j) CHECK(t[0].u(0, j) == Approx(v[j]).margin(1e-6));
    CHECK(t[1].w[0] == Approx(v[p.N0]).margin(1e-6));
    CHECK(t[1].w[1] == Approx(v[p.N0 + 1]).margin(1e-6));
    for (int j = 0; j < p.N1; ++j) CHECK(t[1].u(0, j) == Approx(v[p.N0 + 2 + j]).margin(1e-6));
  }
}

TEST_CASE("a first iterate that meets the constraints starts at the warm-start penalty", "[ddp]") {
  // The single-phase toy solved to its optimum, then solved again from it with the
  // multipliers zeroed, as a solution from another code arrives. At Sigma = 1 the
  // first step is the augmented Lagrangian's with lambda = 0, whose minimizer misses
  // the target by about lambda* / Sigma: it leaves the constraints. With
  // warm_start_penalty = 1e4 Sigma starts there and the step keeps ||psi|| 1e4 times
  // closer. A first iterate that misses the constraints keeps the configured Sigma.
  TwoPhaseToy p;
  p.two_phases = false;
  p.N0 = 8;
  Options o;
  o.penalty = {1.0};
  o.penalty_growth = 1.0;
  o.trust_region_initial = 1e3;
  o.trust_region_max = 1e6;
  o.feasibility_tolerance = 1e-10;
  o.optimality_tolerance = 1e-14;
  Trajectory opt = toy_guess(p);
  {
    Solver s(p, o);
    REQUIRE(s.solve(opt).converged());
  }
  REQUIRE(opt[0].lambda.norm() > 0.1);  // the target binds
  opt[0].lambda.setZero();
  const auto first_step = [&](double warm, Trajectory t) {
    Options w = o;
    w.warm_start_penalty = warm;
    w.max_iterations = 2;
    IterationLog rec;
    Solver s(p, w);
    s.solve(t, &rec);
    REQUIRE(rec.it.size() == 2);
    CHECK(rec.it[0].accepted);
    return std::make_pair(rec.it[0].penalty, rec.it[1].constraint_norm);
  };
  const auto [cold_sigma, cold_psi] = first_step(0.0, opt);
  const auto [warm_sigma, warm_psi] = first_step(1e4, opt);
  CHECK(cold_sigma == 1.0);
  CHECK(warm_sigma == 1e4);
  INFO("||psi|| after the first step: " << cold_psi << " at Sigma 1, " << warm_psi << " at 1e4");
  CHECK(cold_psi > 1e-3);
  CHECK(warm_psi < 1e-3 * cold_psi);
  // From the toy's first iterate (||psi|| about 1) Sigma stays at 1.
  const auto [far_sigma, far_psi] = first_step(1e4, toy_guess(p));
  CHECK(far_sigma == 1.0);
  // A solve again from a solution resumes the penalty it ended at, never below the one set.
  Summary last;
  last.penalty = 1e5;
  CHECK(resumed_options(o, last).warm_start_penalty == 1e5);
  Options high = o;
  high.warm_start_penalty = 1e6;
  CHECK(resumed_options(high, last).warm_start_penalty == 1e6);
  CHECK(resumed_options(o, last).penalty == o.penalty);
}

TEST_CASE("a control scaling of the wrong length is refused when the solver is built", "[ddp]") {
  TwoPhaseToy p;
  Options o;
  o.control_scaling = {1.0, 2.0};
  CHECK_THROWS_WITH(Solver(p, o), Catch::Matchers::Contains("control_scaling has 2 entries"));
}

TEST_CASE("a parameter scaling that is not positive is refused when the solver is built", "[ddp]") {
  TwoPhaseToy p;
  p.w1_scaling = {1.0, 0.0};
  CHECK_THROWS_WITH(Solver(p, Options{}), Catch::Matchers::Contains("parameter_scaling: phase 1"));
}

TEST_CASE("control bounds are honoured in the backward sweep and the forward pass", "[ddp]") {
  // Same toy, but |u| <= umax small enough to be active: the solution must
  // respect it at every stage and still be feasible.
  TwoPhaseToy p;
  p.two_phases = false;
  p.k = 1e3;
  p.a = 0.0;
  p.N0 = 10;
  struct BoundedToy final : public Problem {
    TwoPhaseToy inner;
    double umax = 0.0;
    int num_phases() const override { return inner.num_phases(); }
    PhaseDims dims(int i) const override { return inner.dims(i); }
    void initial_state(int i, const VectorXd& w, VectorExpansion& o, bool d) const override { inner.initial_state(i, w, o, d); }
    void transition(int i, int k, const VectorXd& x, const VectorXd& u, const VectorXd& w, Eigen::Ref<VectorXd> xn) const override { inner.transition(i, k, x, u, w, xn); }
    void transition_derivatives(int i, int k, const VectorXd& x, const VectorXd& u, const VectorXd& w, TransitionOut& o) const override { inner.transition_derivatives(i, k, x, u, w, o); }
    bool has_stage_cost(int i) const override { return true; }
    void stage_cost(int i, int k, const VectorXd& x, const VectorXd& u, const VectorXd& w, ScalarExpansion& o, bool d) const override { inner.stage_cost(i, k, x, u, w, o, d); }
    void phase_objective(int i, const VectorXd& y, ScalarExpansion& o, bool d) const override { inner.phase_objective(i, y, o, d); }
    void phase_constraints(int i, const VectorXd& y, VectorExpansion& o, bool d) const override { inner.phase_constraints(i, y, o, d); }
    void control_bounds(int, int, Eigen::Ref<VectorXd> lo, Eigen::Ref<VectorXd> hi) const override { lo[0] = -umax; hi[0] = umax; }
  };
  BoundedToy b;
  b.inner = p;
  // Bound at 80 % of the unbounded optimum's largest control, so that it binds.
  {
    Eigen::VectorXd v;
    toy_inner(p, toy_reference_w0(p), &v);
    b.umax = 0.8 * v.cwiseAbs().maxCoeff();
  }
  Trajectory t;
  const Summary sum = solve_from_zero(b, 1, tight_options(500), t);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  CHECK(t[0].u.cwiseAbs().maxCoeff() <= b.umax + 1e-12);
  CHECK(t[0].u.cwiseAbs().maxCoeff() == Approx(b.umax).margin(1e-9));  // the bound is active
}

TEST_CASE("a control leaving its bound gets no feedback, so the model predicts the clipped forward pass", "[ddp]") {
  // x+ = x + b_k u_k from x_0 = 0, b = (2, 1), u_0 in [0, 1], u_1 in [0, 10];
  // J = -u_0 + (x_2 - 1)^2, a linear-quadratic problem, so the model of the first
  // iteration from u = (0, 0) is exact for the step the forward pass takes (rho = 1,
  // eq. 3.39) unless the forward pass clips a control the model did not.
  // With feedback on u_1 (a free variable of its TRQP, A_1 = 1, gain -1 on x_1) the
  // step A_0 = 1 moves x_1 by 2 and the law asks u_1 = 1 - 2 = -1, which the bound
  // clips to 0: the actual change is -1 where the model says -2 (rho 0.5). u_1 sits at
  // its bound in the nominal, so it takes its feed-forward step alone.
  // The optimum: u_1 = 0 at its bound, u_0 = 5/8 (-1 + 4 (2 u_0 - 1) = 0), J = -9/16.
  TwoStageBoxToy p(1.0, 1.0);
  Options o;
  o.trust_region_initial = 10.0;  // no radius: the steps are the TRQPs' box-bounded minimizers
  o.optimality_tolerance = 1e-14;
  o.max_iterations = 50;
  Trajectory t = make_trajectory(p, {VectorXd::Zero(1)}, {VectorXd::Zero(0)});
  IterationLog obs;
  Solver s(p, o);
  const Summary sum = s.solve(t, &obs);
  INFO(sum.brief_report());
  REQUIRE(!obs.it.empty());
  // The first step: A_0 = 1/8 (min -s + 4 s^2, V_xx = 2 through u_1 without feedback),
  // A_1 = 1; the model is exact, so rho = 1 to rounding.
  CHECK(obs.it[0].ratio == Approx(1.0).margin(1e-12));
  CHECK(obs.it[0].accepted);
  REQUIRE(sum.converged());
  CHECK(t[0].u(0, 0) == Approx(0.625).margin(1e-9));
  CHECK(t[0].u(0, 1) == 0.0);
  CHECK(sum.cost == Approx(-9.0 / 16.0).margin(1e-12));
}

TEST_CASE("at the minimum radius, feedback the forward pass clipped is dropped instead of stalling", "[ddp]") {
  // x+ = x + b_k u_k from x_0 = 0, b = (2, 1), u_0 in [0, 1], u_1 >= 0; J = -c u_0 +
  // (x_2 - eps)^2 from u = (0, eps): u_1 sits eps above its bound, free in its TRQP
  // (Q_u = 0, A_1 = 0, gain -1 on x_1: u_1 cancels any deviation of x_1, so V_xx = 0
  // at x_1 and stage 0's step is the radius, A_0 = Delta). The law then asks u_1 =
  // eps - 2 Delta < 0, which the forward pass clips to 0: the model's -c Delta becomes
  // -c Delta + (2 Delta - eps)^2 > 0, a rejection at any radius down to eps / 2. With
  // the radius held at its minimum, the solver drops u_1's feedback (Solver::Impl::
  // solve): the model over u_0 alone, -c s + 4 s^2, is exact for the unclipped law
  // (rho = 1) and the solve reaches the optimum u = ((eps + c / 4) / 2, 0), J = -c u_0 +
  // (c / 4)^2. Without the rule it stalls at the first iterate.
  TwoStageBoxToy p(1e-3, 1e-3);
  const double eps = p.target;
  Options o;
  o.trust_region_min = 1e-2;  // every radius is the minimum one, and eps < 2 Delta
  o.trust_region_initial = 1e-2;
  o.trust_region_max = 1e-2;
  o.optimality_tolerance = 1e-16;
  o.max_iterations = 100;
  Trajectory t = make_trajectory(p, {VectorXd::Zero(1)}, {VectorXd::Zero(0)});
  t[0].u(0, 1) = eps;
  IterationLog obs;
  Solver s(p, o);
  const Summary sum = s.solve(t, &obs);
  INFO(sum.brief_report());
  REQUIRE(obs.it.size() >= 2);
  // The first trial clips u_1 and is rejected: dJ = -c Delta + (2 Delta - eps)^2.
  CHECK_FALSE(obs.it[0].accepted);
  CHECK(obs.it[0].ratio == Approx((-p.c * 1e-2 + std::pow(2e-2 - eps, 2)) / (-p.c * 1e-2)).epsilon(1e-9));
  // The second, without u_1's feedback, is exact: s = c / 8 inside the radius.
  CHECK(obs.it[1].accepted);
  CHECK(obs.it[1].ratio == Approx(1.0).margin(1e-9));
  REQUIRE(sum.converged());
  CHECK(t[0].u(0, 0) == Approx((eps + p.c / 4) / 2).epsilon(1e-9));
  CHECK(t[0].u(0, 1) == Approx(0.0).margin(1e-12));
  CHECK(sum.cost == Approx(-p.c * (eps + p.c / 4) / 2 + std::pow(p.c / 4, 2)).epsilon(1e-9));
}

TEST_CASE("a path penalty of eq. 6.2 that binds on many stages converges to its optimum", "[ddp]") {
  // The penalty's curvature jumps from 0 to 2c where a stage crosses v_max, the case the
  // trust region (eq. 3.40) must absorb. The optimum rides the limit: the fastest stage
  // exceeds it by the penalty's slack only (its multiplier / 2c, well below 1e-2 with
  // c = 1e4), and the plateau is longer than the unlimited profile's 45 % above v_max
  // (v = 6 t (1 - t) >= 1.2 on t in [0.276, 0.724]), so at least a quarter of the stages
  // are within 1e-3 of the limit.
  SpeedLimitToy p;
  Trajectory t;
  const Summary sum = solve_from_zero(p, 0, tight_options(3000), t);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  const double vpeak = t[0].x.row(1).maxCoeff();
  CHECK(vpeak > p.v_max);
  CHECK(vpeak < p.v_max + 1e-2);
  int riding = 0;
  for (int k = 0; k <= p.N; ++k) riding += t[0].x(1, k) > p.v_max - 1e-3;
  CHECK(riding >= p.N / 4);
}
