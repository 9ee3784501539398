// Epochs, time scales and analytic ephemerides through ERFA (see ephemeris.hpp).
//
// ERFA conventions relied on here (from the routines' own documentation):
//  - eraEpv00: Earth, heliocentric and barycentric, BCRS axes (ICRS-aligned, equatorial),
//    au and au/day, TDB argument; status +1 outside 1900-2100 (|t| > 100 Julian years).
//  - eraMoon98: Moon, geocentric, GCRS axes (ICRS-aligned, equatorial), au and au/day,
//    TT argument.
//  - eraPlan94: planets and EMB, heliocentric, mean equator and equinox of J2000.0
//    (equatorial), au and au/day, TDB argument; status +1 outside 1000-3000
//    (|t| > 1 Julian millennium), +2 Kepler iteration failed.
// Ecliptic J2000 is obtained by one rotation about x by the obliquity (see kObliquityArcsec).
//
// Velocity of the eraPlan94 bodies: eraPlan94 returns the two-body velocity of its
// osculating elements, ignoring the rates of its secular and periodic element terms, so it
// is not the time derivative of its own position (measured: 1.4e-4 relative for Mars,
// 1.8 m/s; up to 4e-3 for Neptune). Boundary-condition time derivatives need r, v, a to be
// one consistent trajectory, so for these bodies r, v and a come from a quintic Hermite
// interpolant of the eraPlan94 position and its 7-point central differences at nodes
// (see body_state). (Against REFERENCE.md vf the two differ little: 3.3 m/s for
// the derivative, 2.5 m/s for eraPlan94's velocity; eraPlan94's documented Mars velocity
// RMS error is 2 m/s.) eraEpv00's velocity is the derivative of its position to 1e-8, so
// Earth and EMB keep it and only a is differenced.
#include "spiral/astro/ephemeris.hpp"
#include "spiral/astro/exchange.hpp"

#include <erfa.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string_view>

