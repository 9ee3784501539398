// Steering of a coasting stage for models with RSW spherical thrust controls
// p = [T, alpha, beta, ...] (thrust direction cos(beta) [sin(alpha) r_hat +
// cos(alpha) s_hat] + sin(beta) w_hat, eq. 2.10-2.11).
//
// Why: at zero throttle the angles do not change the transition, so their
// gradient vanishes and a gradient method never moves them; yet the throttle's
// own gradient, dJ/dT = (T_max/m) g . d(alpha, beta) + (mass cost), depends on
// them. With an unfavourable direction dJ/dT > 0 on every coasting stage and
// the throttle stays at its bound 0 for good: a spurious stationary point of
// the spherical parametrisation, which a Cartesian thrust vector does not have.
// (A coast from a coasting first iterate is exactly this.) The first-order best
// direction is d* = -g / |g| with g the gradient of the cost-to-go at the
// stage's end along unit thrust accelerations in R, S and W: for a Cartesian
// state Lawden's primer vector, in general B^T V_x. Setting the angles of a
// coasting stage to d* changes neither the stage's transition nor the cost, and
// gives the throttle a descent direction wherever thrusting can pay off.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <numbers>

namespace spiral::problems {

// Sets p[1], p[2] (alpha, beta) of a stage whose throttle p[0] is zero to the
// first-order best thrust direction for the cost-to-go gradient vx_next at the
// stage's end, the stage spanning dtau of the model's independent variable from
// x at tau. The directional effects are central differences of the rhs between
// opposite unit directions at full throttle (the mass-flow term, the same for
// every direction, cancels), carried to the stage's end to second order in
// dtau. Returns true if the angles changed. No allocation.
template <class Model>
bool orient_coasting_steering(const Model& model, const std::array<double, Model::nx>& x,
                              std::array<double, Model::np>& p, double tau, double dtau,
                              const Eigen::Ref<const Eigen::VectorXd>& vx_next) {
  static_assert(Model::np >= 3, "RSW spherical controls [T, alpha, beta] first");
  if (p[0] != 0.0) return false;
  constexpr double half_pi = 0.5 * std::numbers::pi;
  // (alpha, beta) of +R, -R, +S, -S, +W, -W.
  constexpr double dirs[6][2] = {{half_pi, 0.0}, {-half_pi, 0.0}, {0.0, 0.0},
                                 {std::numbers::pi, 0.0}, {0.0, half_pi}, {0.0, -half_pi}};
  std::array<double, Model::np> q = p;
  q[0] = 1.0;
  std::array<double, Model::nx> fp{}, fm{}, df{}, xe{}, ge{};
  double g[3];
  double xscale = 1.0;
  for (int i = 0; i < Model::nx; ++i) xscale = std::fmax(xscale, std::fabs(x[i]));
  for (int axis = 0; axis < 3; ++axis) {
    q[1] = dirs[2 * axis][0];
    q[2] = dirs[2 * axis][1];
    model.rhs(x, q, tau, fp);
    q[1] = dirs[2 * axis + 1][0];
    q[2] = dirs[2 * axis + 1][1];
    model.rhs(x, q, tau, fm);
    // df: the rate a unit thrust acceleration along +axis adds. Its effect on
    // x_{k+1} to second order in dtau: dtau df + dtau^2/2 (df/dx) df (so that a
    // position-only V_x still sees it); (df/dx) df by a central difference of
    // the thrust-free rhs.
    double dn = 0.0;
    for (int i = 0; i < Model::nx; ++i) {
      df[i] = 0.5 * (fp[i] - fm[i]);
      dn = std::fmax(dn, std::fabs(df[i]));
    }
    double s = 0.0;
    for (int i = 0; i < Model::nx; ++i) s += vx_next[i] * df[i];
    if (dn > 0.0) {
      q[0] = 0.0;
      const double eps = 1e-6 * xscale / dn;
      for (int i = 0; i < Model::nx; ++i) xe[i] = x[i] + eps * df[i];
      model.rhs(xe, q, tau, fp);
      for (int i = 0; i < Model::nx; ++i) xe[i] = x[i] - eps * df[i];
      model.rhs(xe, q, tau, ge);
      for (int i = 0; i < Model::nx; ++i) s += 0.5 * dtau * vx_next[i] * (fp[i] - ge[i]) / (2.0 * eps);
      q[0] = 1.0;
    }
    g[axis] = dtau * s;
  }
  const double norm = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
  if (!(norm > 0.0) || !std::isfinite(norm)) return false;
  const double dr = -g[0] / norm, ds = -g[1] / norm, dw = -g[2] / norm;
  const double alpha = std::atan2(dr, ds);
  const double beta = std::asin(std::fmax(-1.0, std::fmin(1.0, dw)));
  // Unchanged when the current direction is already d* (to rounding).
  const double cb = std::cos(p[2]);
  const double cur[3] = {cb * std::sin(p[1]), cb * std::cos(p[1]), std::sin(p[2])};
  if (cur[0] * dr + cur[1] * ds + cur[2] * dw > 1.0 - 1e-14) return false;
  p[1] = alpha;
  p[2] = beta;
  return true;
}

// The same for a ddp::Problem's stage: controls u = [T, alpha, beta] followed
// by the model's parameters w (np = 3 + size of w); writes u's angles.
template <class Model>
bool orient_coasting_steering(const Model& model, const Eigen::Ref<const Eigen::VectorXd>& x,
                              const Eigen::Ref<const Eigen::VectorXd>& w, double tau, double dtau,
                              const Eigen::Ref<const Eigen::VectorXd>& vx_next, Eigen::Ref<Eigen::VectorXd> u) {
  std::array<double, Model::nx> xa;
  std::array<double, Model::np> p;
  for (int i = 0; i < Model::nx; ++i) xa[i] = x[i];
  for (int i = 0; i < 3; ++i) p[i] = u[i];
  for (int i = 3; i < Model::np; ++i) p[i] = w[i - 3];
  if (!orient_coasting_steering(model, xa, p, tau, dtau, vx_next)) return false;
  u[1] = p[1];
  u[2] = p[2];
  return true;
}

}  // namespace spiral::problems
