// Geocentric many-revolution dynamics for chapter 4 of the thesis: the
// Sundman transformation dt = eta dtau (eq. 4.1-4.3, 4.6) applied to
//  - CartesianSundman: x = [t, r, v, m]            (eq. 4.11-4.14, 4.19a)
//  - MeeSundman:       x = [t, p, f, g, h, k, L, m] (eq. 4.18-4.24, 2.14-2.22)
// and a time-domain Cartesian model (CartesianTime) for independent
// verification with rk87_adaptive. Perturbations: zonal harmonics J2 (eq.
// 4.14c), J3, J4, the Moon and the Sun as third bodies on two-body orbits (eq.
// 4.14d, Table 4.2, sec. 5.3.2; kepler_orbit.hpp). Thrust: constant-power model
// T_a = gamma_L T_max with throttle T in [0, 1] and RSW angles (eq. 2.11, 4.14b,
// 4.22, 5.14; rsw_thrust.hpp), gamma_L the smoothed eclipse model (eclipse.hpp, 1
// when it is off). The element
// conversions are in astro/elements.hpp, the GEO terminal constraints of eq.
// 4.16b / 4.26a in kinds/manyrev/geo_target.hpp.
//
// Everything is nondimensional; the caller picks the units (thesis_units_4_27
// builds the DU/TU/FU/MU of eq. 4.27). All models follow the concept of
// rk8.hpp and are generic_scalar: their rhs is a template evaluated with
// double, ad::Dual2 and jet::SymJet2. Besides arithmetic they use the jets'
// public static `chain(a, f, f', f'')` (both jet types have it): unary
// functions (powers, sin/cos, squares, the Moon's position as a function of
// time) are then one chain-rule step each with f, f', f'' computed in double
// without libm pow, and sin/cos of one argument share one sin and one cos.
// A scalar type without `chain` falls back to sqrt/pow/sin/cos by ADL.
//
// Cost model behind the formulations below: in the hot loop
// (rk8_propagate_stt with SymJet2<11>, 66 packed Hessian entries) a jet
// product costs ~4 x 66 + 2 x 11 = 290 multiply-adds, a chain step (pow,
// sin, cos, squares) ~2 x 66 + 11 = 143 and a linear operation 78, so the rhs
// are written to minimize jet products: common subexpressions once,
// squares as chain steps, coefficients folded before vectors are formed
// (gravity, J2-J4 and radial thrust share one coefficient of r), the
// Sundman factor folded into the MEE coefficients (eta b_L of eq. 2.19/4.23
// is 1, q/sqrt(1-e^2) or q^2/(1-e^2)^(3/2) in closed form), and the zonal
// terms projected on RSW without forming r in MEE. Measured (this machine,
// -O3, portable SSE2 build, one RK8 step per stage, STM + STT): Cartesian
// two-body ~40 us, MEE two-body ~36 us, MEE with J2 and the Moon ~78 us.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <concepts>
#include <numbers>
#include <stdexcept>
#include <type_traits>
#include <utility>

#include <spiral/astro/elements.hpp>
#include <spiral/astro/units.hpp>
#include <spiral/dynamics/dual2.hpp>
#include <spiral/dynamics/eclipse.hpp>
#include <spiral/dynamics/kepler_orbit.hpp>
#include <spiral/dynamics/rsw_thrust.hpp>
#include <spiral/dynamics/scalar.hpp>
// rk8.hpp (the integrators and jet::SymJet2) is deliberately not included:
// nothing here needs it, and including it before heliocentric.hpp makes
// TimeScaledStage's `using ad::value; value(x)` ambiguous for SymJet2
// (ad::value and jet::value overloads).

