// Epochs, time scales and analytic ephemerides through ERFA.
// All states are heliocentric, ecliptic and mean equinox of J2000, in km and km/s. The
// ecliptic is JPL's (DE/Horizons): the ICRS rotated about x by the IAU 1976 obliquity
// 84381.448", which is also the obliquity eraPlan94 uses internally.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <string_view>
#include <stdexcept>

namespace spiral::problems {

using Vec3 = Eigen::Vector3d;

// A TDB epoch as a two-part Julian date (jd1 + jd2), jd1 holding the integral day part.
struct Epoch {
  double jd1 = 2451545.0;
  double jd2 = 0.0;
  [[nodiscard]] double jd() const { return jd1 + jd2; }
  [[nodiscard]] double days_since_j2000() const { return (jd1 - 2451545.0) + jd2; }
  [[nodiscard]] Epoch plus_days(double d) const { return Epoch{jd1, jd2 + d}; }
  // Days from `earlier` to this epoch, part by part to keep the precision of the
  // two-part Julian dates.
  [[nodiscard]] double days_since(const Epoch& earlier) const { return (jd1 - earlier.jd1) + (jd2 - earlier.jd2); }
};

// Thrown for a malformed date, an unknown time scale or body, or an epoch outside
// the range the ephemeris supports. The message names the offending text.
struct EphemerisError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// Parses "YYYY-MM-DD", "YYYY-MM-DDThh:mm", "YYYY-MM-DDThh:mm:ss[.fff]" (also with a space
// for 'T') in the time scale `scale` ("TDB", "TT", "TAI" or "UTC") and returns TDB.
Epoch parse_epoch(const std::string& text, const std::string& scale = "TDB");
// ISO 8601 TDB string, milliseconds, e.g. "2007-04-10T12:00:00.000".
std::string format_epoch_tdb(const Epoch& e);

// Bodies: "mercury", "venus", "earth", "emb" (Earth-Moon barycentre), "mars", "jupiter",
// "saturn", "uranus", "neptune" (case-insensitive).
bool is_known_body(const std::string& name);
// The known bodies' names, comma-separated, in the order above (for error messages).
std::string known_bodies();
// ASCII lower case (body names, time scales, key suggestions).
std::string ascii_lower(std::string_view s);
// First and last epoch for which body_state accepts the body (ERFA's stated validity):
// earth and emb J1900.0-J2100.0 TDB (eraEpv00), the others J1000.0-J3000.0 TDB (eraPlan94).
Epoch ephemeris_first_epoch(const std::string& body);
Epoch ephemeris_last_epoch(const std::string& body);

struct BodyState {
  Vec3 r_km;
  Vec3 v_kms;
  Vec3 a_kms2;  // acceleration, d v / dt of the same ephemeris (for time derivatives)
  Vec3 j_kms3 = Vec3::Zero();  // jerk, d a / dt (only with body_state(..., true))
};
// Heliocentric ecliptic J2000 state. Throws EphemerisError outside the valid range or for
// an unknown body. r, v, a are mutually consistent (v = dr/dt, a = dv/dt to ~1e-7):
// earth from eraEpv00, emb = earth + moon (eraMoon98) / (1 + 81.30056), the others from
// eraPlan94 positions through a smooth interpolant of their finite-difference r, v, a
// (eraPlan94's own velocity is a two-body approximation, not the derivative of its
// position; see ephemeris.cpp). With `with_jerk` also d a / dt: for the eraPlan94 bodies
// the interpolant's own (exact) derivative, for earth and emb a 5-point difference of a.
BodyState body_state(const std::string& body, const Epoch& t, bool with_jerk = false);

// Geocentric states of the Sun and the Moon in ICRS-aligned equatorial axes (the frame
// of the geocentric problems), km and km/s, with the range check of body_state ("earth"):
// the Sun as minus eraEpv00's heliocentric Earth, the Moon from eraMoon98 (TT argument;
// TDB is passed, |TDB - TT| < 2 ms moves it by < 2 m). Their osculating orbits at an
// epoch give the Keplerian Sun and Moon of thesis sec. 5.3.2.
struct GeocentricState {
  Vec3 r_km;
  Vec3 v_kms;
};
GeocentricState sun_geocentric_equatorial(const Epoch& t);
GeocentricState moon_geocentric_equatorial(const Epoch& t);

// The frame of a Mars-centred problem (thesis sec. 6.2.6), as a rotation from the J2000
// ecliptic: z along Mars' north pole at t (IAU WGCCRE 2009: alpha_0 = 317.68143 -
// 0.1061 T, delta_0 = 52.88650 - 0.0609 T deg in the ICRS, T in Julian centuries of TDB
// from J2000), x along the ascending node of the J2000 ecliptic on Mars' equator
// (z x z_ecliptic), y = z x x. With it the thesis' initial orbit (i 92.7 deg, Omega 30 deg at
// 2024-01-01) has the beta angle -33.50 deg; the thesis reports -33.48 (Fig. 6.12).
Eigen::Matrix3d mars_equatorial_from_ecliptic(const Epoch& t);
// The Sun about a planet in that planet's frame, km and km/s: "earth", the geocentric Sun
// above (ICRS-aligned equatorial axes); "mars", minus body_state("mars") rotated into the
// frame of mars_equatorial_from_ecliptic. EphemerisError for another body.
GeocentricState sun_planetocentric(const std::string& body, const Epoch& t);

// Synodic period of two bodies from their mean motions at `t`, in days
// (Earth-Mars about 779.9 days).
double synodic_period_days(const std::string& body_a, const std::string& body_b, const Epoch& t);

}  // namespace spiral::problems
