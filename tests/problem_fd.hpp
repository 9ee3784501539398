// Finite-difference check of a stage transition's STM and STT through the
// ddp::Problem interface, against the problem's own transition (the discrete
// map the forward pass evaluates). Shared by the problem tests.
#pragma once

#include <catch2/catch.hpp>

#include <spiral/ddp/problem.hpp>

#include <algorithm>
#include <cmath>

namespace spiral_test {

struct TransitionFdTolerances {
  double value = 1e-13;  // |f(jets) - f(double)| relative to |f|
  double stm = 1e-8;     // column error relative to max(1, |column|)
  double stt = 1e-7;
  double step = 1e-6;    // central-difference step
  bool relative_step = false;  // step scaled by max(1, |z_a|)
};

// Checks, for stage k of `phase` at z = [x, u, w]:
//   the transition_derivatives value equals transition's (same discrete map);
//   each STM column equals the central difference of the transition;
//   each STT column (per state component) equals the central difference of the STM.
inline void check_transition_fd(const spiral::ddp::Problem& p, int phase, int k, const spiral::ddp::VectorXd& x,
                                const spiral::ddp::VectorXd& u, const spiral::ddp::VectorXd& w,
                                const TransitionFdTolerances& tol = {}) {
  using spiral::ddp::MatrixXd;
  using spiral::ddp::TransitionOut;
  using spiral::ddp::VectorXd;
  const int nx = static_cast<int>(x.size()), nu = static_cast<int>(u.size()), nw = static_cast<int>(w.size());
  const int nz = nx + nu + nw;
  struct Eval {
    VectorXd xn, stm, stt;
    Eval(int nx_, int nz_) : xn(nx_), stm(nx_ * nz_), stt(nz_ * nx_ * nz_) {}
    TransitionOut out(int nx_, int nz_) {
      return TransitionOut{Eigen::Map<VectorXd>(xn.data(), nx_), Eigen::Map<MatrixXd>(stm.data(), nx_, nz_),
                           Eigen::Map<MatrixXd>(stt.data(), nz_, nx_ * nz_)};
    }
  };
  Eval e0(nx, nz);
  TransitionOut out = e0.out(nx, nz);
  p.transition_derivatives(phase, k, x, u, w, out);
  VectorXd f0(nx);
  p.transition(phase, k, x, u, w, f0);
  CHECK((f0 - out.x_next).norm() <= tol.value * f0.norm());
  const auto split = [&](const VectorXd& z, VectorXd& xo, VectorXd& uo, VectorXd& wo) {
    xo = z.head(nx);
    uo = z.segment(nx, nu);
    wo = z.tail(nw);
  };
  VectorXd z(nz);
  z << x, u, w;
  for (int a = 0; a < nz; ++a) {
    const double h = tol.relative_step ? tol.step * std::max(1.0, std::abs(z[a])) : tol.step;
    VectorXd zp = z, zm = z;
    zp[a] += h;
    zm[a] -= h;
    VectorXd xp, up, wp, xm, um, wm, fp(nx), fm(nx);
    split(zp, xp, up, wp);
    split(zm, xm, um, wm);
    p.transition(phase, k, xp, up, wp, fp);
    p.transition(phase, k, xm, um, wm, fm);
    const VectorXd col = (fp - fm) / (2 * h);
    INFO("STM column " << a);
    CHECK((col - out.stm.col(a)).norm() <= tol.stm * std::max(1.0, col.norm()));
    Eval ep(nx, nz), em(nx, nz);
    TransitionOut op = ep.out(nx, nz), om = em.out(nx, nz);
    p.transition_derivatives(phase, k, xp, up, wp, op);
    p.transition_derivatives(phase, k, xm, um, wm, om);
    const MatrixXd dstm = (op.stm - om.stm) / (2 * h);
    for (int i = 0; i < nx; ++i) {
      const VectorXd an = out.stt.middleCols(i * nz, nz).col(a);
      INFO("STT component " << i << " column " << a);
      CHECK((dstm.row(i).transpose() - an).norm() <= tol.stt * std::max(1.0, an.norm()));
    }
  }
}

}  // namespace spiral_test
