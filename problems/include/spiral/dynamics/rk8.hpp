// Runge-Kutta integration of stage dynamics and of their first- and
// second-order state transition matrices (thesis sec. 3.5.2, eq. 3.20-3.23).
//
// Tableau: Prince & Dormand (1981) RK8(7)13M, "High order embedded Runge-Kutta
// formulae", J. Comput. Appl. Math. 7(1). Fixed steps propagate with the
// 8th-order weights; the adaptive integrator uses the 7th-order weights only
// for its error estimate (local extrapolation).
//
// Model concept (see HeliocentricThrust in heliocentric.hpp):
//   struct M {
//     static constexpr int nx;          // integrated state
//     static constexpr int np;          // inputs constant over a stage: controls, then parameters
//     static constexpr bool autonomous; // rhs ignores tau (needed by TimeScaledStage)
//     template <class T> void rhs(const std::array<T, nx>& x, const std::array<T, np>& p,
//                                 double tau, std::array<T, nx>& dxdtau) const;
//     static constexpr bool generic_scalar;  // optional, see jet::SymJet2 below
//   };
// with T = double or spiral::ad::Dual2<nx + np> (or jet::SymJet2<nx + np>
// when generic_scalar is true).
//
// API: evaluate_derivatives (A, H of eq. 3.23), rk8_propagate (forward pass),
// rk8_propagate_stt (state + STM + STT of a stage, the hot loop),
// rk8_propagate_stt_variational (its explicit reference form), rk87_adaptive.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <concepts>
#include <limits>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>

#include <spiral/dynamics/dual2.hpp>