namespace spiral::problems {
namespace {

constexpr double kJ2000 = 2451545.0;       // JD of J2000.0 (TDB)
constexpr double kAuKm = 149597870.7;      // IAU 2012 au, the value ERFA uses (ERFA_DAU)
constexpr double kDaySec = 86400.0;
constexpr double kMuSun = 1.32712440018e11;  // km^3/s^2, as in REFERENCE.md
// Earth/Moon mass ratio of DE405 (REFERENCE.md); EMB = Earth + Moon/(1 + EMRAT).
constexpr double kEmrat = 81.30056;
// Obliquity used for "ecliptic J2000": JPL's DE/Horizons ecliptic frame rotates the
// ICRF about x by the IAU 1976 value 84381.448", not the IAU 2006 value 84381.406" of
// eraObl06/eraEcm06. Measured against REFERENCE.md r0: 2.9 km with 84381.448" (no frame
// bias) versus 8.4 km with 84381.406" (the 0.042" tilt moves z by ~10 km), and v0_z
// matches to 3e-7 km/s only with 84381.448".
constexpr double kObliquityArcsec = 84381.448;
constexpr double kArcsecToRad = 3.14159265358979323846 / (180.0 * 3600.0);
// Earth/EMB: a is the 3-point central difference of eraEpv00's velocity with h = 0.01 day.
// Truncation is ~(w h)^2/6 relative: the Earth's heliocentric motion (w = 0.017 rad/day)
// gives 5e-8; the Moon's 0.23 rad/day wobble gives 9e-7 of a term that is < 1 % of the
// Earth's acceleration. Measured against smaller steps: <= 2e-8 (the rounding floor).
constexpr double kEpv00StepDays = 0.01;
// Earth/EMB jerk: 5-point central difference of a. Measured at 2007-04 over h = 0.002-2 d:
// h = 0.5 d is off by 1.2e-6 relative (short-period terms the stencil does not resolve);
// h = 0.05-0.2 d agree to ~1e-8; below 0.02 d the rounding of a shows. Hence 0.1 d.
constexpr double kEpv00JerkStepDays = 0.1;
// Validity windows, in days from J2000, matching the status tests inside ERFA.
constexpr double kEpv00HalfRangeDays = 100.0 * 365.25;   // eraEpv00: |t| <= 100 Julian yr
constexpr double kPlan94HalfRangeDays = 1000.0 * 365.25;  // eraPlan94: |t| <= 1 millennium

enum class Body { Mercury, Venus, Earth, Emb, Mars, Jupiter, Saturn, Uranus, Neptune };

struct BodyInfo {
  std::string_view name;
  Body body;
  int plan94_index;   // np for eraPlan94, 0 where eraEpv00 is used
  double step_days;   // difference step (see kEpv00StepDays and the table below)
};

// Steps of the 5-point position differences for the eraPlan94 bodies, chosen from a scan
// over 1900-2100 comparing h with 1.5 h: smaller steps amplify eraPlan94's rounding noise
// (~1e-12 of r for Mercury, whose mean longitude spans many revolutions), larger ones hit
// truncation (Mercury's eccentric orbit carries harmonics up to ~3 n). At these steps v
// and a agree with the 1.5 h values to <= 4e-9 and <= 7e-8 (Mercury), <= 1e-8 elsewhere.
constexpr std::array<BodyInfo, 9> kBodies{{
    {"mercury", Body::Mercury, 1, 0.1},
    {"venus", Body::Venus, 2, 0.3},
    {"earth", Body::Earth, 0, kEpv00StepDays},
    {"emb", Body::Emb, 0, kEpv00StepDays},
    {"mars", Body::Mars, 4, 1.0},
    {"jupiter", Body::Jupiter, 5, 3.0},
    {"saturn", Body::Saturn, 6, 10.0},
    {"uranus", Body::Uranus, 7, 20.0},
    {"neptune", Body::Neptune, 8, 20.0},
}};

std::optional<BodyInfo> find_body(const std::string& name) {
  const std::string key = ascii_lower(name);
  for (const auto& b : kBodies)
    if (b.name == key) return b;
  return std::nullopt;
}

BodyInfo require_body(const std::string& name, const char* who) {
  if (auto b = find_body(name)) return *b;
  throw EphemerisError(std::string(who) + ": unknown body '" + name +
                       "' (known: mercury, venus, earth, emb, mars, jupiter, saturn, uranus, "
                       "neptune)");
}

double half_range_days(const BodyInfo& b) {
  // Earth and EMB need eraEpv00; the others only eraPlan94, whose accuracy over
  // 1000-3000 is documented as no worse than 1.5x that over 1800-2050.
  return b.plan94_index == 0 ? kEpv00HalfRangeDays : kPlan94HalfRangeDays;
}

// Splits jd1 + jd2 into an integral jd1 and jd2 in [0, 1) without losing precision.
Epoch normalize(double a, double b) {
  const double ia = std::floor(a);
  const double ib = std::floor(b);
  double frac = (a - ia) + (b - ib);  // both parts exact, sum in [0, 2)
  double whole = ia + ib;
  const double f = std::floor(frac);
  return Epoch{whole + f, frac - f};
}

bool is_leap(int y) { return (y % 4 == 0 && y % 100 != 0) || y % 400 == 0; }
int days_in_month(int y, int m) {
  static constexpr int kDays[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  return (m == 2 && is_leap(y)) ? 29 : kDays[m - 1];
}

// Strict cursor over the epoch text: every character must be consumed by the grammar.
struct Cursor {
  std::string_view s;
  std::size_t i = 0;
  bool done() const { return i == s.size(); }
  bool digits(int n, int& out) {
    if (i + static_cast<std::size_t>(n) > s.size()) return false;
    int v = 0;
    for (int k = 0; k < n; ++k) {
      const char c = s[i + k];
      if (c < '0' || c > '9') return false;
      v = 10 * v + (c - '0');
    }
    out = v;
    i += static_cast<std::size_t>(n);
    return true;
  }
  bool expect(char c) {
    if (i < s.size() && s[i] == c) {
      ++i;
      return true;
    }
    return false;
  }
};

[[noreturn]] void bad_epoch(const std::string& text, const std::string& why) {
  throw EphemerisError("parse_epoch: cannot parse \"" + text +
                       "\" (expected YYYY-MM-DD[Thh:mm[:ss[.fff]]]): " + why);
}

std::string describe(const Epoch& t) {
  char jd[64];
  std::snprintf(jd, sizeof jd, "JD %.6f TDB", t.jd());
  try {
    return format_epoch_tdb(t) + " TDB (" + jd + ")";
  } catch (const EphemerisError&) {
    return jd;
  }
}

// Equatorial (ICRS-aligned for eraEpv00/eraMoon98, mean J2000 for eraPlan94) state in
// au and au/day. Range warnings (status +1) are ignored here: the caller checks the range
// of the requested epoch, and the +-h samples of the difference may step just outside.
void equatorial_pv(const BodyInfo& b, double jd1, double jd2, double pv[2][3]) {
  if (b.plan94_index > 0) {
    const int st = eraPlan94(jd1, jd2, b.plan94_index, pv);
    if (st < 0 || st == 2)
      throw EphemerisError("body_state: eraPlan94 failed (status " + std::to_string(st) +
                           ") for '" + std::string(b.name) + "'");
    // eraPlan94's frame is the dynamical mean equator/equinox of J2000, which differs
    // from the ICRS by the 23 mas frame bias (< 30 km at Mars); negligible next to its
    // documented 7700 km RMS error for Mars, so no bias rotation is applied.
    return;
  }
  double pvh[2][3], pvb[2][3];
  (void)eraEpv00(jd1, jd2, pvh, pvb);  // only status +1 (date range) is possible
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 3; ++j) pv[i][j] = pvh[i][j];
  if (b.body == Body::Emb) {
    // eraMoon98 expects TT; passing TDB (|TDB-TT| < 2 ms) moves the Moon by < 2 m
    // and the EMB by < 3 cm. Both vectors are GCRS/BCRS-aligned, au and au/day.
    double moon[2][3];
    eraMoon98(jd1, jd2, moon);
    const double f = 1.0 / (1.0 + kEmrat);
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 3; ++j) pv[i][j] += f * moon[i][j];
  }
}

// Ecliptic J2000 state in km and km/s (v as returned by ERFA).
void ecliptic_state(const BodyInfo& b, double jd1, double jd2, Vec3& r, Vec3& v) {
  double eq[2][3], ec[2][3], rot[3][3];
  equatorial_pv(b, jd1, jd2, eq);
  eraIr(rot);
  // ecliptic = R1(eps) * equatorial; eraPlan94 itself built its equatorial output from its
  // ecliptic one with this same IAU 1976 obliquity, so for it this is an exact inverse.
  eraRx(kObliquityArcsec * kArcsecToRad, rot);
  eraRxpv(rot, eq, ec);
  const double vscale = kAuKm / kDaySec;
  r = Vec3(ec[0][0], ec[0][1], ec[0][2]) * kAuKm;
  v = Vec3(ec[1][0], ec[1][1], ec[1][2]) * vscale;
}

Vec3 ecliptic_position(const BodyInfo& b, double jd1, double jd2) {
  Vec3 r, v;
  ecliptic_state(b, jd1, jd2, r, v);
  return r;
}

double mean_motion(const BodyState& s, const std::string& name) {
  // Two-body semi-major axis from vis-viva, then n = sqrt(mu / a^3) (rad/s).
  const double r = s.r_km.norm();
  const double v2 = s.v_kms.squaredNorm();
  const double inv_a = 2.0 / r - v2 / kMuSun;
  if (!(inv_a > 0.0))
    throw EphemerisError("synodic_period_days: osculating orbit of '" + name +
                         "' is not elliptic");
  return std::sqrt(kMuSun * inv_a * inv_a * inv_a);
}

}  // namespace