namespace spiral::problems::geo {

namespace detail {
using scalar::HasChain;
using scalar::is_double_v;
using scalar::pow_d;
using scalar::rpow;
using scalar::sincos;
using scalar::sq;
using scalar::time_function;
using scalar::val;
}  // namespace detail

// Table 4.1 constants (km, km^3/s^2).
inline constexpr double kMuEarth_km3_s2 = 398600.44;
inline constexpr double kMuMoon_km3_s2 = 4904.928372;
inline constexpr double kREarth_km = 6378.136;

// Eq. 4.27: DU = 42164 km, TU = 10 sqrt(DU^3/mu), FU = T_max, MU = FU TU^2/DU.
// Note that TU = 10 sqrt(DU^3/mu) makes mu = 100 DU^3/TU^2 (not 0.01): the
// time unit is ten times the canonical one, so mu_nd = mu TU^2/DU^3 = 100.
inline Units thesis_units_4_27(double thrust_newtons, double du_km = 42164.0,
                               double mu_km3_s2 = kMuEarth_km3_s2) {
  return Units::thrust_scaled(du_km, mu_km3_s2, thrust_newtons, 10.0);
}

// Sundman transformation dt = eta dtau (eq. 4.2a-c, 4.18a-c).
enum class Anomaly { true_anomaly, eccentric, mean };


// ---------------------------------------------------------------------------
// Perturbing accelerations in the Earth-equatorial frame (z = Earth's pole).
//
// Zonal harmonics from the potential (acceleration = +grad U)
//   U = -(mu/r) sum_n J_n (R/r)^n P_n(s),  s = z/r,
// P2 = (3s^2 - 1)/2, P3 = (5s^3 - 3s)/2, P4 = (35s^4 - 30s^2 + 3)/8. With
// U(r, s) and grad s = (e_z - s r_hat)/r the acceleration is
//   a = (U_r - s B) r_hat + B e_z,  B = U_s / r,
// which with u = s^2 and eps_n = mu J_n R^n / r^(n+2) gives
//   J2: U_r =  3/2 eps_2 (3u - 1),             B = -3 eps_2 s
//   J3: U_r =  2   eps_3 s (5u - 3),           B = -3/2 eps_3 (5u - 1)
//   J4: U_r =  5/8 eps_4 (35u^2 - 30u + 3),    B = -5/2 eps_4 s (7u - 3)
// so that for J2, (U_r - s B)/r = -3/2 mu J2 R^2/r^5 (1 - 5 z^2/r^2) and
// a_z = -3/2 mu J2 R^2 z/r^5 (3 - 5 z^2/r^2): eq. 4.14c. In Cartesian
// coordinates a = A r + B e_z with A = (U_r - sB)/r:
//   J2: A = -3/2 mu J2 R^2 (1 - 5u)/r^5,        B = -3 mu J2 R^2 z/r^5
//   J3: A = -5/2 mu J3 R^3 z (3 - 7u)/r^7,      B =  3/2 mu J3 R^3 (1 - 5u)/r^5
//   J4: A = 15/8 mu J4 R^4 (1 - 14u + 21u^2)/r^7, B = 5/2 mu J4 R^4 z (3 - 7u)/r^7
// (checked against finite differences of U in tests/geocentric_test.cpp).
//
// Third body (eq. 4.14d): a = -mu_b [(r - r_b)/|r - r_b|^3 + r_b/|r_b|^3], for the Moon
// and the Sun (sec. 5.3.2), each on its own Kepler orbit about the Earth. For the Sun
// the two terms nearly cancel (|r|/|r_b| ~ 3e-4 at GEO): the rounding of the difference
// is ~1e-16 |r_b|/|r| ~ 4e-13 of the solar tidal acceleration itself, negligible beside
// the model's own error (a Kepler Sun), so the direct form is used.
struct Perturbations {
  bool j2 = false, j3 = false, j4 = false, moon = false, sun = false;
  // J2 from Table 4.1; J3, J4: EGM96 unnormalized zonal coefficients,
  // approximate (J_n = -C_n0).
  double J2 = 1.0826265e-3, J3 = -2.5327e-6, J4 = -1.6196e-6;
  double r_earth = 0.0;  // Earth's equatorial radius R (nondimensional)
  double mu_moon = 0.0;  // the Moon's gravitational parameter (nondimensional)
  KeplerOrbit moon_orbit;
  double mu_sun = 0.0;   // the Sun's (nondimensional)
  KeplerOrbit sun_orbit;

