// Orbital elements (thesis sec. 2.2): classical elements, modified equinoctial elements
// (eq. 2.14-2.22) and Cartesian states, conversions between them, the RSW basis and
// apsis radii. Double precision; nondimensional or not, as the caller chooses mu. The
// Cartesian-to-MEE conversion is also written over any scalar type T with arithmetic and
// an ADL-found sqrt (double, ad::Dual2, jets), so that stage terms on the Cartesian state
// chain their derivatives through it.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <cmath>
#include <cstddef>
#include <numbers>
#include <stdexcept>

namespace spiral::problems::geo {

inline constexpr double kPi = std::numbers::pi;
inline constexpr double kDeg = kPi / 180.0;

// Element conversions (double). MEE vector [p, f, g, h, k, L]; angles in
// radians. The MEE are singular at i = 180 deg only (retrograde equatorial
// orbits; h, k -> infinity), the classical elements at e = 0 and i = 0.
using Vec3 = Eigen::Vector3d;
using Mee = Eigen::Matrix<double, 6, 1>;
using State8 = Eigen::Matrix<double, 8, 1>;

struct Classical {
  double a = 1.0, e = 0.0, i = 0.0, raan = 0.0, argp = 0.0, nu = 0.0;
};

// Eq. 2.14a-f.
inline Mee classical_to_mee(double a, double e, double i, double raan, double argp, double nu) {
  const double ti = std::tan(0.5 * i);
  Mee m;
  m << a * (1.0 - e * e), e * std::cos(argp + raan), e * std::sin(argp + raan),
      ti * std::cos(raan), ti * std::sin(raan), raan + argp + nu;
  return m;
}
inline Mee classical_to_mee(const Classical& c) {
  return classical_to_mee(c.a, c.e, c.i, c.raan, c.argp, c.nu);
}

// Eq. 2.22a-b.
inline void mee_to_cartesian(const Mee& x, double mu, Vec3& r, Vec3& v) {
  const double p = x[0], f = x[1], g = x[2], h = x[3], k = x[4], L = x[5];
  const double cL = std::cos(L), sL = std::sin(L);
  const double q = 1.0 + f * cL + g * sL, rr = p / q;
  const double al2 = h * h - k * k, s2 = 1.0 + h * h + k * k, hk2 = 2.0 * h * k;
  const double sm = std::sqrt(mu / p) / s2;
  r << rr / s2 * ((1.0 + al2) * cL + hk2 * sL), rr / s2 * ((1.0 - al2) * sL + hk2 * cL),
      2.0 * rr / s2 * (h * sL - k * cL);
  v << -sm * ((1.0 + al2) * (sL + g) - hk2 * (cL + f)),
      -sm * ((al2 - 1.0) * (cL + f) + hk2 * (sL + g)),
      2.0 * sm * (h * (cL + f) + k * (sL + g));
}

// The angular momentum h = r x v and the eccentricity vector of the osculating orbit,
// over T: e = ((v^2 - mu/r) r - (r.v) v)/mu (= v x h/mu - r_hat). Near a circle e's
// components lose ~1e-16 mu/r absolutely, where e^2 = 1 + 2 E h^2/mu^2 would lose ~1e-16
// relative to 1 (1e-10 of e^2 at e = 1e-3).
template <class T>
struct OsculatingVectors {
  std::array<T, 3> h, e;
};
template <class T>
OsculatingVectors<T> osculating_vectors(const std::array<T, 3>& r, const std::array<T, 3>& v, double mu) {
  using std::sqrt;
  OsculatingVectors<T> o;
  o.h = {r[1] * v[2] - r[2] * v[1], r[2] * v[0] - r[0] * v[2], r[0] * v[1] - r[1] * v[0]};
  const T a = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) - mu / sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  const T b = r[0] * v[0] + r[1] * v[1] + r[2] * v[2];
  for (std::size_t i = 0; i < 3; ++i) o.e[i] = (a * r[i] - b * v[i]) / mu;
  return o;
}

