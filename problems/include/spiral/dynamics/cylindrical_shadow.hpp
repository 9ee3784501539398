// Maximum eclipse duration in a cylindrical shadow (thesis sec. 6.2): the beta angle, the
// circular-orbit duration, the shadow quartic and the Keplerian time spent in each shadow
// passage of an osculating orbit, with exact first and second derivatives in the state.
//
// Model (sec. 6.2.1): the Sun infinitely far along the unit vector s_hat, held fixed
// through a passage; the shadow is the half cylinder of radius R_B behind the body. A
// position r is in shadow when cos(zeta) = s_hat . r_hat < 0 and r sin(zeta) < R_B
// (eq. 6.7). The spacecraft coasts on its osculating Keplerian orbit.
//
// Non-singular form. The thesis writes the shadow condition in the true anomaly nu and the
// perifocal frame (eq. 6.16-6.22), whose derivatives are singular at e = 0 (eq. 6.27).
// Here it is written in the true longitude L and the equinoctial frame of the modified
// equinoctial elements (p, f, g, h, k) (eq. 2.14-2.15; retrograde factor +1):
//   s^2 = 1 + h^2 + k^2,  f_hat = [1 - k^2 + h^2, 2hk, -2k]/s^2,
//   g_hat = [2hk, 1 + k^2 - h^2, 2h]/s^2,   w_hat = [2k, -2h, 1 - h^2 - k^2]/s^2,
//   r = (p/q)(cos L f_hat + sin L g_hat),   q = 1 + f cos L + g sin L,
// so that, with b1 = s_hat . f_hat and b2 = s_hat . g_hat (eq. 6.18 in this frame),
//   cos(zeta) = c(L) = b1 cos L + b2 sin L                                   (eq. 6.19)
//   S(L) = R_B^2 q^2 + p^2 c^2 - p^2                                         (eq. 6.22)
// and r^2 sin^2(zeta) < R_B^2  <=>  p^2 (1 - c^2) < R_B^2 q^2  <=>  S > 0.
// Sign convention: IN SHADOW <=> c < 0 AND S > 0. S increases through 0 at an entry and
// decreases at an exit (L increases with time, dL/dt = sqrt(mu p) q^2/p^2 > 0), which is
// the thesis' "S increasing for nu_entry" (sec. 6.2.4). For an orbit outside the body
// (r_per > R_B), S = R_B^2 q^2 - p^2 < 0 on the terminator c = 0, so passages begin and
// end only at roots of S on the night side c < 0.
//
// The roots (double): rotate to the perifocal frame by the longitude of periapsis
// varpi = atan2(g, f) (0 at e = 0), nu = L - varpi; cos(nu) solves the shadow quartic
// (eq. 6.23-6.24), which is S(nu) S(-nu)/p^4; each root gives +-nu, each candidate is
// polished by Newton on S(L) itself (unsquared, which also settles the +- ambiguity),
// kept when it converges with c < 0, and classified by the sign of dS/dL. The passages
// are checked (entries and exits alternate; the midpoint of each passage is in shadow and
// the midpoint of each gap sunlit); if that check fails, a sampled search with bisection
// replaces the quartic (ShadowPassages::sampled).
//
// The derivatives (scalar T = double, ad::Dual2, any jet with T::chain): each double root
// L0 is refined by two Newton steps on S(L) written over T, starting from the constant
// T(L0): at an exact root, the first step has the derivatives of the implicit root
// dL*/dx = -S_x/S_L, the second its second derivatives too (the Newton error is squared
// at each step: O(dx^2), then O(dx^4)). The passage time then follows from Kepler's
// equation in the eccentric longitude F (eq. 6.14-6.15, 6.25-6.26 equinoctially; no e,
// no varpi), smooth at f = g = 0.
//
// Cost: out of eclipse season (r_per sin|beta| >= R_B) one test, ~10 ns; in season one 4x4
// real eigenvalue problem and a few Newton steps per candidate, ~3 us in double; with
// ad::Dual2<11> ~20 us (two Newton steps per crossing, one Kepler evaluation per needed
// passage). No heap allocation.
//
// Limits: the durations are continuous where a passage appears (0 at a grazing orbit) but
// their derivatives grow like 1/(passage width) there (dS/dL -> 0 at the crossings);
// `current` jumps at the entry and exit (the thesis' per-stage charge). Two passages per
// orbit are handled (and `longest` would have a kink where they are equally long), but
// none turned up in 2e6 random draws (e up to 0.95, r_per down to R_B).
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