Epoch parse_epoch(const std::string& text, const std::string& scale) {
  const std::string sc = ascii_lower(scale);
  if (sc != "tdb" && sc != "tt" && sc != "tai" && sc != "utc")
    throw EphemerisError("parse_epoch: unknown time scale '" + scale +
                         "' (expected TDB, TT, TAI or UTC) for \"" + text + "\"");

  Cursor c{text};
  int iy = 0, im = 0, id = 0, ih = 0, imin = 0, isec = 0;
  double sec = 0.0;
  if (!c.digits(4, iy) || !c.expect('-') || !c.digits(2, im) || !c.expect('-') ||
      !c.digits(2, id))
    bad_epoch(text, "malformed date");
  if (!c.done()) {
    if (!c.expect('T') && !c.expect(' ')) bad_epoch(text, "expected 'T' or ' ' after the date");
    if (!c.digits(2, ih) || !c.expect(':') || !c.digits(2, imin))
      bad_epoch(text, "malformed time (expected hh:mm)");
    if (c.expect(':')) {
      if (!c.digits(2, isec)) bad_epoch(text, "malformed seconds");
      sec = isec;
      if (c.expect('.')) {
        const std::size_t start = c.i;
        while (!c.done() && c.s[c.i] >= '0' && c.s[c.i] <= '9') ++c.i;
        if (c.i == start) bad_epoch(text, "no digits after the decimal point");
        // from_chars is locale-independent, unlike strtod.
        const std::string frac = "0." + std::string(c.s.substr(start, c.i - start));
        double f = 0.0;
        std::from_chars(frac.data(), frac.data() + frac.size(), f);
        sec += f;
      }
    }
    if (!c.done()) bad_epoch(text, "unexpected trailing characters");
  }
  if (im < 1 || im > 12) bad_epoch(text, "month out of range 01-12");
  if (id < 1 || id > days_in_month(iy, im)) bad_epoch(text, "day out of range for the month");
  if (ih > 23) bad_epoch(text, "hour out of range 00-23");
  if (imin > 59) bad_epoch(text, "minute out of range 00-59");
  // Second 60 exists only in UTC, on a day ending with a leap second (checked by eraDtf2d).
  if (isec > 60 || (isec == 60 && sc != "utc")) bad_epoch(text, "second out of range 00-59");
  if (sc == "utc" && iy < 1960)
    bad_epoch(text, "UTC before 1960 is not defined in ERFA's TAI-UTC table (eraDat)");

  const std::string erfa_scale = sc == "utc" ? "UTC" : sc == "tai" ? "TAI" : "TT";
  double d1 = 0.0, d2 = 0.0;
  // eraDtf2d gives a two-part JD (0h of the day + fraction); for "UTC" it accounts for the
  // length of a leap-second day, returning +2 if the time is past the end of the day.
  const int st = eraDtf2d(erfa_scale.c_str(), iy, im, id, ih, imin, sec, &d1, &d2);
  if (st < 0) bad_epoch(text, "rejected by eraDtf2d (status " + std::to_string(st) + ")");
  if (st >= 2) bad_epoch(text, "time past the end of the day (second 60 needs a UTC leap second)");
  // st == 1 ("dubious year"): for UTC after ERFA's leap-second table, future leap
  // seconds cannot be known; the result is kept (error of 1 s per missing leap second).

  if (sc == "tdb") return normalize(d1, d2);

  double tt1 = d1, tt2 = d2;
  if (sc == "utc") {
    double tai1 = 0.0, tai2 = 0.0;
    if (eraUtctai(d1, d2, &tai1, &tai2) < 0) bad_epoch(text, "rejected by eraUtctai");
    eraTaitt(tai1, tai2, &tt1, &tt2);
  } else if (sc == "tai") {
    eraTaitt(d1, d2, &tt1, &tt2);
  }
  // TDB - TT by eraDtdb at the geocentre (elong = u = v = 0): its UT1 argument enters
  // only through topocentric terms, which then vanish, so the TT fraction of the day
  // stands in for it. |TDB - TT| < 2 ms, so evaluating at TT rather than TDB is immaterial.
  const double day_fraction =
      std::fmod(std::fmod(tt1 - 0.5, 1.0) + std::fmod(tt2, 1.0) + 2.0, 1.0);
  const double dtr = eraDtdb(tt1, tt2, day_fraction, 0.0, 0.0, 0.0);
  double tdb1 = 0.0, tdb2 = 0.0;
  eraTttdb(tt1, tt2, dtr, &tdb1, &tdb2);
  return normalize(tdb1, tdb2);
}

