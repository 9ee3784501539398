// Dynamics, derivatives and integrators: HeliocentricThrust and
// TimeScaledStage<HeliocentricThrust> (thesis eq. 2.3-2.11, 3.20-3.23,
// 3.48-3.49) with the RK8(7)13M integrators of rk8.hpp.
//
// Tolerances are stated where they are used. Finite differences are
// central, so with step h their truncation error is ~h^2 |f'''|/6 (first
// derivatives) or ~h^2 |f''''|/12 (second), and their rounding error is
// ~eps |f| / h or ~eps |f| / h^2; the steps below balance the two, and the
// tolerances sit one to two orders of magnitude above the resulting error.
#include <catch2/catch.hpp>

#include "model_eval.hpp"

#include <Eigen/Geometry>

#include <cmath>
#include <random>
#include <stdexcept>
#include <vector>

#include <spiral/dynamics/crtbp.hpp>
#include <spiral/dynamics/heliocentric.hpp>
#include <spiral/dynamics/rk8.hpp>
#include <spiral/astro/units.hpp>

using namespace spiral::problems;

namespace {

constexpr double kMuSun = 1.32712440018e11;  // km^3/s^2 (REFERENCE.md)
constexpr double kPi = 3.14159265358979323846;

using HT = HeliocentricThrust;
using TS = TimeScaledStage<HeliocentricThrust>;

// The sec. 3.9 spacecraft: 1000 kg, 0.5 N, Isp 2000 s, canonical heliocentric units.
HT earth_mars_model() {
  const Units u = Units::heliocentric(kMuSun, 1000.0);
  return HT::from_si(u, kMuSun, 0.5, 2000.0);
}

// The same model behind a wrapper without `generic_scalar`, so that the
// integrators use spiral::ad::Dual2 instead of jet::SymJet2.
template <class M>
struct DualOnly {
  static constexpr int nx = M::nx;
  static constexpr int np = M::np;
  static constexpr bool autonomous = M::autonomous;
  M inner;
  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& p, double tau,
           std::array<T, nx>& f) const {
    inner.rhs(x, p, tau, f);
  }
};

using spiral_test::Z;

// Heliocentric state near 1-1.6 AU, nearly circular, inclined up to ~0.3 rad;
// mass 0.5-1; throttle 0.05-1 and arbitrary angles.
Eigen::Matrix<double, 7, 1> random_state(std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  const double r = 1.3 + 0.3 * U(rng);
  const double th = kPi * U(rng), inc = 0.3 * U(rng);
  Eigen::Vector3d rh(std::cos(th) * std::cos(inc), std::sin(th) * std::cos(inc), std::sin(inc));
  Eigen::Vector3d t = Eigen::Vector3d::UnitZ().cross(rh).normalized();
  const double vc = std::sqrt(1.0 / r) * (1.0 + 0.1 * U(rng));
  Eigen::Vector3d v = vc * (t + 0.1 * Eigen::Vector3d(U(rng), U(rng), U(rng)));
  Eigen::Matrix<double, 7, 1> x;
  x << r * rh, v, 0.75 + 0.25 * U(rng);
  return x;
}
Eigen::Vector3d random_controls(std::mt19937& rng) {
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  return {0.525 + 0.475 * U(rng), kPi * U(rng), 1.2 * U(rng)};
}

using spiral_test::flow_of;
using spiral_test::rhs_of;

// Central first and second differences of a vector function g(z):
// jac(i, a) = dg^i/dz^a, hess[i](a, b) = d2g^i/dz^a dz^b.
template <int n, int m, class G>
void central_differences(const G& g, const Eigen::Matrix<double, m, 1>& z, double h1, double h2,
                         Eigen::Matrix<double, n, m>& jac,
                         std::array<Eigen::Matrix<double, m, m>, n>& hess) {
  using V = Eigen::Matrix<double, m, 1>;
  const auto g0 = g(z);
  for (int a = 0; a < m; ++a) {
    const V e = V::Unit(a) * h1;
    jac.col(a) = (g(z + e) - g(z - e)) / (2.0 * h1);
  }
  for (int a = 0; a < m; ++a) {
    const V ea = V::Unit(a) * h2;
    const auto d2 = ((g(z + ea) - 2.0 * g0 + g(z - ea)) / (h2 * h2)).eval();
    for (int i = 0; i < n; ++i) hess[i](a, a) = d2[i];
    for (int b = a + 1; b < m; ++b) {
      const V eb = V::Unit(b) * h2;
      const auto dab =
          ((g(z + ea + eb) - g(z + ea - eb) - g(z - ea + eb) + g(z - ea - eb)) / (4.0 * h2 * h2)).eval();
      for (int i = 0; i < n; ++i) hess[i](a, b) = hess[i](b, a) = dab[i];
    }
  }
}

