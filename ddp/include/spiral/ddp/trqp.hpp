// The trust-region quadratic subproblem solved at every stage and
// inter-phase point of the backward sweep (thesis sec. 3.6, eq. 3.38):
//
//   TRQP(g, H, Delta):  min_s  g^T s + 1/2 s^T H s   s.t.  ||D s|| <= Delta,
//
// with D = diag(d), d > 0, and H symmetric but possibly indefinite, singular
// or badly conditioned. solve_trqp returns the exact global minimizer
// (Moré & Sorensen 1983; Conn, Gould & Toint 2000, ch. 7.3), i.e. a step s and
// multiplier nu with
//   (H + nu D^2) s = -g,   H + nu D^2 positive semidefinite,
//   nu >= 0,               nu (||D s|| - Delta) = 0.
// solve_bounded_trqp adds box bounds lower <= s <= upper and handles them by
// the active-set ("null-space") method of HDDP (Lantoine & Russell): bounded
// components are fixed and the TRQP is re-solved over the free ones.
//
// Sizes are small (controls, parameters, multipliers: n <= kTrqpMaxDim), and
// the solver runs once per stage per iteration, so all storage has a
// compile-time maximum size and lives on the stack: no call allocates on the
// heap, provided the arguments are plain dense storage (an expression such as
// `-g` passed to an Eigen::Ref<const ...> makes Eigen build a heap temporary).
// All functions are reentrant (no shared mutable state) and may be called
// concurrently from OpenMP threads.
#pragma once

#include <Eigen/Core>

namespace spiral::ddp {

inline constexpr int kTrqpMaxDim = 32;

// Dynamic size, fixed maximum size: storage is inline (on the stack).
using SmallVec = Eigen::Matrix<double, Eigen::Dynamic, 1, 0, kTrqpMaxDim, 1>;
using SmallMat = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, kTrqpMaxDim, kTrqpMaxDim>;
using SmallIntVec = Eigen::Matrix<int, Eigen::Dynamic, 1, 0, kTrqpMaxDim, 1>;

struct TrqpResult {
  SmallVec step;               // s, size n
  double nu = 0.0;             // trust-region multiplier (the shift of H + nu D^2)
  double model = 0.0;          // predicted change g^T s + 1/2 s^T H s (<= 0)
  double scaled_norm = 0.0;    // ||D s||
  double min_eig = 0.0;        // smallest eigenvalue of D^-1 H D^-1 (after symmetrization)
  int newton_iterations = 0;   // iterations on the secular equation
  // Exactly one of interior / boundary is set.
  bool interior = false;       // nu = 0: the (minimum-norm) unconstrained minimizer is inside
  bool boundary = false;       // ||D s|| = Delta with nu from the secular equation or hard case
  bool hard_case = false;      // g has no component on the lowest eigenspace; nu = -min_eig and
                               // an eigenvector was added to reach the boundary
};

// Exact global solution of TRQP(g, H, Delta) with ||D s|| <= Delta. Only the
// symmetric part (H + H^T)/2 is used (the model depends on nothing else).
// Throws std::invalid_argument if n > kTrqpMaxDim, sizes disagree, any entry
// of g, H, d is not finite, some d_i <= 0, or Delta is not finite and > 0.
// (n = 0 is allowed and returns an empty step.)
[[nodiscard]] TrqpResult solve_trqp(const Eigen::Ref<const Eigen::VectorXd>& g,
                                    const Eigen::Ref<const Eigen::MatrixXd>& H,
                                    const Eigen::Ref<const Eigen::VectorXd>& d, double delta);

// bound_state values
inline constexpr int kFree = 0;
inline constexpr int kAtLower = -1;
inline constexpr int kAtUpper = +1;

struct BoundedTrqpResult {
  SmallVec step;               // s, size n, lower <= s <= upper and ||D s|| <= Delta
  SmallIntVec bound_state;     // per component: kFree, kAtLower or kAtUpper (s_i at that bound)
  SmallIntVec free_index;      // ascending indices i with bound_state(i) == kFree
  double nu = 0.0;             // multiplier of the final free subproblem
  double model = 0.0;          // g^T s + 1/2 s^T H s over all components
  int iterations = 0;          // active-set iterations used (<= 2n + 2)
  bool converged = false;      // KKT point: no free component outside the box and every
                               // fixed component's bound multiplier has the right sign
  bool radius_exhausted = false;  // the fixed components used up the whole radius, so the
                                  // free ones were held at 0 (nu is then not meaningful)
  bool boundary = false;       // the final free subproblem is on its trust-region boundary
  bool hard_case = false;      // ... and is a hard case
  [[nodiscard]] int n_free() const { return static_cast<int>(free_index.size()); }
  [[nodiscard]] bool is_free(int i) const { return bound_state(i) == kFree; }
};

// min g^T s + 1/2 s^T H s  s.t. ||D s|| <= Delta and lower <= s <= upper, with
// lower <= 0 <= upper componentwise (entries may be +-inf; lower_i = upper_i = 0
// pins s_i = 0). For convex H the result is the global minimizer whenever
// `converged`; for indefinite H the box-and-ball problem is NP-hard in general
// and the result is a KKT point (or, if the iteration cap is hit, the best
// feasible active-set point found). Throws std::invalid_argument on bad input
// as solve_trqp, or if lower/upper are NaN, of the wrong size, or do not
// bracket 0.
[[nodiscard]] BoundedTrqpResult solve_bounded_trqp(const Eigen::Ref<const Eigen::VectorXd>& g,
                                                   const Eigen::Ref<const Eigen::MatrixXd>& H,
                                                   const Eigen::Ref<const Eigen::VectorXd>& d,
                                                   double delta,
                                                   const Eigen::Ref<const Eigen::VectorXd>& lower,
                                                   const Eigen::Ref<const Eigen::VectorXd>& upper);

// out = H_ff + nu D_ff^2 over the free components of r (in the order of
// r.free_index), H symmetrized as in the solver: the matrix the feedback gains
// are computed from. It is positive semidefinite by construction of nu (positive
// definite unless the free subproblem is a hard case or singular with nu = 0).
// Throws std::invalid_argument if H, d do not match r.
void shifted_free_hessian(const BoundedTrqpResult& r, const Eigen::Ref<const Eigen::MatrixXd>& H,
                          const Eigen::Ref<const Eigen::VectorXd>& d, SmallMat& out);

}  // namespace spiral::ddp
