// Trust-region quadratic subproblem (thesis sec. 3.6, eq. 3.38).
//
// Method (Moré & Sorensen 1983; Conn, Gould & Toint 2000, sec. 7.3): with
// y = D s the problem becomes min gh^T y + 1/2 y^T A y, ||y|| <= Delta, where
// gh = D^-1 g and A = D^-1 H D^-1; the multiplier nu is unchanged, since
// (A + nu I) y = -gh  <=>  (H + nu D^2) s = -g. For n <= 32 a full
// eigendecomposition A = Q diag(lambda) Q^T is cheap and makes everything
// explicit: with gamma = Q^T gh,
//   y(nu) = -sum_i gamma_i / (lambda_i + nu) q_i,
// and the boundary multiplier is the root nu > max(0, -lambda_1) of the
// secular equation psi(nu) = 1/||y(nu)|| - 1/Delta = 0 (CGT sec. 7.3).
// psi is concave and increasing there (Moré & Sorensen 1983; CGT sec. 7.3),
// so Newton's method started left of the root converges monotonically
// without further safeguards.
//
// No heap allocation: every vector/matrix has kTrqpMaxDim maximum size, and
// Eigen's SelfAdjointEigenSolver on such types keeps its workspace inline.
// GCC 12 reports -Wmaybe-uninitialized false positives inside Eigen 3.4's
// triangular/selfadjoint products instantiated by the eigensolver; silence
// them in this translation unit only, so the shared build stays clean.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include "spiral/ddp/trqp.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace spiral::ddp {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();
constexpr double kInf = std::numeric_limits<double>::infinity();
// Relative accuracy at which ||y(nu)|| = Delta is accepted; Newton converges
// quadratically, so this costs at most one extra iteration over ~1e-8.
constexpr double kSecularTol = 1e-13;
constexpr int kMaxNewton = 100;
// A bound multiplier of the wrong sign smaller than this (relative to the
// scaled gradient and curvature over the radius) is rounding noise, not a
// reason to release the component.
constexpr double kReleaseTol = 1e-10;

using EigenSolver = Eigen::SelfAdjointEigenSolver<SmallMat>;

double sym(const Eigen::Ref<const Eigen::MatrixXd>& H, int i, int j) {
  // Only the symmetric part of H enters the model.
  return 0.5 * (H(i, j) + H(j, i));
}

int validate(const Eigen::Ref<const Eigen::VectorXd>& g, const Eigen::Ref<const Eigen::MatrixXd>& H,
             const Eigen::Ref<const Eigen::VectorXd>& d, double delta) {
  const Eigen::Index n = g.size();
  if (n > kTrqpMaxDim) throw std::invalid_argument("trqp: dimension exceeds kTrqpMaxDim");
  if (H.rows() != n || H.cols() != n) throw std::invalid_argument("trqp: H must be n x n");
  if (d.size() != n) throw std::invalid_argument("trqp: d must have size n");
  if (!(std::isfinite(delta) && delta > 0.0))
    throw std::invalid_argument("trqp: radius must be finite and > 0");
  if (!g.allFinite()) throw std::invalid_argument("trqp: g has a non-finite entry");
  if (!H.allFinite()) throw std::invalid_argument("trqp: H has a non-finite entry");
  for (Eigen::Index i = 0; i < n; ++i)
    if (!(std::isfinite(d(i)) && d(i) > 0.0))
      throw std::invalid_argument("trqp: scaling d must be finite and > 0");
  return static_cast<int>(n);
}

struct CoreOut {
  SmallVec y;        // scaled step D s over the compressed variables
  double nu = 0.0;
  double min_eig = 0.0;
  int iterations = 0;
  bool interior = false;
  bool boundary = false;
  bool hard_case = false;
};