// max |a - b| / max(1, |b|), elementwise: absolute near zero, relative above 1.
template <class A, class B>
double scaled_error(const A& a, const B& b) {
  return ((a - b).array().abs() / b.array().abs().max(1.0)).maxCoeff();
}
template <class T>
double scaled_error_tensor(const T& a, const T& b) {
  double e = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) e = std::max(e, scaled_error(a[i], b[i]));
  return e;
}

// Kepler's equation for an elliptic two-body orbit (f and g functions):
// the exact state after dt from (r0, v0).
Eigen::Matrix<double, 6, 1> kepler(const Eigen::Vector3d& r0, const Eigen::Vector3d& v0, double mu,
                                   double dt) {
  const double r0n = r0.norm();
  const double a = 1.0 / (2.0 / r0n - v0.squaredNorm() / mu);
  REQUIRE(a > 0.0);
  const double n = std::sqrt(mu / (a * a * a));
  const double ecosE0 = 1.0 - r0n / a, esinE0 = r0.dot(v0) / std::sqrt(mu * a);
  const double e = std::hypot(ecosE0, esinE0);
  const double E0 = std::atan2(esinE0, ecosE0);
  const double M = std::remainder(E0 - esinE0 + n * dt, 2.0 * kPi);
  double E = M + e * std::sin(M);
  for (int it = 0; it < 50; ++it) {
    const double dE = (E - e * std::sin(E) - M) / (1.0 - e * std::cos(E));
    E -= dE;
    if (std::fabs(dE) < 1e-16) break;
  }
  // Unwrap E - E0 to the revolution count implied by dt.
  const double revs = std::floor((E0 - esinE0 + n * dt + kPi) / (2.0 * kPi));
  const double dE = E + 2.0 * kPi * revs - E0;
  const double f = 1.0 - a / r0n * (1.0 - std::cos(dE));
  const double g = dt - (dE - std::sin(dE)) / n;
  const Eigen::Vector3d r = f * r0 + g * v0;
  const double rn = r.norm();
  const double fd = -std::sqrt(mu * a) / (rn * r0n) * std::sin(dE);
  const double gd = 1.0 - a / rn * (1.0 - std::cos(dE));
  Eigen::Matrix<double, 6, 1> out;
  out << r, fd * r0 + gd * v0;
  return out;
}

// An elliptic orbit (a = 1.2, e = 0.3, i = 0.2 rad) at periapsis, unit mass.
Eigen::Matrix<double, 7, 1> elliptic_state(double a, double e) {
  const double rp = a * (1.0 - e), vp = std::sqrt((1.0 + e) / rp);
  Eigen::Matrix<double, 7, 1> x;
  x << rp, 0.0, 0.0, 0.0, vp * std::cos(0.2), vp * std::sin(0.2), 1.0;
  return x;
}

}  // namespace

TEST_CASE("Units: canonical heliocentric units and SI conversions", "[units]") {
  const Units u = Units::heliocentric(kMuSun, 1000.0);
  CHECK(u.du_km == kAU_km);
  // 2 pi TU is the Gaussian year of a massless body about the Sun,
  // 365.2568983 days; 1e-6 days allows the last digits of mu and AU.
  CHECK(std::fabs(2.0 * kPi * u.time_days(1.0) - 365.2568983) < 1e-6 * 365.0);
  // VU = sqrt(mu/AU) = 29.7847 km/s (Earth's mean orbital speed); 1e-4 km/s.
  CHECK(std::fabs(u.vu_km_s() - 29.78469) < 1e-4);
  CHECK(std::fabs(u.mu_nd(kMuSun) - 1.0) < 1e-15);
  // 0.5 N on 1000 kg is 5e-4 m/s^2 against mu/AU^2 = 5.9301e-3 m/s^2: 0.084316.
  // A missing km -> m conversion would be off by 1000.
  CHECK(std::fabs(u.thrust_nd(0.5) - 0.084316) < 2e-6);
  CHECK(std::fabs(u.thrust_newtons(u.thrust_nd(0.5)) - 0.5) < 1e-15);
  // Isp 2000 s: 19.6133 km/s exhaust velocity over 29.7847 km/s.
  CHECK(std::fabs(u.exhaust_velocity_nd(2000.0) - 19.6133 / 29.78469) < 1e-6);
  CHECK(std::fabs(u.days_nd(348.79) - 348.79 * 86400.0 / u.tu_s) < 1e-15);
  // Generic factory: Earth-centred units, DU = 6378.136 km.
  const Units ge = Units::from(6378.136, 398600.44, 1000.0);
  CHECK(std::fabs(ge.tu_s - std::sqrt(std::pow(6378.136, 3) / 398600.44)) < 1e-9);
  CHECK_THROWS_AS(Units::from(-1.0, 1.0, 1.0), std::invalid_argument);
}