  [[nodiscard]] bool zonal() const { return j2 || j3 || j4; }
  [[nodiscard]] bool third_body() const { return moon || sun; }
  [[nodiscard]] bool any() const { return zonal() || third_body(); }

  // Table 4.1 values in the units (du_km, tu_s); flags all off.
  static Perturbations table_4_1(double du_km, double tu_s, double t_moon_elements_nd) {
    Perturbations p;
    const double gm_unit = du_km * du_km * du_km / (tu_s * tu_s);
    p.r_earth = kREarth_km / du_km;
    p.mu_moon = kMuMoon_km3_s2 / gm_unit;
    p.moon_orbit = MoonOrbit::table_4_2(du_km, tu_s, kMuEarth_km3_s2, kMuMoon_km3_s2,
                                        t_moon_elements_nd);
    return p;
  }
};

// Zonal potential of J_n alone (for tests and energy checks): U_n as above.
inline double zonal_potential(int n, double Jn, double mu, double R, const Eigen::Vector3d& r) {
  const double rn = r.norm(), s = r.z() / rn;
  double Pn = 0.0;
  switch (n) {
    case 2: Pn = 0.5 * (3.0 * s * s - 1.0); break;
    case 3: Pn = 0.5 * (5.0 * s * s * s - 3.0 * s); break;
    case 4: Pn = (35.0 * s * s * s * s - 30.0 * s * s + 3.0) / 8.0; break;
    default: throw std::invalid_argument("zonal_potential: n must be 2, 3 or 4");
  }
  return -(mu / rn) * Jn * std::pow(R / rn, n) * Pn;
}

namespace detail {

// Cartesian zonal terms: adds A to cr and B to cz (a = A r + B e_z), given
// r2 = |r|^2, z, ir = 1/|r|.
template <class T>
inline void zonal_cartesian(const Perturbations& P, double mu, const T& r2, const T& z,
                            const T& ir, T& cr, T& cz) {
  const double R = P.r_earth;
  const double c2 = mu * P.J2 * R * R, c3 = mu * P.J3 * R * R * R, c4 = mu * P.J4 * R * R * R * R;
  const T u = sq(z * ir);
  if (P.j2 || P.j3) {
    const T ir5 = rpow(r2, -2.5);
    const T X = ir5 * (1.0 - 5.0 * u);  // J2's A and J3's B
    if (P.j2) {
      cr += (-1.5 * c2) * X;
      cz += (-3.0 * c2) * (ir5 * z);
    }
    if (P.j3) cz += (1.5 * c3) * X;
  }
  if (P.j3 || P.j4) {
    const T ir7 = rpow(r2, -3.5);
    const T Y = (ir7 * z) * (3.0 - 7.0 * u);  // J3's A and J4's B
    if (P.j3) cr += (-2.5 * c3) * Y;
    if (P.j4) {
      cz += (2.5 * c4) * Y;
      cr += (15.0 / 8.0 * c4) * (ir7 * (1.0 + u * (-14.0) + 21.0 * sq(u)));
    }
  }
}

// Spherical zonal terms (U_r, B) from r and s = z/r (MEE form).
template <class T>
inline void zonal_spherical(const Perturbations& P, double mu, const T& r, const T& s, T& Ur,
                            T& B) {
  const double R = P.r_earth;
  const double c2 = mu * P.J2 * R * R, c3 = mu * P.J3 * R * R * R, c4 = mu * P.J4 * R * R * R * R;
  const T u = sq(s);
  Ur = T(0.0);
  B = T(0.0);
  if (P.j2) {
    const T e2 = rpow(r, -4.0);
    Ur += (1.5 * c2) * (e2 * (3.0 * u - 1.0));
    B += (-3.0 * c2) * (e2 * s);
  }
  if (P.j3) {
    const T e3 = rpow(r, -5.0);
    Ur += (2.0 * c3) * ((e3 * s) * (5.0 * u - 3.0));
    B += (-1.5 * c3) * (e3 * (5.0 * u - 1.0));
  }
  if (P.j4) {
    const T e4 = rpow(r, -6.0);
    Ur += (0.625 * c4) * (e4 * (3.0 + u * (-30.0) + 35.0 * sq(u)));
    B += (-2.5 * c4) * ((e4 * s) * (7.0 * u - 3.0));
  }
}

// Third-body acceleration (eq. 4.14d) of a body of gravitational parameter mu_b on
// `orbit`, at spacecraft position r and time jet t.
template <class T>
inline void third_body_acceleration(const KeplerOrbit& orbit, double mu_b, const T& t, const T& rx,
                                    const T& ry, const T& rz, std::array<T, 3>& am) {
  const KeplerKinematics k = orbit.kinematics(val(t));
  const T dx = rx - time_function(t, k.r[0], k.v[0], k.a[0]);
  const T dy = ry - time_function(t, k.r[1], k.v[1], k.a[1]);
  const T dz = rz - time_function(t, k.r[2], k.v[2], k.a[2]);
  const T id3 = rpow(sq(dx) + sq(dy) + sq(dz), -1.5);
  const double mm = -mu_b;
  am[0] = mm * (dx * id3 + time_function(t, k.g[0], k.gd[0], k.gdd[0]));
  am[1] = mm * (dy * id3 + time_function(t, k.g[1], k.gd[1], k.gdd[1]));
  am[2] = mm * (dz * id3 + time_function(t, k.g[2], k.gd[2], k.gdd[2]));
}

// The Moon's and the Sun's accelerations, as switched on in P (at least one is).
template <class T>
inline void third_body_accelerations(const Perturbations& P, const T& t, const T& rx, const T& ry,
                                     const T& rz, std::array<T, 3>& am) {
  if (P.moon) {
    third_body_acceleration(P.moon_orbit, P.mu_moon, t, rx, ry, rz, am);
    if (P.sun) {
      std::array<T, 3> as;
      third_body_acceleration(P.sun_orbit, P.mu_sun, t, rx, ry, rz, as);
      for (int c = 0; c < 3; ++c) am[c] += as[c];
    }
  } else {
    third_body_acceleration(P.sun_orbit, P.mu_sun, t, rx, ry, rz, am);
  }
}

// Cartesian acceleration (eq. 4.14a-d) of [r, v, m] with inputs [T, alpha, beta]:
//   a = -mu r/r^3 + (T_a T/m) [u_r r_hat + u_s s_hat + u_w w_hat] + a_zonal + a_moon + a_sun
// with T_a = gamma_L T_max (eq. 5.14; gamma_L = 1 without the shadow model), gamma_L
// returned in `gamma` for the mass flow.
// with RSW as eq. 2.10 (r_hat = r/r, w_hat = h/|h|, s_hat = w_hat x r_hat =
// (h x r)/(|h| r)). Returns r2 and ih = 1/|h| for the Sundman factor; h is
// undefined for rectilinear motion, which these transfers never approach.
template <class T>
inline void cartesian_acceleration(double mu, double thrust, const Perturbations& P,
                                   const SmoothedShadow& shadow, const T& t, const T& rx,
                                   const T& ry, const T& rz, const T& vx, const T& vy,
                                   const T& vz, const T& m, const T& thr, const T& alpha,
                                   const T& beta, std::array<T, 3>& acc, T& r2, T& ih, T& gamma,
                                   bool need_ih) {
  r2 = sq(rx) + sq(ry) + sq(rz);
  const T ir = rpow(r2, -0.5);
  T cr = (-mu) * rpow(r2, -1.5);
  T cz(0.0);
  if (P.zonal()) zonal_cartesian(P, mu, r2, rz, ir, cr, cz);
  if (thrust != 0.0 || need_ih) {
    std::array<T, 3> h;
    angular_momentum(rx, ry, rz, vx, vy, vz, h);
    ih = rpow(sq(h[0]) + sq(h[1]) + sq(h[2]), -0.5);
    if (thrust != 0.0) {
      // T_a T / m, T_a = gamma_L T_max (eq. 4.14b, 5.14), in RSW (rsw_thrust.hpp).
      RswCartesianCoefficients<T> c;
      if (shadow.enabled) {
        gamma = shadow.sunlight(t, rx, ry, rz);
        c = rsw_thrust_cartesian(T(((thrust * thr) / m) * gamma), alpha, beta, ir, ih);
      } else {
        c = rsw_thrust_cartesian(T((thrust * thr) / m), alpha, beta, ir, ih);
      }
      cr += c.r;
      std::array<T, 3> s;
      along_track(h, rx, ry, rz, s);
      acc[0] = cr * rx + c.s * s[0] + c.w * h[0];
      acc[1] = cr * ry + c.s * s[1] + c.w * h[1];
      acc[2] = cr * rz + c.s * s[2] + c.w * h[2] + cz;
    } else {
      acc[0] = cr * rx;
      acc[1] = cr * ry;
      acc[2] = cr * rz + cz;
    }
  } else {
    acc[0] = cr * rx;
    acc[1] = cr * ry;
    acc[2] = cr * rz + cz;
  }
  if (P.third_body()) {
    std::array<T, 3> am;
    third_body_accelerations(P, t, rx, ry, rz, am);
    for (int c = 0; c < 3; ++c) acc[c] += am[c];
  }
}

}  // namespace detail

// ---------------------------------------------------------------------------
// Cartesian state with the Sundman transformation (eq. 4.11-4.14, 4.19a):
//   x = [t, rx, ry, rz, vx, vy, vz, m], p = [T, alpha, beta],
//   dx/dtau = eta(x) [1, v, a, -T_max T/c]   (eq. 4.13)
// with eta from eq. 4.2: true anomaly r^2/h, eccentric sqrt(a/mu) r, mean
// sqrt(a^3/mu), a from vis-viva 1/a = 2/r - v^2/mu (osculating). The rhs does
// not use tau: time is the state x[0] (the Moon's position depends on it).
struct CartesianSundman {
  static constexpr int nx = 8;
  static constexpr int np = 3;
  static constexpr bool autonomous = true;
  static constexpr bool generic_scalar = true;

