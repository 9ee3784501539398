// The cylindrical shadow and the maximum eclipse duration (thesis sec. 6.2,
// dynamics/cylindrical_shadow.hpp): the beta angle (eq. 6.9-6.10), the squaring identity
// of the shadow quartic (eq. 6.22-6.24), the entry and exit longitudes against a
// brute-force search along the orbit with the direct test of eq. 6.7, the Keplerian
// durations against quadrature and eq. 6.11, and the first and second derivatives of the
// stage's duration against finite differences, circular orbits included.
#include <catch2/catch.hpp>

#include <spiral/dynamics/cylindrical_shadow.hpp>
#include <spiral/dynamics/dual2.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <iomanip>
#include <numbers>
#include <random>
#include <vector>

using namespace spiral;
using namespace spiral::problems;

namespace {

constexpr double kPi = std::numbers::pi, kTwoPi = 2.0 * std::numbers::pi;
constexpr double kMuMars = 42828.3, kRMars = 3389.9;         // km^3/s^2, km
constexpr double kMuEarth = 398600.4418, kREarth = 6378.137;  // km^3/s^2, km

struct Mee {
  double p, f, g, h, k;
};

// The equinoctial frame written independently of the module (eq. 2.15).
struct Frame {
  Eigen::Vector3d fh, gh, wh;
};
Frame frame(double h, double k) {
  const double s2 = 1.0 + h * h + k * k;
  return {Eigen::Vector3d(1.0 - k * k + h * h, 2.0 * h * k, -2.0 * k) / s2,
          Eigen::Vector3d(2.0 * h * k, 1.0 + k * k - h * h, 2.0 * h) / s2,
          Eigen::Vector3d(2.0 * k, -2.0 * h, 1.0 - h * h - k * k) / s2};
}
Eigen::Vector3d position(const Mee& o, double L) {
  const Frame fr = frame(o.h, o.k);
  const double r = o.p / (1.0 + o.f * std::cos(L) + o.g * std::sin(L));
  return r * (std::cos(L) * fr.fh + std::sin(L) * fr.gh);
}
// eq. 6.7 on the Cartesian position: cos(zeta) < 0 and r sin(zeta) = |r x s| < R_B.
bool direct_in_shadow(const Mee& o, double L, const Eigen::Vector3d& s, double R_B) {
  const Eigen::Vector3d r = position(o, L);
  return r.dot(s) < 0.0 && r.cross(s).norm() < R_B;
}

struct BruteCrossing {
  double L;
  bool entry;
};
// The direct test at n longitudes, each change of state bisected to 1e-13 rad.
std::vector<BruteCrossing> brute_crossings(const Mee& o, const Eigen::Vector3d& s, double R_B, int n = 20000) {
  std::vector<BruteCrossing> out;
  bool prev = direct_in_shadow(o, 0.0, s, R_B);
  for (int i = 1; i <= n; ++i) {
    double lo = kTwoPi * (i - 1) / n, hi = kTwoPi * i / n;
    const bool cur = direct_in_shadow(o, hi, s, R_B);
    if (cur == prev) continue;
    while (hi - lo > 1e-13) {
      const double mid = 0.5 * (lo + hi);
      (direct_in_shadow(o, mid, s, R_B) == prev ? lo : hi) = mid;
    }
    out.push_back({std::fmod(0.5 * (lo + hi), kTwoPi), cur});
    prev = cur;
  }
  return out;
}

double angle_diff(double a, double b) {
  const double d = std::remainder(a - b, kTwoPi);
  return std::abs(d);
}

Eigen::Vector3d random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n;
  Eigen::Vector3d v(n(rng), n(rng), n(rng));
  return v.normalized();
}
// An orbit of eccentricity e, random orientation (i in [0, 170] deg).
Mee random_orbit(std::mt19937_64& rng, double p, double e) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double varpi = kTwoPi * u(rng), raan = kTwoPi * u(rng), inc = u(rng) * 170.0 * kPi / 180.0;
  const double t = std::tan(0.5 * inc);
  return {p, e * std::cos(varpi), e * std::sin(varpi), t * std::cos(raan), t * std::sin(raan)};
}
std::array<double, 3> arr(const Eigen::Vector3d& v) { return {v[0], v[1], v[2]}; }

// The passage crossings of the module, as a flat list of (L in [0, 2 pi), entry?).
std::vector<BruteCrossing> module_crossings(const geo::ShadowPassages& ps) {
  std::vector<BruteCrossing> out;
  for (int i = 0; i < ps.count; ++i) {
    out.push_back({std::fmod(ps.passage[static_cast<std::size_t>(i)].entry, kTwoPi), true});
    out.push_back({std::fmod(ps.passage[static_cast<std::size_t>(i)].exit, kTwoPi), false});
  }
  return out;
}

// Worst distance between the brute-force and the module's crossings (each brute crossing
// to the module's crossing of the same kind nearest to it); infinity if the counts differ.
double crossing_error(const std::vector<BruteCrossing>& brute, const std::vector<BruteCrossing>& mod) {
  if (brute.size() != mod.size()) return HUGE_VAL;
  double worst = 0.0;
  for (const auto& b : brute) {
    double best = HUGE_VAL;
    for (const auto& m : mod)
      if (m.entry == b.entry) best = std::min(best, angle_diff(m.L, b.L));
    worst = std::max(worst, best);
  }
  return worst;
}