TEST_CASE("HeliocentricThrust: A and H against finite differences of rhs", "[dynamics]") {
  const HT model = earth_mars_model();
  std::mt19937 rng(20180401);
  for (int trial = 0; trial < 20; ++trial) {
    Z<HT> z;
    z << random_state(rng), random_controls(rng);
    typename ModelTypes<HT>::State f;
    typename ModelTypes<HT>::Jacobian A, Afd;
    typename ModelTypes<HT>::Tensor H, Hfd;
    evaluate_derivatives(model, typename ModelTypes<HT>::State(z.head<7>()),
                         typename ModelTypes<HT>::Inputs(z.tail<3>()), 0.0, f, A, H);
    central_differences<7, 10>([&](const Z<HT>& q) { return rhs_of(model, q, 0.0); }, z, 1e-6,
                               1e-4, Afd, Hfd);
    INFO("trial " << trial);
    CHECK(scaled_error(f, rhs_of(model, z, 0.0)) < 1e-15);
    // |f| ~ 1, derivatives up to ~10 (1/r^4): h = 1e-6 gives ~1e-10.
    CHECK(scaled_error(A, Afd) < 1e-8);
    // h = 1e-4: truncation ~1e-8 x |f''''| ~ 1e-7, rounding ~1e-16/1e-8 = 1e-8.
    CHECK(scaled_error_tensor(H, Hfd) < 2e-6);
    // Structure the hot loop relies on: r' = v and m' = -uT/c have zero Hessians.
    CHECK(H[0].isZero(0.0));
    CHECK(H[6].isZero(0.0));
  }
}

// A CRTBP point z = [x, u] 19,000-150,000 km from the Moon, synodic speeds up to ~0.5,
// with controls of either set: [throttle, alpha, beta] or components of norm < 1.
template <class M>
Z<M> crtbp_point(const M& model, std::mt19937& rng, bool spherical) {
  std::uniform_real_distribution<double> U(-1.0, 1.0), R(0.05, 0.4), Mass(0.9, 1.0), T(0.05, 1.0);
  Eigen::Vector3d d(U(rng), U(rng), 0.5 * U(rng));
  d = R(rng) * d.normalized();
  // The RSW frame's derivatives grow as 1/|r2 x v|: velocities within 17 deg of the
  // radius (rectilinear motion, which no transfer approaches) are drawn again.
  Eigen::Vector3d v;
  do v = Eigen::Vector3d(0.5 * U(rng), 0.5 * U(rng), 0.2 * U(rng));
  while (d.cross(v).norm() < 0.3 * d.norm() * v.norm());
  Eigen::Vector3d u = spherical ? Eigen::Vector3d(T(rng), 3.0 * U(rng), 1.5 * U(rng))
                                : Eigen::Vector3d(U(rng), U(rng), U(rng)) * (0.55 * T(rng));
  Z<M> z;
  z << 1.0 - model.mu + d.x(), d.y(), d.z(), v, Mass(rng), u;
  return z;
}

template <class M>
void check_crtbp_rhs(const M& model, bool spherical, std::uint32_t seed) {
  std::mt19937 rng(seed);
  for (int trial = 0; trial < 20; ++trial) {
    const Z<M> z = crtbp_point(model, rng, spherical);
    typename ModelTypes<M>::State f;
    typename ModelTypes<M>::Jacobian A, Afd, Ah;
    typename ModelTypes<M>::Tensor H, Hfd, Hh;
    evaluate_derivatives(model, typename ModelTypes<M>::State(z.template head<7>()),
                         typename ModelTypes<M>::Inputs(z.template tail<3>()), 0.0, f, A, H);
    // Second differences at h and h/2, Richardson-extrapolated to O(h^4): near the Moon
    // the fourth derivatives of 1/r2^3 are large (at r2 = 0.077 the plain difference with
    // h = 1e-4 missed one entry by 1.4e-3, converging as h^2 to the exact value).
    const auto g = [&](const Z<M>& q) { return rhs_of(model, q, 0.0); };
    central_differences<7, 10>(g, z, 1e-7, 1e-4, Afd, Hfd);
    central_differences<7, 10>(g, z, 1e-7, 5e-5, Ah, Hh);
    for (int i = 0; i < 7; ++i) Hfd[i] = (4.0 * Hh[i] - Hfd[i]) / 3.0;
    INFO("trial " << trial);
    CHECK(scaled_error(f, rhs_of(model, z, 0.0)) < 1e-15);
    // Near the Moon mu/r2^3 reaches 0.012/0.05^3 ~ 100, and each derivative adds a
    // factor 1/r2 ~ 20: A with h = 1e-7 (measured worst 6e-9 of |A| over these trials);
    // H as above (measured worst 1.2e-6).
    CHECK(scaled_error(A, Afd) < 1e-7);
    CHECK(scaled_error_tensor(H, Hfd) < 2e-5);
    CHECK(H[0].isZero(0.0));
  }
}

TEST_CASE("CRTBP models: A and H against finite differences of rhs", "[dynamics][crtbp]") {
  // Table 2.1's Earth-Moon system; 2000 kg, 1.5 N, Isp 1950 s (Table 7.5).
  const Units u = EarthMoonTable21::units(2000.0);
  SECTION("RSW spherical controls about the Moon") {
    const auto m = CrtbpThrust::from_si(u, EarthMoonTable21::mu, 1.5, 1950.0);
    check_crtbp_rhs(m, true, 20180702);
  }
  SECTION("Cartesian controls with the mass leak eps_T = 1e-8 (Table 7.4's first)") {
    const auto m = CrtbpCartesianThrust::from_si(u, EarthMoonTable21::mu, 1.5, 1950.0, 1e-8);
    check_crtbp_rhs(m, false, 20180703);
  }
}

