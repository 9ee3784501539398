// Tests of the trust-region quadratic subproblem (thesis eq. 3.38) and its
// box-bounded active-set variant. Each solution is checked against a closed
// form, an independent reference (bisection on the multiplier of a diagonal
// problem), the Moré-Sorensen optimality conditions, or a brute-force sampling
// of the feasible set. Tolerances are stated where they are used.
// GCC 12 reports -Wmaybe-uninitialized false positives inside Eigen 3.4's
// products instantiated by SelfAdjointEigenSolver; not about this code.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <catch2/catch.hpp>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "spiral/ddp/trqp.hpp"

using namespace spiral::ddp;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

double model(const VectorXd& g, const MatrixXd& H, const VectorXd& s) { return g.dot(s) + 0.5 * s.dot(H * s); }

double scaled_norm(const VectorXd& s, const VectorXd& d) { return s.cwiseProduct(d).norm(); }

// Moré-Sorensen conditions: (H + nu D^2) s = -g, H + nu D^2 >= 0, nu >= 0,
// ||Ds|| <= Delta, nu (||Ds|| - Delta) = 0. `tol` is a relative backward
// error: the residual is measured against the size of the terms that make it.
void check_kkt(const VectorXd& g, const MatrixXd& H, const VectorXd& d, double delta, const TrqpResult& r,
               double tol) {
  const VectorXd s = r.step;
  const double nu = r.nu;
  const VectorXd d2 = d.cwiseAbs2();
  CHECK(nu >= 0.0);
  // Feasibility is enforced by construction (the step is trimmed to the ball).
  CHECK(scaled_norm(s, d) <= delta * (1.0 + 1e-14));
  CHECK(r.scaled_norm == Approx(scaled_norm(s, d)).epsilon(1e-14));
  const VectorXd resid = H * s + nu * d2.cwiseProduct(s) + g;
  const double scale = H.norm() * s.norm() + nu * d2.cwiseProduct(s).norm() + g.norm();
  CHECK(resid.norm() <= tol * scale);
  if (nu > 0.0) CHECK(std::abs(scaled_norm(s, d) - delta) <= 1e-12 * delta);  // secular tolerance 1e-13
  const VectorXd dinv = d.cwiseInverse();
  const MatrixXd A = dinv.asDiagonal() * (H + nu * MatrixXd(d2.asDiagonal())) * dinv.asDiagonal();
  const double lmin = Eigen::SelfAdjointEigenSolver<MatrixXd>(0.5 * (A + A.transpose())).eigenvalues()(0);
  CHECK(lmin >= -tol * (A.norm() + 1.0));
  // The two evaluations of g.s + s.H.s/2 round differently (summation order,
  // fused multiply-adds under -march=native): each is within a few eps of
  // |g||s| + ||H|| |s|^2, which for ||H|| = 1e6 exceeds 1e-12 of the value.
  CHECK(r.model == Approx(model(g, H, s)).epsilon(1e-12).margin(1e-14 * (g.norm() * s.norm() + H.norm() * s.squaredNorm()) + 1e-300));
  CHECK(r.model <= 0.0);
  CHECK(r.interior != r.boundary);
}