// r sin(zeta)/p on the night side: its minimum over L by sampling and golden section.
double min_rho_night(const Mee& o, const Eigen::Vector3d& s) {
  Mee unit = o;
  unit.p = 1.0;
  const auto rho = [&](double L) {
    const Eigen::Vector3d r = position(unit, L);
    return r.dot(s) < 0.0 ? r.cross(s).norm() : HUGE_VAL;
  };
  double best = HUGE_VAL, Lb = 0.0;
  for (int i = 0; i < 4000; ++i) {
    const double L = kTwoPi * i / 4000;
    if (rho(L) < best) best = rho(L), Lb = L;
  }
  double a = Lb - kTwoPi / 4000, b = Lb + kTwoPi / 4000;
  const double gr = 0.5 * (std::sqrt(5.0) - 1.0);
  for (int it = 0; it < 100; ++it) {
    const double c = b - gr * (b - a), d = a + gr * (b - a);
    (rho(c) < rho(d) ? b : a) = (rho(c) < rho(d) ? d : c);
  }
  return rho(0.5 * (a + b));
}

// dt/dL = r^2/h = p^2/(q^2 sqrt(mu p)) (Keplerian), composite Simpson on n intervals.
double quadrature_time(const Mee& o, double L1, double L2, double mu, int n = 20000) {
  const auto f = [&](double L) {
    const double q = 1.0 + o.f * std::cos(L) + o.g * std::sin(L);
    return o.p * o.p / (q * q * std::sqrt(mu * o.p));
  };
  const double hh = (L2 - L1) / n;
  double sum = f(L1) + f(L2);
  for (int i = 1; i < n; ++i) sum += (i % 2 ? 4.0 : 2.0) * f(L1 + i * hh);
  return sum * hh / 3.0;
}

}  // namespace

TEST_CASE("Beta angle: eq. 6.9 in right ascension and declination equals asin(w . s)", "[shadow]") {
  std::mt19937_64 rng(20240101);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0.0;
  for (int trial = 0; trial < 2000; ++trial) {
    const double inc = kPi * u(rng), raan = kTwoPi * u(rng);
    const Eigen::Vector3d w(std::sin(inc) * std::sin(raan), -std::sin(inc) * std::cos(raan), std::cos(inc));
    const Eigen::Vector3d s = random_unit(rng);
    const geo::RaDec rd = geo::sun_ra_dec(arr(s));  // eq. 6.10
    const double b_vec = geo::beta_angle(arr(w), arr(s));
    const double b_rd = geo::beta_angle_ra_dec(inc, raan, rd.ra, rd.dec);
    worst = std::max(worst, std::abs(b_vec - b_rd));
    // The MEE normal w_hat of eq. 2.15 is the same vector (h = tan(i/2) cos raan, ...).
    const Frame fr = frame(std::tan(0.5 * inc) * std::cos(raan), std::tan(0.5 * inc) * std::sin(raan));
    if (inc < 0.99 * kPi) CHECK((fr.wh - w).norm() < 1e-12);
  }
  // Both are asin of the same product computed two ways (~1e-16 each); asin amplifies by
  // 1/cos(beta), up to ~1e-8 for |beta| within 1e-8 of 90 deg, which random draws do
  // not reach: 1e-12 leaves room for cos(beta) down to 1e-4.
  INFO("beta angle max |eq. 6.9 - asin(w.s)| = " << worst);
  CHECK(worst < 1e-12);
}

TEST_CASE("Beta angle over Dual2: asin and acos by one chain step", "[shadow]") {
  using D3 = ad::Dual2<3>;
  const std::array<double, 3> w{0.36, -0.48, 0.8};  // unit
  const std::array<D3, 3> wd{D3(w[0]), D3(w[1]), D3(w[2])};
  const std::array<D3, 3> sd{D3::variable(0.6, 0), D3::variable(0.0, 1), D3::variable(0.8, 2)};
  const D3 b = geo::beta_angle(wd, sd);
  const double x = 0.36 * 0.6 + 0.8 * 0.8, cb = std::sqrt(1.0 - x * x);
  const D3 a = scalar::acos_t(wd[0] * sd[0] + wd[1] * sd[1] + wd[2] * sd[2]);
  // d asin(w.s)/ds = w/sqrt(1 - x^2), d^2 = w w^T x/(1 - x^2)^(3/2); acos: the negatives.
  for (int i = 0; i < 3; ++i) {
    CHECK(b.g[i] == Approx(w[static_cast<std::size_t>(i)] / cb).epsilon(1e-14));
    CHECK(a.g[i] == Approx(-w[static_cast<std::size_t>(i)] / cb).epsilon(1e-14));
    for (int j = 0; j < 3; ++j) {
      const double hij = w[static_cast<std::size_t>(i)] * w[static_cast<std::size_t>(j)] * x / (cb * cb * cb);
      CHECK(b.h(i, j) == Approx(hij).epsilon(1e-13));
      CHECK(a.h(i, j) == Approx(-hij).epsilon(1e-13));
    }
  }
  CHECK(b.v == Approx(std::asin(x)).epsilon(1e-15));
}

