// The circular restricted three-body problem in the synodic frame (thesis sec. 2.3,
// eq. 2.31-2.33) with low-thrust propulsion and mass flow, nondimensional: the primaries
// of mass 1 - mu and mu at x = -mu and x = 1 - mu, unit distance between them and unit
// angular rate of the frame about z. With r1 = |r - (-mu, 0, 0)|, r2 = |r - (1 - mu, 0, 0)|:
//   x'' - 2 y' =  x - (1 - mu)(x + mu)/r1^3 - mu (x - 1 + mu)/r2^3 + a_x
//   y'' + 2 x' =  y - (1 - mu) y/r1^3      - mu y/r2^3            + a_y
//   z''        =    - (1 - mu) z/r1^3      - mu z/r2^3            + a_z
//   m'         = -T_max u / c                                      (eq. 2.6)
// Two control sets, a model each: CrtbpThrust, a = (T_max u / m) d with d the RSW
// direction of thesis eq. 2.10-2.11 about the second primary (the Moon): R along r2, W
// along r2 x v with v the synodic velocity, S = W x R; and CrtbpCartesianThrust, a =
// (T_max / m) [u_x, u_y, u_z] with the mass flow of the mass-leak norm u = sqrt(u_x^2 +
// u_y^2 + u_z^2 + eps_T) (eq. 2.4, 2.9). The Jacobi constant C = x^2 + y^2 + 2(1 - mu)/r1 + 2 mu/r2
// - |v|^2 (eq. 2.38) is constant on ballistic arcs. Models follow the concept in rk8.hpp.
#pragma once

#include <spiral/astro/units.hpp>
#include <spiral/dynamics/rsw_thrust.hpp>

#include <array>
#include <cmath>
#include <type_traits>

namespace spiral::problems {

// Table 2.1, the Earth-Moon system as the thesis prints it. mu is not the usual
// 0.0121505856 (DE405 masses): with it the periodic orbits of Tables 7.1, 7.3 and 7.5 do
// not close (tests/crtbp_test.cpp); with this one they do, to the six digits of their
// initial conditions, with the tabled periods and Jacobi constants.
struct EarthMoonTable21 {
  static constexpr double mu = 0.012004715741012;
  static constexpr double length_km = 384747.962856037;  // R
  static constexpr double time_s = 375727.551633535;     // 1 / omega
  // DU = R, TU = 1/omega, MU = the spacecraft's initial mass.
  static Units units(double mass_kg) {
    Units u;
    u.du_km = length_km;
    u.tu_s = time_s;
    u.mu_kg = mass_kg;
    return u;
  }
};

// Gravity of both primaries with the Coriolis and centrifugal terms (eq. 2.31-2.33
// without thrust), over the scalar type of the models below.
template <class T>
inline void crtbp_ballistic(const std::array<T, 7>& x, double mu, std::array<T, 3>& a) {
  using std::pow;
  using std::sqrt;
  const T x1 = x[0] + mu, x2 = x[0] - (1.0 - mu);
  const T yz = x[1] * x[1] + x[2] * x[2];
  T g1, g2;
  if constexpr (std::is_same_v<T, double>) {
    const T d1 = x1 * x1 + yz, d2 = x2 * x2 + yz;
    g1 = (1.0 - mu) / (d1 * sqrt(d1));
    g2 = mu / (d2 * sqrt(d2));
  } else {  // one chain-rule step each for jets
    g1 = (1.0 - mu) * pow(T(x1 * x1 + yz), -1.5);
    g2 = mu * pow(T(x2 * x2 + yz), -1.5);
  }
  a[0] = 2.0 * x[4] + x[0] - g1 * x1 - g2 * x2;
  a[1] = -2.0 * x[3] + x[1] - (g1 + g2) * x[1];
  a[2] = -(g1 + g2) * x[2];
}

// Eq. 2.38.
template <class V>
[[nodiscard]] inline double crtbp_jacobi(const V& x, double mu) {
  const double x1 = x[0] + mu, x2 = x[0] - (1.0 - mu), yz = x[1] * x[1] + x[2] * x[2];
  return x[0] * x[0] + x[1] * x[1] + 2.0 * (1.0 - mu) / std::sqrt(x1 * x1 + yz) + 2.0 * mu / std::sqrt(x2 * x2 + yz) -
         (x[3] * x[3] + x[4] * x[4] + x[5] * x[5]);
}

// What the models with throttle and angles p = [u, alpha, beta] share: x = [r (3), v (3),
// m] in the synodic frame, tau = t, the constants, and the Jacobi constant.
template <class Derived>
struct CrtbpThrottleModel {
  static constexpr int nx = 7;
  static constexpr int np = 3;
  static constexpr bool autonomous = true;
  static constexpr bool generic_scalar = true;

  double mu = EarthMoonTable21::mu;
  double thrust = 0.0;            // T_max
  double exhaust_velocity = 1.0;  // I_sp g0

  static Derived from_si(const Units& u, double mu_ratio, double thrust_n, double isp_s) {
    Derived m;
    m.mu = mu_ratio;
    m.thrust = u.thrust_nd(thrust_n);
    m.exhaust_velocity = u.exhaust_velocity_nd(isp_s);
    return m;
  }