// The TRQP in scaled variables: min b^T y + 1/2 y^T A y, ||y|| <= delta.
void solve_scaled(const SmallMat& A, const SmallVec& b, double delta, CoreOut& out) {
  const int m = static_cast<int>(A.rows());
  out = CoreOut{};
  out.y.setZero(m);
  if (m == 0) {
    out.interior = true;
    return;
  }

  EigenSolver es;
  es.compute(A, Eigen::ComputeEigenvectors);
  if (es.info() != Eigen::Success) throw std::runtime_error("trqp: eigendecomposition failed");
  const auto& Q = es.eigenvectors();
  SmallVec lam = es.eigenvalues();  // ascending
  out.min_eig = lam(0);

  SmallVec gam(m);
  for (int i = 0; i < m; ++i) gam(i) = Q.col(i).dot(b);
  const double gam0_raw = gam(0);

  // The symmetric QR algorithm is backward stable: eigenvalues carry an
  // absolute error ~ eps ||A||, and gamma an error ~ eps ||b||. Below those
  // levels the values are indistinguishable from zero, and treating them as
  // exact zeros is what lets a singular A (e.g. zero throttle, where the
  // steering rows vanish) give a zero step in the flat directions instead of
  // a spurious full-radius step along rounding noise.
  const double tol_lam = m * kEps * std::max(std::abs(lam(0)), std::abs(lam(m - 1)));
  const double tol_gam = m * kEps * b.norm();
  for (int i = 0; i < m; ++i) {
    if (std::abs(lam(i)) <= tol_lam) lam(i) = 0.0;
    if (std::abs(gam(i)) <= tol_gam) gam(i) = 0.0;
  }

  // Work with mu = nu + lambda_1, so lambda_i + nu = delta_i + mu with
  // delta_i = lambda_i - lambda_1 >= 0: no cancellation near the pole
  // nu = -lambda_1, where the (near-)hard case lives.
  const double lam1 = lam(0);
  SmallVec dl(m);
  for (int i = 0; i < m; ++i) dl(i) = lam(i) - lam1;

  // ||y||^2 and sum gamma_i^2/(lambda_i+nu)^3 at mu; terms with gamma_i = 0
  // are absent (pseudo-inverse), a zero denominator with gamma_i != 0 means
  // ||y|| = inf.
  auto norms = [&](double mu, double& p2, double& w2) {
    p2 = 0.0;
    w2 = 0.0;
    for (int i = 0; i < m; ++i) {
      if (gam(i) == 0.0) continue;
      const double den = dl(i) + mu;
      if (!(den > 0.0)) {
        p2 = kInf;
        w2 = kInf;
        return;
      }
      const double t = gam(i) / den;  // |t| <= Delta at Newton iterates: no overflow
      p2 += t * t;
      w2 += t * t / den;
    }
  };

  // nu >= 0 and H + nu D^2 >= 0 (Moré-Sorensen) <=> mu >= max(lambda_1, 0).
  const double mu_lo = std::max(lam1, 0.0);
  double p2 = 0.0, w2 = 0.0;
  norms(mu_lo, p2, w2);
  double mu = mu_lo;

  if (p2 <= delta * delta) {
    // The minimum-norm solution at the smallest admissible shift is inside.
    if (lam1 >= 0.0) {
      // nu = 0: unconstrained minimizer (pseudo-inverse if A is singular with
      // gamma in its range; then s is the minimum-norm global solution).
      out.interior = true;
    } else {
      // Hard case (Moré & Sorensen 1983; CGT sec. 7.3): nu = -lambda_1, and
      // the boundary is reached along the lowest eigenvector, which adds
      // nothing to the linear term and lambda_1 tau^2/2 to the curvature.
      out.hard_case = true;
      out.boundary = true;
    }
  } else {
    // Every term bounds the root from below: Delta^2 >= gamma_i^2/(lambda_i+nu*)^2
    // gives mu* >= |gamma_i|/Delta - delta_i, so mu starts left of the root.
    for (int i = 0; i < m; ++i) mu = std::max(mu, std::abs(gam(i)) / delta - dl(i));
    out.boundary = true;
    for (int it = 0; it < kMaxNewton; ++it) {
      norms(mu, p2, w2);
      const double p = std::sqrt(p2);
      if (std::abs(p - delta) <= kSecularTol * delta || !(w2 > 0.0)) break;
      // Newton on psi(nu) = 1/||y|| - 1/Delta, with psi' = ||w||^2/||y||^3
      // evaluated in closed form from the eigendecomposition.
      const double mu_next = mu + (p2 / w2) * (p - delta) / delta;
      ++out.iterations;
      // Iterates increase monotonically to the root; a non-increase means
      // rounding has taken over and mu is as good as it gets.
      if (!(mu_next > mu)) break;
      mu = mu_next;
    }
  }

  SmallVec z(m);
  for (int i = 0; i < m; ++i) z(i) = gam(i) == 0.0 ? 0.0 : -gam(i) / (dl(i) + mu);
  if (out.hard_case) {
    const double zn2 = z.squaredNorm();
    const double tau = std::sqrt(std::max(0.0, delta * delta - zn2));
    // Either sign is optimal; take the one that also decreases the (below
    // tolerance) linear term.
    z(0) = gam0_raw > 0.0 ? -tau : tau;
  }
  out.y.noalias() = Q * z;
  const double yn = out.y.norm();
  // Feasibility is guaranteed, not approximate: trim the secular-equation
  // residual (relative 1e-13) if it lies outside.
  if (yn > delta) out.y *= delta / yn;
  out.nu = out.interior ? 0.0 : mu - lam1;
}

struct SubOut {
  double nu = 0.0;
  double min_eig = 0.0;
  int iterations = 0;
  bool interior = false;
  bool boundary = false;
  bool hard_case = false;
};