TEST_CASE("Kepler's equation: the equinoctial mean longitude is M + varpi of eq. 6.25-6.26", "[shadow]") {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0.0, worst_turn = 0.0;
  for (int trial = 0; trial < 20000; ++trial) {
    const double e = 0.9 * u(rng), varpi = kTwoPi * u(rng), L = 4.0 * kPi * (u(rng) - 0.5);
    const double f = e * std::cos(varpi), g = e * std::sin(varpi), nu = L - varpi;
    const double sE = std::sin(nu) * std::sqrt(1.0 - e * e) / (1.0 + e * std::cos(nu));  // eq. 6.25a
    const double cE = (e + std::cos(nu)) / (1.0 + e * std::cos(nu));                     // eq. 6.25b
    const double E = std::atan2(sE, cE);                                                 // eq. 6.25c
    const double M = E - e * std::sin(E);                                                // eq. 6.26
    const double lam = geo::mean_longitude(f, g, L);
    worst = std::max(worst, angle_diff(lam, M + varpi));
    // Continuous in L: one turn in L is one turn in lambda.
    worst_turn = std::max(worst_turn, std::abs(geo::mean_longitude(f, g, L + kTwoPi) - lam - kTwoPi));
  }
  // Angles of size < 4 pi from O(1) terms: rounding ~1e-15; 1e-13 (e <= 0.9: eq. 6.25
  // loses ~1/(1 - e) near apoapsis, 10x).
  INFO("max |lambda - (M + varpi)| " << worst << ", max turn error " << worst_turn);
  CHECK(worst < 1e-13);
  CHECK(worst_turn < 1e-13);
}

TEST_CASE("Circular eclipse duration (eq. 6.11): limits", "[shadow]") {
  const double r = 20000.0, P = kTwoPi * std::sqrt(r * r * r / kMuMars);
  // beta = 0: half-angle asin(R_B/r) of the shadow seen from the centre, exactly.
  CHECK(geo::circular_eclipse_duration(r, 0.0, kRMars, kMuMars) ==
        Approx(2.0 * std::asin(kRMars / r) / kTwoPi * P).epsilon(1e-14));
  // The limit beta: cos(beta) = sqrt(1 - (R/r)^2) and beyond, no eclipse.
  const double bmax = std::acos(std::sqrt(1.0 - (kRMars / r) * (kRMars / r)));
  CHECK(geo::circular_eclipse_duration(r, bmax + 1e-9, kRMars, kMuMars) == 0.0);
  CHECK(geo::circular_eclipse_duration(r, -bmax - 1e-9, kRMars, kMuMars) == 0.0);
  CHECK(geo::circular_eclipse_duration(r, bmax - 1e-6, kRMars, kMuMars) > 0.0);
  CHECK(geo::circular_eclipse_duration(0.5 * kRMars, 0.3, kRMars, kMuMars) ==
        Approx(0.5 * kTwoPi * std::sqrt(std::pow(0.5 * kRMars, 3) / kMuMars)).epsilon(1e-14));
}

TEST_CASE("Shadow quartic: p^4 quartic(cos nu) = S(nu) S(-nu) of eq. 6.22", "[shadow]") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0.0;
  for (int trial = 0; trial < 20000; ++trial) {
    const double p = 10000.0 + 90000.0 * u(rng), R = kRMars, e = 0.95 * u(rng);
    const double th = kTwoPi * u(rng), rb = u(rng);  // (beta1, beta2) in the unit disk
    const double b1 = rb * std::cos(th), b2 = rb * std::sin(th), nu = kTwoPi * u(rng);
    const auto S = [&](double v) {  // eq. 6.22
      const double c = b1 * std::cos(v) + b2 * std::sin(v);
      return R * R * (1.0 + e * std::cos(v)) * (1.0 + e * std::cos(v)) + p * p * c * c - p * p;
    };
    const auto a = geo::shadow_quartic(R / p, e, b1, b2);
    const double lhs = geo::quartic_value(a, std::cos(nu)), rhs = S(nu) * S(-nu) / (p * p * p * p);
    worst = std::max(worst, std::abs(lhs - rhs));
  }
  // Both sides are sums of O(1) terms (|alpha_i| < 20, |S/p^2| < 2): rounding ~1e-15.
  INFO("quartic identity max abs error = " << worst);
  CHECK(worst < 1e-13);
}