// Inverse of eq. 2.22 (prograde MEE) over T: p = |h|^2/mu; w_hat = h/|h| =
// [2k, -2h, 1 - h^2 - k^2]/s^2 gives k = h_x/(|h| + h_z), h = -h_y/(|h| + h_z) (w_x/(1 +
// w_z) and -w_y/(1 + w_z) without the division; singular at i = 180 deg only, where
// |h| + h_z = 0); f, g are the eccentricity vector's components on f_hat, g_hat, and
// L = atan2(r.g_hat, r.f_hat), in (-pi, pi], by the caller's atan2 over T (std::atan2 for
// double; scalar::atan2_t in dynamics/scalar.hpp for any T).
template <class T, class Atan2>
std::array<T, 6> cartesian_to_mee(const std::array<T, 3>& r, const std::array<T, 3>& v, double mu, Atan2&& atan2) {
  using std::sqrt;
  const OsculatingVectors<T> o = osculating_vectors(r, v, mu);
  const T hn2 = o.h[0] * o.h[0] + o.h[1] * o.h[1] + o.h[2] * o.h[2];
  const T den = sqrt(hn2) + o.h[2];  // |h| (1 + w_z)
  const T k = o.h[0] / den, h = -o.h[1] / den;
  const T is2 = 1.0 / (1.0 + h * h + k * k);
  const std::array<T, 3> fh{(1.0 - k * k + h * h) * is2, 2.0 * h * k * is2, -2.0 * k * is2};
  const std::array<T, 3> gh{2.0 * h * k * is2, (1.0 + k * k - h * h) * is2, 2.0 * h * is2};
  const auto dot = [](const std::array<T, 3>& a, const std::array<T, 3>& b) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  };
  return {hn2 / mu, dot(o.e, fh), dot(o.e, gh), h, k, atan2(dot(r, gh), dot(r, fh))};
}
inline Mee cartesian_to_mee(const Vec3& r, const Vec3& v, double mu) {
  const std::array<double, 3> ra{r.x(), r.y(), r.z()}, va{v.x(), v.y(), v.z()};
  const Vec3 hv = r.cross(v);
  if (!(hv.norm() + hv.z() > 0.0)) throw std::domain_error("cartesian_to_mee: inclination 180 deg");
  const std::array<double, 6> m =
      cartesian_to_mee<double>(ra, va, mu, [](double y, double x) { return std::atan2(y, x); });
  return Mee(m.data());
}

// Angles in [0, 2 pi) except i in [0, pi]. Undefined node for i = 0 and
// periapsis for e = 0 (atan2 of zeros).
inline Classical cartesian_to_classical(const Vec3& r, const Vec3& v, double mu) {
  const auto wrap = [](double a) { const double w = std::fmod(a, 2.0 * kPi); return w < 0.0 ? w + 2.0 * kPi : w; };
  const auto o = osculating_vectors<double>({r.x(), r.y(), r.z()}, {v.x(), v.y(), v.z()}, mu);
  const Vec3 hv(o.h.data()), ev(o.e.data());
  const Vec3 w = hv.normalized();
  const Vec3 nv(-hv.y(), hv.x(), 0.0);  // z x h: ascending node direction
  Classical c;
  c.a = 1.0 / (2.0 / r.norm() - v.squaredNorm() / mu);
  c.e = ev.norm();
  c.i = std::acos(std::clamp(w.z(), -1.0, 1.0));
  c.raan = wrap(std::atan2(nv.y(), nv.x()));
  c.argp = wrap(std::atan2(nv.cross(ev).dot(w), nv.dot(ev)));
  c.nu = wrap(std::atan2(ev.cross(r).dot(w), ev.dot(r)));
  return c;
}

