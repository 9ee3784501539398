// The maximum eclipse duration as a stage penalty (thesis sec. 6.2, eq. 6.6 with eq. 6.2):
//   g_k = Delta t_eclipse,k - Delta t_eclipse,max,  L_k = c g_k^2 for g_k > 0,
// Delta t_eclipse,k the duration of the cylindrical-shadow passage of the osculating
// Keplerian orbit of stage k's state, the Sun held fixed through it (sec. 6.2.1, 6.2.4:
// the shadow quartic and Kepler's equation, dynamics/cylindrical_shadow.hpp). Which stages
// pay:
//   - in_shadow (the thesis, sec. 6.2.5): a stage whose position is in the shadow cylinder,
//     the duration of the passage it is in; successive stages of one passage each pay;
//   - eclipse_season: every stage whose osculating orbit crosses the shadow, the longest
//     passage of that orbit (smooth in the state; more stages pay per eclipse).
// The Sun direction is the unit vector of the problem's Kepler Sun at the stage's time
// x[0], so the penalty's derivatives include its time dependence. The limit is given in
// minutes; g is in the problem's time unit, as the apsis penalties' g is in its length
// unit, so c weighs the nondimensional excess (the thesis' c = 1000 of sec. 6.2.6 binds
// the limit to about a minute in mars_eclipse_40_94min.toml's units). `Model` is the
// state representation (phase/stage_terms.hpp): geo::MeeSundman, x = [t, p, f, g, h, k,
// L, m], or geo::CartesianSundman, x = [t, r, v, m], whose osculating MEE (eq. 2.14-2.15,
// the inverse of eq. 2.22) are formed over T first, so the derivatives chain through the
// conversion (nondimensional, gravitational parameter mu, time unit tu_minutes).
#pragma once

#include <array>
#include <string>

#include <spiral/astro/elements.hpp>
#include <spiral/dynamics/cylindrical_shadow.hpp>
#include <spiral/dynamics/geocentric.hpp>
#include <spiral/dynamics/kepler_orbit.hpp>
#include <spiral/dynamics/scalar.hpp>
#include <spiral/phase/stage_terms.hpp>

namespace spiral::problems {

enum class EclipseStages { in_shadow, eclipse_season };

namespace detail {
// The osculating MEE [p, f, g, h, k, L] of a many-revolution state, over T.
template <class T>
std::array<T, 6> osculating_mee(const geo::MeeSundman*, double, const std::array<T, kManyRevNx>& x) {
  return {x[1], x[2], x[3], x[4], x[5], x[6]};
}
// The Cartesian state's: geo::cartesian_to_mee over T (astro/elements.hpp).
template <class T>
std::array<T, 6> osculating_mee(const geo::CartesianSundman*, double mu, const std::array<T, kManyRevNx>& x) {
  return geo::cartesian_to_mee<T>({x[1], x[2], x[3]}, {x[4], x[5], x[6]}, mu,
                                  [](const T& y, const T& z) { return scalar::atan2_t(y, z); });
}
}  // namespace detail

template <class Model = geo::MeeSundman>
class EclipseDurationTerm final : public ScalarStageTerm<EclipseDurationTerm<Model>, kManyRevNx, kManyRevNu>,
                                  public PenaltyWeightControl {
 public:
  // body_radius, mu: nondimensional; tu_minutes: the time unit in minutes; limit in minutes.
  EclipseDurationTerm(const geo::KeplerOrbit& sun, double body_radius, double mu, double tu_minutes,
                      double limit_minutes, double weight, EclipseStages stages)
      : sun_(sun), rb_(body_radius), mu_(mu), tu_min_(tu_minutes), limit_(limit_minutes / tu_minutes), c_(weight),
        stages_(stages) {}
  [[nodiscard]] std::string name() const override { return "eclipse_duration_max"; }
  [[nodiscard]] bool active() const override { return c_ > 0.0; }

  // The duration (minutes) the term measures at a state, with T = double or ad::Dual2.
  template <class T>
  T duration_minutes(const std::array<T, kManyRevNx>& x) const {
    return tu_min_ * duration(x);
  }
  // The same in the problem's time unit.
  template <class T>
  T duration(const std::array<T, kManyRevNx>& x) const {
    using scalar::rpow;
    using scalar::sq;
    using scalar::time_function;
    const geo::KeplerKinematics k = sun_.kinematics(scalar::val(x[0]));
    const T sx = time_function(x[0], k.r[0], k.v[0], k.a[0]);
    const T sy = time_function(x[0], k.r[1], k.v[1], k.a[1]);
    const T sz = time_function(x[0], k.r[2], k.v[2], k.a[2]);
    const T is = rpow(sq(sx) + sq(sy) + sq(sz), -0.5);
    const std::array<T, 3> s_hat{sx * is, sy * is, sz * is};
    const std::array<T, 6> e = detail::osculating_mee(static_cast<const Model*>(nullptr), mu_, x);
    const auto d = geo::cylindrical_eclipse_duration(e[0], e[1], e[2], e[3], e[4], e[5], s_hat, rb_, mu_);
    return stages_ == EclipseStages::in_shadow ? d.current : d.longest;
  }

  template <class T>
  T value(const StageAt&, const std::array<T, kManyRevNx>& x, const std::array<T, kManyRevNu>&) const {
    const T g = duration(x) - limit_;
    if (!(detail::value_of(g) > 0.0)) return T(0.0);
    return (c_ * scale_) * (g * g);
  }

 private:
  geo::KeplerOrbit sun_;
  double rb_, mu_, tu_min_, limit_, c_;
  EclipseStages stages_;
};

}  // namespace spiral::problems