TEST_CASE("Shadow quartic roots: known roots, a double root and a vanishing leading coefficient", "[shadow]") {
  const auto poly = [](std::array<double, 4> r, double lead) {  // lead * prod (x - r_i)
    std::array<double, 5> a{lead, 0, 0, 0, 0};
    std::array<double, 5> c{1, 0, 0, 0, 0};  // coefficients high to low, degree grows
    int deg = 0;
    for (double ri : r) {
      std::array<double, 5> n{};
      for (int i = 0; i <= deg; ++i) {
        n[static_cast<std::size_t>(i)] += c[static_cast<std::size_t>(i)];
        n[static_cast<std::size_t>(i + 1)] -= ri * c[static_cast<std::size_t>(i)];
      }
      c = n, ++deg;
    }
    for (int i = 0; i < 5; ++i) a[static_cast<std::size_t>(i)] = lead * c[static_cast<std::size_t>(i)];
    return a;
  };
  std::array<double, 4> roots{};
  {
    const int n = geo::shadow_quartic_roots(poly({-0.9, -0.2, 0.35, 3.0}, 0.7), roots);
    REQUIRE(n == 3);  // 3.0 is outside [-1, 1]
    CHECK(roots[0] == Approx(-0.9).margin(1e-14));
    CHECK(roots[1] == Approx(-0.2).margin(1e-14));
    CHECK(roots[2] == Approx(0.35).margin(1e-14));
  }
  {
    // A double root (the symmetric case beta2 = 0: the quartic is a square): found to
    // ~sqrt(eps) = 1e-8, as a pair.
    const int n = geo::shadow_quartic_roots(poly({0.4, 0.4, -0.6, -0.6}, 1.0), roots);
    REQUIRE(n == 4);
    for (int i = 0; i < 2; ++i) CHECK(roots[static_cast<std::size_t>(i)] == Approx(-0.6).margin(1e-7));
    for (int i = 2; i < 4; ++i) CHECK(roots[static_cast<std::size_t>(i)] == Approx(0.4).margin(1e-7));
  }
  {
    // A cubic: the leading coefficient is exactly 0.
    std::array<double, 5> a = poly({0.1, -0.5, 0.8, 0.0}, 1.0);  // x (x-0.1)(x+0.5)(x-0.8)
    const std::array<double, 5> cubic{0.0, a[0], a[1], a[2], a[3]};  // divided by x
    const int n = geo::shadow_quartic_roots(cubic, roots);
    REQUIRE(n == 3);
    CHECK(roots[0] == Approx(-0.5).margin(1e-14));
    CHECK(roots[1] == Approx(0.1).margin(1e-14));
    CHECK(roots[2] == Approx(0.8).margin(1e-14));
  }
}

TEST_CASE("Shadow entry and exit against a brute-force search along the orbit", "[shadow]") {
  std::mt19937_64 rng(424242);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst = 0.0;
  int with_eclipse = 0, without = 0, grazing = 0, near_miss = 0, sampled = 0, densified = 0;
  const auto check_case = [&](const Mee& o, const Eigen::Vector3d& s, double R_B, double mu) {
    const geo::ShadowPassages ps = geo::shadow_entry_exit(o.p, o.f, o.g, o.h, o.k, arr(s), R_B, mu);
    auto brute = brute_crossings(o, s, R_B);
    if (brute.size() != module_crossings(ps).size()) {
      // A passage shorter than the 3e-4 rad spacing slips between the samples: 100 times
      // denser (the module's answer does not steer the search).
      brute = brute_crossings(o, s, R_B, 2000000);
      ++densified;
    }
    const double err = crossing_error(brute, module_crossings(ps));
    INFO(std::setprecision(17) << "p " << o.p << " f " << o.f << " g " << o.g << " h " << o.h << " k " << o.k << " s " << s.transpose());
    // Bisection to 1e-13 rad and roots to ~1e-15 rad; the conditioning of a crossing is
    // 1/|dS/dL|, ~1e3 at the near-grazing cases below (half-widths ~1e-3 rad): 1e-9.
    CHECK(err < 1e-9);
    worst = std::max(worst, err);
    sampled += ps.sampled ? 1 : 0;
    // The thesis' sign (sec. 6.2.4): S increases at the entry, decreases at the exit.
    geo::shadow_detail::OrbitShadow sh{o.p, o.f, o.g, 0.0, 0.0, R_B};
    geo::equinoctial_sun_components(o.h, o.k, arr(s), sh.b1, sh.b2);
    for (int i = 0; i < ps.count; ++i) {
      double d1 = 0.0, d2 = 0.0;
      sh.S(ps.passage[static_cast<std::size_t>(i)].entry, &d1);
      sh.S(ps.passage[static_cast<std::size_t>(i)].exit, &d2);
      CHECK(d1 > 0.0);
      CHECK(d2 < 0.0);
    }
    return ps.count;
  };
  // Random eccentric orbits at Mars (p 10000-100000 km, e <= 0.7) and Earth (p 8000-80000
  // km), random Sun directions: most see no eclipse, many see one.
  for (int trial = 0; trial < 400; ++trial) {
    const bool mars = trial % 2 == 0;
    const double p = mars ? 10000.0 + 90000.0 * u(rng) : 8000.0 + 72000.0 * u(rng);
    const double e = trial % 10 == 0 ? 0.0 : 0.7 * u(rng);
    const Mee o = random_orbit(rng, p, e);
    const double R = mars ? kRMars : kREarth;
    if (o.p / (1.0 + e) < 1.05 * R) continue;
    // Half the draws put the Sun near the orbit plane, where eclipses are.
    Eigen::Vector3d s = random_unit(rng);
    if (trial % 4 < 2) {
      const Eigen::Vector3d w = frame(o.h, o.k).wh;
      s = (s - (0.9 + 0.1 * u(rng)) * s.dot(w) * w).normalized();
    }
    (check_case(o, s, R, mars ? kMuMars : kMuEarth) > 0 ? with_eclipse : without)++;
  }
  // Near-grazing: scale p so that the night side's minimum of r sin(zeta) is R_B/(1 + eps):
  // eps > 0 a short passage (half-width ~ sqrt(eps) rad), eps < 0 a near miss.
  int found = 0;
  for (int trial = 0; found < 60 && trial < 2000; ++trial) {
    const Mee shape = random_orbit(rng, 1.0, 0.7 * u(rng));
    const Eigen::Vector3d s = random_unit(rng);
    const double rho = min_rho_night(shape, s);
    const double eps = std::array<double, 5>{1e-3, 1e-5, 1e-6, -1e-6, -1e-3}[static_cast<std::size_t>(found % 5)];
    Mee o = shape;
    o.p = kRMars / (rho * (1.0 + eps));
    const double e = std::hypot(o.f, o.g);
    if (!(o.p > 8000.0 && o.p < 150000.0 && o.p / (1.0 + e) > 1.05 * kRMars)) continue;
    ++found;
    const int n = check_case(o, s, kRMars, kMuMars);
    if (eps > 0.0) {
      CHECK(n == 1);
      ++grazing;
    } else {
      CHECK(n == 0);
      ++near_miss;
    }
  }
  // The Sun on the apse line (+-P: the passage centred on apoapsis or periapsis) or along
  // +-Q: beta1 beta2 = 0, the quartic is a perfect square with double roots.
  for (int trial = 0; trial < 200; ++trial) {
    const Mee o = random_orbit(rng, 10000.0 + 90000.0 * u(rng), trial % 10 == 0 ? 0.0 : 0.7 * u(rng));
    const Frame fr = frame(o.h, o.k);
    const double varpi = std::atan2(o.g, o.f);
    const Eigen::Vector3d P = std::cos(varpi) * fr.fh + std::sin(varpi) * fr.gh, Q = fr.wh.cross(P);
    const Eigen::Vector3d axis = std::array<Eigen::Vector3d, 4>{P, -P, Q, -Q}[static_cast<std::size_t>(trial % 4)];
    const double beta = trial % 8 < 4 ? 0.0 : 0.05 * u(rng);
    (check_case(o, std::cos(beta) * axis + std::sin(beta) * fr.wh, kRMars, kMuMars) > 0 ? with_eclipse
                                                                                      : without)++;
  }
  INFO("entry/exit vs brute force: max error " << worst << " rad; " << with_eclipse << " eclipsing, " << without
                                               << " not, " << grazing << " grazing, " << near_miss
                                               << " near misses; " << densified << " needed the denser search");
  CHECK(found == 60);
  CHECK(with_eclipse > 50);  // the test must exercise eclipses...
  CHECK(without > 50);       // ...and orbits without
  CHECK(sampled == 0);       // the quartic path never needed the sampled fallback
  CHECK(worst < 1e-9);       // measured 5e-12
}