// Independent reference for diagonal H: s_i(nu) = -g_i / (h_i + nu d_i^2),
// nu = 0 if that is feasible with h > 0, else bisection on ||D s(nu)|| = Delta
// over nu > max(0, -min h_i/d_i^2) (no hard case: every g_i != 0 where needed).
double diag_reference_nu(const VectorXd& h, const VectorXd& g, const VectorXd& d, double delta) {
  const int n = static_cast<int>(h.size());
  double lo = 0.0;
  for (int i = 0; i < n; ++i) lo = std::max(lo, -h(i) / (d(i) * d(i)));
  auto norm_at = [&](double nu) {
    double p2 = 0.0;
    for (int i = 0; i < n; ++i) {
      if (g(i) == 0.0) continue;
      const double t = d(i) * g(i) / (h(i) + nu * d(i) * d(i));
      p2 += t * t;
    }
    return std::sqrt(p2);
  };
  if (lo == 0.0 && h.minCoeff() > 0.0 && norm_at(0.0) <= delta) return 0.0;
  double hi = lo + 1.0;
  while (norm_at(hi) > delta) hi = lo + 2.0 * (hi - lo);
  for (int it = 0; it < 300; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    (norm_at(mid) > delta ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

MatrixXd random_orthogonal(int n, std::mt19937& rng) {
  std::normal_distribution<double> N;
  MatrixXd M(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) M(i, j) = N(rng);
  return Eigen::HouseholderQR<MatrixXd>(M).householderQ();
}

// Minimum of the model over a polar (2-D) or spherical (3-D) grid of the
// scaled ball ||D s|| <= Delta, optionally restricted to a box. Every sampled
// point is feasible, so the global minimum is <= the sampled minimum.
double sampled_min(const VectorXd& g, const MatrixXd& H, const VectorXd& d, double delta,
                   const VectorXd* lower = nullptr, const VectorXd* upper = nullptr) {
  const int n = static_cast<int>(g.size());
  // In y = D s: m = gh^T y + y^T A y / 2, box lower_i d_i <= y_i <= upper_i d_i.
  const VectorXd dinv = d.cwiseInverse();
  const VectorXd gh = dinv.cwiseProduct(g);
  const MatrixXd A = dinv.asDiagonal() * H * dinv.asDiagonal();
  double ylo[3], yhi[3];
  for (int i = 0; i < n; ++i) {
    ylo[i] = lower ? (*lower)(i) * d(i) : -kInf;
    yhi[i] = upper ? (*upper)(i) * d(i) : kInf;
  }
  double best = 0.0;  // s = 0 is feasible
  auto visit = [&](const double* y) {
    double m = 0.0;
    for (int i = 0; i < n; ++i) {
      if (y[i] < ylo[i] || y[i] > yhi[i]) return;
      double ay = 0.0;
      for (int j = 0; j < n; ++j) ay += A(i, j) * y[j];
      m += (gh(i) + 0.5 * ay) * y[i];
    }
    best = std::min(best, m);
  };
  const double pi = std::acos(-1.0);
  double y[3];
  if (n == 2) {
    const int nr = 300, nt = 1440;
    for (int a = 1; a <= nr; ++a)
      for (int b = 0; b < nt; ++b) {
        const double rho = delta * a / nr, th = 2.0 * pi * b / nt;
        y[0] = rho * std::cos(th);
        y[1] = rho * std::sin(th);
        visit(y);
      }
  } else {
    const int nr = 40, nt = 120, np = 240;
    for (int a = 1; a <= nr; ++a)
      for (int b = 0; b <= nt; ++b)
        for (int c = 0; c < np; ++c) {
          const double rho = delta * a / nr, th = pi * b / nt, ph = 2.0 * pi * c / np;
          y[0] = rho * std::sin(th) * std::cos(ph);
          y[1] = rho * std::sin(th) * std::sin(ph);
          y[2] = rho * std::cos(th);
          visit(y);
        }
  }
  return best;
}

}  // namespace

TEST_CASE("trqp: positive definite, interior Newton step", "[trqp]") {
  MatrixXd H(2, 2);
  H << 4, 1, 1, 3;
  VectorXd g(2), d = VectorXd::Ones(2);
  g << 1, 2;
  const auto r = solve_trqp(g, H, d, 10.0);
  const VectorXd newton = -H.ldlt().solve(g);
  REQUIRE(r.interior);
  CHECK_FALSE(r.hard_case);
  CHECK(r.nu == 0.0);
  // Eigendecomposition vs. LDL^T of a condition-2.6 matrix: agree to ~1e-15.
  CHECK((VectorXd(r.step) - newton).norm() <= 1e-13 * newton.norm());
  CHECK(r.model == Approx(0.5 * g.dot(newton)).epsilon(1e-13));  // m(s*) = g^T s*/2
  check_kkt(g, H, d, 10.0, r, 1e-13);
}

TEST_CASE("trqp: positive definite, boundary", "[trqp]") {
  MatrixXd H(2, 2);
  H << 4, 1, 1, 3;
  VectorXd g(2), d = VectorXd::Ones(2);
  g << 10, 20;
  const double delta = 1.0;  // ||H^-1 g|| ~ 6.4 > 1
  const auto r = solve_trqp(g, H, d, delta);
  REQUIRE(r.boundary);
  CHECK(r.nu > 0.0);
  CHECK(scaled_norm(r.step, d) == Approx(delta).epsilon(1e-12));
  check_kkt(g, H, d, delta, r, 1e-13);
}

TEST_CASE("trqp: indefinite Hessian goes to the boundary", "[trqp]") {
  std::mt19937 rng(11);
  const MatrixXd Q = random_orthogonal(3, rng);
  const MatrixXd H = Q * Eigen::Vector3d(2.0, -1.0, 0.5).asDiagonal() * Q.transpose();
  VectorXd g(3), d = VectorXd::Ones(3);
  g << 0.01, -0.02, 0.03;  // tiny gradient: without the bound the model is unbounded
  const auto r = solve_trqp(g, H, d, 0.5);
  REQUIRE(r.boundary);
  CHECK(r.min_eig == Approx(-1.0).epsilon(1e-13));
  CHECK(r.nu >= 1.0);  // H + nu I >= 0 needs nu >= -lambda_min = 1
  check_kkt(g, H, d, 0.5, r, 1e-12);
}

TEST_CASE("trqp: singular Hessian with zero rows (zero throttle)", "[trqp]") {
  VectorXd d = VectorXd::Ones(3);
  SECTION("steering rows and gradient vanish: no steering update") {
    MatrixXd H = MatrixXd::Zero(3, 3);
    H(0, 0) = 5.0;
    VectorXd g(3);
    g << -1.0, 0.0, 0.0;
    const auto r = solve_trqp(g, H, d, 1.0);
    REQUIRE(r.interior);
    CHECK(r.nu == 0.0);
    CHECK(r.step(0) == Approx(0.2).epsilon(1e-15));
    // Exactly zero, not a rounding-noise step along the flat directions.
    CHECK(r.step(1) == 0.0);
    CHECK(r.step(2) == 0.0);
    check_kkt(g, H, d, 1.0, r, 1e-14);
  }
  SECTION("a zero row coupled to nothing, others coupled") {
    MatrixXd H(3, 3);
    H << 0, 0, 0, 0, 4, 1, 0, 1, 3;
    VectorXd g(3);
    g << 0.0, 1.0, 1.0;
    const auto r = solve_trqp(g, H, d, 1.0);
    CHECK(r.step(0) == 0.0);
    CHECK(r.interior);
    const VectorXd sub = -H.bottomRightCorner(2, 2).ldlt().solve(g.tail(2));
    CHECK((VectorXd(r.step).tail(2) - sub).norm() <= 1e-14 * sub.norm());
    CHECK(r.min_eig == 0.0);
  }
  SECTION("zero rows inside a larger coupled matrix stay exactly zero") {
    // Rows/columns 1 and 4 of a random 6x6 matrix are zeroed, as are g1, g4:
    // those components are decoupled and must get exactly s_i = 0 whether the
    // rest is definite (interior) or indefinite (boundary).
    std::mt19937 rng(42);
    std::normal_distribution<double> N;
    for (int rep = 0; rep < 20; ++rep) {
      MatrixXd M(6, 6);
      VectorXd g6(6), d6(6);
      for (int i = 0; i < 6; ++i) {
        g6(i) = 0.1 * N(rng);
        d6(i) = std::exp(0.5 * N(rng));
        for (int j = 0; j < 6; ++j) M(i, j) = N(rng);
      }
      MatrixXd H6 = rep % 2 == 0 ? MatrixXd(M.transpose() * M + MatrixXd::Identity(6, 6)) : MatrixXd(M + M.transpose());
      for (int z : {1, 4}) {
        H6.row(z).setZero();
        H6.col(z).setZero();
        g6(z) = 0.0;
      }
      const auto r = solve_trqp(g6, H6, d6, 0.5);
      INFO("rep=" << rep);
      CHECK(r.step(1) == 0.0);
      CHECK(r.step(4) == 0.0);
      CHECK(r.min_eig <= 0.0);
      check_kkt(g6, H6, d6, 0.5, r, 1e-12);
    }
  }
  SECTION("gradient in the null space: boundary, against bisection") {
    VectorXd h(2), g2(2), d2 = VectorXd::Ones(2);
    h << 2.0, 0.0;
    g2 << 1.0, 1.0;
    const MatrixXd H2 = h.asDiagonal();
    const auto r = solve_trqp(g2, H2, d2, 1.0);
    REQUIRE(r.boundary);
    const double nu = diag_reference_nu(h, g2, d2, 1.0);
    CHECK(r.nu == Approx(nu).epsilon(1e-12));
    CHECK(r.step(0) == Approx(-1.0 / (2.0 + nu)).epsilon(1e-12));
    CHECK(r.step(1) == Approx(-1.0 / nu).epsilon(1e-12));
    check_kkt(g2, H2, d2, 1.0, r, 1e-13);
  }
  SECTION("nearly zero rows (1e-19) are flat to working precision") {
    MatrixXd H = MatrixXd::Zero(3, 3);
    H(0, 0) = 5.0;
    H(1, 1) = 1e-19;
    H(0, 1) = H(1, 0) = 1e-19;
    VectorXd g(3);
    g << -1.0, 1e-19, 0.0;
    const auto r = solve_trqp(g, H, d, 10.0);
    // The exact minimizer is ~(0.2, -1, 0) with m* = -0.1 - 5e-20; any step
    // whose model is within a few ulps of m* is as good. What must not happen
    // is a full-radius step along the flat direction driven by rounding noise.
    CHECK(r.model <= -0.1 + 1e-16);
    CHECK(std::abs(r.step(1)) <= 1.0 + 1e-12);
    CHECK(std::abs(r.step(2)) <= 1e-15);
  }
}

TEST_CASE("trqp: hard case, analytic solution", "[trqp]") {
  SECTION("2-D, D = I") {
    // H = diag(-1, 2), g = (0, 2), Delta = 2: nu = 1, s2 = -2/3,
    // s1 = +-sqrt(4 - 4/9) = +-4 sqrt(2)/3, m = -8/3.
    MatrixXd H = Eigen::Vector2d(-1.0, 2.0).asDiagonal();
    VectorXd g(2), d = VectorXd::Ones(2);
    g << 0.0, 2.0;
    const auto r = solve_trqp(g, H, d, 2.0);
    REQUIRE(r.hard_case);
    CHECK(r.boundary);
    CHECK(r.nu == Approx(1.0).epsilon(1e-14));
    CHECK(r.step(1) == Approx(-2.0 / 3.0).epsilon(1e-14));
    CHECK(std::abs(r.step(0)) == Approx(4.0 * std::sqrt(2.0) / 3.0).epsilon(1e-14));
    CHECK(r.model == Approx(-8.0 / 3.0).epsilon(1e-14));
    check_kkt(g, H, d, 2.0, r, 1e-14);
  }
  SECTION("rotated and scaled: same scaled problem, same values") {
    std::mt19937 rng(5);
    const MatrixXd R = random_orthogonal(2, rng);
    VectorXd d(2);
    d << 0.5, 8.0;
    // D^-1 H D^-1 = R diag(-1, 2) R^T and D^-1 g = R (0, 2)^T.
    const MatrixXd H = d.asDiagonal() * R * Eigen::Vector2d(-1.0, 2.0).asDiagonal() * R.transpose() * d.asDiagonal();
    const VectorXd g = d.asDiagonal() * R * Eigen::Vector2d(0.0, 2.0);
    const auto r = solve_trqp(g, H, d, 2.0);
    CHECK(r.hard_case);
    CHECK(r.nu == Approx(1.0).epsilon(1e-12));
    CHECK(r.model == Approx(-8.0 / 3.0).epsilon(1e-12));
    // The y = D s component along R e2 is -2/3.
    CHECK((R.transpose() * d.cwiseProduct(VectorXd(r.step)))(1) == Approx(-2.0 / 3.0).epsilon(1e-12));
    check_kkt(g, H, d, 2.0, r, 1e-12);
  }
  SECTION("3-D, double lowest eigenvalue") {
    // H = diag(-1, -1, 3), g = (0, 0, 3), Delta = 3: nu = 1, s3 = -3/4,
    // ||(s1, s2)||^2 = 9 - 9/16, m = -9/4 + (-(9 - 9/16) + 3 * 9/16)/2 = -45/8.
    MatrixXd H = Eigen::Vector3d(-1.0, -1.0, 3.0).asDiagonal();
    VectorXd g(3), d = VectorXd::Ones(3);
    g << 0.0, 0.0, 3.0;
    const auto r = solve_trqp(g, H, d, 3.0);
    REQUIRE(r.hard_case);
    CHECK(r.nu == Approx(1.0).epsilon(1e-14));
    CHECK(r.step(2) == Approx(-0.75).epsilon(1e-14));
    CHECK(r.model == Approx(-45.0 / 8.0).epsilon(1e-14));
    check_kkt(g, H, d, 3.0, r, 1e-14);
  }
  SECTION("near hard case: tiny component on the lowest eigenvector") {
    MatrixXd H = Eigen::Vector2d(-1.0, 2.0).asDiagonal();
    VectorXd g(2), d = VectorXd::Ones(2);
    g << 1e-9, 2.0;
    const auto r = solve_trqp(g, H, d, 2.0);
    CHECK(r.boundary);
    CHECK_FALSE(r.hard_case);
    CHECK(r.step(0) < 0.0);  // the gradient picks the sign
    // m differs from the hard-case -8/3 by O(|g1| Delta) = O(2e-9).
    CHECK(r.model == Approx(-8.0 / 3.0).margin(1e-8));
    CHECK(r.model < -8.0 / 3.0);
    check_kkt(g, H, d, 2.0, r, 1e-12);
    CHECK(r.newton_iterations <= 60);
  }
}

TEST_CASE("trqp: non-identity scaling D against bisection", "[trqp]") {
  VectorXd h(3), g(3), d(3);
  h << 1.0, 2.0, -0.5;
  g << -3.0, -4.0, 0.7;
  d << 1.0, 10.0, 0.1;
  const MatrixXd H = h.asDiagonal();
  for (double delta : {0.05, 1.0, 4.0}) {
    const auto r = solve_trqp(g, H, d, delta);
    const double nu = diag_reference_nu(h, g, d, delta);
    CHECK(r.nu == Approx(nu).epsilon(1e-11));
    for (int i = 0; i < 3; ++i) CHECK(r.step(i) == Approx(-g(i) / (h(i) + nu * d(i) * d(i))).epsilon(1e-11));
    CHECK(scaled_norm(r.step, d) == Approx(delta).epsilon(1e-12));
    check_kkt(g, H, d, delta, r, 1e-12);
  }
}

TEST_CASE("trqp: one-dimensional closed forms", "[trqp]") {
  struct Case {
    double h, g, d, delta, s, nu;
    bool hard;
  };
  // Interior: s = -g/h. Boundary: s = -sign(g) Delta/d and
  // (h + nu d^2) Delta/d = |g|  =>  nu = (|g| d/Delta - h)/d^2.
  // g = 0, h < 0: s = +-Delta/d, nu = -h/d^2. g = h = 0: s = 0.
  const Case cases[] = {
      {2.0, -1.0, 1.0, 1.0, 0.5, 0.0, false},
      {2.0, -4.0, 1.0, 1.0, 1.0, 2.0, false},
      {2.0, 4.0, 2.0, 1.0, -0.5, (4.0 * 2.0 - 2.0) / 4.0, false},
      {-3.0, 1.0, 1.0, 0.5, -0.5, 2.0 - (-3.0), false},
      {-3.0, -1.0, 4.0, 2.0, 0.5, (1.0 * 4.0 / 2.0 + 3.0) / 16.0, false},
      {0.0, 2.0, 1.0, 3.0, -3.0, 2.0 / 3.0, false},
      {-2.0, 0.0, 2.0, 1.0, 0.5, 0.5, true},
      {0.0, 0.0, 1.0, 1.0, 0.0, 0.0, false},
  };
  for (const auto& c : cases) {
    VectorXd g(1), d(1);
    MatrixXd H(1, 1);
    g << c.g;
    d << c.d;
    H << c.h;
    const auto r = solve_trqp(g, H, d, c.delta);
    INFO("h=" << c.h << " g=" << c.g << " d=" << c.d << " Delta=" << c.delta);
    CHECK(r.hard_case == c.hard);
    if (c.hard)
      CHECK(std::abs(r.step(0)) == Approx(c.s).epsilon(1e-15));
    else
      CHECK(r.step(0) == Approx(c.s).epsilon(1e-14).margin(1e-300));
    CHECK(r.nu == Approx(c.nu).epsilon(1e-14).margin(1e-300));
    CHECK(r.model == Approx(c.g * r.step(0) + 0.5 * c.h * r.step(0) * r.step(0)).epsilon(1e-15).margin(1e-300));
  }
}

TEST_CASE("trqp: badly conditioned Hessian (eigenvalues 1e-10 .. 1e6)", "[trqp]") {
  const Eigen::Vector4d lam(1e-10, 1e-4, 1.0, 1e6);
  VectorXd d = VectorXd::Ones(4);
  SECTION("diagonal, interior, exact answer") {
    const MatrixXd H = lam.asDiagonal();
    Eigen::Vector4d s_true(0.0, 0.5, 0.3, -0.2);
    const VectorXd g = -(H * s_true);
    const auto r = solve_trqp(g, H, d, 1.0);
    REQUIRE(r.interior);
    // Componentwise exact up to rounding of g_i / h_i.
    CHECK((VectorXd(r.step) - VectorXd(s_true)).cwiseAbs().maxCoeff() <= 1e-15);
  }
  SECTION("diagonal, component along the 1e-10 eigenvalue") {
    // lambda = 1e-10 is below eps * ||H|| = 2e-10: numerically it is 0, and
    // whether s_0 comes out as the exact 0.5 or as 0 changes the model by
    // 1e-10 * 0.5^2 / 2 ~ 1e-11, a relative 1e-15 of m. Only that is asserted.
    const MatrixXd H = lam.asDiagonal();
    Eigen::Vector4d s_true(0.5, 0.5, 0.3, -0.2);
    const VectorXd g = -(H * s_true);
    const auto r = solve_trqp(g, H, d, 1.0);
    const double m_true = 0.5 * g.dot(s_true);
    CHECK(r.model <= m_true + 1e-14 * std::abs(m_true));
    CHECK(scaled_norm(r.step, d) <= 1.0 * (1.0 + 1e-14));
  }
  SECTION("rotated, boundary: backward stable and not worse than a reference point") {
    std::mt19937 rng(2024);
    std::normal_distribution<double> N;
    for (int rep = 0; rep < 20; ++rep) {
      const MatrixXd Q = random_orthogonal(4, rng);
      const MatrixXd H = Q * lam.asDiagonal() * Q.transpose();
      VectorXd g(4);
      for (int i = 0; i < 4; ++i) g(i) = N(rng);
      const double delta = 0.3;
      const auto r = solve_trqp(g, H, d, delta);
      // Eigensolver backward error ~ eps ||H|| = 2e-10 absolute; relative to
      // the terms of the residual that is well below 1e-10.
      check_kkt(g, H, d, delta, r, 1e-10);
      // Reference point from the known decomposition (bisection in the
      // eigenbasis), feasible by construction: the solver must not lose to it
      // by more than rounding.
      const VectorXd gq = Q.transpose() * g;
      const double nu = diag_reference_nu(lam, gq, VectorXd::Ones(4), delta);
      VectorXd yref = -gq.cwiseQuotient(lam + VectorXd::Constant(4, nu));
      if (yref.norm() > delta) yref *= delta / yref.norm();
      const double mref = model(g, H, Q * yref);
      // Evaluating s^T H s with ||H|| = 1e6 and ||s|| = Delta already costs
      // ~eps ||H|| Delta^2 = 2e-11 in rounding (observed differences of either
      // sign up to 2e-12); allow 4x that.
      CHECK(r.model <= mref + 4.0 * std::numeric_limits<double>::epsilon() * H.norm() * delta * delta);
    }
  }
}

TEST_CASE("trqp: zero gradient", "[trqp]") {
  VectorXd g = VectorXd::Zero(3), d(3);
  d << 1.0, 2.0, 0.5;
  SECTION("positive definite: s = 0") {
    MatrixXd H(3, 3);
    H << 3, 1, 0, 1, 2, 0.5, 0, 0.5, 1;
    const auto r = solve_trqp(g, H, d, 1.0);
    CHECK(r.interior);
    CHECK(VectorXd(r.step).isZero(0.0));
    CHECK(r.model == 0.0);
  }
  SECTION("zero Hessian too: s = 0") {
    const auto r = solve_trqp(g, MatrixXd::Zero(3, 3), d, 1.0);
    CHECK(r.interior);
    CHECK(VectorXd(r.step).isZero(0.0));
  }
  SECTION("indefinite: full step along the lowest eigenvector") {
    std::mt19937 rng(3);
    const MatrixXd R = random_orthogonal(3, rng);
    // Scaled Hessian D^-1 H D^-1 = R diag(1, -2, 3) R^T.
    const MatrixXd A = R * Eigen::Vector3d(1.0, -2.0, 3.0).asDiagonal() * R.transpose();
    const MatrixXd H = d.asDiagonal() * A * d.asDiagonal();
    const double delta = 0.7;
    const auto r = solve_trqp(g, H, d, delta);
    REQUIRE(r.hard_case);
    CHECK(r.nu == Approx(2.0).epsilon(1e-13));
    CHECK(scaled_norm(r.step, d) == Approx(delta).epsilon(1e-14));
    CHECK(r.model == Approx(0.5 * -2.0 * delta * delta).epsilon(1e-13));
    // y = D s is parallel to R e2.
    const VectorXd y = d.cwiseProduct(VectorXd(r.step));
    CHECK(std::abs(y.dot(R.col(1))) == Approx(delta).epsilon(1e-13));
    check_kkt(g, H, d, delta, r, 1e-13);
  }
}

TEST_CASE("trqp: random 2-D and 3-D problems vs. brute-force sampling", "[trqp]") {
  std::mt19937 rng(20180501);
  std::normal_distribution<double> N;
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  int hard_seen = 0, indefinite_seen = 0;
  for (int n : {2, 3}) {
    const int reps = n == 2 ? 60 : 16;
    for (int rep = 0; rep < reps; ++rep) {
      MatrixXd H(n, n);
      VectorXd g(n), d(n);
      for (int i = 0; i < n; ++i) {
        g(i) = N(rng);
        d(i) = std::exp(0.5 * N(rng));
        for (int j = 0; j <= i; ++j) H(i, j) = H(j, i) = 2.0 * N(rng);
      }
      const double delta = std::exp(U(rng));
      if (rep % 3 == 0) {
        // Make it a hard case: remove the gradient's component on the lowest
        // eigenvector of the scaled Hessian and shrink the rest.
        const VectorXd dinv = d.cwiseInverse();
        Eigen::SelfAdjointEigenSolver<MatrixXd> es(dinv.asDiagonal() * H * dinv.asDiagonal());
        VectorXd gh = dinv.cwiseProduct(g);
        gh -= es.eigenvectors().col(0) * es.eigenvectors().col(0).dot(gh);
        g = 0.05 * d.cwiseProduct(gh);
      }
      const auto r = solve_trqp(g, H, d, delta);
      hard_seen += r.hard_case;
      indefinite_seen += r.min_eig < 0.0;
      INFO("n=" << n << " rep=" << rep);
      check_kkt(g, H, d, delta, r, 1e-12);
      const double smin = sampled_min(g, H, d, delta);
      // |m| scale of the problem in scaled variables.
      const VectorXd dinv = d.cwiseInverse();
      const double scale = dinv.cwiseProduct(g).norm() * delta +
                           (dinv.asDiagonal() * H * dinv.asDiagonal()).norm() * delta * delta;
      // Global optimality: no sampled feasible point may beat the solution
      // by more than rounding of the model evaluation (1e-12 of its scale).
      CHECK(r.model <= smin + 1e-12 * scale);
      // ... and the grid resolves the minimum (spacing ~ Delta/300 in 2-D,
      // Delta/40 in 3-D, error second order at an interior/boundary optimum).
      CHECK(smin - r.model <= (n == 2 ? 1e-3 : 1e-2) * scale);
    }
  }
  // The sample really exercised indefinite and hard cases.
  CHECK(hard_seen >= 10);        // observed 19 of 76
  CHECK(indefinite_seen >= 30);  // observed 69 of 76
}

TEST_CASE("trqp: accepts inputs up to kTrqpMaxDim", "[trqp]") {
  const int n = kTrqpMaxDim;
  std::mt19937 rng(8);
  std::normal_distribution<double> N;
  MatrixXd M(n, n);
  VectorXd g(n), d(n);
  for (int i = 0; i < n; ++i) {
    g(i) = N(rng);
    d(i) = std::exp(0.3 * N(rng));
    for (int j = 0; j < n; ++j) M(i, j) = N(rng);
  }
  const MatrixXd H = M + M.transpose();
  const auto r = solve_trqp(g, H, d, 0.8);
  check_kkt(g, H, d, 0.8, r, 1e-11);
  // A fixed-size matrix block binds to the Ref arguments as well.
  Eigen::Matrix<double, 4, 4> F = H.topLeftCorner(4, 4);
  const auto r4 = solve_trqp(g.head(4), F.block(0, 0, 4, 4), d.head(4), 0.8);
  check_kkt(g.head(4), F, d.head(4), 0.8, r4, 1e-12);
}

TEST_CASE("trqp: invalid input throws", "[trqp]") {
  VectorXd g = VectorXd::Ones(2), d = VectorXd::Ones(2);
  MatrixXd H = MatrixXd::Identity(2, 2);
  CHECK_NOTHROW(solve_trqp(g, H, d, 1.0));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  CHECK_THROWS_AS(solve_trqp(VectorXd::Ones(kTrqpMaxDim + 1), MatrixXd::Identity(kTrqpMaxDim + 1, kTrqpMaxDim + 1),
                             VectorXd::Ones(kTrqpMaxDim + 1), 1.0),
                  std::invalid_argument);
  CHECK_THROWS_AS(solve_trqp(g, H, d, 0.0), std::invalid_argument);
  CHECK_THROWS_AS(solve_trqp(g, H, d, -1.0), std::invalid_argument);
  CHECK_THROWS_AS(solve_trqp(g, H, d, kInf), std::invalid_argument);
  CHECK_THROWS_AS(solve_trqp(g, H, d, nan), std::invalid_argument);
  VectorXd bad_d = d;
  bad_d(1) = 0.0;
  CHECK_THROWS_AS(solve_trqp(g, H, bad_d, 1.0), std::invalid_argument);
  bad_d(1) = -2.0;
  CHECK_THROWS_AS(solve_trqp(g, H, bad_d, 1.0), std::invalid_argument);
  VectorXd bad_g = g;
  bad_g(0) = nan;
  CHECK_THROWS_AS(solve_trqp(bad_g, H, d, 1.0), std::invalid_argument);
  MatrixXd bad_H = H;
  bad_H(0, 1) = kInf;
  CHECK_THROWS_AS(solve_trqp(g, bad_H, d, 1.0), std::invalid_argument);
  CHECK_THROWS_AS(solve_trqp(g, MatrixXd::Identity(3, 3), d, 1.0), std::invalid_argument);
  CHECK_THROWS_AS(solve_trqp(g, H, VectorXd::Ones(3), 1.0), std::invalid_argument);

  VectorXd lo = -VectorXd::Ones(2), up = VectorXd::Ones(2);
  CHECK_NOTHROW(solve_bounded_trqp(g, H, d, 1.0, lo, up));
  VectorXd bad = lo;
  bad(0) = 0.1;  // lower > 0
  CHECK_THROWS_AS(solve_bounded_trqp(g, H, d, 1.0, bad, up), std::invalid_argument);
  bad = up;
  bad(1) = -0.1;  // upper < 0
  CHECK_THROWS_AS(solve_bounded_trqp(g, H, d, 1.0, lo, bad), std::invalid_argument);
  bad = lo;
  bad(1) = nan;
  CHECK_THROWS_AS(solve_bounded_trqp(g, H, d, 1.0, bad, up), std::invalid_argument);
  CHECK_THROWS_AS(solve_bounded_trqp(g, H, d, 1.0, VectorXd::Zero(3), up), std::invalid_argument);
  CHECK_THROWS_AS(solve_bounded_trqp(g, H, bad_d, 1.0, lo, up), std::invalid_argument);
  const auto br = solve_bounded_trqp(g, H, d, 1.0, lo, up);
  SmallMat S;
  CHECK_THROWS_AS(shifted_free_hessian(br, MatrixXd::Identity(3, 3), VectorXd::Ones(3), S), std::invalid_argument);
}

// ---------------------------------------------------------------- bounds ---

namespace {

// Bounded KKT: free rows of w = g + H s + nu D^2 s vanish, bound multipliers
// z = -w have the right sign (z >= 0 at upper, <= 0 at lower), box and ball
// feasibility, complementarity of nu with the whole ball.
void check_bounded_kkt(const VectorXd& g, const MatrixXd& H, const VectorXd& d, double delta, const VectorXd& lo,
                       const VectorXd& up, const BoundedTrqpResult& r, double tol) {
  const int n = static_cast<int>(g.size());
  const VectorXd s = r.step;
  REQUIRE(r.converged);
  CHECK(r.nu >= 0.0);
  CHECK(scaled_norm(s, d) <= delta * (1.0 + 1e-14));
  const VectorXd w = g + H * s + r.nu * d.cwiseAbs2().cwiseProduct(s);
  const double scale = g.norm() + H.norm() * s.norm() + r.nu * d.cwiseAbs2().cwiseProduct(s).norm();
  int nf = 0;
  for (int i = 0; i < n; ++i) {
    CHECK(s(i) >= lo(i));
    CHECK(s(i) <= up(i));
    if (r.bound_state(i) == kFree) {
      CHECK(std::abs(w(i)) <= tol * scale);
      CHECK(r.free_index(nf++) == i);
    } else if (lo(i) == up(i)) {
      CHECK(s(i) == lo(i));  // pinned: an equality, its multiplier has either sign
    } else if (r.bound_state(i) == kAtUpper) {
      CHECK(s(i) == up(i));
      CHECK(w(i) <= tol * scale);
    } else {
      CHECK(s(i) == lo(i));
      CHECK(w(i) >= -tol * scale);
    }
  }
  CHECK(nf == r.n_free());
  if (r.nu > 0.0) CHECK(scaled_norm(s, d) == Approx(delta).epsilon(1e-12));
  // The two evaluations of g.s + s.H.s/2 round differently (summation order,
  // fused multiply-adds under -march=native): each is within a few eps of
  // |g||s| + ||H|| |s|^2, which for ||H|| = 1e6 exceeds 1e-12 of the value.
  CHECK(r.model == Approx(model(g, H, s)).epsilon(1e-12).margin(1e-14 * (g.norm() * s.norm() + H.norm() * s.squaredNorm()) + 1e-300));
  CHECK(r.iterations <= 2 * n + 2);
}

}  // namespace

TEST_CASE("bounded trqp: unconstrained solution already inside the box", "[trqp][bounds]") {
  MatrixXd H(3, 3);
  H << 4, 1, 0, 1, 3, 0.5, 0, 0.5, 2;
  VectorXd g(3), d(3), lo(3), up(3);
  g << 0.3, -0.2, 0.1;
  d << 1.0, 2.0, 0.5;
  lo << -1.0, -kInf, -1.0;
  up << 1.0, 1.0, kInf;
  for (double delta : {10.0, 0.05}) {  // interior, then trust-region boundary
    const auto r = solve_bounded_trqp(g, H, d, delta, lo, up);
    const auto u = solve_trqp(g, H, d, delta);
    CHECK(r.n_free() == 3);
    CHECK(r.iterations == 1);
    CHECK((VectorXd(r.step) - VectorXd(u.step)).norm() == 0.0);  // the identical computation
    CHECK(r.nu == u.nu);
    CHECK(r.boundary == u.boundary);
    check_bounded_kkt(g, H, d, delta, lo, up, r, 1e-13);
  }
}

TEST_CASE("bounded trqp: one bound active", "[trqp][bounds]") {
  // H = I, g = (-2, 0.5): unconstrained s = (2, -0.5); with s0 <= 1 the
  // separable problem gives s = (1, -0.5) and multiplier z0 = 2 - 1 = 1.
  const MatrixXd H = MatrixXd::Identity(2, 2);
  VectorXd g(2), d = VectorXd::Ones(2), lo(2), up(2);
  g << -2.0, 0.5;
  lo << -kInf, -kInf;
  up << 1.0, kInf;
  const auto r = solve_bounded_trqp(g, H, d, 10.0, lo, up);
  CHECK(r.bound_state(0) == kAtUpper);
  CHECK(r.is_free(1));
  CHECK(r.step(0) == 1.0);
  CHECK(r.step(1) == Approx(-0.5).epsilon(1e-15));
  CHECK(r.nu == 0.0);
  CHECK(r.model == Approx(-2.0 + 0.5 - 0.25 + 0.125).epsilon(1e-15));
  check_bounded_kkt(g, H, d, 10.0, lo, up, r, 1e-14);
}

TEST_CASE("bounded trqp: both bounds active, coupled Hessian", "[trqp][bounds]") {
  MatrixXd H(3, 3);
  H << 2, 0.5, 0, 0.5, 1, 0.2, 0, 0.2, 1;
  VectorXd g(3), d = VectorXd::Ones(3), lo(3), up(3);
  g << -6.0, 4.0, 0.3;
  lo << -2.0, -1.0, -kInf;
  up << 1.0, 2.0, kInf;
  // Unconstrained -H^-1 g leaves the box through s0 > 1 and s1 < -1.
  const VectorXd unc = -H.ldlt().solve(g);
  REQUIRE(unc(0) > 1.0);
  REQUIRE(unc(1) < -1.0);
  const auto r = solve_bounded_trqp(g, H, d, 10.0, lo, up);
  CHECK(r.bound_state(0) == kAtUpper);
  CHECK(r.bound_state(1) == kAtLower);
  CHECK(r.is_free(2));
  // Reduced problem: s2 = -(g2 + H20 s0 + H21 s1)/H22.
  CHECK(r.step(2) == Approx(-(0.3 + 0.0 * 1.0 + 0.2 * -1.0) / 1.0).epsilon(1e-14));
  check_bounded_kkt(g, H, d, 10.0, lo, up, r, 1e-14);
  // Convex problem: the KKT point is the global minimum over box and ball.
  // The 3-D grid spacing (~Delta/40 = 0.25) is too coarse here, so compare to a
  // dense sampling of the box face instead: s0 = 1, s1 = -1, s2 on a line.
  double best = kInf;
  for (int k = -20000; k <= 20000; ++k) {
    Eigen::Vector3d s(1.0, -1.0, k * 1e-4);
    best = std::min(best, model(g, H, s));
  }
  CHECK(r.model <= best + 1e-14);
}

TEST_CASE("bounded trqp: a fixed variable must be released", "[trqp][bounds]") {
  // H = [[1, -0.9], [-0.9, 1]], g = (-1, 0): unconstrained s = (5.26, 4.74)
  // leaves the box [-1, 1]^2 through both upper bounds. Fixing both gives
  // (1, 1) with w = g + H s = (-0.9, 0.1): w1 > 0 at an upper bound means s1
  // wants to decrease, so it is released; then s1 = 0.9 (inside) and
  // w0 = -1 + 1 - 0.81 < 0 confirms s0 at its bound. m(1, 0.9) = -0.905 <
  // m(1, 1) = -0.9. Path: solve, fix both / check, release s1 / solve: 3.
  MatrixXd H(2, 2);
  H << 1, -0.9, -0.9, 1;
  VectorXd g(2), d = VectorXd::Ones(2), lo = -VectorXd::Ones(2), up = VectorXd::Ones(2);
  g << -1.0, 0.0;
  const auto r = solve_bounded_trqp(g, H, d, 10.0, lo, up);
  CHECK(r.iterations == 3);
  CHECK(r.bound_state(0) == kAtUpper);
  CHECK(r.is_free(1));
  CHECK(r.step(0) == 1.0);
  CHECK(r.step(1) == Approx(0.9).epsilon(1e-15));
  CHECK(r.model == Approx(-0.905).epsilon(1e-14));
  check_bounded_kkt(g, H, d, 10.0, lo, up, r, 1e-14);
  const double smin = sampled_min(g, H, d, 10.0, &lo, &up);
  CHECK(r.model <= smin + 1e-14);
}

TEST_CASE("bounded trqp: bound and trust region active together", "[trqp][bounds]") {
  // H = I, g = (-3, -4), Delta = 1: TRQP gives (0.6, 0.8); with s0 <= 0.2
  // the free s1 gets radius sqrt(1 - 0.04) and goes to its boundary:
  // s = (0.2, sqrt(0.96)), nu = 4/sqrt(0.96) - 1; z0 = 3 - 0.2 (1 + nu) > 0.
  const MatrixXd H = MatrixXd::Identity(2, 2);
  VectorXd g(2), d = VectorXd::Ones(2), lo(2), up(2);
  g << -3.0, -4.0;
  lo << -kInf, -kInf;
  up << 0.2, kInf;
  const auto r = solve_bounded_trqp(g, H, d, 1.0, lo, up);
  CHECK(r.bound_state(0) == kAtUpper);
  CHECK(r.step(0) == 0.2);
  CHECK(r.step(1) == Approx(std::sqrt(0.96)).epsilon(1e-14));
  CHECK(r.nu == Approx(4.0 / std::sqrt(0.96) - 1.0).epsilon(1e-13));
  CHECK(r.boundary);
  check_bounded_kkt(g, H, d, 1.0, lo, up, r, 1e-13);

  SECTION("shifted free Hessian reproduces the free step") {
    SmallMat S;
    shifted_free_hessian(r, H, d, S);
    REQUIRE(S.rows() == 1);
    CHECK(S(0, 0) == Approx(1.0 + r.nu).epsilon(1e-15));
    // (H_ff + nu D_ff^2) s_f = -(g_f + H_fx s_x): here (1 + nu) s1 = 4.
    CHECK(S(0, 0) * r.step(1) == Approx(4.0).epsilon(1e-13));
  }
}

TEST_CASE("bounded trqp: pinned component and indefinite Hessian", "[trqp][bounds]") {
  SECTION("lower = upper = 0 pins the component") {
    MatrixXd H(2, 2);
    H << 2, 1, 1, 2;
    VectorXd g(2), d = VectorXd::Ones(2), lo(2), up(2);
    g << -1.0, -1.0;
    lo << 0.0, -kInf;
    up << 0.0, kInf;
    const auto r = solve_bounded_trqp(g, H, d, 10.0, lo, up);
    CHECK(r.step(0) == 0.0);
    CHECK(r.bound_state(0) != kFree);
    CHECK(r.step(1) == Approx(0.5).epsilon(1e-15));
    check_bounded_kkt(g, H, d, 10.0, lo, up, r, 1e-14);
  }
  SECTION("negative curvature runs into the box") {
    // H = diag(-1, 1), g = (0.1, 0), |s0| <= 0.5: the model along s0 is
    // 0.1 s0 - s0^2/2, lowest at s0 = -0.5 (-0.175) rather than +0.5 (-0.075).
    MatrixXd H = Eigen::Vector2d(-1.0, 1.0).asDiagonal();
    VectorXd g(2), d = VectorXd::Ones(2), lo(2), up(2);
    g << 0.1, 0.0;
    lo << -0.5, -kInf;
    up << 0.5, kInf;
    const auto r = solve_bounded_trqp(g, H, d, 2.0, lo, up);
    CHECK(r.bound_state(0) == kAtLower);
    CHECK(r.step(0) == -0.5);
    CHECK(r.step(1) == 0.0);
    CHECK(r.model == Approx(-0.175).epsilon(1e-15));
    check_bounded_kkt(g, H, d, 2.0, lo, up, r, 1e-14);
    CHECK(r.model <= sampled_min(g, H, d, 2.0, &lo, &up) + 1e-14);
  }
}

TEST_CASE("bounded trqp: random convex problems vs. brute-force sampling", "[trqp][bounds]") {
  std::mt19937 rng(77);
  std::normal_distribution<double> N;
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int active_seen = 0, released_seen = 0;
  for (int n : {2, 3}) {
    const int reps = n == 2 ? 60 : 12;
    for (int rep = 0; rep < reps; ++rep) {
      MatrixXd M(n, n);
      VectorXd g(n), d(n), lo(n), up(n);
      for (int i = 0; i < n; ++i) {
        g(i) = 2.0 * N(rng);
        d(i) = std::exp(0.5 * N(rng));
        // Tight boxes in the scaled variables, so bounds bind often.
        lo(i) = -0.6 * U(rng) / d(i);
        up(i) = 0.6 * U(rng) / d(i);
        for (int j = 0; j < n; ++j) M(i, j) = N(rng);
      }
      if (rep % 5 == 0) lo(0) = -kInf;
      const MatrixXd H = M.transpose() * M + 0.05 * MatrixXd::Identity(n, n);
      const double delta = 0.3 + U(rng);
      const auto r = solve_bounded_trqp(g, H, d, delta, lo, up);
      INFO("n=" << n << " rep=" << rep);
      // Convex: the KKT point found is the global minimum over box and ball.
      check_bounded_kkt(g, H, d, delta, lo, up, r, 1e-11);
      active_seen += r.n_free() < n;
      released_seen += r.iterations > 2;
      const VectorXd dinv = d.cwiseInverse();
      const double scale = dinv.cwiseProduct(g).norm() * delta +
                           (dinv.asDiagonal() * H * dinv.asDiagonal()).norm() * delta * delta;
      CHECK(r.model <= sampled_min(g, H, d, delta, &lo, &up) + 1e-12 * scale);
    }
  }
  CHECK(active_seen >= 40);  // observed 65 of 72
  CHECK(released_seen >= 5);  // observed 19
}

TEST_CASE("bounded trqp: random indefinite problems stay feasible and terminate", "[trqp][bounds]") {
  // Box and ball with indefinite H is NP-hard in general; the active-set
  // method guarantees feasibility, termination within 2n+2 iterations and a
  // model value no worse than 0 (s = 0 is feasible) or than the first clipped
  // feasible point. It is usually a KKT point, checked when reported.
  std::mt19937 rng(99);
  std::normal_distribution<double> N;
  std::uniform_real_distribution<double> U(0.0, 1.0);
  int converged = 0, total = 0;
  for (int n : {2, 4, 8, 16}) {
    for (int rep = 0; rep < 25; ++rep) {
      MatrixXd H(n, n);
      VectorXd g(n), d(n), lo(n), up(n);
      for (int i = 0; i < n; ++i) {
        g(i) = N(rng);
        d(i) = std::exp(0.5 * N(rng));
        lo(i) = -U(rng) / d(i);
        up(i) = U(rng) / d(i);
        for (int j = 0; j <= i; ++j) H(i, j) = H(j, i) = N(rng);
      }
      const double delta = 0.5 + U(rng);
      const auto r = solve_bounded_trqp(g, H, d, delta, lo, up);
      INFO("n=" << n << " rep=" << rep);
      ++total;
      CHECK(r.iterations <= 2 * n + 2);
      CHECK(scaled_norm(r.step, d) <= delta * (1.0 + 1e-14));
      CHECK((VectorXd(r.step) - lo).minCoeff() >= 0.0);
      CHECK((up - VectorXd(r.step)).minCoeff() >= 0.0);
      CHECK(r.model <= 0.0);
      CHECK(r.model == Approx(model(g, H, r.step)).epsilon(1e-12));
      if (r.converged) {
        ++converged;
        check_bounded_kkt(g, H, d, delta, lo, up, r, 1e-10);
        SmallMat S;
        shifted_free_hessian(r, H, d, S);
        // The free block H_ff + nu D_ff^2 is positive semidefinite.
        if (S.rows() > 0) {
          // In the scaled variables, D_ff^-1 (H_ff + nu D_ff^2) D_ff^-1.
          MatrixXd Sd = S;
          for (int a = 0; a < S.rows(); ++a)
            for (int b = 0; b < S.rows(); ++b) Sd(a, b) /= d(r.free_index(a)) * d(r.free_index(b));
          const double lmin = Eigen::SelfAdjointEigenSolver<MatrixXd>(Sd).eigenvalues()(0);
          CHECK(lmin >= -1e-10 * (Sd.norm() + 1.0));
        }
      }
    }
  }
  // Almost all runs end at a KKT point (observed 99 of 100); require 90%.
  CHECK(10 * converged >= 9 * total);
}