TEST_CASE("CRTBP models: the RK8 stage map's STM and STT against finite differences", "[rk8][stm][crtbp]") {
  const Units u = EarthMoonTable21::units(2000.0);
  const double dt = u.days_nd(17.5 / 80.0);  // a stage of the DRO transfer (Table 7.1)
  const auto check = [&](const auto& model, bool spherical) {
    using M = std::decay_t<decltype(model)>;
    std::mt19937 rng(7);
    for (int trial = 0; trial < 6; ++trial) {
      const Z<M> z = crtbp_point(model, rng, spherical);
      StageDerivatives<M> d;
      rk8_propagate_stt(model, typename ModelTypes<M>::State(z.template head<7>()),
                        typename ModelTypes<M>::Inputs(z.template tail<3>()), 0.0, dt, 2, d);
      typename ModelTypes<M>::Jacobian P, Ph;
      typename ModelTypes<M>::Tensor Tfd, Th;
      const auto g = [&](const Z<M>& q) { return flow_of(model, q, 0.0, dt, 2); };
      central_differences<7, 10>(g, z, 1e-7, 1e-4, P, Tfd);
      central_differences<7, 10>(g, z, 1e-7, 5e-5, Ph, Th);
      for (int i = 0; i < 7; ++i) Tfd[i] = (4.0 * Th[i] - Tfd[i]) / 3.0;
      INFO("trial " << trial);
      // The map's derivatives over a 0.05 TU stage stay within the rhs budgets.
      CHECK(scaled_error(d.stm, P) < 1e-7);
      CHECK(scaled_error_tensor(d.stt, Tfd) < 2e-5);
    }
  };
  check(CrtbpThrust::from_si(u, EarthMoonTable21::mu, 1.5, 1950.0), true);
  check(CrtbpCartesianThrust::from_si(u, EarthMoonTable21::mu, 1.5, 1950.0, 1e-8), false);
}

TEST_CASE("TimeScaledStage: A and H against finite differences of rhs", "[dynamics]") {
  const TS model{earth_mars_model(), 40};
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (int trial = 0; trial < 10; ++trial) {
    Z<TS> z;
    z << random_state(rng), random_controls(rng), 0.3 * U(rng), 6.0 + 0.5 * U(rng);
    const double s = 40.0 * (0.5 + 0.5 * U(rng));
    typename ModelTypes<TS>::State f;
    typename ModelTypes<TS>::Jacobian A, Afd;
    typename ModelTypes<TS>::Tensor H, Hfd;
    evaluate_derivatives(model, typename ModelTypes<TS>::State(z.head<7>()),
                         typename ModelTypes<TS>::Inputs(z.tail<5>()), s, f, A, H);
    central_differences<7, 12>([&](const Z<TS>& q) { return rhs_of(model, q, s); }, z, 1e-6, 1e-4,
                               Afd, Hfd);
    INFO("trial " << trial);
    // Same scales as above times Delta = (tf - t0)/N ~ 0.15.
    CHECK(scaled_error(A, Afd) < 1e-8);
    CHECK(scaled_error_tensor(H, Hfd) < 2e-6);
    // dx/ds = Delta f: against the inner model directly (rounding only).
    const double delta = (z[11] - z[10]) / 40.0;
    Z<HT> zi = z.head<10>();
    CHECK(scaled_error(f, (delta * rhs_of(model.inner, zi, 0.0)).eval()) < 1e-15);
  }
}

TEST_CASE("rk8_propagate_stt: STM and STT against finite differences of rk8_propagate",
          "[rk8][stm]") {
  const HT model = earth_mars_model();
  const Units u = Units::heliocentric(kMuSun, 1000.0);
  const double dt = u.days_nd(348.79 / 40.0);  // an Earth-Mars stage, 0.15 TU
  std::mt19937 rng(42);
  for (int steps : {1, 2}) {
    for (int trial = 0; trial < 6; ++trial) {
      Z<HT> z;
      z << random_state(rng), random_controls(rng);
      const typename ModelTypes<HT>::State x0 = z.head<7>();
      const typename ModelTypes<HT>::Inputs p = z.tail<3>();
      StageDerivatives<HT> d;
      rk8_propagate_stt(model, x0, p, 0.3, 0.3 + dt, steps, d);
      typename ModelTypes<HT>::Jacobian Pfd;
      typename ModelTypes<HT>::Tensor Tfd;
      central_differences<7, 10>([&](const Z<HT>& q) { return flow_of(model, q, 0.3, 0.3 + dt, steps); },
                                 z, 1e-6, 1e-4, Pfd, Tfd);
      INFO("steps " << steps << " trial " << trial);
      // Over 0.15 TU the map's derivatives stay O(1): same budgets as for rhs.
      CHECK(scaled_error(d.stm, Pfd) < 1e-8);
      CHECK(scaled_error_tensor(d.stt, Tfd) < 2e-6);
      // x1 is the forward pass' value: the same arithmetic, so bitwise in
      // practice; 4 ulp allowed in case a compiler contracts differently.
      const auto x1 = flow_of(model, z, 0.3, 0.3 + dt, steps);
      CHECK(((d.x1 - x1).array().abs() <= 4.0 * 2.2e-16 * x1.array().abs()).all());
      // The STT is symmetric by construction.
      for (int i = 0; i < 7; ++i) CHECK(d.stt[i] == d.stt[i].transpose());
    }
  }
}

