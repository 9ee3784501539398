// Canonical units for nondimensional dynamics. Base units: DU (km), TU (s),
// MU (kg); TU is chosen so that the central body's gravitational parameter is
// 1 DU^3/TU^2 when built with `heliocentric`/`from`. Force is kg km/s^2 = kN
// in the base units, so thrust given in newtons is divided by 1000 first.
#pragma once

#include <cmath>
#include <stdexcept>

namespace spiral::problems {

inline constexpr double kG0_m_s2 = 9.80665;         // standard gravity, m/s^2 (eq. 2.6)
inline constexpr double kAU_km = 149597870.7;        // astronomical unit (IAU 2012), km
inline constexpr double kDay_s = 86400.0;            // day, s

struct Units {
  double du_km = 1.0;      // distance unit DU, km
  double tu_s = 1.0;       // time unit TU, s
  double mu_kg = 1.0;      // mass unit MU, kg
  double gm_km3_s2 = 1.0;  // gravitational parameter the units were built on, km^3/s^2

  // Derived units.
  [[nodiscard]] double vu_km_s() const { return du_km / tu_s; }           // VU, km/s
  [[nodiscard]] double au_km_s2() const { return du_km / (tu_s * tu_s); } // acceleration unit, km/s^2
  [[nodiscard]] double fu_kn() const { return mu_kg * au_km_s2(); }       // FU, kg km/s^2 = kN
  [[nodiscard]] double gm_unit() const { return du_km * du_km * du_km / (tu_s * tu_s); }  // km^3/s^2

  // DU = du_km, TU = sqrt(DU^3 / mu), so mu = 1 DU^3/TU^2.
  static Units from(double du_km, double mu_km3_s2, double mu_kg) {
    if (!(du_km > 0.0) || !(mu_km3_s2 > 0.0) || !(mu_kg > 0.0))
      throw std::invalid_argument("Units::from: units must be positive");
    Units u;
    u.du_km = du_km;
    u.tu_s = std::sqrt(du_km * du_km * du_km / mu_km3_s2);
    u.mu_kg = mu_kg;
    u.gm_km3_s2 = mu_km3_s2;
    return u;
  }
  // Thrust units (eq. 4.17d, 4.27): DU = du_km, TU = time_factor sqrt(DU^3 / mu), FU =
  // T_max, MU = FU TU^2 / DU (kN s^2 / km = kg), so that the maximum thrust is 1 FU.
  static Units thrust_scaled(double du_km, double mu_km3_s2, double thrust_newtons, double time_factor) {
    if (!(du_km > 0.0) || !(mu_km3_s2 > 0.0) || !(thrust_newtons > 0.0) || !(time_factor > 0.0))
      throw std::invalid_argument("Units::thrust_scaled: arguments must be positive");
    Units u;
    u.du_km = du_km;
    u.tu_s = time_factor * std::sqrt(du_km * du_km * du_km / mu_km3_s2);
    u.mu_kg = (thrust_newtons * 1e-3) * u.tu_s * u.tu_s / du_km;
    u.gm_km3_s2 = mu_km3_s2;
    return u;
  }
  // DU = 1 AU.
  static Units heliocentric(double mu_sun_km3_s2, double mass_kg) {
    return from(kAU_km, mu_sun_km3_s2, mass_kg);
  }

  // Conversions to and from nondimensional values.
  [[nodiscard]] double mu_nd(double mu_km3_s2) const { return mu_km3_s2 / gm_unit(); }
  [[nodiscard]] double length_nd(double km) const { return km / du_km; }
  [[nodiscard]] double time_nd(double s) const { return s / tu_s; }
  [[nodiscard]] double days_nd(double days) const { return days * kDay_s / tu_s; }
  [[nodiscard]] double speed_nd(double km_s) const { return km_s / vu_km_s(); }
  [[nodiscard]] double mass_nd(double kg) const { return kg / mu_kg; }
  // N = kg m/s^2 = 1e-3 kN.
  [[nodiscard]] double thrust_nd(double newtons) const { return newtons * 1e-3 / fu_kn(); }
  // Exhaust velocity Isp g0 (eq. 2.6): m/s -> km/s -> VU.
  [[nodiscard]] double exhaust_velocity_nd(double isp_s) const {
    return isp_s * kG0_m_s2 * 1e-3 / vu_km_s();
  }
  [[nodiscard]] double length_km(double nd) const { return nd * du_km; }
  [[nodiscard]] double time_s(double nd) const { return nd * tu_s; }
  [[nodiscard]] double time_days(double nd) const { return nd * tu_s / kDay_s; }
  [[nodiscard]] double speed_km_s(double nd) const { return nd * vu_km_s(); }
  [[nodiscard]] double mass_kg(double nd) const { return nd * mu_kg; }
  [[nodiscard]] double thrust_newtons(double nd) const { return nd * fu_kn() * 1e3; }
};

}  // namespace spiral::problems