TEST_CASE("Passage duration against quadrature of dt/dL and, circular, eq. 6.11", "[shadow]") {
  std::mt19937_64 rng(99);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double worst_quad = 0.0, worst_circ = 0.0;
  int n_quad = 0, n_circ = 0;
  for (int trial = 0; trial < 600; ++trial) {
    const double p = 10000.0 + 90000.0 * u(rng);
    const bool circular = trial % 3 == 0;
    const Mee o = random_orbit(rng, p, circular ? 0.0 : 0.7 * u(rng));
    const Eigen::Vector3d w = frame(o.h, o.k).wh;
    Eigen::Vector3d s = random_unit(rng);
    s = (s - (0.8 + 0.2 * u(rng)) * s.dot(w) * w).normalized();
    const geo::ShadowPassages ps = geo::shadow_entry_exit(o.p, o.f, o.g, o.h, o.k, arr(s), kRMars, kMuMars);
    for (int i = 0; i < ps.count; ++i) {
      const auto& pi = ps.passage[static_cast<std::size_t>(i)];
      const double q = quadrature_time(o, pi.entry, pi.exit, kMuMars);
      worst_quad = std::max(worst_quad, std::abs(pi.duration - q) / q);
      ++n_quad;
    }
    if (circular) {
      const double beta = geo::beta_angle(arr(w), arr(s));
      const double dt = geo::circular_eclipse_duration(o.p, beta, kRMars, kMuMars);
      const auto d = geo::cylindrical_eclipse_duration(o.p, o.f, o.g, o.h, o.k, 0.0, arr(s), kRMars, kMuMars);
      // acos near 1 amplifies the rounding of its argument by 1/sqrt(1 - x^2): skip the
      // grazing draws (duration below 1e-3 of the period).
      const double P = kTwoPi * std::sqrt(o.p * o.p * o.p / kMuMars);
      if (dt > 1e-3 * P) {
        worst_circ = std::max(worst_circ, std::abs(d.longest - dt) / dt);
        ++n_circ;
      } else {
        CHECK(d.longest < 2e-3 * P);
      }
    }
  }
  INFO("duration: max rel error vs quadrature " << worst_quad << " (" << n_quad << " passages), vs eq. 6.11 "
                                                << worst_circ << " (" << n_circ << " circular)");
  // Simpson with 2e4 intervals on a smooth integrand: truncation ~(h^4) ~ 1e-20 relative,
  // rounding of the 2e4-term sum ~1e-13; Kepler's equation ~1e-15 relative: 1e-11
  // (measured 5e-13).
  CHECK(n_quad > 100);
  CHECK(worst_quad < 1e-11);
  // Two routes to the same angle (roots ~1e-15 rad; acos amplifies by 1/sin of the
  // half-angle, < 1e3 for durations above 1e-3 of the period): 1e-9 (measured 5e-12).
  CHECK(n_circ > 50);
  CHECK(worst_circ < 1e-9);
}