TEST_CASE("rk8_propagate_stt differentiates the discrete map, not the flow", "[rk8][stm]") {
  // One 1.5 TU step (a quarter orbit): RK8 is then ~1e-4 off the true flow,
  // and the STM must follow the discrete map.
  const HT model = earth_mars_model();
  Z<HT> z;
  z << 1.0, 0.05, 0.01, -0.05, 1.0, 0.02, 0.9, 0.7, 0.3, 0.1;
  const typename ModelTypes<HT>::State x0 = z.head<7>();
  const typename ModelTypes<HT>::Inputs p = z.tail<3>();
  StageDerivatives<HT> d;
  rk8_propagate_stt(model, x0, p, 0.0, 1.5, 1, d);
  typename ModelTypes<HT>::Jacobian Pmap, Pflow;
  typename ModelTypes<HT>::Tensor Tmap, Tflow;
  central_differences<7, 10>([&](const Z<HT>& q) { return flow_of(model, q, 0.0, 1.5, 1); }, z,
                             1e-6, 1e-4, Pmap, Tmap);
  central_differences<7, 10>([&](const Z<HT>& q) { return flow_of(model, q, 0.0, 1.5, 64); }, z,
                             1e-6, 1e-4, Pflow, Tflow);
  // Derivatives grow to ~5 over a quarter orbit: FD budgets times 5.
  CHECK(scaled_error(d.stm, Pmap) < 5e-8);
  CHECK(scaled_error_tensor(d.stt, Tmap) < 1e-5);
  // ... while the converged flow differs by far more than those budgets,
  // so the two checks above could tell a flow STM from the map's.
  CHECK(scaled_error(d.stm, Pflow) > 1e-6);
  CHECK(scaled_error_tensor(d.stt, Tflow) > 1e-4);
}

TEST_CASE("rk8_propagate_stt agrees with the explicit variational form and with Dual2",
          "[rk8][stm]") {
  const HT model = earth_mars_model();
  const DualOnly<HT> dual{model};
  std::mt19937 rng(3);
  for (int trial = 0; trial < 4; ++trial) {
    const typename ModelTypes<HT>::State x0 = random_state(rng);
    const typename ModelTypes<HT>::Inputs p = random_controls(rng);
    StageDerivatives<HT> a, b;
    StageDerivatives<DualOnly<HT>> c, e;
    rk8_propagate_stt(model, x0, p, 0.0, 0.3, 2, a);             // jets, SymJet2
    rk8_propagate_stt_variational(model, x0, p, 0.0, 0.3, 2, b); // A, H, contraction
    rk8_propagate_stt(dual, x0, p, 0.0, 0.3, 2, c);              // jets, Dual2
    rk8_propagate_stt_variational(dual, x0, p, 0.0, 0.3, 2, e);  // A, H from Dual2
    // Same derivatives by different association orders: rounding only,
    // ~1e-15 relative per operation over a few hundred operations.
    // The states share the forward pass' double arithmetic (bitwise equal
    // in practice; 4 ulp in case of different FMA contraction).
    CHECK(((a.x1 - b.x1).array().abs() <= 8.8e-16 * a.x1.array().abs()).all());
    CHECK(((a.x1 - c.x1).array().abs() <= 8.8e-16 * a.x1.array().abs()).all());
    CHECK(scaled_error(a.stm, b.stm) < 1e-13);
    CHECK(scaled_error(a.stm, c.stm) < 1e-13);
    CHECK(scaled_error(a.stm, e.stm) < 1e-13);
    for (int i = 0; i < 7; ++i) {
      CHECK(scaled_error(a.stt[i], b.stt[i]) < 1e-12);
      CHECK(scaled_error(a.stt[i], c.stt[i]) < 1e-12);
      CHECK(scaled_error(a.stt[i], e.stt[i]) < 1e-12);
    }
  }
}