namespace spiral::problems {

template <class M>
concept StageModel = requires(const M& m, const std::array<double, M::nx>& x,
                              const std::array<double, M::np>& p, std::array<double, M::nx>& f) {
  requires M::nx > 0 && M::np >= 0;
  m.rhs(x, p, 0.0, f);
  m.rhs(std::declval<const std::array<ad::Dual2<M::nx + M::np>, M::nx>&>(),
        std::declval<const std::array<ad::Dual2<M::nx + M::np>, M::np>&>(), 0.0,
        std::declval<std::array<ad::Dual2<M::nx + M::np>, M::nx>&>());
};

// Fixed-size types of a model; z = [x, p] is the augmented state (eq. 3.19-3.20).
template <class M>
struct ModelTypes {
  static constexpr int nx = M::nx;
  static constexpr int np = M::np;
  static constexpr int nz = nx + np;
  using State = Eigen::Matrix<double, nx, 1>;
  using Inputs = Eigen::Matrix<double, np, 1>;
  using Jacobian = Eigen::Matrix<double, nx, nz>;  // d(.)^i / dz^a
  using Hessian = Eigen::Matrix<double, nz, nz>;
  using Tensor = std::array<Hessian, nx>;          // [i](a, b) = d2(.)^i / dz^a dz^b
};

// ---------------------------------------------------------------------------
// Prince-Dormand RK8(7)13M. Rational coefficients of the paper, which satisfy
// the order conditions to about 1e-18 (checked with exact fractions).
namespace rk8_detail {

inline constexpr int kStages = 13;

inline constexpr double kC[kStages] = {
    0.0, 1.0 / 18.0, 1.0 / 12.0, 1.0 / 8.0, 5.0 / 16.0, 3.0 / 8.0, 59.0 / 400.0, 93.0 / 200.0,
    5490023248.0 / 9719169821.0, 13.0 / 20.0, 1201146811.0 / 1299019798.0, 1.0, 1.0};

// kA[i][j], j < i; most entries vanish and the loops skip them.
inline constexpr double kA[kStages][kStages] = {
    {},
    {1.0 / 18.0},
    {1.0 / 48.0, 1.0 / 16.0},
    {1.0 / 32.0, 0.0, 3.0 / 32.0},
    {5.0 / 16.0, 0.0, -75.0 / 64.0, 75.0 / 64.0},
    {3.0 / 80.0, 0.0, 0.0, 3.0 / 16.0, 3.0 / 20.0},
    {29443841.0 / 614563906.0, 0.0, 0.0, 77736538.0 / 692538347.0, -28693883.0 / 1125000000.0,
     23124283.0 / 1800000000.0},
    {16016141.0 / 946692911.0, 0.0, 0.0, 61564180.0 / 158732637.0, 22789713.0 / 633445777.0,
     545815736.0 / 2771057229.0, -180193667.0 / 1043307555.0},
    {39632708.0 / 573591083.0, 0.0, 0.0, -433636366.0 / 683701615.0, -421739975.0 / 2616292301.0,
     100302831.0 / 723423059.0, 790204164.0 / 839813087.0, 800635310.0 / 3783071287.0},
    {246121993.0 / 1340847787.0, 0.0, 0.0, -37695042795.0 / 15268766246.0,
     -309121744.0 / 1061227803.0, -12992083.0 / 490766935.0, 6005943493.0 / 2108947869.0,
     393006217.0 / 1396673457.0, 123872331.0 / 1001029789.0},
    {-1028468189.0 / 846180014.0, 0.0, 0.0, 8478235783.0 / 508512852.0,
     1311729495.0 / 1432422823.0, -10304129995.0 / 1701304382.0, -48777925059.0 / 3047939560.0,
     15336726248.0 / 1032824649.0, -45442868181.0 / 3398467696.0, 3065993473.0 / 597172653.0},
    {185892177.0 / 718116043.0, 0.0, 0.0, -3185094517.0 / 667107341.0, -477755414.0 / 1098053517.0,
     -703635378.0 / 230739211.0, 5731566787.0 / 1027545527.0, 5232866602.0 / 850066563.0,
     -4093664535.0 / 808688257.0, 3962137247.0 / 1805957418.0, 65686358.0 / 487910083.0},
    {403863854.0 / 491063109.0, 0.0, 0.0, -5068492393.0 / 434740067.0, -411421997.0 / 543043805.0,
     652783627.0 / 914296604.0, 11173962825.0 / 925320556.0, -13158990841.0 / 6184727034.0,
     3936647629.0 / 1978049680.0, -160528059.0 / 685178525.0, 248638103.0 / 1413531060.0, 0.0}};

// 8th-order weights (propagation).
inline constexpr double kB[kStages] = {
    14005451.0 / 335480064.0, 0.0, 0.0, 0.0, 0.0, -59238493.0 / 1068277825.0,
    181606767.0 / 758867731.0, 561292985.0 / 797845732.0, -1041891430.0 / 1371343529.0,
    760417239.0 / 1151165299.0, 118820643.0 / 751138087.0, -528747749.0 / 2220607170.0, 1.0 / 4.0};

// 7th-order weights (error estimate only).
inline constexpr double kBhat[kStages] = {
    13451932.0 / 455176623.0, 0.0, 0.0, 0.0, 0.0, -808719846.0 / 976000145.0,
    1757004468.0 / 5645159321.0, 656045339.0 / 265891186.0, -3867574721.0 / 1518517206.0,
    465885868.0 / 322736535.0, 53011238.0 / 667516719.0, 2.0 / 45.0, 0.0};

template <int n>
using Arr = std::array<double, n>;

// Stage point X_i = x + h sum_j a_ij k_j. rk8_propagate and the state part of
// rk8_propagate_stt both go through these two functions, so their states are
// the same floating-point operations in the same order (bitwise equal).
template <int n>
inline void stage_point(const Arr<n>& x, double h, const std::array<Arr<n>, kStages>& k, int i,
                        Arr<n>& X) {
  for (int c = 0; c < n; ++c) {
    double s = 0.0;
    for (int j = 0; j < i; ++j)
      if (kA[i][j] != 0.0) s += kA[i][j] * k[j][c];
    X[c] = x[c] + h * s;
  }
}
template <int n>
inline void weighted_update(Arr<n>& x, double h, const std::array<Arr<n>, kStages>& k,
                            const double (&w)[kStages]) {
  for (int c = 0; c < n; ++c) {
    double s = 0.0;
    for (int j = 0; j < kStages; ++j)
      if (w[j] != 0.0) s += w[j] * k[j][c];
    x[c] += h * s;
  }
}

// One fixed RK8 step of the state, slopes left in k.
template <class M>
inline void rk8_step(const M& model, Arr<M::nx>& x, const Arr<M::np>& p, double tau, double h,
                     std::array<Arr<M::nx>, kStages>& k) {
  Arr<M::nx> X;
  for (int i = 0; i < kStages; ++i) {
    stage_point<M::nx>(x, h, k, i, X);
    model.rhs(X, p, tau + kC[i] * h, k[i]);
  }
  weighted_update<M::nx>(x, h, k, kB);
}

template <int n, class V>
inline Arr<n> to_array(const V& v) {
  Arr<n> a;
  for (int i = 0; i < n; ++i) a[i] = v[i];
  return a;
}

// Seeded Dual2 evaluation: gradient and Hessian of every rhs component with
// respect to z = [x, p] at once (eq. 3.23).
template <class M>
inline void seeded_rhs(const M& model, const Arr<M::nx>& x, const Arr<M::np>& p, double tau,
                       std::array<ad::Dual2<M::nx + M::np>, M::nx>& fd) {
  using D = ad::Dual2<M::nx + M::np>;
  std::array<D, M::nx> xd;
  std::array<D, M::np> pd;
  for (int i = 0; i < M::nx; ++i) xd[i] = D::variable(x[i], i);
  for (int j = 0; j < M::np; ++j) pd[j] = D::variable(p[j], M::nx + j);
  model.rhs(xd, pd, tau, fd);
}

}  // namespace rk8_detail

// ---------------------------------------------------------------------------
// Dynamics vector f, matrix A^{i,a} (eq. 3.23a) and tensor A^{i,ab} (eq. 3.23b)
// of the x-rows of the augmented dynamics; the p-rows are identically zero.
template <StageModel M>
void evaluate_derivatives(const M& model, const typename ModelTypes<M>::State& x,
                          const typename ModelTypes<M>::Inputs& p, double tau,
                          typename ModelTypes<M>::State& f, typename ModelTypes<M>::Jacobian& A,
                          typename ModelTypes<M>::Tensor& H) {
  std::array<ad::Dual2<M::nx + M::np>, M::nx> fd;
  rk8_detail::seeded_rhs(model, rk8_detail::to_array<M::nx>(x), rk8_detail::to_array<M::np>(p),
                         tau, fd);
  for (int i = 0; i < M::nx; ++i) {
    f[i] = fd[i].v;
    A.row(i) = fd[i].g.transpose();
    H[i] = fd[i].h;
  }
}

// Fixed-step RK8 from tau0 to tau1 in `steps` equal steps (tau1 < tau0 allowed).
template <StageModel M>
void rk8_propagate(const M& model, const typename ModelTypes<M>::State& x0,
                   const typename ModelTypes<M>::Inputs& p, double tau0, double tau1, int steps,
                   typename ModelTypes<M>::State& x1) {
  if (steps < 1) throw std::invalid_argument("rk8_propagate: steps must be >= 1");
  auto x = rk8_detail::to_array<M::nx>(x0);
  const auto pa = rk8_detail::to_array<M::np>(p);
  const double h = (tau1 - tau0) / steps;
  std::array<rk8_detail::Arr<M::nx>, rk8_detail::kStages> k;
  for (int s = 0; s < steps; ++s) rk8_detail::rk8_step(model, x, pa, tau0 + s * h, h, k);
  for (int i = 0; i < M::nx; ++i) x1[i] = x[i];
}

// State and x-rows of the augmented STM/STT over one stage:
//   stm(i, a)    = d x1^i / d z0^a          (eq. 3.21a)
//   stt[i](a, b) = d2 x1^i / d z0^a d z0^b  (eq. 3.21b), symmetric.
// The p-rows of the augmented STM are [0 I] and those of the STT vanish
// (p has zero dynamics), so they are not stored.
template <class M>
struct StageDerivatives {
  using Types = ModelTypes<M>;
  typename Types::State x1;
  typename Types::Jacobian stm;
  typename Types::Tensor stt;
};

namespace rk8_detail {

// Nonzero columns of tableau row I (and of the weights), at compile time, so
// that each stage combination is one fused pass over its operands.
template <int I>
struct RowNz {
  static constexpr int count = [] {
    int n = 0;
    for (int j = 0; j < I; ++j) n += kA[I][j] != 0.0;
    return n;
  }();
  static constexpr std::array<int, count> cols = [] {
    std::array<int, count> c{};
    int n = 0;
    for (int j = 0; j < I; ++j)
      if (kA[I][j] != 0.0) c[n++] = j;
    return c;
  }();
};
struct WeightNz {
  static constexpr int count = [] {
    int n = 0;
    for (int j = 0; j < kStages; ++j) n += kB[j] != 0.0;
    return n;
  }();
  static constexpr std::array<int, count> cols = [] {
    std::array<int, count> c{};
    int n = 0;
    for (int j = 0; j < kStages; ++j)
      if (kB[j] != 0.0) c[n++] = j;
    return c;
  }();
};

// out = base + sum_q w_q K[cols_q], evaluated by Eigen in a single loop.
template <class Cols, class Mat, class Coef>
inline void fused_combination(Mat& out, const Mat& base, const std::array<Mat, kStages>& K,
                              double h, const Coef& coef) {
  [&]<std::size_t... q>(std::index_sequence<q...>) {
    if constexpr (sizeof...(q) == 0)
      out = base;
    else
      out.noalias() = base + (((h * coef(Cols::cols[q])) * K[Cols::cols[q]]) + ...);
  }(std::make_index_sequence<Cols::count>{});
}
template <class Cols, class Mat, class Coef>
inline void fused_accumulate(Mat& acc, const std::array<Mat, kStages>& K, double h,
                             const Coef& coef) {
  [&]<std::size_t... q>(std::index_sequence<q...>) {
    acc.noalias() += (((h * coef(Cols::cols[q])) * K[Cols::cols[q]]) + ...);
  }(std::make_index_sequence<Cols::count>{});
}

template <int N, class F, int... J>
inline void for_columns_impl(F&& f, std::integer_sequence<int, J...>) {
  (f(std::integral_constant<int, J>{}), ...);
}
// f(std::integral_constant<int, j>) for j = 0..N-1: loop bounds that depend
// on j are compile-time constants, which lets triangular loops vectorize.
template <int N, class F>
inline void for_columns(F&& f) {
  for_columns_impl<N>(f, std::make_integer_sequence<int, N>{});
}

// Access to the outputs of the seeded evaluation for either jet type.
template <int N>
inline bool hessian_full(const ad::Dual2<N>& d, Eigen::Matrix<double, N, N>& H) {
  if ((d.h.array() == 0.0).all()) return false;
  H = d.h;
  return true;
}

}  // namespace rk8_detail

// ---------------------------------------------------------------------------
// SymJet2<N>: the same second-order forward AD as spiral::ad::Dual2<N>, but
// storing only the upper triangle of the symmetric Hessian (N(N+1)/2 values)
// and written as fused loops without Eigen temporaries. Profiling
// rk8_propagate_stt (callgrind) showed the Dual2 evaluations at 60 % of the
// time, in Eigen's outer products and in copies; with this type a stage of
// the heliocentric model takes 382k instructions instead of 761k (explicit
// form: 557k instead of 932k). The STT packs Hessians in the same layout.
// A model opts in with `static constexpr bool generic_scalar = true;`,
// promising its rhs is a template that only uses arithmetic with doubles,
// sqrt, pow(x, double), sin, cos, exp, log (found by ADL after
// `using std::sqrt;` etc.) and spiral::ad::value. Other models get Dual2.
namespace jet {

template <int N>
struct SymJet2 {
  static constexpr int NT = N * (N + 1) / 2;
  static constexpr int NA = N + NT + 1;
  // Packed index of (i, j): column-major upper triangle.
  static constexpr int index(int i, int j) { return i <= j ? j * (j + 1) / 2 + i : i * (i + 1) / 2 + j; }

