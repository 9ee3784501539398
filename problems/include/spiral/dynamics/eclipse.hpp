// Smoothed conical eclipses (thesis sec. 5.1-5.2): the fraction of sunlight a spacecraft
// sees past an occulting body, and its logistic smoothing, which scales the thrust
// available (T_a = gamma_L T_max, eq. 5.13-5.14).
//
// Geometry (eq. 5.2-5.7), positions relative to the occulting body B (the central body):
//   r_sun/sc = r_sun - r_sc,  r_B/sc = -r_sc                         (eq. 5.2-5.3)
//   sin(aSR) = R_sun / |r_sun/sc|,  sin(aBR) = R_B / |r_B/sc|          (eq. 5.4-5.5)
//   cos(aD)  = r_B/sc . r_sun/sc / (|r_B/sc| |r_sun/sc|)               (eq. 5.6)
// An eclipse occurs when aSR + aBR > aD and B is nearer than the Sun (eq. 5.7); it is
// total in umbra (aD <= aBR - aSR, aSR <= aBR), partial in penumbra (aD > |aBR - aSR|)
// and annular in antumbra (aD <= aBR - aSR, aSR > aBR). Eq. 5.4-5.5 are the thesis' (it
// notes that the exact apparent radii differ slightly); they are kept so that the
// reproductions use its model.
//
// The logistic sunlight fraction (eq. 5.12), a smooth step from total eclipse to sunlight:
//   gamma_L = 1 / (1 + exp{-c_s [aD - c_t (aSR + aBR)]})
// with sharpness c_s > 0 (1/rad) and transition coefficient c_t > 0, which moves the
// step. Written once over the scalar type (double, ad::Dual2, jet::SymJet2), so that
// its gradient and Hessian in the state and time are exact.
//
// Saturation: with y = c_s [aD - c_t (aSR + aBR)], |y| > 40 gives gamma_L within
// exp(-40) = 4.2e-18 of 0 or 1, below the rounding of 1.0, and derivatives below
// c_s exp(-40) |dy| ~ 1e-15 |dy|; there the fraction is returned as the constant 0 or 1.
// This skips the jet arithmetic on the stages in full sun (most of them), and keeps the
// derivative of acos away from aD = pi (spacecraft between the body and the Sun), where
// it is infinite.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <array>
#include <cmath>

#include <spiral/dynamics/kepler_orbit.hpp>
#include <spiral/dynamics/scalar.hpp>

namespace spiral::problems::geo {

enum class ShadowRegion { sunlight, penumbra, umbra, antumbra };
const char* to_string(ShadowRegion r);

// The angles of eq. 5.4-5.6 (radians) and the region they put the spacecraft in.
struct ShadowGeometry {
  double aSR = 0.0, aBR = 0.0, aD = 0.0;
  bool body_nearer = true;  // |r_B/sc| < |r_sun/sc|: the body can hide the Sun
  ShadowRegion region = ShadowRegion::sunlight;
};

// r_sc and r_sun relative to the occulting body; r_sun_radius, body_radius: R_sun, R_B
// (same length unit). Requires the spacecraft outside the body.
inline ShadowGeometry shadow_geometry(const Eigen::Vector3d& r_sc, const Eigen::Vector3d& r_sun,
                                      double sun_radius, double body_radius) {
  const Eigen::Vector3d to_sun = r_sun - r_sc, to_body = -r_sc;
  const double ds = to_sun.norm(), db = to_body.norm();
  ShadowGeometry g;
  g.aSR = std::asin(std::min(1.0, sun_radius / ds));
  g.aBR = std::asin(std::min(1.0, body_radius / db));
  g.aD = std::acos(std::clamp(to_body.dot(to_sun) / (db * ds), -1.0, 1.0));
  g.body_nearer = db < ds;
  if (!g.body_nearer || g.aSR + g.aBR <= g.aD) {
    g.region = ShadowRegion::sunlight;
  } else if (g.aD <= std::abs(g.aBR - g.aSR)) {
    g.region = g.aSR <= g.aBR ? ShadowRegion::umbra : ShadowRegion::antumbra;
  } else {
    g.region = ShadowRegion::penumbra;
  }
  return g;
}

// The logistic of eq. 5.11 at y = c_s (x - x*), saturated as described above.
inline constexpr double kLogisticSaturation = 40.0;
inline double logistic(double y) {
  if (y > kLogisticSaturation) return 1.0;
  if (y < -kLogisticSaturation) return 0.0;
  return 1.0 / (1.0 + std::exp(-y));
}

// The smoothed eclipse model of one occulting body (sec. 5.2): its radius, the Sun's
// radius and orbit relative to it (sun_orbit, sec. 5.3.2), and (c_s, c_t). Off unless
// `enabled`; then sunlight() is gamma_L and 1 otherwise.
struct SmoothedShadow {
  bool enabled = false;
  double sun_radius = 0.0, body_radius = 0.0;  // R_sun, R_B (nondimensional)
  double sharpness = 0.0;                      // c_s (1/rad)
  double transition = 1.0;                     // c_t
  KeplerOrbit sun_orbit;                       // the Sun's position relative to the body