TEST_CASE("TimeScaledStage: STM/STT, time sensitivities and equivalence with the inner model",
          "[rk8][stm][time]") {
  const HT inner = earth_mars_model();
  constexpr int N = 40;
  const TS model{inner, N};
  std::mt19937 rng(11);
  for (int trial = 0; trial < 4; ++trial) {
    const int k = 5 * trial + 3;  // stage index, s in [k, k+1]
    Z<TS> z;
    z << random_state(rng), random_controls(rng), 0.02 * trial, 6.0 + 0.1 * trial;
    const typename ModelTypes<TS>::State x0 = z.head<7>();
    const typename ModelTypes<TS>::Inputs p = z.tail<5>();
    StageDerivatives<TS> d;
    rk8_propagate_stt(model, x0, p, k, k + 1, 1, d);
    typename ModelTypes<TS>::Jacobian Pfd;
    typename ModelTypes<TS>::Tensor Tfd;
    central_differences<7, 12>([&](const Z<TS>& q) { return flow_of(model, q, k, k + 1, 1); }, z,
                               1e-6, 1e-4, Pfd, Tfd);
    INFO("trial " << trial);
    CHECK(scaled_error(d.stm, Pfd) < 1e-8);
    CHECK(scaled_error_tensor(d.stt, Tfd) < 2e-6);

    // Autonomous stage: x_{k+1} depends on (t0, tf) through Delta = (tf - t0)/N
    // only, so the t0 and tf columns are exact negatives.
    CHECK((d.stm.col(10) + d.stm.col(11)).isZero(0.0));
    for (int i = 0; i < 7; ++i) CHECK((d.stt[i].col(10) + d.stt[i].col(11)).isZero(0.0));
    // Per stage (x_k held): dx_{k+1}/dtf = f(x_{k+1}) dDelta/dtf = f(x_{k+1})/N
    // for the exact flow; RK8's truncation over 0.15 TU (observed ~1e-13)
    // separates the two.
    const auto fx1 = rhs_of(inner, (Z<HT>() << d.x1, p.head<3>()).finished(), 0.0);
    CHECK(scaled_error(d.stm.col(11), (fx1 / N).eval()) < 1e-11);

    // The same stage in physical time with the inner model (t_k, t_{k+1} of
    // eq. 3.48): equal up to the rounding of the rescaling.
    const double t0 = z[10], tf = z[11];
    typename ModelTypes<HT>::State xi;
    rk8_propagate(inner, x0, typename ModelTypes<HT>::Inputs(p.head<3>()), model.time_at(k, t0, tf),
                  model.time_at(k + 1, t0, tf), 1, xi);
    CHECK(scaled_error(d.x1, xi) < 1e-14);
  }
}

TEST_CASE("TimeScaledStage: chained t0/tf sensitivities take the forms of eq. 3.49", "[rk8][time]") {
  // From a fixed x0, chain the stage STMs/STTs over the (t0, tf) columns:
  //   T_{k+1} = Phi_x T_k + Phi_w,
  //   S_{k+1}^i = T_k^T Phi_xx^i T_k + T_k^T Phi_xw^i + Phi_wx^i T_k + Phi_ww^i + Phi_x^i S_k.
  // With constant controls the totals must be dx_{k+1}/dtf = x'_{k+1} (k+1)/N,
  // dx_{k+1}/dt0 = -x'_{k+1} (k+1)/N and d2x_{k+1}/dtf2 = d2/dt0^2 =
  // -d2/dt0 dtf = x''_{k+1} ((k+1)/N)^2, x'' = A_x x' (eq. 3.49a-b, d-e, g
  // for this mesh with the departure state held fixed).
  const HT inner = earth_mars_model();
  constexpr int N = 40;
  const TS model{inner, N};
  typename ModelTypes<TS>::State x = elliptic_state(1.0, 0.05);
  typename ModelTypes<TS>::Inputs p;
  p << 0.8, 0.3, -0.1, 0.0, 6.0;
  const typename ModelTypes<HT>::Inputs pin = p.head<3>();
  Eigen::Matrix<double, 7, 2> T = Eigen::Matrix<double, 7, 2>::Zero();
  std::array<Eigen::Matrix2d, 7> S;
  for (auto& m : S) m.setZero();
  for (int k = 0; k < 12; ++k) {
    StageDerivatives<TS> d;
    rk8_propagate_stt(model, x, p, k, k + 1, 1, d);
    const Eigen::Matrix<double, 7, 7> Px = d.stm.leftCols<7>();
    const Eigen::Matrix<double, 7, 2> Pw = d.stm.rightCols<2>();
    std::array<Eigen::Matrix2d, 7> Sn;
    for (int i = 0; i < 7; ++i) {
      const Eigen::Matrix<double, 7, 7> Hxx = d.stt[i].topLeftCorner<7, 7>();
      const Eigen::Matrix<double, 7, 2> Hxw = d.stt[i].topRightCorner<7, 2>();
      const Eigen::Matrix2d Hww = d.stt[i].bottomRightCorner<2, 2>();
      Sn[i] = T.transpose() * Hxx * T + T.transpose() * Hxw + Hxw.transpose() * T + Hww;
      for (int g = 0; g < 7; ++g) Sn[i] += Px(i, g) * S[g];
    }
    T = (Px * T + Pw).eval();
    S = Sn;
    x = d.x1;

    typename ModelTypes<HT>::State f;
    typename ModelTypes<HT>::Jacobian A;
    typename ModelTypes<HT>::Tensor H;
    evaluate_derivatives(inner, x, pin, 0.0, f, A, H);
    const Eigen::Matrix<double, 7, 1> fdot = A.leftCols<7>() * f;
    const double c = (k + 1.0) / N;
    Eigen::Matrix<double, 7, 1> s00, s01, s11;
    for (int i = 0; i < 7; ++i) {
      s00[i] = S[i](0, 0);
      s01[i] = S[i](0, 1);
      s11[i] = S[i](1, 1);
    }
    INFO("stage " << k);
    // RK8 truncation per stage ~1e-13 (previous test), accumulated over 12
    // stages: observed up to 2.6e-12 (first order) and 4.7e-12 (second).
    CHECK(scaled_error(T.col(1), (c * f).eval()) < 2e-11);
    CHECK(scaled_error(T.col(0), (-c * f).eval()) < 2e-11);
    CHECK(scaled_error(s11, (c * c * fdot).eval()) < 1e-10);
    CHECK(scaled_error(s00, (c * c * fdot).eval()) < 1e-10);
    CHECK(scaled_error(s01, (-c * c * fdot).eval()) < 1e-10);
  }
}