  double mu = 1.0;
  double thrust = 0.0;            // T_max (constant power: T_a = gamma_L T_max, eq. 5.14)
  double exhaust_velocity = 1.0;  // c = I_sp g0
  Anomaly anomaly = Anomaly::true_anomaly;
  Perturbations perturbations;
  SmoothedShadow shadow;          // gamma_L (eclipse.hpp); off: gamma_L = 1

  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& p, double /*tau*/,
           std::array<T, nx>& dx) const {
    using detail::rpow;
    using detail::sq;
    std::array<T, 3> acc;
    T r2, ih, gamma(1.0);
    const bool true_an = anomaly == Anomaly::true_anomaly;
    detail::cartesian_acceleration(mu, thrust, perturbations, shadow, x[0], x[1], x[2], x[3],
                                   x[4], x[5], x[6], x[7], p[0], p[1], p[2], acc, r2, ih, gamma,
                                   true_an);
    T eta;
    if (true_an) {
      eta = r2 * ih;  // r^2/h (eq. 4.2c)
    } else {
      // w = 2 mu/r - v^2 = mu/a (vis-viva).
      const T w = (2.0 * mu) * rpow(r2, -0.5) - (sq(x[4]) + sq(x[5]) + sq(x[6]));
      if (anomaly == Anomaly::eccentric)
        eta = rpow(r2 / w, 0.5);  // r sqrt(a/mu) (eq. 4.2b)
      else
        eta = mu * rpow(w, -1.5);  // sqrt(a^3/mu) (eq. 4.2a)
    }
    dx[0] = eta;
    dx[1] = eta * x[4];
    dx[2] = eta * x[5];
    dx[3] = eta * x[6];
    dx[4] = eta * acc[0];
    dx[5] = eta * acc[1];
    dx[6] = eta * acc[2];
    if (shadow.enabled && thrust != 0.0)
      dx[7] = eta * (((-thrust / exhaust_velocity) * gamma) * p[0]);  // -T_a T / c
    else
      dx[7] = eta * ((-thrust / exhaust_velocity) * p[0]);
  }
};

