// The Cartesian thrust control set (thesis eq. 2.4): u = [u_x, u_y, u_z], the thrust
// over its maximum along the model's axes, each in [-1, 1]; the norm bound |u| <= 1 is
// the problem's to impose (the CRTBP kind charges a stage penalty beyond it). A coast
// needs no steering: the vector carries its own direction, and its gradient does not
// vanish at u = 0 as the spherical angles' does (steering.hpp). A forced coast bounds
// every component to 0. Models follow the concept of rk8.hpp with inputs [u, w...].
#pragma once

#include <spiral/ddp/problem.hpp>

#include <Eigen/Core>

namespace spiral::problems {

struct CartesianThrustControls {
  static constexpr int nu = 3;
  static void bounds(Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) {
    lo.setConstant(-1.0);
    hi.setConstant(1.0);
  }
  static void coast_bounds(Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) {
    lo.setZero();
    hi.setZero();
  }
  template <class Model>
  static bool orient_idle(const Model&, const ddp::VectorXd&, const ddp::VectorXd&, double, double,
                          const Eigen::Ref<const ddp::VectorXd>&, Eigen::Ref<ddp::VectorXd>) {
    return false;
  }
};

}  // namespace spiral::problems
