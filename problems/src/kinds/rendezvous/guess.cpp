// Multi-revolution first iterate of a fixed-time rendezvous (see the header).
#include <spiral/kinds/rendezvous/guess.hpp>
#include <spiral/dynamics/rk8.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace spiral::problems {

namespace {

constexpr double kTwoPi = 2.0 * std::numbers::pi;
constexpr double kMaxTilt = 2.0;          // |c1|: beyond it the profile is bang-bang anyway
constexpr double kAngleTolerance = 1e-6;  // rad
constexpr double kEnergyTolerance = 1e-6; // relative

using State = ModelTypes<HeliocentricThrust>::State;
using Inputs = ModelTypes<HeliocentricThrust>::Inputs;

// Signed angle from a to b about the unit vector `axis`, in (-pi, pi]: that of their
// projections on the plane normal to it (the triple product ignores the components
// along the axis; the dot product has them removed).
double step_angle(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& axis) {
  return std::atan2(a.cross(b).dot(axis), a.dot(b) - a.dot(axis) * b.dot(axis));
}

struct Outcome {
  double energy = 0.0;  // v^2/2 - mu/r at t_f
  double angle = 0.0;   // swept about the departure normal, rad
  bool valid = false;   // integrated faithfully and never near the Sun
};

// A member is discarded (its outcome is NaN to the searches) when it comes within
// kCrashRadius of the Sun or when a stage integrated in twice the problem's steps
// moves its state by more than kStageTolerance relative to |(r, v)|: deep inward
// spirals make stages of a large fraction of an orbit, whose RK8 error, not the
// thrust, then sets the final energy (measured on P0 and P1 of TOPS at 40 stages of
// one step: such members err by 1e-2 and more, the others by 1e-3 and less).
constexpr double kCrashRadius = 1e-2;     // DU
constexpr double kStageTolerance = 1e-3;  // relative

double energy(const State& s, double mu) { return 0.5 * s.segment<3>(3).squaredNorm() - mu / s.head<3>().norm(); }

// The propagated member (c0, c1) of the family; controls and states into u, x when given.
Outcome simulate(const RendezvousProblem& p, const Eigen::Vector3d& axis, double c0, double c1,
                 Eigen::MatrixXd* u, Eigen::MatrixXd* x) {
  const int n = p.spec().stages;
  const int steps = p.spec().steps_per_stage;
  const double h = p.stage_duration_nd();
  State s;
  s.head<6>() = p.departure_nd();
  s[6] = 1.0;
  if (x) x->col(0) = s;
  Outcome o;
  o.valid = true;
  for (int k = 0; k < n; ++k) {
    const double tau = 2.0 * (k + 0.5) / n - 1.0;
    const double a = std::clamp(c0 - c1 * tau, -1.0, 1.0);
    // Thrust along the velocity in RSW (eq. 2.10-2.11): u_r = cos(beta) sin(alpha),
    // u_s = cos(beta) cos(alpha), so alpha = atan2(v_r, v_s); against it for a < 0.
    const Eigen::Vector3d r = s.head<3>(), v = s.segment<3>(3);
    const Eigen::Vector3d r_hat = r.normalized();
    const Eigen::Vector3d s_hat = r.cross(v).normalized().cross(r_hat);
    double yaw = std::atan2(v.dot(r_hat), v.dot(s_hat));
    if (a < 0.0) yaw += yaw > 0.0 ? -std::numbers::pi : std::numbers::pi;
    const Inputs in(std::abs(a), yaw, 0.0);
    State s1, s2;
    rk8_propagate(p.model(), s, in, k * h, (k + 1) * h, steps, s1);
    rk8_propagate(p.model(), s, in, k * h, (k + 1) * h, 2 * steps, s2);
    if (!s1.allFinite() || s1.head<3>().norm() < kCrashRadius || (s1 - s2).head<6>().norm() > kStageTolerance * s.head<6>().norm())
      o.valid = false;
    o.angle += step_angle(r, s1.head<3>(), axis);
    s = s1;
    if (u) u->col(k) = in;
    if (x) x->col(k + 1) = s;
    if (!o.valid && !u) break;
  }
  o.energy = energy(s, p.model().mu);
  if (!o.valid && !u) o.energy = o.angle = std::numeric_limits<double>::quiet_NaN();
  return o;
}

// A root of f on [lo, hi] by the Illinois variant of regula falsi, f(lo) and f(hi) of
// opposite signs; an invalid (NaN) trial ends it at the better end.
template <class F>
double refine_root(F& f, double lo, double hi, double flo, double fhi, double tolerance) {
  int side = 0;
  double z = lo;
  for (int it = 0; it < 100; ++it) {
    z = (lo * fhi - hi * flo) / (fhi - flo);
    const double fz = f(z);
    if (std::isnan(fz)) return std::abs(flo) < std::abs(fhi) ? lo : hi;
    if (std::abs(fz) < tolerance || hi - lo < 1e-14) return z;
    if ((fz > 0.0) == (fhi > 0.0)) {
      hi = z;
      fhi = fz;
      if (side == -1) flo *= 0.5;
      side = -1;
    } else {
      lo = z;
      flo = fz;
      if (side == 1) fhi *= 0.5;
      side = 1;
    }
  }
  return z;
}

// The root of f on [lo, hi] nearest `preferred`: f is sampled on kGrid intervals and
// the sign change nearest `preferred` refined. The extreme members of the family can
// be far from monotone (a spiral deep into the Sun, steps of a large fraction of an
// orbit), so no single bracket over the whole range is trusted. Without a sign
// change, the sample with the smallest |f|; NaN samples (discarded members) are
// never chosen.
template <class F>
double nearest_root(F&& f, double lo, double hi, double preferred, double tolerance) {
  constexpr int kGrid = 16;
  std::array<double, kGrid + 1> z{}, fz{};
  for (int i = 0; i <= kGrid; ++i) {
    z[i] = lo + (hi - lo) * i / kGrid;
    fz[i] = f(z[i]);
  }
  int best = -1;
  for (int i = 0; i < kGrid; ++i) {
    if (std::isnan(fz[i]) || std::isnan(fz[i + 1]) || (fz[i] > 0.0) == (fz[i + 1] > 0.0)) continue;
    const auto distance = [&](int j) { return std::abs(0.5 * (z[j] + z[j + 1]) - preferred); };
    if (best < 0 || distance(i) < distance(best)) best = i;
  }
  if (best >= 0) return refine_root(f, z[best], z[best + 1], fz[best], fz[best + 1], tolerance);
  int closest = -1;
  for (int i = 0; i <= kGrid; ++i)
    if (!std::isnan(fz[i]) && (closest < 0 || std::abs(fz[i]) < std::abs(fz[closest]))) closest = i;
  return closest < 0 ? preferred : z[closest];
}

}  // namespace