  template <class V>
  [[nodiscard]] double jacobi(const V& x) const {
    return crtbp_jacobi(x, mu);
  }
};

// The angles in the RSW frame about the Moon (eq. 2.10-2.11).
struct CrtbpThrust : CrtbpThrottleModel<CrtbpThrust> {
  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& p, double /*tau*/, std::array<T, nx>& dx) const {
    using std::pow;
    using std::sqrt;
    std::array<T, 3> g;
    crtbp_ballistic(x, mu, g);
    // RSW about the Moon (eq. 2.10): a = c_r r2 + c_s (h x r2) + c_w h, h = r2 x v.
    const T x2 = x[0] - (1.0 - mu);
    std::array<T, 3> h, s;
    angular_momentum(x2, x[1], x[2], x[3], x[4], x[5], h);
    const T h2 = h[0] * h[0] + h[1] * h[1] + h[2] * h[2];
    const T d2 = x2 * x2 + x[1] * x[1] + x[2] * x[2];
    T ir, ih;
    if constexpr (std::is_same_v<T, double>) {
      ir = 1.0 / sqrt(d2);
      ih = 1.0 / sqrt(h2);
    } else {
      ir = pow(d2, -0.5);
      ih = pow(h2, -0.5);
    }
    const RswCartesianCoefficients<T> c = rsw_thrust_cartesian(T((thrust * p[0]) / x[6]), p[1], p[2], ir, ih);
    along_track(h, x2, x[1], x[2], s);
    dx[0] = x[3];
    dx[1] = x[4];
    dx[2] = x[5];
    dx[3] = g[0] + c.r * x2 + c.s * s[0] + c.w * h[0];
    dx[4] = g[1] + c.r * x[1] + c.s * s[1] + c.w * h[1];
    dx[5] = g[2] + c.r * x[2] + c.s * s[2] + c.w * h[2];
    dx[6] = (-thrust / exhaust_velocity) * p[0];  // eq. 2.6
  }
};

// x and p as CrtbpThrust's, the angles measured in the synodic frame instead of RSW
// about the Moon: d = cos(beta) [cos(alpha) x^ + sin(alpha) y^] + sin(beta) z^ (eq. 2.10
// with R = y^, S = x^, W = z^, so that orient_coasting_steering's directions hold).
// Why: the RSW frame of eq. 2.10 is undefined where h = r2 x v vanishes, and a planar
// transfer whose angular momentum about the Moon changes sign (DADDy's Lyapunov L1 to
// L2, configs/crtbp_daddy_lyapunov.toml) crosses h = 0: W flips from +z to -z, S with
// it, and a stage across the crossing has a thrust direction that jumps mid-stage. This
// frame has no singularity in the state (only the usual one of the angles at beta =
// +-pi/2, in the controls).
struct CrtbpSynodicThrust : CrtbpThrottleModel<CrtbpSynodicThrust> {
  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& p, double /*tau*/, std::array<T, nx>& dx) const {
    using std::cos;
    using std::sin;
    std::array<T, 3> g;
    crtbp_ballistic(x, mu, g);
    const T k = (thrust * p[0]) / x[6];
    const T kc = k * cos(p[2]);
    dx[0] = x[3];
    dx[1] = x[4];
    dx[2] = x[5];
    dx[3] = g[0] + kc * cos(p[1]);
    dx[4] = g[1] + kc * sin(p[1]);
    dx[5] = g[2] + k * sin(p[2]);
    dx[6] = (-thrust / exhaust_velocity) * p[0];  // eq. 2.6
  }
};

// x as above, p = [u_x, u_y, u_z] in the synodic frame (eq. 2.4); the mass flow of the
// mass-leak norm (eq. 2.9), whose eps_T > 0 keeps its derivatives finite on coasts.
struct CrtbpCartesianThrust {
  static constexpr int nx = 7;
  static constexpr int np = 3;
  static constexpr bool autonomous = true;
  static constexpr bool generic_scalar = true;

  double mu = EarthMoonTable21::mu;
  double thrust = 0.0;
  double exhaust_velocity = 1.0;
  double mass_leak = 1e-8;  // eps_T

  static CrtbpCartesianThrust from_si(const Units& u, double mu_ratio, double thrust_n, double isp_s, double eps_t) {
    CrtbpCartesianThrust m;
    m.mu = mu_ratio;
    m.thrust = u.thrust_nd(thrust_n);
    m.exhaust_velocity = u.exhaust_velocity_nd(isp_s);
    m.mass_leak = eps_t;
    return m;
  }

  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& p, double /*tau*/, std::array<T, nx>& dx) const {
    using std::sqrt;
    std::array<T, 3> g;
    crtbp_ballistic(x, mu, g);
    const T k = thrust / x[6];
    dx[0] = x[3];
    dx[1] = x[4];
    dx[2] = x[5];
    dx[3] = g[0] + k * p[0];
    dx[4] = g[1] + k * p[1];
    dx[5] = g[2] + k * p[2];
    dx[6] = (-thrust / exhaust_velocity) * sqrt(T(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + mass_leak));
  }

  template <class V>
  [[nodiscard]] double jacobi(const V& x) const {
    return crtbp_jacobi(x, mu);
  }
};

}  // namespace spiral::problems