namespace {

constexpr int kNv = 9;  // (p, f, g, h, k, L, s0, s1, s2)
using D9 = ad::Dual2<kNv>;

struct Probe {
  double current, longest;
};
Probe eval_double(const std::array<double, kNv>& x, double R_B, double mu) {
  const auto d = geo::cylindrical_eclipse_duration(x[0], x[1], x[2], x[3], x[4], x[5],
                                                   std::array<double, 3>{x[6], x[7], x[8]}, R_B, mu);
  return {d.current, d.longest};
}

// Max over entries of |AD - FD|, relative to the largest FD entry, for the gradient and
// the Hessian in scaled variables u_i = x_i/sigma_i (sigma_p = p, 1 otherwise).
struct DerivError {
  double grad = 0.0, hess = 0.0;
};
DerivError derivative_error(const std::array<double, kNv>& x, double R_B, double mu, bool use_current,
                            bool* finite = nullptr) {
  std::array<D9, kNv> v;
  for (int i = 0; i < kNv; ++i) v[static_cast<std::size_t>(i)] = D9::variable(x[static_cast<std::size_t>(i)], i);
  const auto dd = geo::cylindrical_eclipse_duration(v[0], v[1], v[2], v[3], v[4], v[5],
                                                    std::array<D9, 3>{v[6], v[7], v[8]}, R_B, mu);
  const D9& ad = use_current ? dd.current : dd.longest;
  if (finite) *finite = ad.g.allFinite() && ad.h.allFinite();
  const auto F = [&](const std::array<double, kNv>& y) {
    const Probe pr = eval_double(y, R_B, mu);
    return use_current ? pr.current : pr.longest;
  };
  std::array<double, kNv> sigma{};
  sigma.fill(1.0);
  sigma[0] = x[0];
  // Central differences in the scaled variables at steps 2e-5 and 1e-5, Richardson-
  // extrapolated (error O(h^4)). The duration varies on short scales near a shadow's edge
  // (kappa = sqrt(|F'''/F'|) measured up to ~1e3 here), so the plain O(h^2) error,
  // (h kappa)^2/6, would be ~1e-4-1e-3 at h = 1e-4; extrapolated at h = 2e-5 it is
  // ~(h kappa)^4 < 1e-6. Rounding: ~1e-15 |F|/h ~ 5e-11 |F| for the gradient and
  // ~1e-15 |F|/h^2 ~ 3e-6 |F| for the Hessian, whose largest entries are >~1e3 |F|.
  const auto fd = [&](double hstep, Eigen::Matrix<double, kNv, 1>& gfd, Eigen::Matrix<double, kNv, kNv>& hfd) {
    const double f0 = F(x);
    for (int i = 0; i < kNv; ++i) {
      const double di = hstep * sigma[static_cast<std::size_t>(i)];
      auto xp = x, xm = x;
      xp[static_cast<std::size_t>(i)] += di;
      xm[static_cast<std::size_t>(i)] -= di;
      const double fp = F(xp), fm = F(xm);
      gfd[i] = (fp - fm) / (2.0 * hstep);
      hfd(i, i) = (fp - 2.0 * f0 + fm) / (hstep * hstep);
      for (int j = 0; j < i; ++j) {
        const double dj = hstep * sigma[static_cast<std::size_t>(j)];
        auto a = x, b = x, c = x, e = x;
        a[static_cast<std::size_t>(i)] += di, a[static_cast<std::size_t>(j)] += dj;
        b[static_cast<std::size_t>(i)] += di, b[static_cast<std::size_t>(j)] -= dj;
        c[static_cast<std::size_t>(i)] -= di, c[static_cast<std::size_t>(j)] += dj;
        e[static_cast<std::size_t>(i)] -= di, e[static_cast<std::size_t>(j)] -= dj;
        hfd(i, j) = hfd(j, i) = (F(a) - F(b) - F(c) + F(e)) / (4.0 * hstep * hstep);
      }
    }
  };
  Eigen::Matrix<double, kNv, 1> g1, g2, gad;
  Eigen::Matrix<double, kNv, kNv> h1, h2, had;
  fd(2e-5, g1, h1);
  fd(1e-5, g2, h2);
  const Eigen::Matrix<double, kNv, 1> gfd = (4.0 * g2 - g1) / 3.0;
  const Eigen::Matrix<double, kNv, kNv> hfd = (4.0 * h2 - h1) / 3.0;
  for (int i = 0; i < kNv; ++i) {
    gad[i] = ad.g[i] * sigma[static_cast<std::size_t>(i)];
    for (int j = 0; j < kNv; ++j)
      had(i, j) = ad.h(i, j) * sigma[static_cast<std::size_t>(i)] * sigma[static_cast<std::size_t>(j)];
  }
  const double f0 = F(x);
  // The Dual2 value comes from two more Newton steps on the crossings than the double
  // path's polished roots, and -O3 contracts to FMA: measured 1.1e-13 relative at
  // e = 0.6 (a crossing's rounding ~1e-16 rad over dS/dL), so 1e-11.
  CHECK(ad.v == Approx(f0).epsilon(1e-11));
  DerivError err;
  err.grad = (gad - gfd).cwiseAbs().maxCoeff() / std::max(1e-300, gfd.cwiseAbs().maxCoeff());
  err.hess = (had - hfd).cwiseAbs().maxCoeff() / std::max(1e-300, hfd.cwiseAbs().maxCoeff());
  // L moves neither crossing: its derivatives vanish.
  CHECK(ad.g[5] == 0.0);
  CHECK(ad.h.row(5).cwiseAbs().maxCoeff() == 0.0);
  return err;
}

// The state at the middle of the orbit's first passage (in shadow there).
std::array<double, kNv> in_shadow_state(const Mee& o, const Eigen::Vector3d& s, double R_B, double mu) {
  const auto ps = geo::shadow_entry_exit(o.p, o.f, o.g, o.h, o.k, arr(s), R_B, mu);
  REQUIRE(ps.count >= 1);
  const double L = 0.5 * (ps.passage[0].entry + ps.passage[0].exit);
  return {o.p, o.f, o.g, o.h, o.k, L, s[0], s[1], s[2]};
}

// A Sun direction at beta angle beta from the orbit plane, at in-plane angle phi from
// f_hat (phi + pi: the anti-Sun direction in the plane).
Eigen::Vector3d sun_at(const Mee& o, double beta, double phi) {
  const Frame fr = frame(o.h, o.k);
  return std::cos(beta) * (std::cos(phi) * fr.fh + std::sin(phi) * fr.gh) + std::sin(beta) * fr.wh;
}

}  // namespace

