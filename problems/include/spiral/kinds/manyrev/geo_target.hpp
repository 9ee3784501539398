// The GEO terminal constraints of the many-revolution transfers (eq. 4.16b, 4.26a).
#pragma once

#include <spiral/astro/elements.hpp>

#include <Eigen/Core>
#include <array>
#include <cmath>

namespace spiral::problems::geo {

// GEO terminal constraints with value, Jacobian and Hessians with respect to
// the 8-element model state.
using Constraint5 = Eigen::Matrix<double, 5, 1>;
using ConstraintJac = Eigen::Matrix<double, 5, 8>;
using ConstraintHess = std::array<Eigen::Matrix<double, 8, 8>, 5>;

// An MEE target orbit (eq. 6.5c, Case E): psi = [p, f, g, h, k] - target, the final
// longitude free; linear. GEO (eq. 4.26a) is the target [p_GEO, 0, 0, 0, 0].
inline void mee_target_constraints(const State8& x, const std::array<double, 5>& target, Constraint5& psi,
                                   ConstraintJac& J, ConstraintHess& H) {
  psi << x[1] - target[0], x[2] - target[1], x[3] - target[2], x[4] - target[3], x[5] - target[4];
  J.setZero();
  for (int i = 0; i < 5; ++i) J(i, 1 + i) = 1.0;
  for (auto& Hi : H) Hi.setZero();
}

// Eq. 4.26a (MEE): psi = [p - p_target, f, g, h, k]; linear.
inline void geo_constraints_mee(const State8& x, double p_target, Constraint5& psi,
                                ConstraintJac& J, ConstraintHess& H) {
  mee_target_constraints(x, {p_target, 0.0, 0.0, 0.0, 0.0}, psi, J, H);
}

// Eq. 4.16b / 4.26a (Cartesian): psi = [|r| - r_t, |v| - v_t, r.v, z, vz].
inline void geo_constraints_cartesian(const State8& x, double r_target, double v_target,
                                      Constraint5& psi, ConstraintJac& J, ConstraintHess& H) {
  const Vec3 r = x.segment<3>(1), v = x.segment<3>(4);
  const double rn = r.norm(), vn = v.norm();
  psi << rn - r_target, vn - v_target, r.dot(v), r.z(), v.z();
  J.setZero();
  for (auto& Hi : H) Hi.setZero();
  const Vec3 rh = r / rn, vh = v / vn;
  J.block<1, 3>(0, 1) = rh.transpose();
  J.block<1, 3>(1, 4) = vh.transpose();
  J.block<1, 3>(2, 1) = v.transpose();
  J.block<1, 3>(2, 4) = r.transpose();
  J(3, 3) = 1.0;
  J(4, 6) = 1.0;
  H[0].block<3, 3>(1, 1) = (Eigen::Matrix3d::Identity() - rh * rh.transpose()) / rn;
  H[1].block<3, 3>(4, 4) = (Eigen::Matrix3d::Identity() - vh * vh.transpose()) / vn;
  H[2].block<3, 3>(1, 4).setIdentity();
  H[2].block<3, 3>(4, 1).setIdentity();
}

}  // namespace spiral::problems::geo