double swept_angle(const Eigen::Ref<const Eigen::Matrix3Xd>& r, const Eigen::Vector3d& axis) {
  double angle = 0.0;
  for (Eigen::Index k = 0; k + 1 < r.cols(); ++k) angle += step_angle(r.col(k), r.col(k + 1), axis);
  return angle;
}

double angle_about(const Eigen::Vector3d& from, const Eigen::Vector3d& to, const Eigen::Vector3d& axis) {
  const double a = step_angle(from, to, axis);
  return a < 0.0 ? a + kTwoPi : a;
}

Eigen::Vector3d departure_normal(const RendezvousProblem& p) {
  const Vec6& x0 = p.departure_nd();
  return x0.head<3>().cross(x0.tail<3>()).normalized();
}

double trajectory_revolutions(const RendezvousProblem& p, const Eigen::Ref<const Eigen::MatrixXd>& x) {
  const Eigen::Matrix3Xd r = x.topRows(3);
  return swept_angle(r, departure_normal(p)) / kTwoPi;
}

RevolutionGuess revolution_guess(const RendezvousProblem& p, int revolutions) {
  if (revolutions < 0) throw std::invalid_argument("revolution_guess: revolutions must be non-negative");
  const Eigen::Vector3d axis = departure_normal(p);
  const Vec6& x0 = p.departure_nd();
  const Vec6& xt = p.arrival_nd();
  const double mu = p.model().mu;
  RevolutionGuess g;
  g.target_angle_rad = kTwoPi * revolutions + angle_about(x0.head<3>(), xt.head<3>(), axis);
  const double target_energy = 0.5 * xt.tail<3>().squaredNorm() - mu / xt.head<3>().norm();
  g.target_semi_major_axis_au = -0.5 * mu / target_energy;

  // Inner search: the mean throttle that ends at the target's orbital energy, the one
  // nearest a coast; outer: the tilt that ends at the target angle, the least tilted.
  const auto mean_for = [&](double c1) {
    const double reach = 1.0 + std::abs(c1);
    return nearest_root(
        [&](double c0) { return simulate(p, axis, c0, c1, nullptr, nullptr).energy / target_energy - 1.0; },
        -reach, reach, 0.0, 0.1 * kEnergyTolerance);
  };
  const double c1 = nearest_root(
      [&](double t) { return simulate(p, axis, mean_for(t), t, nullptr, nullptr).angle - g.target_angle_rad; },
      -kMaxTilt, kMaxTilt, 0.0, 0.1 * kAngleTolerance);
  const double c0 = mean_for(c1);

  const int n = p.spec().stages;
  g.trajectory.u.resize(3, n);
  g.trajectory.x.resize(RendezvousProblem::nx, n + 1);
  g.trajectory.w.resize(0);
  g.trajectory.lambda.setZero(RendezvousProblem::nc);
  const Outcome o = simulate(p, axis, c0, c1, &g.trajectory.u, &g.trajectory.x);
  g.mean_throttle = c0;
  g.throttle_tilt = c1;
  g.swept_angle_rad = o.angle;
  g.semi_major_axis_au = -0.5 * mu / o.energy;
  g.matched = o.valid && std::abs(o.angle - g.target_angle_rad) < kAngleTolerance &&
              std::abs(o.energy / target_energy - 1.0) < kEnergyTolerance;
  return g;
}

}  // namespace spiral::problems