  [[nodiscard]] ShadowGeometry geometry(double t, const Eigen::Vector3d& r_sc) const {
    Eigen::Vector3d rs, vs;
    sun_orbit.state(t, rs, vs);
    return shadow_geometry(r_sc, rs, sun_radius, body_radius);
  }
  // y = c_s [aD - c_t (aSR + aBR)] in double.
  [[nodiscard]] double argument(const ShadowGeometry& g) const {
    return sharpness * (g.aD - transition * (g.aSR + g.aBR));
  }
  [[nodiscard]] double sunlight_at(double t, const Eigen::Vector3d& r_sc) const {
    if (!enabled) return 1.0;
    const ShadowGeometry g = geometry(t, r_sc);
    return g.body_nearer ? logistic(argument(g)) : 1.0;
  }

  // gamma_L (eq. 5.12) at the time jet t and the spacecraft position (rx, ry, rz).
  template <class T>
  T sunlight(const T& t, const T& rx, const T& ry, const T& rz) const {
    using scalar::rpow;
    using scalar::sq;
    using scalar::time_function;
    using scalar::val;
    if (!enabled) return T(1.0);
    const KeplerKinematics k = sun_orbit.kinematics(val(t));
    const Eigen::Vector3d r0(val(rx), val(ry), val(rz));
    const ShadowGeometry g0 = shadow_geometry(r0, k.r, sun_radius, body_radius);
    if (!g0.body_nearer) return T(1.0);
    const double y0 = argument(g0);
    if (y0 > kLogisticSaturation) return T(1.0);
    if (y0 < -kLogisticSaturation) return T(0.0);
    if constexpr (scalar::is_double_v<T>) return logistic(y0);
    // The transition band: the same angles as jets.
    const T dx = time_function(t, k.r[0], k.v[0], k.a[0]) - rx;  // r_sun/sc (eq. 5.2)
    const T dy = time_function(t, k.r[1], k.v[1], k.a[1]) - ry;
    const T dz = time_function(t, k.r[2], k.v[2], k.a[2]) - rz;
    const T ids = rpow(sq(dx) + sq(dy) + sq(dz), -0.5);
    const T idb = rpow(sq(rx) + sq(ry) + sq(rz), -0.5);
    const T aSR = arcsin(sun_radius * ids);                          // eq. 5.4
    const T aBR = arcsin(body_radius * idb);                         // eq. 5.5
    const T aD = arccos(-(rx * dx + ry * dy + rz * dz) * (ids * idb));  // eq. 5.6
    const T y = sharpness * (aD - transition * (aSR + aBR));
    // 1/(1 + e^-y): f' = f (1 - f), f'' = f (1 - f)(1 - 2 f) (eq. 5.11-5.12).
    const double f = 1.0 / (1.0 + std::exp(-val(y))), f1 = f * (1.0 - f);
    return time_function(y, f, f1, f1 * (1.0 - 2.0 * f));
  }

 private:
  // asin and acos of a jet argument in (-1, 1), one chain step each.
  template <class T>
  static T arcsin(const T& a) {
    const double x = scalar::val(a), w = 1.0 / (1.0 - x * x), s = std::sqrt(w);
    return scalar::time_function(a, std::asin(x), s, x * w * s);
  }
  template <class T>
  static T arccos(const T& a) {
    const double x = scalar::val(a), w = 1.0 / (1.0 - x * x), s = std::sqrt(w);
    return scalar::time_function(a, std::acos(x), -s, -x * w * s);
  }
};

inline const char* to_string(ShadowRegion r) {
  switch (r) {
    case ShadowRegion::sunlight: return "sunlight";
    case ShadowRegion::penumbra: return "penumbra";
    case ShadowRegion::umbra: return "umbra";
    case ShadowRegion::antumbra: return "antumbra";
  }
  return "?";
}

}  // namespace spiral::problems::geo
