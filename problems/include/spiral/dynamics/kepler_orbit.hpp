// A body on a two-body (Kepler) orbit about the central body: its position, velocity
// and acceleration at a time, and as a jet of a time jet (value, gradient and Hessian
// exact). Used for the Moon (Table 4.2, eq. 4.14d-4.15) and for the Sun (sec. 5.3.2:
// the Earth's heliocentric Keplerian motion, seen from the Earth) in the third-body
// accelerations (geocentric.hpp) and the shadow model (eclipse.hpp).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <spiral/astro/elements.hpp>
#include <spiral/dynamics/scalar.hpp>

namespace spiral::problems::geo {

struct KeplerKinematics {
  Eigen::Vector3d r, v, a;     // position, velocity, acceleration -mu r/|r|^3
  Eigen::Vector3d g, gd, gdd;  // indirect term g = r/|r|^3 (eq. 4.14d) and its time derivatives
};

struct KeplerOrbit {
  // Elements (nondimensional lengths, radians) at t_elements.
  double a = 1.0, e = 0.0, i = 0.0, raan = 0.0, argp = 0.0, M0 = 0.0;
  // Gravitational parameter of the relative two-body orbit: mu_earth +
  // mu_moon (the Earth-Moon relative motion), nondimensional.
  double mu = 1.0;
  // Epoch of the elements on the caller's nondimensional time axis.
  double t_elements = 0.0;
  // Derived by init(): mean motion and perifocal unit vectors P, Q.
  double n = 1.0;
  Eigen::Vector3d P = Eigen::Vector3d::UnitX(), Q = Eigen::Vector3d::UnitY();

  void init() {
    if (!(a > 0.0) || !(e >= 0.0 && e < 1.0) || !(mu > 0.0))
      throw std::invalid_argument("KeplerOrbit: needs a > 0, 0 <= e < 1, mu > 0");
    n = std::sqrt(mu / (a * a * a));
    const double cO = std::cos(raan), sO = std::sin(raan), cw = std::cos(argp),
                 sw = std::sin(argp), ci = std::cos(i), si = std::sin(i);
    P = {cO * cw - sO * sw * ci, sO * cw + cO * sw * ci, sw * si};
    Q = {-cO * sw - sO * cw * ci, -sO * sw + cO * cw * ci, cw * si};
  }

  static KeplerOrbit from_elements(double a, double e, double i, double raan, double argp,
                                 double M0, double mu, double t_elements) {
    KeplerOrbit o;
    o.a = a;
    o.e = e;
    o.i = i;
    o.raan = raan;
    o.argp = argp;
    o.M0 = M0;
    o.mu = mu;
    o.t_elements = t_elements;
    o.init();
    return o;
  }

  // The orbit through the state (r, v) at t_elements (osculating elements; sec. 5.3.2:
  // the Sun and the Moon from their osculating elements at the reference epoch). P is
  // the unit eccentricity vector, Q = W x P with W = h/|h|; i, raan and argp are
  // filled for reports (argp and raan are 0 for an equatorial orbit, where they are
  // undefined). Needs an elliptic orbit with e > 1e-10 (P is undefined for a circle).
  static KeplerOrbit from_state(const Eigen::Vector3d& r, const Eigen::Vector3d& v, double mu,
                                double t_elements) {
    const double rn = r.norm(), v2 = v.squaredNorm(), rv = r.dot(v);
    const Eigen::Vector3d h = r.cross(v);
    const double inv_a = 2.0 / rn - v2 / mu;
    const Eigen::Vector3d ev = ((v2 - mu / rn) * r - rv * v) / mu;
    const double e = ev.norm();
    if (!(mu > 0.0) || !(inv_a > 0.0) || !(e > 1e-10 && e < 1.0) || !(h.norm() > 0.0))
      throw std::invalid_argument("KeplerOrbit::from_state: needs an elliptic, non-circular orbit and mu > 0");
    KeplerOrbit o;
    o.a = 1.0 / inv_a;
    o.e = e;
    o.mu = mu;
    o.t_elements = t_elements;
    o.n = std::sqrt(mu * inv_a * inv_a * inv_a);
    const Eigen::Vector3d W = h.normalized();
    o.P = ev / e;
    o.Q = W.cross(o.P);
    o.i = std::acos(std::clamp(W.z(), -1.0, 1.0));
    const Eigen::Vector3d node(-h.y(), h.x(), 0.0);  // e_z x h
    const double nn = node.norm();
    o.raan = nn > 0.0 ? std::atan2(node.y(), node.x()) : 0.0;
    o.argp = nn > 0.0 ? std::atan2(W.dot(node.cross(o.P)) / nn, node.dot(o.P) / nn) : std::atan2(o.P.y(), o.P.x());
    // Eccentric anomaly: e cos E = 1 - r/a, e sin E = r.v / sqrt(mu a).
    const double E = std::atan2(rv / std::sqrt(mu * o.a), 1.0 - rn * inv_a);
    o.M0 = E - e * std::sin(E);
    return o;
  }