// Time-domain Cartesian model (tau = t): x = [r, v, m], p = [T, alpha, beta].
// Not autonomous: tau is the time of the Moon's position.
struct CartesianTime {
  static constexpr int nx = 7;
  static constexpr int np = 3;
  static constexpr bool autonomous = false;
  static constexpr bool generic_scalar = true;

  double mu = 1.0;
  double thrust = 0.0;
  double exhaust_velocity = 1.0;
  Perturbations perturbations;
  SmoothedShadow shadow;

  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& p, double tau,
           std::array<T, nx>& dx) const {
    std::array<T, 3> acc;
    T r2, ih, gamma(1.0);
    const T t(tau);
    detail::cartesian_acceleration(mu, thrust, perturbations, shadow, t, x[0], x[1], x[2], x[3],
                                   x[4], x[5], x[6], p[0], p[1], p[2], acc, r2, ih, gamma, false);
    dx[0] = x[3];
    dx[1] = x[4];
    dx[2] = x[5];
    dx[3] = acc[0];
    dx[4] = acc[1];
    dx[5] = acc[2];
    dx[6] = ((-thrust / exhaust_velocity) * gamma) * p[0];
  }
};

// The time-domain model with the forces of a Sundman model (gravity, thrust, exhaust
// velocity, perturbations, shadow): what an independent re-integration in time flies.
inline CartesianTime time_domain(const CartesianSundman& m) {
  CartesianTime t;
  t.mu = m.mu;
  t.thrust = m.thrust;
  t.exhaust_velocity = m.exhaust_velocity;
  t.perturbations = m.perturbations;
  t.shadow = m.shadow;
  return t;
}