std::string format_epoch_tdb(const Epoch& e, int decimals) {
  if (decimals < 0 || decimals > 9)
    throw EphemerisError("format_epoch_tdb: " + std::to_string(decimals) + " decimals (0-9)");
  int iy = 0, im = 0, id = 0, ihmsf[4] = {0, 0, 0, 0};
  // eraD2dtf rounds to ndp decimals and carries into the date; the scale name only
  // matters for UTC, so any other name gives a plain 86400 s day.
  if (!std::isfinite(e.jd1) || !std::isfinite(e.jd2) ||
      eraD2dtf("TDB", decimals, e.jd1, e.jd2, &iy, &im, &id, ihmsf) < 0) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "JD %.6f", e.jd());
    throw EphemerisError(std::string("format_epoch_tdb: cannot format ") + buf);
  }
  char buf[64];
  if (decimals == 0)
    std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d", iy, im, id, ihmsf[0], ihmsf[1], ihmsf[2]);
  else
    std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%0*d", iy, im, id, ihmsf[0], ihmsf[1], ihmsf[2],
                  decimals, ihmsf[3]);
  return buf;
}

std::string format_epoch_tdb(const Epoch& e) { return format_epoch_tdb(e, 3); }

Eigen::Matrix3d icrf_from_ecliptic_j2000() {
  // ecliptic = R1(eps) equatorial (ecliptic_state), so equatorial = R1(eps)^T ecliptic.
  const double eps = kObliquityArcsec * kArcsecToRad;
  Eigen::Matrix3d m;
  m << 1.0, 0.0, 0.0,
       0.0, std::cos(eps), -std::sin(eps),
       0.0, std::sin(eps), std::cos(eps);
  return m;
}

