// Thrust in the RSW frame, written once for every model (thesis eq. 2.3, 2.10-2.11):
// the control set u = [T, alpha, beta] (throttle, in-plane and out-of-plane angles)
// gives the thrust acceleration
//   a_T = (T_a T / m) [cos(beta) sin(alpha) r_hat + cos(beta) cos(alpha) s_hat + sin(beta) w_hat]
// with r_hat = r/r, w_hat = h/|h|, s_hat = w_hat x r_hat (eq. 2.10). Element models
// (MEE) take the RSW components directly (eq. 2.18, A.1); Cartesian models take the
// coefficients of a_T = c_r r + c_s (h x r) + c_w h, which avoid normalising the basis
// (s_hat = (h x r)/(|h| r) because h is normal to r). Templates over the scalar type
// (double, ad::Dual2, jet::SymJet2), like the right-hand sides that use them.
#pragma once

#include <spiral/dynamics/scalar.hpp>

#include <array>

namespace spiral::problems {

// [Delta_r, Delta_s, Delta_w] of eq. 2.11 for the thrust acceleration magnitude
// `accel` = T_a T / m and the angles alpha, beta.
template <class T>
struct RswComponents {
  T r, s, w;
};

template <class T>
inline RswComponents<T> rsw_thrust(const T& accel, const T& alpha, const T& beta) {
  T sa, ca, sb, cb;
  scalar::sincos(alpha, sa, ca);
  scalar::sincos(beta, sb, cb);
  const T kcb = accel * cb;
  return {kcb * sa, kcb * ca, accel * sb};
}

// The same acceleration as coefficients on r, h x r and h, given 1/r and 1/|h|:
// c_r = Delta_r / r, c_s = Delta_s / (|h| r), c_w = Delta_w / |h|. Undefined for
// rectilinear motion (h = 0), which low-thrust transfers never approach.
template <class T>
struct RswCartesianCoefficients {
  T r, s, w;
};

template <class T>
inline RswCartesianCoefficients<T> rsw_thrust_cartesian(const T& accel, const T& alpha, const T& beta, const T& ir,
                                                        const T& ih) {
  const RswComponents<T> d = rsw_thrust(accel, alpha, beta);
  return {d.r * ir, d.s * (ih * ir), d.w * ih};
}

// h = r x v and s' = h x r, the unnormalised W and S directions.
template <class T>
inline void angular_momentum(const T& rx, const T& ry, const T& rz, const T& vx, const T& vy, const T& vz,
                             std::array<T, 3>& h) {
  h[0] = ry * vz - rz * vy;
  h[1] = rz * vx - rx * vz;
  h[2] = rx * vy - ry * vx;
}
template <class T>
inline void along_track(const std::array<T, 3>& h, const T& rx, const T& ry, const T& rz, std::array<T, 3>& s) {
  s[0] = h[1] * rz - h[2] * ry;
  s[1] = h[2] * rx - h[0] * rz;
  s[2] = h[0] * ry - h[1] * rx;
}

}  // namespace spiral::problems