#include <spiral/dynamics/scalar.hpp>

namespace spiral::problems::geo {

namespace shadow_detail {

inline constexpr double kTwoPi = 2.0 * std::numbers::pi;

// x wrapped into [0, 2 pi).
inline double wrap_2pi(double x) {
  double w = std::fmod(x, kTwoPi);
  if (w < 0.0) w += kTwoPi;
  return w >= kTwoPi ? 0.0 : w;
}

}  // namespace shadow_detail

// ---------------------------------------------------------------------------------------
// Beta angle and the circular orbit (sec. 6.2.2).

// The Sun's beta angle between the orbit plane and the Sun, sin(beta) = w_hat . s_hat
// (eq. 6.9 in vector form; w_hat the unit orbit normal, s_hat the unit Sun direction).
template <class T>
T beta_angle(const std::array<T, 3>& w_hat, const std::array<T, 3>& s_hat) {
  return scalar::asin_t(w_hat[0] * s_hat[0] + w_hat[1] * s_hat[1] + w_hat[2] * s_hat[2]);
}

// The Sun's right ascension and declination from its direction (eq. 6.10; the thesis'
// eq. 6.10b reads tan(beta) for tan(delta)).
struct RaDec {
  double ra = 0.0, dec = 0.0;  // rad
};
inline RaDec sun_ra_dec(const std::array<double, 3>& s) {
  return {std::atan2(s[1], s[0]), std::atan2(s[2], std::hypot(s[0], s[1]))};
}

// eq. 6.9: sin(beta) = cos(dec) sin(i) sin(raan - ra) + sin(dec) cos(i).
inline double beta_angle_ra_dec(double inclination, double raan, double ra_sun, double dec_sun) {
  return std::asin(std::cos(dec_sun) * std::sin(inclination) * std::sin(raan - ra_sun) +
                   std::sin(dec_sun) * std::cos(inclination));
}

// Eclipse duration of a circular orbit of radius r at beta angle beta (eq. 6.11-6.12):
//   dt = acos(sqrt(1 - (R_B/r)^2) / cos(beta)) P/pi,  P = 2 pi sqrt(r^3/mu),
// 0 when |cos(beta)| <= sqrt(1 - (R_B/r)^2) (the orbit misses the shadow) and P/2 for
// r <= R_B. Time in the unit of mu.
inline double circular_eclipse_duration(double r, double beta, double R_B, double mu) {
  const double period = 2.0 * std::numbers::pi * std::sqrt(r * r * r / mu);  // eq. 6.12
  const double x = std::sqrt(std::max(0.0, 1.0 - (R_B / r) * (R_B / r)));
  const double cb = std::abs(std::cos(beta));
  if (cb <= x) return 0.0;
  return std::acos(x / cb) * period / std::numbers::pi;  // eq. 6.11
}

// ---------------------------------------------------------------------------------------
// The shadow quartic (sec. 6.2.4).

// Coefficients {alpha_1, ..., alpha_5} of S = alpha_1 x^4 + alpha_2 x^3 + alpha_3 x^2 +
// alpha_4 x + alpha_5 in x = cos(nu) (eq. 6.23-6.24), alpha = R_B/p, beta1 = s.P, beta2 =
// s.Q (eq. 6.18). It is S(nu) S(-nu)/p^4 of eq. 6.22: with S = U + V sin(nu), U =
// p^2[alpha^2 (1 + e x)^2 + (b1^2 - b2^2) x^2 + b2^2 - 1], V = 2 p^2 b1 b2 x, the product
// is U^2 - V^2 (1 - x^2).
inline std::array<double, 5> shadow_quartic(double alpha, double e, double beta1, double beta2) {
  const double a2 = alpha * alpha, a4 = a2 * a2, e2 = e * e;
  const double b1s = beta1 * beta1, b2s = beta2 * beta2, d = b2s - b1s, o = 1.0 - b2s;
  return {a4 * e2 * e2 - 2.0 * a2 * e2 * d + (b1s + b2s) * (b1s + b2s),           // eq. 6.24b
          4.0 * a4 * e2 * e - 4.0 * a2 * e * d,                                    // eq. 6.24c
          6.0 * a4 * e2 - 2.0 * a2 * d - 2.0 * a2 * e2 * o + 2.0 * d * o - 4.0 * b2s * b1s,  // eq. 6.24d
          4.0 * a4 * e - 4.0 * a2 * e * o,                                         // eq. 6.24e
          a4 - 2.0 * a2 * o + o * o};                                              // eq. 6.24f
}

// The quartic and its derivative at x (Horner).
inline double quartic_value(const std::array<double, 5>& a, double x, double* dx = nullptr) {
  double v = a[0], d = 0.0;
  for (int i = 1; i < 5; ++i) {
    d = d * x + v;
    v = v * x + a[static_cast<std::size_t>(i)];
  }
  if (dx) *dx = d;
  return v;
}

namespace shadow_detail {

// Eigenvalues of the companion matrix of the monic x^n + c[0] x^(n-1) + ... + c[n-1],
// kept when |imag| <= im_tol; appended to out (n <= 4).
template <int N>
void companion_roots(const double* c, double im_tol, std::array<double, 4>& out, int& count) {
  Eigen::Matrix<double, N, N> m = Eigen::Matrix<double, N, N>::Zero();
  for (int j = 0; j < N; ++j) m(0, j) = -c[j];
  for (int i = 1; i < N; ++i) m(i, i - 1) = 1.0;
  // Eigen's default of 40 n QR iterations in all fails on ~2% of the symmetric cases (Sun
  // on the apse line or along Q: beta1 beta2 = 0, the quartic a square with double roots);
  // 250 n failed on 1 of 4e5 such draws and the transpose then on none; the sampled
  // search is a third chance.
  Eigen::EigenSolver<Eigen::Matrix<double, N, N>> es;
  es.setMaxIterations(250 * N);
  es.compute(m, false);
  if (es.info() != Eigen::Success) es.compute(m.transpose(), false);
  if (es.info() != Eigen::Success) return;
  const auto& ev = es.eigenvalues();
  for (int i = 0; i < N; ++i)
    if (std::abs(ev[i].imag()) <= im_tol) out[static_cast<std::size_t>(count++)] = ev[i].real();
}

// Candidate real roots of the quartic: companion eigenvalues with |imag| <= im_tol (a
// double root comes out as a pair with |imag| ~ sqrt(eps)), after dropping leading
// coefficients below 1e-10 of the largest (their roots are huge, far outside [-1, 1]),
// each polished by Newton on the full quartic while |quartic| decreases.
inline int quartic_candidates(const std::array<double, 5>& a, double im_tol, std::array<double, 4>& out) {
  double scale = 0.0;
  for (double v : a) scale = std::max(scale, std::abs(v));
  int count = 0;
  if (scale == 0.0) return 0;
  int lead = 0;
  while (lead < 4 && std::abs(a[static_cast<std::size_t>(lead)]) <= 1e-10 * scale) ++lead;
  const int n = 4 - lead;
  std::array<double, 4> c{};
  for (int j = 0; j < n; ++j)
    c[static_cast<std::size_t>(j)] =
        a[static_cast<std::size_t>(lead + 1 + j)] / a[static_cast<std::size_t>(lead)];
  switch (n) {
    case 4: companion_roots<4>(c.data(), im_tol, out, count); break;
    case 3: companion_roots<3>(c.data(), im_tol, out, count); break;
    case 2: companion_roots<2>(c.data(), im_tol, out, count); break;
    case 1: out[static_cast<std::size_t>(count++)] = -c[0]; break;
    default: break;
  }
  for (int i = 0; i < count; ++i) {
    double& x = out[static_cast<std::size_t>(i)];
    double d = 0.0, v = quartic_value(a, x, &d);
    for (int it = 0; it < 8 && v != 0.0 && d != 0.0; ++it) {
      const double xn = x - v / d;
      double dn = 0.0;
      const double vn = quartic_value(a, xn, &dn);
      if (!(std::abs(vn) < std::abs(v))) break;
      x = xn, v = vn, d = dn;
    }
  }
  return count;
}

}  // namespace shadow_detail

// Real roots of the shadow quartic (coefficients as from shadow_quartic) in [-1, 1],
// ascending: companion-matrix eigenvalues (degree reduced when the leading coefficients
// vanish), polished by Newton; an eigenvalue pair with |imag| <= 1e-7 counts as real (a
// double root, to ~1e-8). Returns the number of roots (<= 4).
inline int shadow_quartic_roots(const std::array<double, 5>& a, std::array<double, 4>& roots) {
  std::array<double, 4> cand{};
  const int nc = shadow_detail::quartic_candidates(a, 1e-7, cand);
  int n = 0;
  for (int i = 0; i < nc; ++i) {
    const double x = cand[static_cast<std::size_t>(i)];
    if (x >= -1.0 - 1e-12 && x <= 1.0 + 1e-12) roots[static_cast<std::size_t>(n++)] = std::clamp(x, -1.0, 1.0);
  }
  std::sort(roots.begin(), roots.begin() + n);
  return n;
}

// ---------------------------------------------------------------------------------------
// The shadow function in the true longitude (over T).

// b1 = s_hat . f_hat, b2 = s_hat . g_hat (eq. 6.18 in the equinoctial frame). s_hat is
// used as given (a unit vector from the caller); derivatives in its components are those
// of these formulas.
template <class T>
void equinoctial_sun_components(const T& h, const T& k, const std::array<T, 3>& s_hat, T& b1, T& b2) {
  const T hh = h * h, kk = k * k, twohk = 2.0 * (h * k);
  const T is2 = 1.0 / (1.0 + hh + kk);
  b1 = (s_hat[0] * (1.0 - kk + hh) + s_hat[1] * twohk - s_hat[2] * (2.0 * k)) * is2;
  b2 = (s_hat[0] * twohk + s_hat[1] * (1.0 + kk - hh) + s_hat[2] * (2.0 * h)) * is2;
}

// S(L) = R_B^2 q^2 + p^2 c^2 - p^2 (eq. 6.22 in L) and dS/dL = 2 R_B^2 q q' + 2 p^2 c c',
// q' = -f sin L + g cos L, c' = -b1 sin L + b2 cos L; cos_zeta: c(L) (eq. 6.19).
template <class T>
T shadow_function(const T& p, const T& f, const T& g, const T& b1, const T& b2, double R_B, const T& L,
                  T* dS_dL = nullptr, T* cos_zeta = nullptr) {
  T sL, cL;
  scalar::sincos(L, sL, cL);
  const T q = 1.0 + f * cL + g * sL, c = b1 * cL + b2 * sL;
  const T pp = p * p, RR = T(R_B * R_B);
  if (dS_dL) *dS_dL = 2.0 * (RR * (q * (g * cL - f * sL)) + pp * (c * (b2 * cL - b1 * sL)));
  if (cos_zeta) *cos_zeta = c;
  return RR * (q * q) + pp * (c * c - 1.0);
}

// Two Newton steps on S(L) over T from the double root L0 (see the top): the root with
// exact value, gradient and Hessian in (p, f, g, b1, b2) and through them in the state.
template <class T>
T refine_shadow_crossing(const T& p, const T& f, const T& g, const T& b1, const T& b2, double R_B, double L0) {
  T L = T(L0);
  for (int step = 0; step < 2; ++step) {
    T dS;
    const T S = shadow_function(p, f, g, b1, b2, R_B, L, &dS);
    L = L - S / dS;
  }
  return L;
}

// The mean longitude lambda at true longitude L (eq. 6.25-6.26 equinoctially). The
// eccentric longitude F = E + varpi follows from the Broucke-Cefola relations
//   X1 = a[(1 - g^2 bc) cos F + f g bc sin F - f],  Y1 = a[(1 - f^2 bc) sin F + f g bc cos F - g]
// with X1 = r cos L, Y1 = r sin L, bc = 1/(1 + eta), eta = sqrt(1 - f^2 - g^2): the matrix
// [[1 - g^2 bc, f g bc], [f g bc, 1 - f^2 bc]] has determinant 1 - e^2 bc = eta, so
//   cos F = f + eta [(1 - f^2 bc) cos L - f g bc sin L]/q,
//   sin F = g + eta [(1 - g^2 bc) sin L - f g bc cos L]/q     (r/(a eta) = eta/q).
// F = L + atan2(sin(F - L), cos(F - L)), continuous in L (F - L = E - nu), and Kepler's
// equation M = E - e sin E is lambda = F - f sin F + g cos F.
template <class T>
T mean_longitude(const T& f, const T& g, const T& L) {
  using std::sqrt;
  T sL, cL;
  scalar::sincos(L, sL, cL);
  const T eta = sqrt(1.0 - f * f - g * g), bc = 1.0 / (1.0 + eta), fgbc = f * g * bc;
  const T eq = eta / (1.0 + f * cL + g * sL);
  const T cF = f + eq * ((1.0 - f * f * bc) * cL - fgbc * sL);
  const T sF = g + eq * ((1.0 - g * g * bc) * sL - fgbc * cL);
  const T F = L + scalar::atan2_t(sF * cL - cF * sL, cF * cL + sF * sL);
  return F - f * sF + g * cF;
}

// Keplerian time from true longitude L1 to L2 >= L1 (L2 unwrapped: L1 < L2 < L1 + 2 pi):
// (lambda2 - lambda1)/n, n = sqrt(mu/a^3) = sqrt(mu/p^3) eta^3 (eq. 6.14-6.15).
template <class T>
T time_between_longitudes(const T& p, const T& f, const T& g, const T& L1, const T& L2, double mu) {
  using std::sqrt;
  const T eta2 = 1.0 - f * f - g * g;
  const T inv_n = sqrt(p * p * p / mu) / (eta2 * sqrt(eta2));
  return (mean_longitude(f, g, L2) - mean_longitude(f, g, L1)) * inv_n;
}

// ---------------------------------------------------------------------------------------
// The passages of an orbit through the shadow (double).

// One passage: the true longitudes of entry (in [0, 2 pi)) and exit (entry < exit <
// entry + 2 pi: reached after the entry going forward in L), and its duration.
struct ShadowPassage {
  double entry = 0.0, exit = 0.0;  // rad
  double duration = 0.0;           // the time unit of mu (0 if not computed)
};

// At most two passages (S is of degree 2 in (cos L, sin L): at most four roots a turn).
struct ShadowPassages {
  std::array<ShadowPassage, 2> passage{};
  int count = 0;
  bool sampled = false;  // the quartic's roots failed the check; found by sampling
};

namespace shadow_detail {

struct OrbitShadow {
  double p, f, g, b1, b2, R_B;
  double S(double L, double* dS = nullptr, double* c = nullptr) const {
    return shadow_function(p, f, g, b1, b2, R_B, L, dS, c);
  }
  bool in_shadow(double L) const {
    double c = 0.0;
    const double s = S(L, nullptr, &c);
    return c < 0.0 && s > 0.0;
  }
  // Newton on S from L (steps limited to 0.2 rad); true and the root in L if it converged
  // to a night-side root (c < 0) with a nonzero slope; slope: dS/dL there.
  bool polish(double& L, double& slope) const {
    const double tol = 1e-10 * p * p;
    double last = std::numeric_limits<double>::infinity();
    for (int it = 0; it < 60; ++it) {
      double d = 0.0;
      const double s = S(L, &d);
      if (d == 0.0) return false;
      const double step = std::clamp(s / d, -0.2, 0.2);
      // Converged, or stalled at the rounding of S (a slowly crossed root: S' small).
      if (std::abs(step) < 1e-15 || (std::abs(step) >= last && std::abs(s) <= tol)) break;
      L -= step;
      last = std::abs(step);
      if (it == 59) return false;
    }
    double c = 0.0;
    const double s = S(L, &slope, &c);
    return std::abs(s) <= tol && c < 0.0 && slope != 0.0;
  }
};

struct Crossing {
  double L;     // in [0, 2 pi)
  double slope; // dS/dL: > 0 entry, < 0 exit
};

// Pairs sorted crossings into passages; false if entries and exits do not alternate or
// the midpoints disagree with the direct test.
inline bool pair_crossings(const OrbitShadow& o, const std::array<Crossing, 8>& x, int n, ShadowPassages& out) {
  out.count = 0;
  if (n == 0) return !o.in_shadow(std::atan2(-o.b2, -o.b1));  // the anti-Sun longitude, c minimal
  if (n % 2 != 0 || n > 4) return false;
  const int first = x[0].slope > 0.0 ? 0 : 1;  // index of the first entry
  for (int j = 0; j < n; j += 2) {
    const Crossing& en = x[static_cast<std::size_t>((first + j) % n)];
    const Crossing& ex = x[static_cast<std::size_t>((first + j + 1) % n)];
    if (!(en.slope > 0.0) || !(ex.slope < 0.0)) return false;
    ShadowPassage& ps = out.passage[static_cast<std::size_t>(out.count++)];
    ps.entry = en.L;
    ps.exit = en.L + wrap_2pi(ex.L - en.L);
    if (!o.in_shadow(0.5 * (ps.entry + ps.exit))) return false;
    const Crossing& next = x[static_cast<std::size_t>((first + j + 2) % n)];
    if (o.in_shadow(ps.exit + 0.5 * wrap_2pi(next.L - ex.L))) return false;
  }
  return true;
}

// Sorts crossings by L and drops duplicates (within 1e-9 rad, cyclically).
inline int sort_unique(std::array<Crossing, 8>& x, int n) {
  std::sort(x.begin(), x.begin() + n, [](const Crossing& a, const Crossing& b) { return a.L < b.L; });
  int m = 0;
  for (int i = 0; i < n; ++i) {
    const Crossing& c = x[static_cast<std::size_t>(i)];
    if (m > 0 && c.L - x[static_cast<std::size_t>(m - 1)].L < 1e-9) continue;
    x[static_cast<std::size_t>(m++)] = c;
  }
  if (m > 1 && x[0].L + kTwoPi - x[static_cast<std::size_t>(m - 1)].L < 1e-9) --m;
  return m;
}

// The fallback: the direct test at 1440 longitudes, bisection of each change of state,
// Newton on S to finish. Misses passages shorter than ~2 pi/1440 rad.
inline int sampled_crossings(const OrbitShadow& o, std::array<Crossing, 8>& x) {
  constexpr int kSamples = 1440;
  int n = 0;
  bool prev = o.in_shadow(0.0);
  for (int i = 1; i <= kSamples && n < 8; ++i) {
    double lo = kTwoPi * (i - 1) / kSamples, hi = kTwoPi * i / kSamples;
    const bool cur = o.in_shadow(hi);
    if (cur == prev) continue;
    for (int it = 0; it < 60; ++it) {
      const double mid = 0.5 * (lo + hi);
      (o.in_shadow(mid) == prev ? lo : hi) = mid;
    }
    double L = 0.5 * (lo + hi), slope = 0.0;
    double Lp = L;
    if (!o.polish(Lp, slope) || std::abs(Lp - L) > 1e-6) o.S(L, &slope);
    else L = Lp;
    x[static_cast<std::size_t>(n++)] = {wrap_2pi(L), cur ? std::abs(slope) : -std::abs(slope)};
    prev = cur;
  }
  return n;
}

}  // namespace shadow_detail

// The shadow passages of the osculating orbit (p, f, g, h, k) for the Sun direction s_hat
// and body radius R_B (same length unit as p); durations with mu if mu > 0. Meant for an
// ellipse outside the body (p/(1 + e) > R_B; otherwise the orbit's dive into the body is
// not treated); none for a non-elliptic orbit (e >= 1 or p <= 0), so that an optimizer's
// wild iterate gets 0 rather than NaN.
inline ShadowPassages shadow_passages(double p, double f, double g, double h, double k,
                                      const std::array<double, 3>& s_hat, double R_B, double mu = 0.0) {
  using namespace shadow_detail;
  ShadowPassages out;
  const double e = std::hypot(f, g);
  if (!(e < 1.0) || !(p > 0.0)) return out;
  OrbitShadow o{p, f, g, 0.0, 0.0, R_B};
  equinoctial_sun_components(h, k, s_hat, o.b1, o.b2);
  // No eclipse unless r_per sin|beta| < R_B: S > 0 needs p^2 (1 - c^2) < R_B^2 q^2 and c^2
  // <= b1^2 + b2^2 = cos^2(beta). (An exact necessary condition, used instead of eq. 6.20.)
  const double sin2beta = 1.0 - (o.b1 * o.b1 + o.b2 * o.b2);
  const double r_per = p / (1.0 + e);
  if (sin2beta > 0.0 && r_per * r_per * sin2beta >= R_B * R_B) return out;

  // The quartic in cos(nu), nu = L - varpi (eq. 6.23-6.24) with beta1 = s.P, beta2 = s.Q.
  const double varpi = e > 0.0 ? std::atan2(g, f) : 0.0;
  const double cw = std::cos(varpi), sw = std::sin(varpi);
  const double beta1 = cw * o.b1 + sw * o.b2, beta2 = -sw * o.b1 + cw * o.b2;
  const std::array<double, 5> a = shadow_quartic(R_B / p, e, beta1, beta2);
  // Generous: a candidate that is no root of S is rejected by the Newton polish.
  std::array<double, 4> cand{};
  const int nc = quartic_candidates(a, 1e-3, cand);
  std::array<Crossing, 8> x{};
  int n = 0;
  for (int i = 0; i < nc; ++i) {
    const double xi = cand[static_cast<std::size_t>(i)];
    if (xi < -1.01 || xi > 1.01) continue;
    const double nu = std::acos(std::clamp(xi, -1.0, 1.0));
    for (double sgn : {1.0, -1.0}) {
      double L = varpi + sgn * nu, slope = 0.0;
      if (o.polish(L, slope)) x[static_cast<std::size_t>(n++)] = {wrap_2pi(L), slope};
    }
  }
  n = sort_unique(x, n);
  if (!pair_crossings(o, x, n, out)) {
    n = sort_unique(x, sampled_crossings(o, x));
    out.sampled = true;
    if (!pair_crossings(o, x, n, out)) out.count = 0;
  }
  if (mu > 0.0)
    for (int i = 0; i < out.count; ++i) {
      ShadowPassage& ps = out.passage[static_cast<std::size_t>(i)];
      ps.duration = time_between_longitudes(p, f, g, ps.entry, ps.exit, mu);
    }
  return out;
}

// ---------------------------------------------------------------------------------------
// The eclipse duration of a stage (sec. 6.2.5).

template <class T>
struct ShadowDuration {
  T current = T(0.0);  // the passage whose shadow holds the position at L; 0 if sunlit
  T longest = T(0.0);  // the orbit's longest passage; 0 if none (out of eclipse season)
  bool in_shadow = false;
  int passages = 0;
};

// Delta t_eclipse,k of eq. 6.6 on the osculating orbit (p, f, g, h, k) at true longitude L,
// Sun direction s_hat (unit; used as given), body radius R_B, in the units of mu (lengths
// as p, time as mu's). `current` is the whole passage's duration (entry to exit), as the
// thesis charges each stage of a passage; it is piecewise constant in L (jumps at entry and
// exit), so its L-derivative is 0. Exact first and second derivatives over T.
template <class T>
ShadowDuration<T> cylindrical_eclipse_duration(const T& p, const T& f, const T& g, const T& h, const T& k,
                                               const T& L, const std::array<T, 3>& s_hat, double R_B,
                                               double mu) {
  using scalar::val;
  using shadow_detail::kTwoPi;
  ShadowDuration<T> out;
  const ShadowPassages ps = shadow_passages(val(p), val(f), val(g), val(h), val(k),
                                            {val(s_hat[0]), val(s_hat[1]), val(s_hat[2])}, R_B, mu);
  out.passages = ps.count;
  if (ps.count == 0) return out;
  int current = -1, longest = 0;
  for (int i = 0; i < ps.count; ++i) {
    const ShadowPassage& pi = ps.passage[static_cast<std::size_t>(i)];
    if (shadow_detail::wrap_2pi(val(L) - pi.entry) < pi.exit - pi.entry) current = i;
    if (pi.duration > ps.passage[static_cast<std::size_t>(longest)].duration) longest = i;
  }
  out.in_shadow = current >= 0;
  if constexpr (scalar::is_double_v<T>) {
    out.longest = ps.passage[static_cast<std::size_t>(longest)].duration;
    if (current >= 0) out.current = ps.passage[static_cast<std::size_t>(current)].duration;
  } else {
    T b1, b2;
    equinoctial_sun_components(h, k, s_hat, b1, b2);
    const auto duration = [&](const ShadowPassage& pi) {
      // S is 2 pi-periodic: the unwrapped exit refines in place.
      const T L1 = refine_shadow_crossing(p, f, g, b1, b2, R_B, pi.entry);
      const T L2 = refine_shadow_crossing(p, f, g, b1, b2, R_B, pi.exit);
      return time_between_longitudes(p, f, g, L1, L2, mu);
    };
    out.longest = duration(ps.passage[static_cast<std::size_t>(longest)]);
    if (current == longest) out.current = out.longest;
    else if (current >= 0) out.current = duration(ps.passage[static_cast<std::size_t>(current)]);
  }
  return out;
}

// The double entry and exit longitudes of the orbit's passages (for plots and reports).
inline ShadowPassages shadow_entry_exit(double p, double f, double g, double h, double k,
                                        const std::array<double, 3>& s_hat, double R_B, double mu) {
  return shadow_passages(p, f, g, h, k, s_hat, R_B, mu);
}

}  // namespace spiral::problems::geo