TEST_CASE("Eclipse duration: first and second derivatives against finite differences", "[shadow]") {
  struct Case {
    const char* name;
    Mee o;
    double beta, phi, R_B, mu;
  };
  const std::vector<Case> cases = {
      {"Mars e = 0.3, apoapsis side", {30000.0, 0.3 * std::cos(0.4), 0.3 * std::sin(0.4), 0.3, -0.2}, 0.05, 0.9,
       kRMars, kMuMars},
      {"Mars e = 0.6, periapsis side", {40000.0, -0.5, 0.33, -0.7, 0.4}, -0.02, 2.0, kRMars, kMuMars},
      {"Mars e = 0.3, Sun on the apse line (double roots)", {30000.0, 0.3 * std::cos(0.4), 0.3 * std::sin(0.4), 0.3, -0.2},
       0.0, 0.4, kRMars, kMuMars},
      {"Mars e = 1e-4", {100000.0, 1e-4 * std::cos(2.0), 1e-4 * std::sin(2.0), 0.8, 0.1}, 0.015, -1.0, kRMars,
       kMuMars},
      {"Mars circular f = g = 0", {20000.0, 0.0, 0.0, 0.2, 0.5}, 0.1, 0.3, kRMars, kMuMars},
      {"Earth GTO-like e = 0.7", {24000.0, 0.7 * std::cos(-1.0), 0.7 * std::sin(-1.0), 0.04, 0.02}, 0.1, 2.5,
       kREarth, kMuEarth},
      {"Earth GEO circular", {42164.0, 0.0, 0.0, 0.0, 0.0}, 0.08, 1.0, kREarth, kMuEarth},
  };
  double worst_g = 0.0, worst_h = 0.0;
  for (const Case& c : cases) {
    INFO(c.name);
    const Eigen::Vector3d s = sun_at(c.o, c.beta, c.phi);
    const auto x = in_shadow_state(c.o, s, c.R_B, c.mu);
    for (bool use_current : {true, false}) {
      bool finite = false;
      const DerivError err = derivative_error(x, c.R_B, c.mu, use_current, &finite);
      CHECK(finite);
      // The FD errors of derivative_error, measured up to 3e-8 (gradient; truncation, Mars
      // e = 1e-4 near the season's edge) and 9e-6 (Hessian; rounding, Earth e = 0.7: it
      // grows as 1/h^2 when the steps shrink): 1e-6 and 1e-4. A wrong Hessian is O(1) off
      // (one Newton step instead of two in refine_shadow_crossing gives 0.8-1.0 here).
      INFO("gradient " << err.grad << ", Hessian " << err.hess << (use_current ? " (current)" : " (longest)"));
      CHECK(err.grad < 1e-6);
      CHECK(err.hess < 1e-4);
      worst_g = std::max(worst_g, err.grad);
      worst_h = std::max(worst_h, err.hess);
    }
    // Sunlit, same orbit: current = 0 with zero derivatives, longest as above.
    auto xs = x;
    xs[5] += kPi;
    const DerivError err = derivative_error(xs, c.R_B, c.mu, false);
    CHECK(err.grad < 1e-6);
    CHECK(err.hess < 1e-4);
    std::array<D9, kNv> v;
    for (int i = 0; i < kNv; ++i) v[static_cast<std::size_t>(i)] = D9::variable(xs[static_cast<std::size_t>(i)], i);
    const auto d = geo::cylindrical_eclipse_duration(v[0], v[1], v[2], v[3], v[4], v[5],
                                                     std::array<D9, 3>{v[6], v[7], v[8]}, c.R_B, c.mu);
    CHECK_FALSE(d.in_shadow);
    CHECK(d.current.v == 0.0);
    CHECK(d.current.g.cwiseAbs().maxCoeff() == 0.0);
    CHECK(d.current.h.cwiseAbs().maxCoeff() == 0.0);
  }
  INFO("derivatives: max relative error gradient " << worst_g << ", Hessian " << worst_h);
  CHECK(worst_g < 1e-6);
  CHECK(worst_h < 1e-4);
}