inline Classical mee_to_classical(const Mee& x) {
  const auto wrap = [](double a) { const double w = std::fmod(a, 2.0 * kPi); return w < 0.0 ? w + 2.0 * kPi : w; };
  Classical c;
  c.e = std::hypot(x[1], x[2]);
  c.a = x[0] / (1.0 - c.e * c.e);
  c.i = 2.0 * std::atan(std::hypot(x[3], x[4]));
  c.raan = wrap(std::atan2(x[4], x[3]));
  const double lp = std::atan2(x[2], x[1]);  // longitude of periapsis
  c.argp = wrap(lp - c.raan);
  c.nu = wrap(x[5] - lp);
  return c;
}

inline void classical_to_cartesian(const Classical& c, double mu, Vec3& r, Vec3& v) {
  mee_to_cartesian(classical_to_mee(c), mu, r, v);
}

// RSW basis Q = [r_hat s_hat w_hat] (eq. 2.10, 2.20): from r, v, and in
// closed form from the MEE (the formulas MeeSundman uses).
inline Eigen::Matrix3d rsw_basis(const Vec3& r, const Vec3& v) {
  Eigen::Matrix3d Q;
  const Vec3 hv = r.cross(v);
  Q.col(0) = r.normalized();
  Q.col(2) = hv.normalized();
  Q.col(1) = hv.cross(r).normalized();
  return Q;
}
inline Eigen::Matrix3d rsw_basis_mee(const Mee& x) {
  const double h = x[3], k = x[4], cL = std::cos(x[5]), sL = std::sin(x[5]);
  const double s2 = 1.0 + h * h + k * k;
  const Vec3 fh = Vec3(1.0 - k * k + h * h, 2.0 * h * k, -2.0 * k) / s2;
  const Vec3 gh = Vec3(2.0 * h * k, 1.0 + k * k - h * h, 2.0 * h) / s2;
  Eigen::Matrix3d Q;
  Q.col(0) = cL * fh + sL * gh;
  Q.col(1) = cL * gh - sL * fh;
  Q.col(2) = Vec3(2.0 * k, -2.0 * h, 1.0 - h * h - k * k) / s2;
  return Q;
}

// Model states: [t, r, v, m] <-> [t, p, f, g, h, k, L, m].
inline State8 mee_state_to_cartesian(const State8& x, double mu) {
  Vec3 r, v;
  mee_to_cartesian(Mee(x.segment<6>(1)), mu, r, v);
  State8 y;
  y << x[0], r, v, x[7];
  return y;
}
inline State8 cartesian_state_to_mee(const State8& x, double mu) {
  State8 y;
  y << x[0], cartesian_to_mee(x.segment<3>(1), x.segment<3>(4), mu), x[7];
  return y;
}

// Plot helpers: periapsis and apoapsis radii, inclination.
struct ApsisRadii {
  double periapsis = 0.0, apoapsis = 0.0;  // apoapsis = inf for e >= 1
};
inline ApsisRadii apsis_radii_mee(const Mee& x) {
  const double e = std::hypot(x[1], x[2]);
  return {x[0] / (1.0 + e), e < 1.0 ? x[0] / (1.0 - e) : std::numeric_limits<double>::infinity()};
}
inline ApsisRadii apsis_radii(const Vec3& r, const Vec3& v, double mu) {
  const auto o = osculating_vectors<double>({r.x(), r.y(), r.z()}, {v.x(), v.y(), v.z()}, mu);
  const double e = Vec3(o.e.data()).norm(), p = Vec3(o.h.data()).squaredNorm() / mu;
  return {p / (1.0 + e), e < 1.0 ? p / (1.0 - e) : std::numeric_limits<double>::infinity()};
}
inline double inclination_mee(const Mee& x) { return 2.0 * std::atan(std::hypot(x[3], x[4])); }
inline double inclination(const Vec3& r, const Vec3& v) {
  const Vec3 hv = r.cross(v);
  return std::acos(std::clamp(hv.z() / hv.norm(), -1.0, 1.0));
}

}  // namespace spiral::problems::geo