  // [gradient (N) | packed Hessian (NT) | value] in one aligned array, so that
  // linear operations are one vectorized loop over all NA values (separate
  // members cost ~7 % more instructions in rk8_propagate_stt).
  alignas(16) double d[NA];

  double* g() { return d; }
  const double* g() const { return d; }
  double* h() { return d + N; }
  const double* h() const { return d + N; }
  double& val() { return d[N + NT]; }
  [[nodiscard]] double val() const { return d[N + NT]; }
  [[nodiscard]] double grad(int i) const { return d[i]; }
  [[nodiscard]] double hess(int i, int j) const { return d[N + index(i, j)]; }

  SymJet2() : SymJet2(0.0) {}
  SymJet2(double value) {  // NOLINT: implicit constants, as Dual2
    for (int e = 0; e < NA - 1; ++e) d[e] = 0.0;
    val() = value;
  }
  static SymJet2 variable(double value, int i) {
    SymJet2 r(value);
    r.d[i] = 1.0;
    return r;
  }

  SymJet2& operator+=(const SymJet2& b) {
    for (int e = 0; e < NA; ++e) d[e] += b.d[e];
    return *this;
  }
  SymJet2& operator-=(const SymJet2& b) {
    for (int e = 0; e < NA; ++e) d[e] -= b.d[e];
    return *this;
  }
  SymJet2& operator*=(double s) {
    for (int e = 0; e < NA; ++e) d[e] *= s;
    return *this;
  }
  SymJet2& operator/=(double s) { return *this *= (1.0 / s); }
  SymJet2& operator+=(double s) { val() += s; return *this; }
  SymJet2& operator-=(double s) { val() -= s; return *this; }
  SymJet2& operator*=(const SymJet2& b) { return *this = *this * b; }
  SymJet2& operator/=(const SymJet2& b) { return *this = *this / b; }

