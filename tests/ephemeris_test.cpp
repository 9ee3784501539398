// Tests of epochs, time scales and the ERFA-based ephemeris (problems/src/ephemeris.cpp).
// Reference states are those of /work/shared/REFERENCE.md (JPL DE, ecliptic J2000).
#include "spiral/astro/ephemeris.hpp"

#include <catch2/catch.hpp>
#include <erfa.h>

#include <cmath>
#include <string>
#include <vector>

using spiral::problems::BodyState;
using spiral::problems::Epoch;
using spiral::problems::EphemerisError;
using spiral::problems::Vec3;
namespace sp = spiral::problems;

namespace {

constexpr double kDay = 86400.0;
constexpr double kMuSun = 1.32712440018e11;
const Epoch kDeparture{2454201.0, 0.0};  // 2007-04-10 12:00 TDB
const Vec3 kR0(-140699693.0, -51614428.0, 980.0);
const Vec3 kV0(9.774596, -28.07828, 4.337725e-4);
const Vec3 kRf(-172682023.0, 176959469.0, 7948912.0);
const Vec3 kVf(-16.427384, -14.860506, 9.21486e-2);

const std::vector<std::string> kAllBodies{"mercury", "venus", "earth", "emb", "mars",
                                          "jupiter", "saturn", "uranus", "neptune"};

// Seconds from a to b, differencing the integral parts first so that JD rounding
// (~40 us at JD 2.45e6) does not enter.
double seconds_between(const Epoch& a, const Epoch& b) {
  return ((b.jd1 - a.jd1) + (b.jd2 - a.jd2)) * kDay;
}

// Expects `f` to throw EphemerisError whose message contains every string in `parts`.
template <class F>
void require_error_mentioning(F f, const std::vector<std::string>& parts) {
  bool thrown = false;
  try {
    f();
  } catch (const EphemerisError& e) {
    thrown = true;
    const std::string msg = e.what();
    for (const auto& p : parts) {
      INFO("message: " << msg << "\nexpected to contain: " << p);
      CHECK(msg.find(p) != std::string::npos);
    }
  }
  CHECK(thrown);
}

// Epochs spread over 1900-2100 (fractional days, so no grid alignment with the steps).
std::vector<Epoch> sample_epochs() {
  std::vector<Epoch> out;
  for (int k = 0; k < 40; ++k) out.push_back(Epoch{2451545.0, -36000.0 + k * 1811.37 + 0.29});
  return out;
}

}  // namespace

TEST_CASE("ephemeris: EMB at the Earth-Mars departure matches REFERENCE r0, v0", "[ephemeris]") {
  const BodyState s = sp::body_state("emb", kDeparture);
  const double dr = (s.r_km - kR0).norm();
  const double dv = (s.v_kms - kV0).norm();
  INFO("EMB - r0 = " << (s.r_km - kR0).transpose() << " km (|.| = " << dr << ")");
  INFO("|EMB v - v0| = " << dv * 1e3 << " m/s");
  // Observed: 2.88 km and 0.004 m/s. REFERENCE.md says ERFA lands ~3 km from r0; 10 km
  // leaves room for ERFA/DE version differences, yet fails for a wrong frame or Moon term.
  CHECK(dr < 10.0);
  // The out-of-plane component discriminates the obliquity: 84381.448" (used) gives
  // -dz = 2.3 km, the IAU 2006 value 84381.406" would give 8.2 km.
  CHECK(std::fabs(s.r_km.z() - kR0.z()) < 5.0);
  CHECK(dv < 1e-3);  // 1 m/s
}