// ---------------------------------------------------------------------------
// Modified equinoctial elements with the Sundman transformation (eq. 4.18-4.24):
//   x = [t, p, f, g, h, k, L, m], inputs [T, alpha, beta],
//   dx/dtau = eta [1, A (Delta_thrust + Q^T delta_p) + b, -T_max T/c]  (eq. 4.20)
// with A and b of eq. 2.18-2.19 / 4.21, 4.23 and eta of eq. 4.18a-c:
//   true      eta = (p/q)^2 / sqrt(mu p)
//   eccentric eta = (p/q) sqrt(p/(1 - f^2 - g^2)) / sqrt(mu)
//   mean      eta = (p/(1 - f^2 - g^2))^(3/2) / sqrt(mu).
// Folding: with C = eta sqrt(p/mu) (true p^2/(mu q^2), eccentric
// p^2/(mu q sqrt(1-e^2)), mean p^2/(mu (1-e^2)^(3/2))) every row of eta A is
// C times a polynomial in (p, f, g, h, k, sin L, cos L, 1/q), and eta b_L =
// 1, q/sqrt(1-e^2), q^2/(1-e^2)^(3/2) respectively.
//
// Thrust enters directly in RSW (eq. 2.11, A.1): Delta = (T_max T/m) [sin a
// cos b, cos a cos b, sin b]. Perturbations delta_p are formed in the
// inertial frame from the position r of eq. 2.22a and projected by Q^T (eq.
// 2.20-2.21). The RSW basis is taken in closed form from the MEE: with the
// equinoctial frame (s^2 = 1 + h^2 + k^2)
//   f_hat = [1 - k^2 + h^2, 2hk, -2k]/s^2,  g_hat = [2hk, 1 + k^2 - h^2, 2h]/s^2,
//   w_hat = [2k, -2h, 1 - h^2 - k^2]/s^2,
// r_hat = cos L f_hat + sin L g_hat (which is eq. 2.22a divided by r),
// s_hat = -sin L f_hat + cos L g_hat = w_hat x r_hat and w_hat = h/|h| (eq.
// 2.10) for prograde orbits (i < 180 deg, where the MEE are defined). This
// is checked against the Cartesian route (eq. 2.10 from mee_to_cartesian) in
// the tests. The zonal terms project without forming r: Delta_r = U_r,
// Delta_s = B s_hat_z, Delta_w = B w_hat_z with s = r_hat_z = 2(h sin L -
// k cos L)/s^2, s_hat_z = 2(h cos L + k sin L)/s^2, w_hat_z = 2/s^2 - 1.
struct MeeSundman {
  static constexpr int nx = 8;
  static constexpr int np = 3;
  static constexpr bool autonomous = true;
  static constexpr bool generic_scalar = true;

