// Heliocentric two-body dynamics with constant-thrust low-thrust propulsion
// (thesis sec. 2.1) and the time-scaling adapter for variable departure and
// arrival times (sec. 3.9.1). Models follow the concept in rk8.hpp.
#pragma once

#include <array>
#include <cmath>
#include <type_traits>

#include <spiral/dynamics/dual2.hpp>
#include <spiral/dynamics/rsw_thrust.hpp>
#include <spiral/astro/units.hpp>

namespace spiral::problems {

// x = [r (3), v (3), m], p = [u, alpha, beta]; independent variable tau = t.
// All members nondimensional (see Units).
struct HeliocentricThrust {
  static constexpr int nx = 7;
  static constexpr int np = 3;
  static constexpr bool autonomous = true;
  static constexpr bool generic_scalar = true;  // rhs works with any Dual2-like scalar (rk8.hpp)

  double mu = 1.0;                // gravitational parameter
  double thrust = 0.0;            // T_max; eq. 2.7 in its constant-power limit T_a = T_max
  double exhaust_velocity = 1.0;  // I_sp g0

  // From SI: thrust in newtons, Isp in seconds, mu in km^3/s^2.
  static HeliocentricThrust from_si(const Units& u, double mu_km3_s2, double thrust_n, double isp_s) {
    HeliocentricThrust m;
    m.mu = u.mu_nd(mu_km3_s2);
    m.thrust = u.thrust_nd(thrust_n);
    m.exhaust_velocity = u.exhaust_velocity_nd(isp_s);
    return m;
  }

  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& p, double /*tau*/,
           std::array<T, nx>& dx) const {
    using std::pow;
    using std::sqrt;
    const T& rx = x[0];
    const T& ry = x[1];
    const T& rz = x[2];
    const T& vx = x[3];
    const T& vy = x[4];
    const T& vz = x[5];
    const T& m = x[6];
    const T& u = p[0];

    const T r2 = rx * rx + ry * ry + rz * rz;
    // RSW frame (eq. 2.10) from h = r x v (rsw_thrust.hpp).
    std::array<T, 3> h, s;
    angular_momentum(rx, ry, rz, vx, vy, vz, h);
    const T h2 = h[0] * h[0] + h[1] * h[1] + h[2] * h[2];
    // 1/r, 1/r^3, 1/|h|. For jets one chain-rule step each (pow) is cheaper
    // than sqrt, reciprocal and products.
    const auto inv_pow = [](const T& a, double e) -> T {
      if constexpr (std::is_same_v<T, double>)
        return e == -0.5 ? 1.0 / sqrt(a) : 1.0 / (a * sqrt(a));
      else
        return pow(a, e);
    };
    const T ir = inv_pow(r2, -0.5);
    const T ir3 = inv_pow(r2, -1.5);
    const T ih = inv_pow(h2, -0.5);
    // Thrust acceleration (T/m) [u_r u_s u_w] in RSW (eq. 2.11), eq. 2.3, as
    // a = c_r r + c_s (h x r) + c_w h, with gravity -mu/r^3 folded into c_r.
    const RswCartesianCoefficients<T> c = rsw_thrust_cartesian(T((thrust * u) / m), p[1], p[2], ir, ih);
    const T c_r = c.r - mu * ir3;
    along_track(h, rx, ry, rz, s);

    dx[0] = vx;
    dx[1] = vy;
    dx[2] = vz;
    dx[3] = c_r * rx + c.s * s[0] + c.w * h[0];
    dx[4] = c_r * ry + c.s * s[1] + c.w * h[1];
    dx[5] = c_r * rz + c.s * s[2] + c.w * h[2];
    dx[6] = (-thrust / exhaust_velocity) * u;  // eq. 2.6, mass decreasing
  }
};

// Variable initial and final times by an accordion mesh (eq. 3.48): stage k
// of N spans t in [t_k, t_{k+1}], t_k = t0 + k (tf - t0)/N. The adapter
// integrates stage k over s in [k, k+1] with
//   dx/ds = (tf - t0)/N * f(x, p_inner),   t(s) = t0 + s (tf - t0)/N,
// and appends (t0, tf) to the inputs: p = [p_inner, t0, tf].
//
// Why this is equivalent to eq. 3.49: the substitution t = t(s) maps stage k
// exactly onto [t_k, t_{k+1}] of the mesh, so in exact arithmetic the stage
// map x_{k+1}(x_k, u_k, t0, tf) is the physical-time one. Eq. 3.49 obtains
// its (t0, tf) sensitivities by chaining x', x'' and Phi_x' with the mesh
// derivatives of eq. 3.48. Here, for an autonomous model, the stage depends
// on (t0, tf) only through Delta = (tf - t0)/N, with dDelta/dt0 = -1/N =
// dt_{k+1}/dt0 - dt_k/dt0 and dDelta/dtf = 1/N; since t0 and tf are inputs
// with zero dynamics, the augmented STM/STT of eq. 3.22 integrate exactly
// those chained terms (dx_{k+1}/dDelta = x'_{k+1}, d2/dDelta2 = x''_{k+1},
// d2/dx_k dDelta = Phi_x'), and as exact derivatives of the discrete RK map.
// The terms of eq. 3.49 carried by dt_k/dt0 (the motion of the stage's start
// node) reach x_{k+1} through x_k's own dependence on (t0, tf), which the
// DDP chain rule over the upstream stages supplies: for the autonomous flow
// Phi_x x'_k = x'_{k+1}, so the chained totals are dx_{k+1}/dtf =
// x'_{k+1} (k+1)/N and d2x_{k+1}/dtf2 = x''_{k+1} ((k+1)/N)^2, the forms of
// eq. 3.49d-e (checked in tests/dynamics_test.cpp).
template <class Inner>
struct TimeScaledStage {
  static_assert(Inner::autonomous,
                "TimeScaledStage needs an autonomous model: t(s) carries no derivatives");
  static constexpr int nx = Inner::nx;
  static constexpr int np = Inner::np + 2;
  static constexpr int inner_np = Inner::np;
  static constexpr bool autonomous = true;  // the scaled rhs does not depend on s either
  static constexpr bool generic_scalar = requires { requires Inner::generic_scalar; };

  Inner inner;
  int stages = 1;  // N

  // Physical time at mesh coordinate s (stage k is s in [k, k+1]).
  [[nodiscard]] double time_at(double s, double t0, double tf) const {
    return t0 + s * (tf - t0) / stages;
  }

  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& p, double s,
           std::array<T, nx>& dx) const {
    std::array<T, Inner::np> pin;
    for (int j = 0; j < Inner::np; ++j) pin[j] = p[j];
    const T& t0 = p[Inner::np];
    const T& tf = p[Inner::np + 1];
    const T delta = (tf - t0) * (1.0 / stages);
    // The inner model ignores its time argument (autonomous); pass t(s) anyway.
    inner.rhs(x, pin, ad::primal(t0) + s * ad::primal(delta), dx);
    for (int i = 0; i < nx; ++i) dx[i] = delta * dx[i];
  }
};

}  // namespace spiral::problems