// TRQP over the components listed in F (original indices), gradient geff
// (full length, read on F), radius delta. Writes s(i) for i in F.
void solve_subset(const Eigen::Ref<const Eigen::MatrixXd>& H, const Eigen::Ref<const Eigen::VectorXd>& d,
                  const SmallVec& geff, const SmallIntVec& F, double delta, SmallVec& s, SubOut& info) {
  const int nf = static_cast<int>(F.size());
  // Components whose row of H (within F) and gradient are exactly zero are
  // decoupled with zero model contribution; s_i = 0 is optimal for them in
  // every case (KKT: nu d_i^2 s_i = 0, and any curvature needed for the hard
  // case is found among the coupled components or is zero). Removing them
  // exactly is more reliable than trusting the eigensolver with exact zeros.
  SmallIntVec C(nf);
  int m = 0;
  bool decoupled = false;
  for (int a = 0; a < nf; ++a) {
    const int i = F(a);
    bool zero = geff(i) == 0.0;
    for (int b = 0; zero && b < nf; ++b) zero = sym(H, i, F(b)) == 0.0;
    if (zero) {
      s(i) = 0.0;
      decoupled = true;
    } else {
      C(m++) = i;
    }
  }
  SmallMat A(m, m);
  SmallVec bh(m);
  for (int a = 0; a < m; ++a) {
    const int i = C(a);
    bh(a) = geff(i) / d(i);
    for (int b = 0; b < m; ++b) A(a, b) = sym(H, i, C(b)) / (d(i) * d(C(b)));
  }
  CoreOut core;
  solve_scaled(A, bh, delta, core);
  for (int a = 0; a < m; ++a) s(C(a)) = core.y(a) / d(C(a));
  info.nu = core.nu;
  info.min_eig = m == 0 ? 0.0 : (decoupled ? std::min(core.min_eig, 0.0) : core.min_eig);
  info.iterations = core.iterations;
  info.interior = core.interior;
  info.boundary = core.boundary;
  info.hard_case = core.hard_case;
}

double model_value(const Eigen::Ref<const Eigen::VectorXd>& g, const Eigen::Ref<const Eigen::MatrixXd>& H,
                   const SmallVec& s) {
  const int n = static_cast<int>(s.size());
  double lin = 0.0, quad = 0.0;
  for (int i = 0; i < n; ++i) {
    lin += g(i) * s(i);
    double hs = 0.0;
    for (int j = 0; j < n; ++j) hs += H(i, j) * s(j);
    quad += s(i) * hs;
  }
  return lin + 0.5 * quad;
}

}  // namespace

TrqpResult solve_trqp(const Eigen::Ref<const Eigen::VectorXd>& g, const Eigen::Ref<const Eigen::MatrixXd>& H,
                      const Eigen::Ref<const Eigen::VectorXd>& d, double delta) {
  const int n = validate(g, H, d, delta);
  SmallVec geff = g;
  SmallIntVec F(n);
  for (int i = 0; i < n; ++i) F(i) = i;
  TrqpResult r;
  r.step.setZero(n);
  SubOut info;
  solve_subset(H, d, geff, F, delta, r.step, info);
  r.nu = info.nu;
  r.min_eig = info.min_eig;
  r.newton_iterations = info.iterations;
  r.interior = info.interior;
  r.boundary = info.boundary;
  r.hard_case = info.hard_case;
  r.model = model_value(g, H, r.step);
  r.scaled_norm = r.step.cwiseProduct(d).norm();
  return r;
}