TEST_CASE("Eclipse duration: zero when sunlit and out of eclipse season", "[shadow]") {
  const Mee o{30000.0, 0.2, -0.1, 0.3, 0.1};
  {
    // In season: the middle of the passage is in shadow (direct test), a point opposite
    // is sunlit; current is the passage's duration or 0, longest the same in both.
    const Eigen::Vector3d s = sun_at(o, 0.02, 1.0);
    const auto ps = geo::shadow_entry_exit(o.p, o.f, o.g, o.h, o.k, arr(s), kRMars, kMuMars);
    REQUIRE(ps.count == 1);
    const double Lin = 0.5 * (ps.passage[0].entry + ps.passage[0].exit), Lout = Lin + kPi;
    CHECK(direct_in_shadow(o, Lin, s, kRMars));
    CHECK_FALSE(direct_in_shadow(o, Lout, s, kRMars));
    const auto din = geo::cylindrical_eclipse_duration(o.p, o.f, o.g, o.h, o.k, Lin, arr(s), kRMars, kMuMars);
    const auto dout = geo::cylindrical_eclipse_duration(o.p, o.f, o.g, o.h, o.k, Lout, arr(s), kRMars, kMuMars);
    CHECK(din.in_shadow);
    CHECK_FALSE(dout.in_shadow);
    CHECK(din.passages == 1);
    CHECK(din.current == din.longest);
    CHECK(din.current > 600.0);  // ~20 min behind Mars at ~20000-40000 km
    CHECK(dout.current == 0.0);
    CHECK(dout.longest == din.longest);
    // Just inside and just outside the entry.
    const double Le = ps.passage[0].entry;
    CHECK(geo::cylindrical_eclipse_duration(o.p, o.f, o.g, o.h, o.k, Le + 1e-9, arr(s), kRMars, kMuMars).in_shadow);
    CHECK_FALSE(
        geo::cylindrical_eclipse_duration(o.p, o.f, o.g, o.h, o.k, Le - 1e-9, arr(s), kRMars, kMuMars).in_shadow);
  }
  {
    // Out of season: r_per sin(beta) > R_B.
    const Eigen::Vector3d s = sun_at(o, 0.5, 1.0);
    std::array<D9, kNv> v;
    const std::array<double, kNv> x{o.p, o.f, o.g, o.h, o.k, 2.0, s[0], s[1], s[2]};
    for (int i = 0; i < kNv; ++i) v[static_cast<std::size_t>(i)] = D9::variable(x[static_cast<std::size_t>(i)], i);
    const auto d = geo::cylindrical_eclipse_duration(v[0], v[1], v[2], v[3], v[4], v[5],
                                                     std::array<D9, 3>{v[6], v[7], v[8]}, kRMars, kMuMars);
    CHECK(d.passages == 0);
    CHECK_FALSE(d.in_shadow);
    CHECK(d.current.v == 0.0);
    CHECK(d.longest.v == 0.0);
    CHECK(d.longest.g.cwiseAbs().maxCoeff() == 0.0);
    CHECK(d.longest.h.cwiseAbs().maxCoeff() == 0.0);
    CHECK(brute_crossings(o, s, kRMars).empty());
  }
  {
    // A hyperbolic iterate: no passage, no NaN.
    const Eigen::Vector3d s = sun_at(o, 0.0, 1.0);
    const auto d = geo::cylindrical_eclipse_duration(o.p, 1.1, 0.0, o.h, o.k, 1.0, arr(s), kRMars, kMuMars);
    CHECK(d.passages == 0);
    CHECK(d.longest == 0.0);
  }
  {
    // The Sun along the orbit normal: cos(zeta) = 0 along the whole orbit, no shadow.
    const Eigen::Vector3d s = frame(o.h, o.k).wh;
    const auto d = geo::cylindrical_eclipse_duration(o.p, o.f, o.g, o.h, o.k, 1.0, arr(s), kRMars, kMuMars);
    CHECK(d.passages == 0);
    CHECK(d.longest == 0.0);
  }
}