TEST_CASE("ephemeris: Mars at arrival is within eraPlan94 accuracy of REFERENCE rf", "[ephemeris]") {
  const BodyState s = sp::body_state("Mars", kDeparture.plus_days(348.79));
  const double dr = (s.r_km - kRf).norm();
  const double dv = (s.v_kms - kVf).norm();
  INFO("|Mars r - rf| = " << dr << " km, |v - vf| = " << dv * 1e3 << " m/s");
  // Observed 13,716 km (REFERENCE: about 14,000 km); eraPlan94's documented Mars RMS
  // error vs DE200 is 7,690 km, maximum 9,000 km radial plus 26" in longitude.
  CHECK(dr < 20000.0);
  CHECK(dr > 1000.0);  // it is an analytic theory: agreement to < 1000 km would be suspect
  // Observed 3.3 m/s; eraPlan94's documented Mars velocity RMS error is 2 m/s.
  CHECK(dv < 6e-3);
}

TEST_CASE("ephemeris: velocity is the derivative of the position", "[ephemeris]") {
  // Simpson's rule over [t - D, t + D] with D = 0.25 day: truncation ~ (w D)^4 / 180,
  // w <= 0.19 rad/day (Mercury near perihelion) gives 3e-8; rounding is < 1e-10.
  // Tolerance 1e-6 relative of the displacement, the consistency the optimizer needs.
  const double D = 0.25;
  for (const auto& body : kAllBodies) {
    double worst = 0.0;
    for (const Epoch& t : sample_epochs()) {
      const BodyState m = sp::body_state(body, t.plus_days(-D));
      const BodyState c = sp::body_state(body, t);
      const BodyState p = sp::body_state(body, t.plus_days(D));
      const Vec3 dr = p.r_km - m.r_km;
      const Vec3 integral = (2.0 * D * kDay / 6.0) * (m.v_kms + 4.0 * c.v_kms + p.v_kms);
      worst = std::max(worst, (dr - integral).norm() / dr.norm());
    }
    INFO(body << ": worst relative mismatch " << worst);
    CHECK(worst < 1e-6);
  }
}

TEST_CASE("ephemeris: acceleration is the derivative of the velocity", "[ephemeris]") {
  // Same Simpson check one derivative higher; tolerance 1e-6 relative of the velocity
  // change (the brief's requirement for boundary-condition time derivatives).
  const double D = 0.25;
  for (const auto& body : kAllBodies) {
    double worst = 0.0;
    for (const Epoch& t : sample_epochs()) {
      const BodyState m = sp::body_state(body, t.plus_days(-D));
      const BodyState c = sp::body_state(body, t);
      const BodyState p = sp::body_state(body, t.plus_days(D));
      const Vec3 dv = p.v_kms - m.v_kms;
      const Vec3 integral = (2.0 * D * kDay / 6.0) * (m.a_kms2 + 4.0 * c.a_kms2 + p.a_kms2);
      worst = std::max(worst, (dv - integral).norm() / dv.norm());
    }
    INFO(body << ": worst relative mismatch " << worst);
    CHECK(worst < 1e-6);
  }
}

TEST_CASE("ephemeris: jerk is the derivative of the acceleration", "[ephemeris]") {
  // Simpson check of body_state(..., true).j_kms3 against the change of a. Earth and
  // EMB (a 5-point difference of a): 1e-6 relative, as above. The eraPlan94 bodies'
  // jerk is the interpolant's third derivative: exact inside each node interval, but
  // a Simpson rule over +-0.25 d spans several intervals and the quintic's third
  // derivative carries its O((n h)^3) truncation. Observed: Mercury 9.6e-5, Venus
  // 6.7e-6, Mars 1.1e-6, the outer planets below; tolerance 3e-4. Only d2psi/dtf2 of
  // the variable-date problems uses it (a second-derivative term of the model).
  const double D = 0.25;
  for (const auto& body : kAllBodies) {
    const double tol = (body == "earth" || body == "emb") ? 1e-6 : 3e-4;
    double worst = 0.0;
    for (const Epoch& t : sample_epochs()) {
      const BodyState m = sp::body_state(body, t.plus_days(-D), true);
      const BodyState c = sp::body_state(body, t, true);
      const BodyState p = sp::body_state(body, t.plus_days(D), true);
      const Vec3 da = p.a_kms2 - m.a_kms2;
      const Vec3 integral = (2.0 * D * kDay / 6.0) * (m.j_kms3 + 4.0 * c.j_kms3 + p.j_kms3);
      worst = std::max(worst, (da - integral).norm() / da.norm());
    }
    INFO(body << ": worst relative mismatch " << worst);
    CHECK(worst < tol);
  }
}