TEST_CASE("RK8 is eighth order on a Kepler orbit", "[rk8]") {
  HT ballistic;  // mu = 1, no thrust
  ballistic.thrust = 0.0;
  const typename ModelTypes<HT>::Inputs p(0.0, 0.0, 0.0);
  // Global error at a fixed time against Kepler's equation, halving the step.
  // Expected ratio 2^8 = 256. Observed ratios lie between 2^8 and 2^9: the
  // pair's 8th-order error constants are small (Prince & Dormand tuned them),
  // so the h^9 term still competes at usable steps, and below ~1e-13 rounding
  // takes over. Accept (150, 600): order 7.2 to 9.2. A mistyped coefficient
  // typically drops the order to 1-4 (ratio 2-16).
  struct Case {
    double a, e, fraction;
    std::vector<int> steps;
  };
  for (const Case& c : {Case{1.2, 0.0, 1.0, {16, 32, 64}}, Case{1.2, 0.3, 0.61, {16, 32}}}) {
    const auto x0 = elliptic_state(c.a, c.e);
    const double t1 = c.fraction * 2.0 * kPi * std::sqrt(c.a * c.a * c.a);
    const auto exact = kepler(x0.head<3>(), x0.segment<3>(3), 1.0, t1);
    std::vector<double> err;
    for (int n : c.steps) {
      typename ModelTypes<HT>::State x1;
      rk8_propagate(ballistic, x0, p, 0.0, t1, n, x1);
      err.push_back((x1.head<6>() - exact).norm());
    }
    for (std::size_t i = 1; i < err.size(); ++i) {
      INFO("e " << c.e << ": " << c.steps[i - 1] << " steps error " << err[i - 1] << ", "
                << c.steps[i] << " steps error " << err[i]);
      CHECK(err[i - 1] / err[i] > 150.0);
      CHECK(err[i - 1] / err[i] < 600.0);
    }
  }
}

TEST_CASE("rk87_adaptive against the analytic Kepler solution", "[rk8][adaptive]") {
  HT ballistic;
  ballistic.thrust = 0.0;
  const typename ModelTypes<HT>::Inputs p(0.0, 0.0, 0.0);
  for (double e : {0.1, 0.6}) {
    const double a = 1.5;
    const auto x0 = elliptic_state(a, e);
    const double period = 2.0 * kPi * std::sqrt(a * a * a);
    const double t1 = 3.3 * period;
    typename ModelTypes<HT>::State x1;
    AdaptiveStats st;
    const AdaptiveStats ret = rk87_adaptive(ballistic, x0, p, 0.0, t1, 1e-12, 1e-12, x1, &st);
    const auto exact = kepler(x0.head<3>(), x0.segment<3>(3), 1.0, t1);
    INFO("e " << e << " accepted " << st.accepted << " rejected " << st.rejected);
    CHECK(ret.accepted == st.accepted);
    CHECK(st.accepted > 10);
    // Local error per step <= ~1e-12 (relative), a few hundred steps and
    // linear along-track growth over 3.3 orbits: a global error of a few
    // 1e-10 is the expected scale; 2e-9 allows the growth factor.
    CHECK((x1.head<3>() - exact.head<3>()).norm() < 2e-9);
    CHECK((x1.segment<3>(3) - exact.tail<3>()).norm() < 2e-9);
    CHECK(x1[6] == 1.0);
    // The controller follows the tolerance: at 1e-8 fewer steps and a larger
    // (yet bounded) error; 8th-order steps scale as tol^(1/8), about 3x.
    typename ModelTypes<HT>::State xl;
    AdaptiveStats sl;
    rk87_adaptive(ballistic, x0, p, 0.0, t1, 1e-8, 1e-8, xl, &sl);
    const double err_loose = (xl.head<6>() - exact).norm();
    INFO("rtol 1e-8: accepted " << sl.accepted << " error " << err_loose);
    CHECK(sl.accepted * 2 < st.accepted);
    CHECK(err_loose < 1e-5);
    CHECK(err_loose > (x1.head<6>() - exact).norm());
    // Backwards returns to the start.
    typename ModelTypes<HT>::State xb;
    rk87_adaptive(ballistic, x1, p, t1, 0.0, 1e-12, 1e-12, xb);
    CHECK((xb - x0).norm() < 4e-9);
  }
  // With thrust: against a converged fixed-step run (4000 steps over
  // 2 TU: error ~1e-15).
  const HT model = earth_mars_model();
  const typename ModelTypes<HT>::State x0 = elliptic_state(1.0, 0.05);
  const typename ModelTypes<HT>::Inputs pu(0.9, 0.4, -0.2);
  typename ModelTypes<HT>::State xa, xf;
  rk87_adaptive(model, x0, pu, 0.0, 2.0, 1e-12, 1e-12, xa);
  rk8_propagate(model, x0, pu, 0.0, 2.0, 4000, xf);
  CHECK((xa - xf).norm() < 1e-10);
}