  // Table 4.2: Earth-centred ICRF (equatorial) elements at 2000-01-01
  // 00:00:00 TDB. du_km/tu_s are the caller's units; t_elements_nd is that
  // epoch on the caller's nondimensional time axis.
  static KeplerOrbit table_4_2(double du_km, double tu_s, double mu_earth_km3s2,
                             double mu_moon_km3s2, double t_elements_nd) {
    const double gm_unit = du_km * du_km * du_km / (tu_s * tu_s);
    return from_elements(381218.68756119 / du_km, 0.06476694, 20.94024252 * kDeg,
                         12.23324045 * kDeg, 60.78357549 * kDeg, 140.74025588 * kDeg,
                         (mu_earth_km3s2 + mu_moon_km3s2) / gm_unit, t_elements_nd);
  }

  // Eccentric anomaly at time t with its sine and cosine: Kepler's equation
  // E - e sin E = M by Newton's method from the second-order series E = M +
  // e sin M (1 + e cos M). Newton converges
  // quadratically, the error after a correction dE being about e dE^2 /
  // (2 (1 - e)), so the loop stops once that is below 1e-17 (machine
  // precision for |E| <= pi), or when the corrections stop decreasing; two
  // iterations for the Moon. sin E and cos E of the last iterate are rotated
  // by the last correction (|dE| < 2e-8, so the third-order Taylor terms are
  // exact in double) instead of being recomputed.
  double eccentric_anomaly(double t, double& sE, double& cE) const {
    // M reduced to [-pi, pi] (std::remainder costs as much as a sine): the
    // reduction's rounding, ~|M| 1e-16, is that of M itself.
    double M = M0 + n * (t - t_elements);
    const double turns = M * (0.5 / kPi);
    // std::round, not a cast to an integer: that is undefined for a NaN or |turns| >= 2^63.
    M -= (2.0 * kPi) * std::round(turns);
    const double sM = std::sin(M), cM = std::cos(M);
    double E = M + e * sM * (1.0 + e * cM), last = std::numeric_limits<double>::infinity();
    for (int it = 0; it < 50; ++it) {
      sE = std::sin(E);
      cE = std::cos(E);
      const double dE = (E - e * sE - M) / (1.0 - e * cE);
      E -= dE;
      const double ad = std::fabs(dE);
      if (e * ad * ad <= 2e-17 * (1.0 - e) || ad >= last) {
        if (ad < 2e-8) {
          const double c = 1.0 - 0.5 * dE * dE, s = dE * (1.0 - dE * dE / 6.0);
          const double s1 = sE * c - cE * s, c1 = cE * c + sE * s;  // angle E - dE
          sE = s1;
          cE = c1;
        } else {
          sE = std::sin(E);
          cE = std::cos(E);
        }
        return E;
      }
      last = ad;
    }
    sE = std::sin(E);
    cE = std::cos(E);
    return E;
  }
  [[nodiscard]] double eccentric_anomaly(double t) const {
    double s, c;
    return eccentric_anomaly(t, s, c);
  }

  void state(double t, Eigen::Vector3d& r, Eigen::Vector3d& v) const {
    double sE, cE;
    eccentric_anomaly(t, sE, cE);
    const double b = a * std::sqrt(1.0 - e * e), ed = n / (1.0 - e * cE);  // dE/dt
    r = (a * (cE - e)) * P + (b * sE) * Q;
    v = (-a * sE * ed) * P + (b * cE * ed) * Q;
  }

  // Position, velocity, acceleration and the indirect term g = r/|r|^3 with
  // two time derivatives (closed form for two-body motion, r.a = -mu/|r|):
  //   g'  = v/|r|^3 - 3 r (r.v)/|r|^5
  //   g'' = a/|r|^3 - 6 v (r.v)/|r|^5 - 3 r (v.v + r.a)/|r|^5 + 15 r (r.v)^2/|r|^7
  [[nodiscard]] KeplerKinematics kinematics(double t) const {
    KeplerKinematics k;
    state(t, k.r, k.v);
    const double r2 = k.r.squaredNorm(), ir = 1.0 / std::sqrt(r2), ir2 = ir * ir;
    const double ir3 = ir2 * ir, ir5 = ir3 * ir2, ir7 = ir5 * ir2;
    const double rv = k.r.dot(k.v), vv = k.v.squaredNorm(), ra = -mu * ir;
    k.a = (-mu * ir3) * k.r;
    k.g = ir3 * k.r;
    k.gd = ir3 * k.v - (3.0 * rv * ir5) * k.r;
    k.gdd = ir3 * k.a - (6.0 * rv * ir5) * k.v +
            (-3.0 * (vv + ra) * ir5 + 15.0 * rv * rv * ir7) * k.r;
    return k;
  }

  // Position as a jet of the time jet t (value, gradient and Hessian
  // exact: r_m(t) = r + v d + a d^2/2 with d = t - value(t)).
  template <class T>
  void position(const T& t, std::array<T, 3>& rm) const {
    const KeplerKinematics k = kinematics(scalar::val(t));
    for (int c = 0; c < 3; ++c) rm[c] = scalar::time_function(t, k.r[c], k.v[c], k.a[c]);
  }
};

// The names of chapter 4, where the only such body was the Moon.
using MoonKinematics = KeplerKinematics;
using MoonOrbit = KeplerOrbit;

}  // namespace spiral::problems::geo