std::string ascii_lower(std::string_view s) {
  std::string out(s);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

bool is_known_body(const std::string& name) { return find_body(name).has_value(); }

std::string known_bodies() {
  std::string out;
  for (const auto& b : kBodies) {
    if (!out.empty()) out += ", ";
    out += b.name;
  }
  return out;
}

Epoch ephemeris_first_epoch(const std::string& body) {
  const BodyInfo b = require_body(body, "ephemeris_first_epoch");
  return Epoch{kJ2000 - half_range_days(b), 0.0};
}

Epoch ephemeris_last_epoch(const std::string& body) {
  const BodyInfo b = require_body(body, "ephemeris_last_epoch");
  return Epoch{kJ2000 + half_range_days(b), 0.0};
}

namespace {

// r, v, a of an eraPlan94 body at `days` from J2000: 7-point central differences of
// the position (truncation O(h^6)). The interpolant's jerk amplifies any inconsistency
// between the nodes' r, v and a by 1/h: with 5-point differences it was 1e-4 off the
// derivative of a for Venus and Mars, with 7-point ones 7e-6 and 1e-6 (Mercury 1e-4,
// the Hermite truncation at its fast motion; tests/ephemeris_test.cpp). Twice or half
// the step made it worse.
BodyState plan94_node(const BodyInfo& b, double days) {
  const double h = b.step_days;
  const double hs = h * kDaySec;
  std::array<Vec3, 7> f;
  for (int k = -3; k <= 3; ++k) f[static_cast<std::size_t>(k + 3)] = ecliptic_position(b, kJ2000, days + k * h);
  BodyState s;
  s.r_km = f[3];
  s.v_kms = (-f[0] + 9.0 * f[1] - 45.0 * f[2] + 45.0 * f[4] - 9.0 * f[5] + f[6]) / (60.0 * hs);
  s.a_kms2 = (2.0 * f[0] - 27.0 * f[1] + 270.0 * f[2] - 490.0 * f[3] + 270.0 * f[4] - 27.0 * f[5] + 2.0 * f[6]) /
             (180.0 * hs * hs);
  return s;
}

// The node states of the last few intervals, per thread (a solve asks for the same
// arrival body at nearby epochs many times).
struct NodeCacheEntry {
  int body = -1;
  double node = 0.0;
  BodyState s;
};
constexpr int kNodeCacheSize = 8;

const BodyState& cached_plan94_node(const BodyInfo& b, double node, double days) {
  thread_local std::array<NodeCacheEntry, kNodeCacheSize> cache;
  thread_local int next = 0;
  for (auto& e : cache)
    if (e.body == b.plan94_index && e.node == node) return e.s;
  NodeCacheEntry& e = cache[static_cast<std::size_t>(next)];
  next = (next + 1) % kNodeCacheSize;
  e.body = b.plan94_index;
  e.node = node;
  e.s = plan94_node(b, days);
  return e.s;
}

}  // namespace

namespace {
// Throws unless t is within half_days of J2000 (also for a NaN epoch); `whose` names the
// ephemeris in the message (e.g. " of 'mars'", or empty).
void require_range(const Epoch& t, double half_days, const std::string& who, const std::string& whose) {
  if (!(std::fabs(t.days_since_j2000()) <= half_days))
    throw EphemerisError(who + ": epoch " + describe(t) + " is outside the ephemeris range" + whose + " (" +
                         format_epoch_tdb(Epoch{kJ2000 - half_days, 0.0}) + " to " +
                         format_epoch_tdb(Epoch{kJ2000 + half_days, 0.0}) + " TDB)");
}
GeocentricState from_au(const double pv[2][3], double sign) {
  const double vscale = kAuKm / kDaySec;
  return {Vec3(pv[0][0], pv[0][1], pv[0][2]) * (sign * kAuKm), Vec3(pv[1][0], pv[1][1], pv[1][2]) * (sign * vscale)};
}
}  // namespace

GeocentricState sun_geocentric_equatorial(const Epoch& t) {
  require_range(t, kEpv00HalfRangeDays, "sun_geocentric_equatorial", "");
  double pvh[2][3], pvb[2][3];
  (void)eraEpv00(t.jd1, t.jd2, pvh, pvb);
  return from_au(pvh, -1.0);
}

GeocentricState moon_geocentric_equatorial(const Epoch& t) {
  require_range(t, kEpv00HalfRangeDays, "moon_geocentric_equatorial", "");
  double pv[2][3];
  eraMoon98(t.jd1, t.jd2, pv);
  return from_au(pv, 1.0);
}

Eigen::Matrix3d mars_equatorial_from_ecliptic(const Epoch& t) {
  constexpr double d2r = 3.14159265358979323846 / 180.0;
  const double T = t.days_since_j2000() / 36525.0;
  const double a0 = (317.68143 - 0.1061 * T) * d2r, d0 = (52.88650 - 0.0609 * T) * d2r;
  const Vec3 pole_icrs(std::cos(d0) * std::cos(a0), std::cos(d0) * std::sin(a0), std::sin(d0));
  // ecliptic = R1(eps) equatorial (ecliptic_state above).
  const double eps = kObliquityArcsec * kArcsecToRad;
  const Vec3 z(pole_icrs.x(), std::cos(eps) * pole_icrs.y() + std::sin(eps) * pole_icrs.z(),
               -std::sin(eps) * pole_icrs.y() + std::cos(eps) * pole_icrs.z());
  const Vec3 x = z.cross(Vec3::UnitZ()).normalized();
  const Vec3 y = z.cross(x);
  Eigen::Matrix3d m;
  m.row(0) = x.transpose();
  m.row(1) = y.transpose();
  m.row(2) = z.transpose();
  return m;
}

GeocentricState sun_planetocentric(const std::string& body, const Epoch& t) {
  const std::string b = ascii_lower(body);
  if (b == "earth") return sun_geocentric_equatorial(t);
  if (b == "mars") {
    const BodyState m = body_state("mars", t);
    const Eigen::Matrix3d R = mars_equatorial_from_ecliptic(t);
    return {-(R * m.r_km), -(R * m.v_kms)};
  }
  throw EphemerisError("sun_planetocentric: no frame for the central body '" + body + "' (earth, mars)");
}

BodyState body_state(const std::string& body, const Epoch& t, bool with_jerk) {
  const BodyInfo b = require_body(body, "body_state");
  require_range(t, half_range_days(b), "body_state", " of '" + body + "'");
  const double days = t.days_since_j2000();
  BodyState s;
  const double h = b.step_days;
  const double hs = h * kDaySec;
  if (b.plan94_index == 0) {
    ecliptic_state(b, t.jd1, t.jd2, s.r_km, s.v_kms);
    Vec3 rp, vp, rm, vm;
    ecliptic_state(b, t.jd1, t.jd2 + h, rp, vp);
    ecliptic_state(b, t.jd1, t.jd2 - h, rm, vm);
    s.a_kms2 = (vp - vm) / (2.0 * hs);
    if (with_jerk) {
      // Five-point central difference of a, step kEpv00JerkStepDays (truncation O(h^4)).
      const double hj = kEpv00JerkStepDays;
      const Vec3 am2 = body_state(body, t.plus_days(-2.0 * hj)).a_kms2;
      const Vec3 am1 = body_state(body, t.plus_days(-hj)).a_kms2;
      const Vec3 ap1 = body_state(body, t.plus_days(hj)).a_kms2;
      const Vec3 ap2 = body_state(body, t.plus_days(2.0 * hj)).a_kms2;
      s.j_kms3 = (am2 - 8.0 * am1 + 8.0 * ap1 - ap2) / (12.0 * hj * kDaySec);
    }
    return s;
  }
  // eraPlan94 bodies: the quintic Hermite interpolant of r, v, a at nodes every
  // step_days (the 5-point differences there). Why: eraPlan94 reduces its epoch to
  // one double of days since J2000 (resolution ~2e-12 d near 2030), so its position
  // is a staircase with ~2e-5 km steps, and a difference quotient over step_days
  // turns that into ~5e-10 km/s of noise in v (measured for Venus). A solve with a
  // free arrival date then sees its cost jump by ~1e-11 between epochs a
  // microsecond apart, and near convergence, where predicted changes are smaller,
  // every step is rejected (TOPS-like min-time cases stalled at ||psi|| 7.5e-8).
  // The interpolant is smooth (C^2 across nodes) and r, v, a are its exact
  // derivatives; it meets the differences at the nodes and departs from them by
  // (n h)^6 / 46080 of r between them (sub-metre for every body; see the table).
  const double node = std::floor(days / h);
  const BodyState& n0 = cached_plan94_node(b, node, node * h);
  const BodyState& n1 = cached_plan94_node(b, node + 1.0, (node + 1.0) * h);
  const double u = ((t.jd1 - kJ2000) - node * h + t.jd2) / h;  // in [0, 1]
  // p(u) = sum c_k u^k with p, p', p'' (per unit u) matching the nodes.
  const Vec3 p0 = n0.r_km, p1 = n1.r_km;
  const Vec3 m0 = n0.v_kms * hs, m1 = n1.v_kms * hs;
  const Vec3 q0 = n0.a_kms2 * (hs * hs), q1 = n1.a_kms2 * (hs * hs);
  const Vec3 c2 = 0.5 * q0;
  const Vec3 c3 = 10.0 * (p1 - p0) - 6.0 * m0 - 4.0 * m1 - 1.5 * q0 + 0.5 * q1;
  const Vec3 c4 = 15.0 * (p0 - p1) + 8.0 * m0 + 7.0 * m1 + 1.5 * q0 - q1;
  const Vec3 c5 = 6.0 * (p1 - p0) - 3.0 * (m0 + m1) - 0.5 * q0 + 0.5 * q1;
  s.r_km = p0 + u * (m0 + u * (c2 + u * (c3 + u * (c4 + u * c5))));
  s.v_kms = (m0 + u * (2.0 * c2 + u * (3.0 * c3 + u * (4.0 * c4 + u * 5.0 * c5)))) / hs;
  s.a_kms2 = (2.0 * c2 + u * (6.0 * c3 + u * (12.0 * c4 + u * 20.0 * c5))) / (hs * hs);
  if (with_jerk) s.j_kms3 = (6.0 * c3 + u * (24.0 * c4 + u * 60.0 * c5)) / (hs * hs * hs);
  return s;
}

double synodic_period_days(const std::string& body_a, const std::string& body_b, const Epoch& t) {
  const double na = mean_motion(body_state(body_a, t), body_a);
  const double nb = mean_motion(body_state(body_b, t), body_b);
  const double dn = std::fabs(na - nb);
  if (!(dn > 1e-12 * std::max(na, nb)))
    throw EphemerisError("synodic_period_days: '" + body_a + "' and '" + body_b +
                         "' have the same mean motion");
  return 2.0 * 3.14159265358979323846 / dn / kDaySec;
}

}  // namespace spiral::problems