namespace {
// x' = x^2, x(0) = 1: x = 1/(1 - t) blows up at t = 1.
struct BlowUp {
  static constexpr int nx = 1;
  static constexpr int np = 1;
  [[maybe_unused]] static constexpr bool autonomous = true;  // part of the model concept
  template <class T>
  void rhs(const std::array<T, 1>& x, const std::array<T, 1>&, double, std::array<T, 1>& f) const {
    f[0] = x[0] * x[0];
  }
};
}  // namespace

TEST_CASE("rk87_adaptive reports singularities and bad input", "[rk8][adaptive]") {
  const BlowUp m;
  Eigen::Matrix<double, 1, 1> x0(1.0), x1, p(0.0);
  // Before the singularity it is accurate: x(0.9) = 10.
  rk87_adaptive(m, x0, p, 0.0, 0.9, 1e-12, 1e-12, x1);
  CHECK(std::fabs(x1[0] - 10.0) < 1e-9);
  // Across it the step size collapses (or the state overflows): an exception.
  CHECK_THROWS_AS(rk87_adaptive(m, x0, p, 0.0, 2.0, 1e-10, 1e-10, x1), std::runtime_error);
  Eigen::Matrix<double, 1, 1> bad(std::nan(""));
  CHECK_THROWS_AS(rk87_adaptive(m, bad, p, 0.0, 1.0, 1e-10, 1e-10, x1), std::runtime_error);
}

TEST_CASE("Ballistic arcs conserve energy and angular momentum, and thrust burns mass linearly",
          "[rk8][dynamics]") {
  HT model = earth_mars_model();
  const double a = 1.3, e = 0.4;
  const auto x0 = elliptic_state(a, e);
  const double period = 2.0 * kPi * std::sqrt(a * a * a);
  auto energy = [](const typename ModelTypes<HT>::State& x) {
    return 0.5 * x.segment<3>(3).squaredNorm() - 1.0 / x.head<3>().norm();
  };
  auto momentum = [](const typename ModelTypes<HT>::State& x) {
    return Eigen::Vector3d(x.head<3>().cross(x.segment<3>(3)));
  };
  // Throttle 0: thrust and mass flow vanish whatever the angles.
  const typename ModelTypes<HT>::Inputs coast(0.0, 0.7, -0.3);
  typename ModelTypes<HT>::State x = x0;
  // 40 stages of 10 steps per orbit, 2 orbits: RK8's local error ~1e-16 per
  // step, so drifts stay at the rounding level (~1e-14 after 800 steps).
  for (int k = 0; k < 80; ++k)
    rk8_propagate(model, x, coast, k * period / 40, (k + 1) * period / 40, 10, x);
  CHECK(std::fabs(energy(x) - energy(x0)) < 1e-12 * std::fabs(energy(x0)));
  CHECK((momentum(x) - momentum(x0)).norm() < 1e-12 * momentum(x0).norm());
  CHECK(x[6] == x0[6]);
  CHECK((x.head<6>() - x0.head<6>()).norm() < 1e-10);  // back at periapsis after 2 periods
  // Thrusting: m' = -u T/c is constant, which RK8 integrates exactly.
  const typename ModelTypes<HT>::Inputs burn(0.7, 0.1, 0.05);
  typename ModelTypes<HT>::State xb;
  rk8_propagate(model, x0, burn, 0.0, 2.0, 7, xb);
  const double m_expected = x0[6] - 0.7 * model.thrust / model.exhaust_velocity * 2.0;
  CHECK(std::fabs(xb[6] - m_expected) < 1e-15);
  // ... and changes the energy (the thrust model is not silently off).
  CHECK(std::fabs(energy(xb) - energy(x0)) > 1e-3);
}