  friend SymJet2 operator+(const SymJet2& a, const SymJet2& b) {
    SymJet2 r(Raw{});
    for (int e = 0; e < NA; ++e) r.d[e] = a.d[e] + b.d[e];
    return r;
  }
  friend SymJet2 operator-(const SymJet2& a, const SymJet2& b) {
    SymJet2 r(Raw{});
    for (int e = 0; e < NA; ++e) r.d[e] = a.d[e] - b.d[e];
    return r;
  }
  friend SymJet2 operator*(double s, const SymJet2& a) {
    SymJet2 r(Raw{});
    for (int e = 0; e < NA; ++e) r.d[e] = s * a.d[e];
    return r;
  }
  friend SymJet2 operator*(const SymJet2& a, double s) { return s * a; }
  friend SymJet2 operator/(const SymJet2& a, double s) { return (1.0 / s) * a; }
  friend SymJet2 operator+(SymJet2 a, double s) { a.val() += s; return a; }
  friend SymJet2 operator+(double s, SymJet2 a) { a.val() += s; return a; }
  friend SymJet2 operator-(SymJet2 a, double s) { a.val() -= s; return a; }
  friend SymJet2 operator-(double s, const SymJet2& a) { SymJet2 r = (-1.0) * a; r.val() += s; return r; }
  friend SymJet2 operator-(const SymJet2& a) { return (-1.0) * a; }

  // (ab)'' = a b'' + b a'' + a' b'^T + b' a'^T
  friend SymJet2 operator*(const SymJet2& a, const SymJet2& b) {
    SymJet2 r(Raw{});
    const double av = a.val(), bv = b.val();
    for (int i = 0; i < N; ++i) r.d[i] = av * b.d[i] + bv * a.d[i];
    rk8_detail::for_columns<N>([&](auto jc) {
      constexpr int j = decltype(jc)::value, off = N + j * (j + 1) / 2;
      const double agj = a.d[j], bgj = b.d[j];
      for (int i = 0; i <= j; ++i)
        r.d[off + i] = av * b.d[off + i] + bv * a.d[off + i] + a.d[i] * bgj + b.d[i] * agj;
    });
    r.val() = av * bv;
    return r;
  }
  // q = a/b from a = q b: q'' = (a'' - q b'' - q' b'^T - b' q'^T) / b
  friend SymJet2 operator/(const SymJet2& a, const SymJet2& b) {
    SymJet2 r(Raw{});
    const double ib = 1.0 / b.val(), q = a.val() * ib;
    for (int i = 0; i < N; ++i) r.d[i] = (a.d[i] - q * b.d[i]) * ib;
    rk8_detail::for_columns<N>([&](auto jc) {
      constexpr int j = decltype(jc)::value, off = N + j * (j + 1) / 2;
      const double qj = r.d[j], bj = b.d[j];
      for (int i = 0; i <= j; ++i)
        r.d[off + i] = (a.d[off + i] - q * b.d[off + i] - r.d[i] * bj - b.d[i] * qj) * ib;
    });
    r.val() = q;
    return r;
  }
  // f(a) from f, f', f'' at a's value.
  static SymJet2 chain(const SymJet2& a, double f, double df, double d2f) {
    SymJet2 r(Raw{});
    for (int i = 0; i < N; ++i) r.d[i] = df * a.d[i];
    rk8_detail::for_columns<N>([&](auto jc) {
      constexpr int j = decltype(jc)::value, off = N + j * (j + 1) / 2;
      const double t = d2f * a.d[j];
      for (int i = 0; i <= j; ++i) r.d[off + i] = df * a.d[off + i] + t * a.d[i];
    });
    r.val() = f;
    return r;
  }
  friend SymJet2 operator/(double s, const SymJet2& b) {
    const double i = 1.0 / b.val();
    return chain(b, s * i, -s * i * i, 2.0 * s * i * i * i);
  }
  friend SymJet2 reciprocal(const SymJet2& b) { return 1.0 / b; }