TEST_CASE("ephemeris: states are smooth at the scale of microseconds", "[ephemeris]") {
  // Epochs 1e-9 to 2e-7 day apart (0.1 ms to 17 ms): v must follow v0 + a0 dt. A
  // difference quotient of eraPlan94's positions fails this: eraPlan94 reduces the
  // epoch to one double of days (a staircase of ~2e-5 km in r), and over a 0.3-day
  // step that gave 5e-10 km/s of noise in Venus' v (measured), enough to stall
  // variable-date solves. Observed now: <= 1e-14 km/s for the eraPlan94 bodies,
  // 1.2e-12 km/s for earth/emb (eraEpv00's own velocity). Tolerance 1e-11 km/s:
  // 50x below the old noise, 8x above the worst observed.
  for (const auto& body : kAllBodies) {
    double worst = 0.0;
    for (const Epoch& e : sample_epochs()) {
      // jd2 in [0, 1), so that the epochs themselves are resolved to ~1e-16 day.
      const Epoch t{e.jd1 + std::floor(e.jd2), e.jd2 - std::floor(e.jd2)};
      const BodyState s0 = sp::body_state(body, t);
      for (int i = 1; i <= 200; ++i) {
        const double dt = i * 1e-9;
        const BodyState s = sp::body_state(body, t.plus_days(dt));
        worst = std::max(worst, (s.v_kms - s0.v_kms - s0.a_kms2 * (dt * kDay)).norm());
      }
    }
    INFO(body << ": worst velocity jump " << worst << " km/s");
    CHECK(worst < 1e-11);
  }
}

TEST_CASE("ephemeris: acceleration is close to the Sun's point-mass gravity", "[ephemeris]") {
  // Relative deviation of a from -mu r / r^3, worst over 1900-2100. Observed: EMB 4.7e-5
  // (Venus and Jupiter), Mars 1.2e-4 (Jupiter, direct and through the Sun's reflex
  // motion), Earth 6.7e-3 (the Moon pulls the Earth with 0.56 % of the Sun's force).
  // Tolerances are about twice the observed; the gap to the next body shows the check is
  // not vacuous (Jupiter's deviation, 1.3e-3, would fail the Mars tolerance).
  struct Case {
    const char* body;
    double tol;
  };
  for (const Case& k : {Case{"emb", 1e-4}, Case{"mars", 3e-4}, Case{"earth", 1.2e-2},
                        Case{"venus", 1.5e-4}, Case{"jupiter", 3e-3}}) {
    double worst = 0.0;
    for (const Epoch& t : sample_epochs()) {
      const BodyState s = sp::body_state(k.body, t);
      const double r = s.r_km.norm();
      const Vec3 g = -kMuSun * s.r_km / (r * r * r);
      worst = std::max(worst, (s.a_kms2 - g).norm() / g.norm());
    }
    INFO(k.body << ": worst relative deviation from two-body " << worst);
    CHECK(worst < k.tol);
  }
}