  double mu = 1.0;
  double thrust = 0.0;
  double exhaust_velocity = 1.0;
  Anomaly anomaly = Anomaly::true_anomaly;
  Perturbations perturbations;
  SmoothedShadow shadow;  // gamma_L (eclipse.hpp); off: gamma_L = 1

  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& u, double /*tau*/,
           std::array<T, nx>& dx) const {
    using detail::rpow;
    using detail::sq;
    const T& p = x[1];
    const T& f = x[2];
    const T& g = x[3];
    const T& h = x[4];
    const T& k = x[5];
    const T& m = x[7];
    T sL, cL;
    detail::sincos(x[6], sL, cL);
    const T q = 1.0 + f * cL + g * sL;  // eq. 2.15a
    const T iq = rpow(q, -1.0);
    const T W = h * sL - k * cL;  // h sin L - k cos L
    const T hh = sq(h), kk = sq(k);
    const T s2 = 1.0 + hh + kk;  // eq. 2.15e
    const T r = p * iq;          // eq. 2.15b

    // Sundman factor eta, C = eta sqrt(p/mu) and eta b_L (eq. 4.18, 2.19).
    T eta(0.0), C(0.0), etab(1.0);
    const double imu = 1.0 / mu, isqmu = 1.0 / std::sqrt(mu);
    switch (anomaly) {
      case Anomaly::true_anomaly: {
        const T r2 = sq(r);
        C = imu * r2;
        eta = isqmu * (r2 * rpow(p, -0.5));
        etab = T(1.0);
        break;
      }
      case Anomaly::eccentric: {
        const T w = rpow(1.0 - sq(f) - sq(g), -0.5);  // 1/sqrt(1 - e^2)
        const T rw = r * w;
        C = imu * (rw * p);
        eta = isqmu * (rw * rpow(p, 0.5));
        etab = q * w;
        break;
      }
      case Anomaly::mean: {
        const T w3 = rpow(1.0 - sq(f) - sq(g), -1.5);
        C = imu * (sq(p) * w3);
        eta = isqmu * (rpow(p, 1.5) * w3);
        etab = sq(q) * w3;
        break;
      }
    }

    // RSW accelerations: thrust (eq. 2.11, A.1) with T_a = gamma_L T_max (eq. 5.14) ...
    T Dr, Ds, Dw, gamma(1.0);
    if (thrust != 0.0) {
      RswComponents<T> d;
      if (shadow.enabled) {
        // The inertial position r = (p/q) R'/s^2 (eq. 2.22a) for the shadow, as below.
        const T ris2 = r * rpow(s2, -1.0), twohk = 2.0 * (h * k);
        const T Rx = (1.0 + hh - kk) * cL + twohk * sL, Ry = twohk * cL + (1.0 - hh + kk) * sL, Rz = 2.0 * W;
        gamma = shadow.sunlight(x[0], ris2 * Rx, ris2 * Ry, ris2 * Rz);
        d = rsw_thrust(T(((thrust * u[0]) / m) * gamma), u[1], u[2]);
      } else {
        d = rsw_thrust(T((thrust * u[0]) / m), u[1], u[2]);
      }
      Dr = d.r;
      Ds = d.s;
      Dw = d.w;
    } else {
      Dr = T(0.0);
      Ds = T(0.0);
      Dw = T(0.0);
    }
    // ... plus Q^T delta_p (eq. 2.21, 4.20).
    const Perturbations& P = perturbations;
    if (P.any()) {
      const T is2 = rpow(s2, -1.0);
      const T twohcks = 2.0 * (h * cL + k * sL);  // s^2 s_hat_z
      const T w_z = 2.0 * is2 - 1.0;              // w_hat_z = (1 - h^2 - k^2)/s^2
      if (P.zonal()) {
        T Ur, B;
        detail::zonal_spherical(P, mu, r, (2.0 * W) * is2, Ur, B);
        Dr += Ur;
        Ds += (B * is2) * twohcks;
        Dw += B * w_z;
      }
      if (P.third_body()) {
        // r = (p/q) r_hat, r_hat = R'/s^2 (eq. 2.22a); S' = s^2 s_hat; W' = s^2 w_hat.
        const T twohk = 2.0 * (h * k);
        const T fx = 1.0 + hh - kk, gy = 1.0 - hh + kk;  // s^2 f_hat_x, s^2 g_hat_y
        const T Rx = fx * cL + twohk * sL, Ry = twohk * cL + gy * sL, Rz = 2.0 * W;
        const T Sx = twohk * cL - fx * sL, Sy = gy * cL - twohk * sL;
        const T ris2 = r * is2;
        std::array<T, 3> am;
        detail::third_body_accelerations(P, x[0], ris2 * Rx, ris2 * Ry, ris2 * Rz, am);
        Dr += is2 * (am[0] * Rx + am[1] * Ry + am[2] * Rz);
        Ds += is2 * (am[0] * Sx + am[1] * Sy + am[2] * twohcks);
        Dw += is2 * (am[0] * (2.0 * k) - am[1] * (2.0 * h)) + am[2] * w_z;
      }
    }

    // eta (A Delta + b) with the C and 1/q factors folded into Delta.
    const T Cq = C * iq;
    const T Dr_ = C * Dr, Ds_ = Cq * Ds, Dw_ = Cq * Dw;
    const T WDw = W * Dw_;
    const T hDw = 0.5 * (s2 * Dw_);
    dx[0] = eta;
    dx[1] = (2.0 * p) * Ds_;                                   // 2p/q sqrt(p/mu) Delta_s
    dx[2] = sL * Dr_ + (q * cL + cL + f) * Ds_ - g * WDw;      // eq. 2.18 row f
    dx[3] = (q * sL + sL + g) * Ds_ - cL * Dr_ + f * WDw;      // row g
    dx[4] = hDw * cL;                                          // s^2 cos L/(2q) Delta_w
    dx[5] = hDw * sL;                                          // s^2 sin L/(2q) Delta_w
    dx[6] = WDw + etab;                                        // row L + b_L
    if (shadow.enabled && thrust != 0.0)
      dx[7] = eta * (((-thrust / exhaust_velocity) * gamma) * u[0]);  // eq. 4.22, T_a = gamma_L T_max
    else
      dx[7] = eta * ((-thrust / exhaust_velocity) * u[0]);  // eq. 4.22
  }
};

}  // namespace spiral::problems::geo