 private:
  struct Raw {};
  explicit SymJet2(Raw) {}  // uninitialized; every value is written by the caller
};

template <int N> SymJet2<N> sqrt(const SymJet2<N>& a) {
  const double x = a.val(), s = std::sqrt(x);
  return SymJet2<N>::chain(a, s, 0.5 / s, -0.25 / (s * x));
}
template <int N> SymJet2<N> pow(const SymJet2<N>& a, double p) {
  const double x = a.val(), f = std::pow(x, p);
  return SymJet2<N>::chain(a, f, p * f / x, p * (p - 1.0) * f / (x * x));
}
template <int N> SymJet2<N> sin(const SymJet2<N>& a) {
  const double s = std::sin(a.val()), c = std::cos(a.val());
  return SymJet2<N>::chain(a, s, c, -s);
}
template <int N> SymJet2<N> cos(const SymJet2<N>& a) {
  const double s = std::sin(a.val()), c = std::cos(a.val());
  return SymJet2<N>::chain(a, c, -s, -c);
}
template <int N> SymJet2<N> exp(const SymJet2<N>& a) {
  const double e = std::exp(a.val());
  return SymJet2<N>::chain(a, e, e, e);
}
template <int N> SymJet2<N> log(const SymJet2<N>& a) {
  const double x = a.val();
  return SymJet2<N>::chain(a, std::log(x), 1.0 / x, -1.0 / (x * x));
}
template <int N> double value(const SymJet2<N>& a) { return a.val(); }

}  // namespace jet

namespace rk8_detail {

template <int N>
inline bool hessian_full(const jet::SymJet2<N>& d, Eigen::Matrix<double, N, N>& H) {
  const double* h = d.h();
  int e = 0;  // exits at the first nonzero: a dense Hessian costs one test
  while (e < jet::SymJet2<N>::NT && h[e] == 0.0) ++e;
  if (e == jet::SymJet2<N>::NT) return false;
  for_columns<N>([&](auto jc) {
    constexpr int j = decltype(jc)::value, off = j * (j + 1) / 2;
    H.col(j).template head<j + 1>() = Eigen::Map<const Eigen::Matrix<double, j + 1, 1>>(h + off);
    for (int i = 0; i < j; ++i) H(j, i) = h[off + i];
  });
  return true;
}


template <class M>
inline constexpr bool generic_scalar_v = requires { requires M::generic_scalar; };

template <class M>
using JetOf = std::conditional_t<generic_scalar_v<M>, jet::SymJet2<M::nx + M::np>,
                                 ad::Dual2<M::nx + M::np>>;

template <class M, class D>
inline void seeded_jets(const M& model, const Arr<M::nx>& x, const Arr<M::np>& p, double tau,
                        std::array<D, M::nx>& fd) {
  // Built in place: a default-constructed jet would be zeroed twice.
  const auto xd = [&]<std::size_t... i>(std::index_sequence<i...>) {
    return std::array<D, M::nx>{D::variable(x[i], static_cast<int>(i))...};
  }(std::make_index_sequence<M::nx>{});
  const auto pd = [&]<std::size_t... j>(std::index_sequence<j...>) {
    return std::array<D, M::np>{D::variable(p[j], M::nx + static_cast<int>(j))...};
  }(std::make_index_sequence<M::np>{});
  model.rhs(xd, pd, tau, fd);
}

// A jet from value, gradient (n values) and packed Hessian, and back.
template <int N>
inline void load_jet(jet::SymJet2<N>& d, double v, const double* g, const double* hp) {
  for (int i = 0; i < N; ++i) d.g()[i] = g[i];
  for (int e = 0; e < jet::SymJet2<N>::NT; ++e) d.h()[e] = hp[e];
  d.val() = v;
}
template <int N>
inline void store_jet(const jet::SymJet2<N>& d, double* g, double* hp) {
  for (int i = 0; i < N; ++i) g[i] = d.g()[i];
  for (int e = 0; e < jet::SymJet2<N>::NT; ++e) hp[e] = d.h()[e];
}
template <class D> inline double jet_grad(const D& d, int i) { return d.g[i]; }
template <int N> inline double jet_grad(const jet::SymJet2<N>& d, int i) { return d.grad(i); }
template <int N>
inline void load_jet(ad::Dual2<N>& d, double v, const double* g, const double* hp) {
  d.v = v;
  for (int i = 0; i < N; ++i) d.g[i] = g[i];
  for_columns<N>([&](auto jc) {
    constexpr int j = decltype(jc)::value, off = j * (j + 1) / 2;
    for (int i = 0; i <= j; ++i) d.h(i, j) = d.h(j, i) = hp[off + i];
  });
}
template <int N>
inline void store_jet(const ad::Dual2<N>& d, double* g, double* hp) {
  for (int i = 0; i < N; ++i) g[i] = d.g[i];
  for_columns<N>([&](auto jc) {
    constexpr int j = decltype(jc)::value, off = j * (j + 1) / 2;
    for (int i = 0; i <= j; ++i) hp[off + i] = d.h(i, j);
  });
}

template <int nx, int nz, class Packed>
inline void unpack_stt(const Packed& S, std::array<Eigen::Matrix<double, nz, nz>, nx>& stt) {
  for (int c = 0; c < nx; ++c)
    for_columns<nz>([&](auto jc) {
      constexpr int j = decltype(jc)::value, off = j * (j + 1) / 2;
      for (int i = 0; i <= j; ++i) stt[c](i, j) = stt[c](j, i) = S(off + i, c);
    });
}

}  // namespace rk8_detail

// State, STM and STT of one stage; see rk8_propagate_stt_variational for the
// equations and why they are exact for the discrete map. This is the same
// computation with the chain rule of eq. 3.22 applied inside the jets:
// at stage point i the jets enter f carrying
//   value X_i, gradient dX_i/dz0, Hessian d2X_i/dz0^2   (x inputs)
//   value p,   gradient e_a,      Hessian 0             (p inputs: rows [0 I])
// and leave it carrying dk_i = A [dX_i; E] and
// d2k_i = A_x d2X_i + [dX_i; E]^T H [dX_i; E], with A and H those of f at
// X_i -- the right-hand sides of eq. 3.22a-b at the stage point, which the
// tableau then combines exactly as the explicit form does.
// Why not form A and H first: a dense jet costs the same per operation
// whether its inputs are unit seeds or full derivatives, so evaluating f on
// seeds and then contracting Psi^T H Psi and A_x d2X (explicit form) spends
// the contraction on top of the same AD work. Measured on the heliocentric
// model (nz = 10, 1 step, callgrind): 382k instructions per stage here
// against 557k for the optimized explicit form, the results agreeing to
// ~1e-15 (tests/dynamics_test.cpp). Fixed-size storage only, ~75 kB of stack
// for nz = 10 (13 stage slopes of the packed STT dominate); thread-safe.
template <StageModel M>
void rk8_propagate_stt(const M& model, const typename ModelTypes<M>::State& x0,
                       const typename ModelTypes<M>::Inputs& p, double tau0, double tau1, int steps,
                       StageDerivatives<M>& out) {
  using namespace rk8_detail;
  constexpr int nx = M::nx, np = M::np, nz = nx + np;
  constexpr int nt = nz * (nz + 1) / 2;
  using JacT = Eigen::Matrix<double, nz, nx>;    // column c: d(.)^c/dz (transposed STM rows)
  using Packed = Eigen::Matrix<double, nt, nx>;  // column c: packed d2(.)^c/dz dz
  using D = JetOf<M>;
  if (steps < 1) throw std::invalid_argument("rk8_propagate_stt: steps must be >= 1");

  auto x = to_array<nx>(x0);
  const auto pa = to_array<np>(p);
  const double h = (tau1 - tau0) / steps;

  JacT Phi = JacT::Zero();  // x-rows of the augmented STM, transposed
  Phi.template topRows<nx>().setIdentity();
  Packed S = Packed::Zero();

  std::array<Arr<nx>, kStages> k;
  std::array<JacT, kStages> K1;
  std::array<Packed, kStages> K2;
  Arr<nx> X;
  JacT X1;
  Packed X2;
  std::array<D, nx> xd, fd;
  const auto pd = [&]<std::size_t... j>(std::index_sequence<j...>) {
    return std::array<D, np>{D::variable(pa[j], nx + static_cast<int>(j))...};
  }(std::make_index_sequence<np>{});

  for (int s = 0; s < steps; ++s) {
    const double tau = tau0 + s * h;
    auto stage = [&](auto ic) {
      constexpr int I = decltype(ic)::value;
      const auto coefA = [](int j) { return kA[I][j]; };
      stage_point<nx>(x, h, k, I, X);
      fused_combination<RowNz<I>>(X1, Phi, K1, h, coefA);
      fused_combination<RowNz<I>>(X2, S, K2, h, coefA);
      const double taui = tau + kC[I] * h;
      model.rhs(X, pa, taui, k[I]);  // the slopes of rk8_propagate, bit for bit
      for (int c = 0; c < nx; ++c) load_jet(xd[c], X[c], X1.col(c).data(), X2.col(c).data());
      model.rhs(xd, pd, taui, fd);
      for (int c = 0; c < nx; ++c) store_jet(fd[c], K1[I].col(c).data(), K2[I].col(c).data());
    };
    for_columns<kStages>(stage);
    weighted_update<nx>(x, h, k, kB);
    const auto coefB = [](int j) { return kB[j]; };
    fused_accumulate<WeightNz>(Phi, K1, h, coefB);
    fused_accumulate<WeightNz>(S, K2, h, coefB);
  }

  for (int i = 0; i < nx; ++i) out.x1[i] = x[i];
  out.stm = Phi.transpose();
  unpack_stt<nx, nz>(S, out.stt);
}

// Explicit form, the reference rk8_propagate_stt is tested against: integrates
// x together with the variational equations eq. 3.22a-b with the same
// tableau, A and H being evaluated (seeded jets, eq. 3.23) at the RK stage
// points of the state, then contracted.
//
// Why this is EXACTLY the derivative of the discrete map rk8_propagate
// computes: one RK step is a finite composition of the stage maps
//   X_i = x + h sum_j a_ij k_j,  k_i = f(X_i, p, tau + c_i h),  x+ = x + h sum_i b_i k_i.
// Differentiating it with respect to z0 by the chain rule gives
//   dX_i = dx + h sum_j a_ij dk_j,   dk_i = A(X_i) [dX_i; E]                  (E = [0 I])
//   d2X_i = d2x + h sum_j a_ij d2k_j,
//   d2k_i^c = A_x(X_i)^{c,g} d2X_i^g + [dX_i; E]^T H^c(X_i) [dX_i; E],
// which is term for term the same RK scheme applied to eq. 3.22a and 3.22b
// (A^{i,g} Phi^{g,a} and A^{i,gh} Phi^{g,a} Phi^{h,b}) with A and H taken at
// X_i. Hence the result is the Jacobian and Hessian of the discrete map up to
// rounding, not an O(h^8) approximation of the continuous flow's, which is
// what DDP's quadratic model (eq. 3.24-3.26) needs to agree with the forward
// pass. The state itself goes through the same double-precision code as
// rk8_propagate, so x1 is bitwise that map's value.
//
// Cost (optimized, though rk8_propagate_stt is cheaper still):
//  - second-order quantities are packed (upper triangle of each symmetric
//    nz x nz block, nz(nz+1)/2 values): every STT operation costs ~55 %;
//  - Psi = [dX; 0 I] (the p-rows of the augmented STM), so
//    Psi^T H Psi = dX^T (H_xx dX + [0 H_xp]) + E^T (H_px dX_p + H_pp) E:
//    nx^2 nz + nx nz(nz+1)/2 + np^2 nx multiply-adds instead of 2 nz^3, and
//    only the upper triangle;
//  - components whose Hessian is exactly zero (r' = v, m' = -uT/c) skip the
//    contraction, and zero entries of A_x are skipped in A_x d2X;
//  - the stage loop is unrolled at compile time so each stage combination
//    sum_j a_ij K_j is one fused pass over the nonzero a_ij only;
//  - all storage is fixed-size on the stack (~60 kB for nz = 10).
template <StageModel M>
void rk8_propagate_stt_variational(const M& model, const typename ModelTypes<M>::State& x0,
                                   const typename ModelTypes<M>::Inputs& p, double tau0,
                                   double tau1, int steps, StageDerivatives<M>& out) {
  using namespace rk8_detail;
  constexpr int nx = M::nx, np = M::np, nz = nx + np;
  constexpr int nt = nz * (nz + 1) / 2;
  using Jac = Eigen::Matrix<double, nx, nz>;
  using Packed = Eigen::Matrix<double, nt, nx>;  // column c: packed d2(.)^c/dz dz
  using D = JetOf<M>;
  if (steps < 1) throw std::invalid_argument("rk8_propagate_stt_variational: steps must be >= 1");

  auto x = to_array<nx>(x0);
  const auto pa = to_array<np>(p);
  const double h = (tau1 - tau0) / steps;

  Jac Phi = Jac::Zero();
  Phi.template leftCols<nx>().setIdentity();
  Packed S = Packed::Zero();

  std::array<Arr<nx>, kStages> k;
  std::array<Jac, kStages> K1;
  std::array<Packed, kStages> K2;
  Arr<nx> X;
  Jac X1;
  Packed X2;
  std::array<D, nx> fd;
  Eigen::Matrix<double, nz, nz> Hf;
  Eigen::Matrix<double, nx, nx> Ax;
  Eigen::Matrix<double, (nx % 2 == 1 && np > 0) ? nx + 1 : nx, nz> G;
  Eigen::Matrix<double, nz, nx> X1T;

  for (int s = 0; s < steps; ++s) {
    const double tau = tau0 + s * h;
    auto stage = [&](auto ic) {
      constexpr int I = decltype(ic)::value;
      // At the first stage of the first step dX = [I 0] and d2X = 0.
      const bool fresh = I == 0 && s == 0;
      stage_point<nx>(x, h, k, I, X);
      const auto coefA = [](int j) { return kA[I][j]; };
      fused_combination<RowNz<I>>(X1, Phi, K1, h, coefA);
      fused_combination<RowNz<I>>(X2, S, K2, h, coefA);
      const double taui = tau + kC[I] * h;
      model.rhs(X, pa, taui, k[I]);  // the slopes of rk8_propagate, bit for bit
      seeded_jets(model, X, pa, taui, fd);

      // dk = A_x dX + A_p E (eq. 3.22a at the stage point)
      for (int c = 0; c < nx; ++c)
        for (int a = 0; a < nx; ++a) Ax(c, a) = jet_grad(fd[c], a);
      Jac& k1 = K1[I];
      if (fresh)
        k1.template leftCols<nx>() = Ax;
      else
        k1.noalias() = Ax * X1;
      for (int c = 0; c < nx; ++c)
        for (int b = 0; b < np; ++b) {
          if (fresh) k1(c, nx + b) = 0.0;
          k1(c, nx + b) += jet_grad(fd[c], nx + b);
        }

      // d2k^c = A_x^{c,g} d2X^g + Psi^T H^c Psi (eq. 3.22b at the stage point)
      Packed& k2 = K2[I];
      if (!fresh) X1T = X1.transpose();
      for (int c = 0; c < nx; ++c) {
        auto col = k2.col(c);
        if (!hessian_full(fd[c], Hf)) {
          col.setZero();
        } else if (fresh) {
          for_columns<nz>([&](auto jc) {
            constexpr int j = decltype(jc)::value, off = j * (j + 1) / 2;
            col.template segment<j + 1>(off) = Hf.col(j).template head<j + 1>();
          });
        } else {
          // G = H_xx dX + [0 H_xp] (nx x nz), rows padded to an even count so
          // every column is whole SIMD packets (the pad row is ignored).
          constexpr int nxp = (nx % 2 == 1 && np > 0) ? nx + 1 : nx;
          using VP = Eigen::Matrix<double, nxp, 1>;
          const double* Hd = Hf.data();
          const double* X1d = X1.data();
          for (int b = 0; b < nz; ++b) {
            VP acc = b >= nx ? VP(Eigen::Map<const VP>(Hd + b * nz)) : VP(VP::Zero());
            for (int g = 0; g < nx; ++g) acc += X1d[b * nx + g] * Eigen::Map<const VP>(Hd + g * nz);
            G.col(b) = acc;
          }
          // Upper triangle of dX^T G, column j as sum_r G(r, j) dX(r, 0:j)^T
          // (axpys on contiguous rows of X1T: no horizontal sums).
          const double* XT = X1T.data();
          for_columns<nz>([&](auto jc) {
            constexpr int j = decltype(jc)::value, off = j * (j + 1) / 2;
            using VJ = Eigen::Matrix<double, j + 1, 1>;
            VJ acc = G(0, j) * Eigen::Map<const VJ>(XT);
            for (int r = 1; r < nx; ++r) acc += G(r, j) * Eigen::Map<const VJ>(XT + r * nz);
            if constexpr (j >= nx) {
              // E^T (H_px dX + H_pp E): p-rows a >= nx of the upper triangle.
              for (int a = nx; a <= j; ++a) {
                double t = Hd[j * nz + a];
                for (int g = 0; g < nx; ++g) t += Hd[g * nz + a] * X1d[j * nx + g];
                acc[a] += t;
              }
            }
            col.template segment<j + 1>(off) = acc;
          });
        }
        if (!fresh)
          for (int g = 0; g < nx; ++g) {
            const double w = Ax(c, g);
            if (w != 0.0) col.noalias() += w * X2.col(g);
          }
      }
    };
    for_columns<kStages>(stage);
    weighted_update<nx>(x, h, k, kB);
    const auto coefB = [](int j) { return kB[j]; };
    fused_accumulate<WeightNz>(Phi, K1, h, coefB);
    fused_accumulate<WeightNz>(S, K2, h, coefB);
  }

  for (int i = 0; i < nx; ++i) out.x1[i] = x[i];
  out.stm = Phi;
  unpack_stt<nx, nz>(S, out.stt);
}

// ---------------------------------------------------------------------------
// Adaptive RK8(7)13M for independent re-verification of solutions.
struct AdaptiveStats {
  int accepted = 0;
  int rejected = 0;
  long evaluations = 0;   // rhs calls
  double last_step = 0.0; // last accepted |h|
  double min_step = std::numeric_limits<double>::infinity();
  double max_step = 0.0;
};

// Standard step-size control (Hairer, Norsett & Wanner, Solving ODEs I,
// sec. II.4): err = RMS_i (x8_i - x7_i) / (atol + rtol max(|x_i|, |x8_i|)),
// accept when err <= 1, h <- h min(5, max(0.2, 0.9 err^(-1/8))) (the error
// estimate is O(h^8): order 7 + 1), growth frozen right after a rejection.
// Propagates the 8th-order solution. Throws std::runtime_error when the step
// underflows (below 16 eps |tau|), the state or its derivative becomes
// non-finite, or after 1e7 attempted steps. A non-finite trial step is
// rejected and retried 10x shorter, so a singularity ends in underflow.
template <StageModel M>
AdaptiveStats rk87_adaptive(const M& model, const typename ModelTypes<M>::State& x0,
                            const typename ModelTypes<M>::Inputs& p, double tau0, double tau1,
                            double rtol, double atol, typename ModelTypes<M>::State& x1,
                            AdaptiveStats* stats = nullptr) {
  using namespace rk8_detail;
  constexpr int nx = M::nx;
  AdaptiveStats st;
  auto x = to_array<nx>(x0);
  const auto pa = to_array<M::np>(p);
  for (double v : x)
    if (!std::isfinite(v)) throw std::runtime_error("rk87_adaptive: non-finite initial state");
  if (!(rtol > 0.0 || atol > 0.0)) throw std::invalid_argument("rk87_adaptive: zero tolerances");
  const double span = tau1 - tau0;
  const double dir = span >= 0.0 ? 1.0 : -1.0;
  if (span == 0.0) {
    x1 = x0;
    if (stats) *stats = st;
    return st;
  }
  auto scale = [&](const Arr<nx>& a, const Arr<nx>& b, int c) {
    return atol + rtol * std::max(std::fabs(a[c]), std::fabs(b[c]));
  };
  auto rms = [&](const Arr<nx>& v, const Arr<nx>& ref) {
    double s = 0.0;
    for (int c = 0; c < nx; ++c) {
      const double q = v[c] / scale(ref, ref, c);
      s += q * q;
    }
    return std::sqrt(s / nx);
  };

  // Initial step (Hairer et al. II.4, "starting step size"), order 8.
  Arr<nx> f0, x_try, f1;
  model.rhs(x, pa, tau0, f0);
  st.evaluations++;
  double d0 = rms(x, x), d1 = rms(f0, x);
  double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
  h0 = std::min(h0, std::fabs(span));
  for (int c = 0; c < nx; ++c) x_try[c] = x[c] + dir * h0 * f0[c];
  model.rhs(x_try, pa, tau0 + dir * h0, f1);
  st.evaluations++;
  Arr<nx> df;
  for (int c = 0; c < nx; ++c) df[c] = (f1[c] - f0[c]) / h0;
  const double d2 = rms(df, x);
  const double dm = std::max(d1, d2);
  double h1 = dm <= 1e-15 ? std::max(1e-6, h0 * 1e-3) : std::pow(0.01 / dm, 1.0 / 8.0);
  double habs = std::min({100.0 * h0, h1, std::fabs(span)});
  if (!(habs > 0.0) || !std::isfinite(habs)) habs = std::fabs(span) * 1e-3;

  std::array<Arr<nx>, kStages> k;
  Arr<nx> X, x8, x7;
  double tau = tau0;
  bool last_rejected = false;
  constexpr long kMaxAttempts = 10'000'000;  // ~1.3e8 rhs calls: a stuck integration
  while (dir * (tau1 - tau) > 0.0) {
    if (st.accepted + st.rejected >= kMaxAttempts)
      throw std::runtime_error("rk87_adaptive: too many steps at tau = " + std::to_string(tau));
    const double eps_t = 16.0 * std::numeric_limits<double>::epsilon() * std::max(std::fabs(tau), std::fabs(tau1));
    if (habs < eps_t)
      throw std::runtime_error("rk87_adaptive: step size underflow at tau = " + std::to_string(tau));
    bool final_step = false;
    if (habs >= std::fabs(tau1 - tau)) {
      habs = std::fabs(tau1 - tau);
      final_step = true;
    }
    const double hs = dir * habs;
    for (int i = 0; i < kStages; ++i) {
      stage_point<nx>(x, hs, k, i, X);
      model.rhs(X, pa, tau + kC[i] * hs, k[i]);
    }
    st.evaluations += kStages;
    for (double v : k[0])  // the slope at the accepted state itself: no step can fix it
      if (!std::isfinite(v)) throw std::runtime_error("rk87_adaptive: non-finite derivative at tau = " + std::to_string(tau));
    x8 = x;
    x7 = x;
    weighted_update<nx>(x8, hs, k, kB);
    weighted_update<nx>(x7, hs, k, kBhat);
    double err = 0.0;
    bool finite = true;
    for (int c = 0; c < nx; ++c) {
      if (!std::isfinite(x8[c])) finite = false;
      const double q = (x8[c] - x7[c]) / scale(x, x8, c);
      err += q * q;
    }
    err = std::sqrt(err / nx);
    if (!finite || !std::isfinite(err)) {
      // Non-finite trial: shrink hard; a genuine singularity ends in underflow.
      st.rejected++;
      last_rejected = true;
      habs *= 0.1;
      continue;
    }
    if (err <= 1.0) {
      tau = final_step ? tau1 : tau + hs;
      x = x8;
      st.accepted++;
      st.last_step = habs;
      st.min_step = std::min(st.min_step, habs);
      st.max_step = std::max(st.max_step, habs);
      double fac = err == 0.0 ? 5.0 : std::min(5.0, std::max(0.2, 0.9 * std::pow(err, -1.0 / 8.0)));
      if (last_rejected) fac = std::min(fac, 1.0);
      habs *= fac;
      last_rejected = false;
    } else {
      st.rejected++;
      last_rejected = true;
      habs *= std::max(0.2, 0.9 * std::pow(err, -1.0 / 8.0));
    }
  }
  for (double v : x)
    if (!std::isfinite(v)) throw std::runtime_error("rk87_adaptive: non-finite state");
  for (int c = 0; c < nx; ++c) x1[c] = x[c];
  if (stats) *stats = st;
  return st;
}

}  // namespace spiral::problems

// So that models calling spiral::ad::value qualified still accept SymJet2
// when this header is included first.
namespace spiral::ad {
template <int N>
double value(const spiral::problems::jet::SymJet2<N>& a) { return a.val(); }
}  // namespace spiral::ad