TEST_CASE("ephemeris: epoch parsing and formatting round trip", "[ephemeris]") {
  const Epoch t = sp::parse_epoch("2007-04-10T12:00");
  CHECK(t.jd1 == 2454201.0);
  CHECK(t.jd2 == 0.0);
  CHECK(sp::format_epoch_tdb(t) == "2007-04-10T12:00:00.000");

  // All accepted spellings of one instant agree exactly.
  const Epoch midnight = sp::parse_epoch("2007-04-10");
  for (const char* s : {"2007-04-10T00:00", "2007-04-10 00:00", "2007-04-10T00:00:00",
                        "2007-04-10T00:00:00.000000"}) {
    INFO(s);
    CHECK(seconds_between(midnight, sp::parse_epoch(s, "tdb")) == 0.0);
  }
  CHECK(seconds_between(midnight, t) == 43200.0);

  // format(parse(s)) reproduces s for millisecond strings (eraD2dtf rounding).
  for (const char* s : {"1900-01-01T00:00:00.000", "1999-12-31T23:59:59.999",
                        "2000-02-29T06:07:08.009", "2009-05-24T17:30:00.500",
                        "2099-12-31T23:59:59.000"}) {
    CHECK(sp::format_epoch_tdb(sp::parse_epoch(s)) == s);
  }
  // parse(format(e)) returns e to the 0.5 ms rounding of the format (plus 1 us of JD
  // arithmetic).
  for (int k = 0; k < 200; ++k) {
    const Epoch e{2415020.0, k * 367.123456789};
    const Epoch back = sp::parse_epoch(sp::format_epoch_tdb(e));
    CHECK(std::fabs(seconds_between(e, back)) <= 0.5e-3 + 1e-6);
  }
  // Rounding carries into the next day.
  CHECK(sp::format_epoch_tdb(Epoch{2454200.5, 1.0 - 1e-9}) == "2007-04-11T00:00:00.000");
}

TEST_CASE("ephemeris: time scales UTC, TAI, TT to TDB", "[ephemeris]") {
  const char* text = "2007-04-10T12:00:00";
  const Epoch tdb = sp::parse_epoch(text, "TDB");
  const Epoch tt = sp::parse_epoch(text, "TT");
  const Epoch tai = sp::parse_epoch(text, "TAI");
  const Epoch utc = sp::parse_epoch(text, "UTC");

  // TDB - TT at the geocentre: compare with the classic approximation
  // 1.657 ms sin g + 0.014 ms sin 2g (g = Earth's mean anomaly), good to ~30 us; and
  // |TDB - TT| < 2 ms always.
  // The TT-labelled instant, expressed in TDB, reads later by TDB - TT.
  const double tdb_minus_tt = seconds_between(tdb, tt);
  const double g = (357.53 + 0.98560028 * (2454201.0 - 2451545.0)) * M_PI / 180.0;
  const double approx = 1.657e-3 * std::sin(g) + 1.4e-5 * std::sin(2.0 * g);
  INFO("TDB - TT = " << tdb_minus_tt * 1e3 << " ms, approximation " << approx * 1e3 << " ms");
  CHECK(std::fabs(tdb_minus_tt - approx) < 3e-5);
  CHECK(std::fabs(tdb_minus_tt) < 2e-3);

  // TT = TAI + 32.184 s exactly, so the same label in TAI is 32.184 s later.
  CHECK(seconds_between(tt, tai) == Approx(32.184).margin(1e-6));
  // TAI - UTC = 33 s throughout 2006-2008.
  CHECK(seconds_between(tai, utc) == Approx(33.0).margin(1e-6));
  // So 12:00 UTC is 65.184 s + (TDB - TT) after 12:00 TDB: 65.1857 s observed.
  const double offset = seconds_between(tdb, utc);
  INFO("TDB - UTC = " << offset << " s");
  CHECK(offset == Approx(65.184 + tdb_minus_tt).margin(1e-6));
  CHECK(std::fabs(offset - 65.18) < 0.01);

  // Leap second: 2016-12-31T23:59:60.5 UTC is valid and lies 0.5 s before 2017-01-01.
  const Epoch leap = sp::parse_epoch("2016-12-31T23:59:60.5", "UTC");
  const Epoch next = sp::parse_epoch("2017-01-01T00:00:00", "UTC");
  CHECK(seconds_between(leap, next) == Approx(0.5).margin(1e-6));
  // And the day before the leap second is 2 s shorter than the span across it.
  const Epoch before = sp::parse_epoch("2016-12-31T23:59:59", "utc");
  CHECK(seconds_between(before, next) == Approx(2.0).margin(1e-6));
}

