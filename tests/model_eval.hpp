// Test helpers shared by the dynamics and geocentric model tests: a model's
// rhs and its fixed-step RK8 flow as plain functions of the augmented
// z = [x, p] (eq. 3.20), for finite differences.
#pragma once

#include <spiral/dynamics/rk8.hpp>

#include <Eigen/Core>
#include <array>

namespace spiral_test {

template <class M>
using Z = Eigen::Matrix<double, M::nx + M::np, 1>;

template <class M>
typename spiral::problems::ModelTypes<M>::State rhs_of(const M& m, const Z<M>& z, double tau) {
  std::array<double, M::nx> x, f;
  std::array<double, M::np> p;
  for (int i = 0; i < M::nx; ++i) x[i] = z[i];
  for (int j = 0; j < M::np; ++j) p[j] = z[M::nx + j];
  m.rhs(x, p, tau, f);
  typename spiral::problems::ModelTypes<M>::State out;
  for (int i = 0; i < M::nx; ++i) out[i] = f[i];
  return out;
}

template <class M>
typename spiral::problems::ModelTypes<M>::State flow_of(const M& m, const Z<M>& z, double t0, double t1, int steps) {
  using T = spiral::problems::ModelTypes<M>;
  typename T::State x1;
  spiral::problems::rk8_propagate(m, typename T::State(z.template head<M::nx>()),
                                  typename T::Inputs(z.template tail<M::np>()), t0, t1, steps, x1);
  return x1;
}

}  // namespace spiral_test