BoundedTrqpResult solve_bounded_trqp(const Eigen::Ref<const Eigen::VectorXd>& g,
                                     const Eigen::Ref<const Eigen::MatrixXd>& H,
                                     const Eigen::Ref<const Eigen::VectorXd>& d, double delta,
                                     const Eigen::Ref<const Eigen::VectorXd>& lower,
                                     const Eigen::Ref<const Eigen::VectorXd>& upper) {
  const int n = validate(g, H, d, delta);
  if (lower.size() != n || upper.size() != n) throw std::invalid_argument("trqp: bounds must have size n");
  for (int i = 0; i < n; ++i)
    if (!(lower(i) <= 0.0 && upper(i) >= 0.0))  // also rejects NaN
      throw std::invalid_argument("trqp: bounds must satisfy lower <= 0 <= upper");

  // Scale of the scaled gradient and curvature over the radius, for the
  // release test.
  double gscale = 0.0, hscale = 0.0;
  for (int i = 0; i < n; ++i) {
    gscale = std::max(gscale, std::abs(g(i)) / d(i));
    for (int j = 0; j < n; ++j) hscale = std::max(hscale, std::abs(H(i, j)) / (d(i) * d(j)));
  }
  const double tol_release = kReleaseTol * (gscale + hscale * delta);

  SmallIntVec state(n);
  for (int i = 0; i < n; ++i) state(i) = (lower(i) == 0.0 && upper(i) == 0.0) ? kAtLower : kFree;

  BoundedTrqpResult best;
  bool have_best = false;
  SmallVec s(n), geff(n);
  SmallIntVec F(n);
  double nu_prev = 0.0;
  const int max_iter = 2 * n + 2;
  int iterations = 0;

  for (int it = 0; it < max_iter; ++it) {
    ++iterations;
    F.resize(n);
    // Fixed components sit on their bounds; the free ones see the linear term
    // g_f + H_fx s_x and the radius left over, sqrt(Delta^2 - ||D_x s_x||^2).
    int nf = 0;
    double r2 = delta * delta;
    for (int i = 0; i < n; ++i) {
      if (state(i) == kFree) {
        F(nf++) = i;
        s(i) = 0.0;
      } else {
        s(i) = state(i) == kAtLower ? lower(i) : upper(i);
        r2 -= (d(i) * s(i)) * (d(i) * s(i));
      }
    }
    F.conservativeResize(nf);
    for (int a = 0; a < nf; ++a) {
      const int i = F(a);
      double v = g(i);
      for (int j = 0; j < n; ++j)
        if (state(j) != kFree) v += sym(H, i, j) * s(j);
      geff(i) = v;
    }

    SubOut info;
    bool exhausted = false;
    if (nf == 0) {
      info.interior = true;  // nothing to solve; the ball constraint plays no role
    } else if (r2 <= 0.0) {
      // Only reachable through rounding: fixing clips components towards 0, so
      // ||D_x s_x|| < Delta strictly in exact arithmetic.
      exhausted = true;
      info.nu = nu_prev;
    } else {
      solve_subset(H, d, geff, F, std::sqrt(r2), s, info);
      nu_prev = info.nu;
    }

    // Components that left the box are fixed at the bound they crossed.
    // Clipping only shrinks |s_i|, which keeps ||D_x s_x|| <= Delta.
    bool violated = false;
    for (int a = 0; a < nf; ++a) {
      const int i = F(a);
      if (s(i) > upper(i)) {
        state(i) = kAtUpper;
        violated = true;
      } else if (s(i) < lower(i)) {
        state(i) = kAtLower;
        violated = true;
      }
    }
    if (violated) continue;

    // A feasible active-set point. Its bound multipliers are z = -w with
    // w = g + H s + nu D^2 s (free rows of w vanish by the TRQP's KKT
    // conditions); z must be >= 0 at an upper bound and <= 0 at a lower one.
    // Release the component whose multiplier is most wrong (scaled by 1/d_i,
    // the gradient in the scaled variables).
    int worst = -1;
    double worst_val = tol_release;
    if (!exhausted) {
      for (int i = 0; i < n; ++i) {
        if (state(i) == kFree || (lower(i) == 0.0 && upper(i) == 0.0)) continue;
        double w = g(i) + info.nu * d(i) * d(i) * s(i);
        for (int j = 0; j < n; ++j) w += sym(H, i, j) * s(j);
        const double wrong = (state(i) == kAtUpper ? w : -w) / d(i);
        if (wrong > worst_val) {
          worst_val = wrong;
          worst = i;
        }
      }
    }
    const bool kkt = !exhausted && worst < 0;
    const double model = model_value(g, H, s);
    if (!have_best || model < best.model || (kkt && model <= best.model)) {
      have_best = true;
      best.step = s;
      best.bound_state = state;
      best.free_index = F;
      best.nu = info.nu;
      best.model = model;
      best.converged = kkt;
      best.radius_exhausted = exhausted;
      best.boundary = info.boundary;
      best.hard_case = info.hard_case;
    }
    if (exhausted || kkt) break;
    state(worst) = kFree;
  }
  // A feasible point always exists: each infeasible iteration fixes at least
  // one more component, so one of the first n+1 iterations is feasible, and
  // max_iter = 2n+2 > n+1.
  best.iterations = iterations;
  return best;
}

void shifted_free_hessian(const BoundedTrqpResult& r, const Eigen::Ref<const Eigen::MatrixXd>& H,
                          const Eigen::Ref<const Eigen::VectorXd>& d, SmallMat& out) {
  const Eigen::Index n = r.bound_state.size();
  if (H.rows() != n || H.cols() != n || d.size() != n)
    throw std::invalid_argument("shifted_free_hessian: H, d do not match the result");
  const int nf = r.n_free();
  out.resize(nf, nf);
  for (int a = 0; a < nf; ++a) {
    const int i = r.free_index(a);
    for (int b = 0; b < nf; ++b) out(a, b) = sym(H, i, r.free_index(b));
    out(a, a) += r.nu * d(i) * d(i);
  }
}

}  // namespace spiral::ddp
