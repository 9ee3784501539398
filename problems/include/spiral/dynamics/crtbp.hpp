// The circular restricted three-body problem in the synodic frame (thesis sec. 2.3,
// eq. 2.31-2.33) with low-thrust propulsion and mass flow, nondimensional: the primaries
// of mass 1 - mu and mu at x = -mu and x = 1 - mu, unit distance between them and unit
// angular rate of the frame about z. With r1 = |r - (-mu, 0, 0)|, r2 = |r - (1 - mu, 0, 0)|:
//   x'' - 2 y' =  x - (1 - mu)(x + mu)/r1^3 - mu (x - 1 + mu)/r2^3 + a_x
//   y'' + 2 x' =  y - (1 - mu) y/r1^3      - mu y/r2^3            + a_y
//   z''        =    - (1 - mu) z/r1^3      - mu z/r2^3            + a_z
//   m'         = -T_max u / c                                      (eq. 2.6)
// The thrust acceleration a = (T_max u / m) d has the RSW direction of thesis eq.
// 2.10-2.11 about the second primary (the Moon): R along r2, W along r2 x v with v the
// synodic velocity, S = W x R. The Jacobi constant C = x^2 + y^2 + 2(1 - mu)/r1 + 2 mu/r2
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

// x = [r (3), v (3), m] in the synodic frame, p = [u, alpha, beta]; tau = t.
struct CrtbpThrust {
  static constexpr int nx = 7;
  static constexpr int np = 3;
  static constexpr bool autonomous = true;
  static constexpr bool generic_scalar = true;

  double mu = EarthMoonTable21::mu;
  double thrust = 0.0;            // T_max
  double exhaust_velocity = 1.0;  // I_sp g0

  static CrtbpThrust from_si(const Units& u, double mu_ratio, double thrust_n, double isp_s) {
    CrtbpThrust m;
    m.mu = mu_ratio;
    m.thrust = u.thrust_nd(thrust_n);
    m.exhaust_velocity = u.exhaust_velocity_nd(isp_s);
    return m;
  }

  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& p, double /*tau*/, std::array<T, nx>& dx) const {
    using std::pow;
    using std::sqrt;
    const T& vx = x[3];
    const T& vy = x[4];
    const T& vz = x[5];
    const T& m = x[6];
    // Positions relative to the primaries.
    const T x1 = x[0] + mu, x2 = x[0] - (1.0 - mu);
    const T& y = x[1];
    const T& z = x[2];
    const T yz = y * y + z * z;
    const T d1 = x1 * x1 + yz, d2 = x2 * x2 + yz;
    const auto inv_pow = [](const T& a, double e) -> T {
      if constexpr (std::is_same_v<T, double>)
        return e == -0.5 ? 1.0 / sqrt(a) : 1.0 / (a * sqrt(a));
      else
        return pow(a, e);
    };
    const T g1 = (1.0 - mu) * inv_pow(d1, -1.5), g2 = mu * inv_pow(d2, -1.5);
    // RSW about the Moon (eq. 2.10): a = c_r r2 + c_s (h x r2) + c_w h, h = r2 x v.
    std::array<T, 3> h, s;
    angular_momentum(x2, y, z, vx, vy, vz, h);
    const T h2 = h[0] * h[0] + h[1] * h[1] + h[2] * h[2];
    const RswCartesianCoefficients<T> c =
        rsw_thrust_cartesian(T((thrust * p[0]) / m), p[1], p[2], inv_pow(d2, -0.5), inv_pow(h2, -0.5));
    along_track(h, x2, y, z, s);
    dx[0] = vx;
    dx[1] = vy;
    dx[2] = vz;
    dx[3] = 2.0 * vy + x[0] - g1 * x1 - g2 * x2 + c.r * x2 + c.s * s[0] + c.w * h[0];
    dx[4] = -2.0 * vx + y - (g1 + g2) * y + c.r * y + c.s * s[1] + c.w * h[1];
    dx[5] = -(g1 + g2) * z + c.r * z + c.s * s[2] + c.w * h[2];
    dx[6] = (-thrust / exhaust_velocity) * p[0];
  }

  // Eq. 2.38.
  template <class V>
  [[nodiscard]] double jacobi(const V& x) const {
    const double x1 = x[0] + mu, x2 = x[0] - (1.0 - mu), yz = x[1] * x[1] + x[2] * x[2];
    return x[0] * x[0] + x[1] * x[1] + 2.0 * (1.0 - mu) / std::sqrt(x1 * x1 + yz) + 2.0 * mu / std::sqrt(x2 * x2 + yz) -
           (x[3] * x[3] + x[4] * x[4] + x[5] * x[5]);
  }
};

}  // namespace spiral::problems