TEST_CASE("ephemeris: malformed epochs are rejected with the text quoted", "[ephemeris]") {
  for (const char* bad :
       {"", "2007", "2007-04", "2007-4-10", "07-04-10", "2007/04/10", " 2007-04-10",
        "2007-04-10 ", "2007-04-10x", "2007-04-10T", "2007-04-10T12", "2007-04-10T12:0",
        "2007-04-10T12:00:", "2007-04-10T12:00:00.", "2007-04-10T12:00:00Z",
        "2007-04-10T12:00:00.5junk", "2007-04-10t12:00", "+2007-04-10", "abcd-ef-gh",
        "2007-13-01", "2007-00-10", "2007-04-00", "2007-04-31", "2007-02-29", "1900-02-29",
        "2007-02-30", "2007-04-10T24:00", "2007-04-10T12:60", "2007-04-10T12:00:60"}) {
    INFO("text: \"" << bad << "\"");
    require_error_mentioning([&] { (void)sp::parse_epoch(bad); },
                             {"\"" + std::string(bad) + "\""});
  }
  // Leap days that exist are accepted.
  CHECK_NOTHROW(sp::parse_epoch("2000-02-29"));
  CHECK_NOTHROW(sp::parse_epoch("2008-02-29T23:59:59.999"));
  // Second 60 only in UTC and only on a leap-second day.
  CHECK_NOTHROW(sp::parse_epoch("2016-12-31T23:59:60", "UTC"));
  require_error_mentioning([] { (void)sp::parse_epoch("2016-12-30T23:59:60", "UTC"); },
                           {"\"2016-12-30T23:59:60\""});
  require_error_mentioning([] { (void)sp::parse_epoch("2016-12-31T23:59:60", "TT"); },
                           {"\"2016-12-31T23:59:60\""});
  // UTC has no TAI-UTC in ERFA before 1960.
  require_error_mentioning([] { (void)sp::parse_epoch("1959-06-01", "UTC"); },
                           {"\"1959-06-01\""});
  // Unknown scale is named.
  require_error_mentioning([] { (void)sp::parse_epoch("2007-04-10", "UT1"); }, {"UT1"});
}

TEST_CASE("ephemeris: validity ranges follow ERFA's status flags", "[ephemeris]") {
  // Earth/EMB: eraEpv00's 1900-2100 window (+-100 Julian years of J2000); the others
  // eraPlan94's 1000-3000 window (+-1 Julian millennium). At the stated limits ERFA
  // returns status 0 and 1e-6 day beyond them status +1.
  double pv[2][3], pvh[2][3], pvb[2][3];
  for (const char* body : {"earth", "emb"}) {
    const Epoch first = sp::ephemeris_first_epoch(body);
    const Epoch last = sp::ephemeris_last_epoch(body);
    CHECK(sp::format_epoch_tdb(first) == "1899-12-31T12:00:00.000");
    CHECK(sp::format_epoch_tdb(last) == "2100-01-01T12:00:00.000");
    CHECK(eraEpv00(first.jd1, first.jd2, pvh, pvb) == 0);
    CHECK(eraEpv00(last.jd1, last.jd2, pvh, pvb) == 0);
    CHECK(eraEpv00(first.jd1, first.jd2 - 1e-6, pvh, pvb) == 1);
    CHECK(eraEpv00(last.jd1, last.jd2 + 1e-6, pvh, pvb) == 1);
    CHECK_NOTHROW(sp::body_state(body, first));
    CHECK_NOTHROW(sp::body_state(body, last));
  }
  const Epoch mfirst = sp::ephemeris_first_epoch("mars");
  const Epoch mlast = sp::ephemeris_last_epoch("mars");
  CHECK(eraPlan94(mfirst.jd1, mfirst.jd2, 4, pv) == 0);
  CHECK(eraPlan94(mlast.jd1, mlast.jd2, 4, pv) == 0);
  CHECK(eraPlan94(mfirst.jd1, mfirst.jd2 - 1e-6, 4, pv) == 1);
  CHECK(eraPlan94(mlast.jd1, mlast.jd2 + 1e-6, 4, pv) == 1);
  CHECK_NOTHROW(sp::body_state("mars", mlast));

  // Outside: the message names the body and the epoch.
  const Epoch late = sp::parse_epoch("2100-01-02");
  require_error_mentioning([&] { (void)sp::body_state("emb", late); },
                           {"'emb'", "2100-01-02T00:00:00.000"});
  require_error_mentioning([&] { (void)sp::body_state("Earth", sp::parse_epoch("1899-12-31")); },
                           {"'Earth'", "1899-12-31T00:00:00.000"});
  CHECK_NOTHROW(sp::body_state("mars", late));  // within eraPlan94's window
  require_error_mentioning([] { (void)sp::body_state("neptune", sp::parse_epoch("3001-01-01")); },
                           {"'neptune'", "3001-01-01"});
  require_error_mentioning([] { (void)sp::body_state("mars", Epoch{NAN, 0.0}); }, {"'mars'"});
}

TEST_CASE("ephemeris: body names", "[ephemeris]") {
  for (const auto& b : kAllBodies) CHECK(sp::is_known_body(b));
  CHECK(sp::is_known_body("MARS"));
  CHECK_FALSE(sp::is_known_body("pluto"));
  CHECK_FALSE(sp::is_known_body("moon"));
  CHECK_FALSE(sp::is_known_body(""));
  // Case-insensitive lookup gives the same state.
  CHECK((sp::body_state("JUPITER", kDeparture).r_km - sp::body_state("jupiter", kDeparture).r_km)
            .norm() == 0.0);
  require_error_mentioning([] { (void)sp::body_state("pluto", kDeparture); }, {"'pluto'"});
  require_error_mentioning([] { (void)sp::ephemeris_first_epoch("vulcan"); }, {"'vulcan'"});
  require_error_mentioning([] { (void)sp::ephemeris_last_epoch("sun"); }, {"'sun'"});
  require_error_mentioning([] { (void)sp::synodic_period_days("earth", "ceres", kDeparture); },
                           {"'ceres'"});
}

TEST_CASE("ephemeris: Earth-Mars synodic period", "[ephemeris]") {
  // REFERENCE: about 779.9 days. From osculating two-body elements the value wanders:
  // EMB-Mars observed 780.02 d at the departure and 779.8-780.2 d over 1900-2100, so
  // 1 day. The Earth itself (not the EMB) carries the Moon's 12 m/s wobble, which moves
  // its osculating a by ~8e-4 relative: observed 777.5-782.5 d, so 3 days.
  const double emb = sp::synodic_period_days("emb", "mars", kDeparture);
  const double earth = sp::synodic_period_days("mars", "earth", kDeparture);
  INFO("EMB-Mars " << emb << " d, Earth-Mars " << earth << " d");
  CHECK(std::fabs(emb - 779.9) < 1.0);
  CHECK(std::fabs(earth - 779.9) < 3.0);
  for (const Epoch& t : sample_epochs()) {
    CHECK(std::fabs(sp::synodic_period_days("emb", "mars", t) - 779.9) < 1.0);
  }
  // Venus-Earth (583.9 d) checks that the formula is not specific to one pair; the
  // tolerance covers the same osculating variation.
  CHECK(std::fabs(sp::synodic_period_days("venus", "emb", kDeparture) - 583.9) < 2.0);
  require_error_mentioning([] { (void)sp::synodic_period_days("mars", "Mars", kDeparture); },
                           {"same mean motion"});
}
