// Several integrated phases in one ddp::Problem (thesis eq. 3.6-3.10 with M > 1): phase i
// has its own stage map (model and control set), stage count and spacing, and its own
// static parameters w_i. A kind derives from MultiIntegratedPhase, hands it one
// PhaseStages per phase, and writes the initial functions Gamma_i(w_i), the objectives and
// the constraints (inter-phase links among them, eq. 3.10).
//
// A stage map reads only the leading parameters of w its model takes; the parameters
// after them (e.g. a phase's initial state, Gamma_i(w_i) = w_i's tail, eq. 7.5) do not
// enter the transition. PaddedStageMap gives such a map the phase's full w, with zero
// STM and STT columns for the trailing parameters.
#pragma once

#include <spiral/phase/integrated_phase.hpp>

#include <memory>
#include <stdexcept>
#include <utility>
#include <vector>

namespace spiral::problems {

class PaddedStageMap final : public StageMap {
 public:
  PaddedStageMap(std::shared_ptr<const StageMap> inner, int extra) : inner_(std::move(inner)), extra_(extra) {
    if (!inner_ || extra < 0) throw std::invalid_argument("PaddedStageMap: an inner map and extra >= 0");
  }
  [[nodiscard]] int nx() const override { return inner_->nx(); }
  [[nodiscard]] int nu() const override { return inner_->nu(); }
  [[nodiscard]] int nw() const override { return inner_->nw() + extra_; }
  void propagate(const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w, double tau0, double tau1,
                 Eigen::Ref<ddp::VectorXd> x_next) const override {
    inner_->propagate(x, u, w, tau0, tau1, x_next);  // the inner map reads w's head
  }
  void derivatives(const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w, double tau0, double tau1,
                   ddp::TransitionOut& out) const override {
    const int n = nx(), nzi = n + nu() + inner_->nw(), nz = nzi + extra_;
    // The inner map's STM and STT in per-thread scratch, sized once.
    thread_local ddp::VectorXd xs, stm, stt;
    xs.resize(n);
    stm.resize(static_cast<Eigen::Index>(n) * nzi);
    stt.resize(static_cast<Eigen::Index>(nzi) * n * nzi);
    ddp::TransitionOut in{Eigen::Map<ddp::VectorXd>(xs.data(), n), Eigen::Map<ddp::MatrixXd>(stm.data(), n, nzi),
                          Eigen::Map<ddp::MatrixXd>(stt.data(), nzi, static_cast<Eigen::Index>(n) * nzi)};
    inner_->derivatives(x, u, w, tau0, tau1, in);
    out.x_next = in.x_next;
    out.stm.setZero();
    out.stm.leftCols(nzi) = in.stm;
    out.stt.setZero();
    for (int i = 0; i < n; ++i)
      out.stt.middleCols(static_cast<Eigen::Index>(i) * nz, nz).topLeftCorner(nzi, nzi) =
          in.stt.middleCols(static_cast<Eigen::Index>(i) * nzi, nzi);
  }
  void bounds(Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const override { inner_->bounds(lo, hi); }
  void coast_bounds(Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const override {
    inner_->coast_bounds(lo, hi);
  }
  bool orient_idle(const ddp::VectorXd& x, const ddp::VectorXd& w, double tau0, double dtau,
                   const Eigen::Ref<const ddp::VectorXd>& vx_next, Eigen::Ref<ddp::VectorXd> u) const override {
    return inner_->orient_idle(x, w, tau0, dtau, vx_next, u);
  }

 private:
  std::shared_ptr<const StageMap> inner_;
  int extra_;
};

// One phase's stages: `map` on tau_k = k dtau, k = 0 .. stages - 1.
struct PhaseStages {
  std::shared_ptr<const StageMap> map;
  double dtau = 0.0;
  int stages = 0;
};

class MultiIntegratedPhase : public ddp::Problem {
 public:
  [[nodiscard]] int num_phases() const override { return static_cast<int>(phases_.size()); }
  [[nodiscard]] const PhaseStages& phase_stages(int i) const { return phases_[static_cast<std::size_t>(i)]; }

  void transition(int i, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w,
                  Eigen::Ref<ddp::VectorXd> x_next) const final {
    const PhaseStages& p = phase_stages(i);
    p.map->propagate(x, u, w, k * p.dtau, (k + 1) * p.dtau, x_next);
  }
  void transition_derivatives(int i, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w,
                              ddp::TransitionOut& out) const final {
    const PhaseStages& p = phase_stages(i);
    p.map->derivatives(x, u, w, k * p.dtau, (k + 1) * p.dtau, out);
  }
  void control_bounds(int i, int, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const final {
    phase_stages(i).map->bounds(lo, hi);
  }
  bool orient_idle_controls(int i, int k, const ddp::VectorXd& x, const ddp::VectorXd& w,
                            const Eigen::Ref<const ddp::VectorXd>& vx_next, Eigen::Ref<ddp::VectorXd> u) const final {
    const PhaseStages& p = phase_stages(i);
    return p.map->orient_idle(x, w, k * p.dtau, p.dtau, vx_next, u);
  }

 protected:
  MultiIntegratedPhase() = default;
  void set_phases(std::vector<PhaseStages> phases) {
    for (const auto& p : phases)
      if (!p.map || p.stages < 1 || !(p.dtau > 0.0))
        throw std::invalid_argument("MultiIntegratedPhase: every phase needs a map, stages and a positive spacing");
    phases_ = std::move(phases);
  }

 private:
  std::vector<PhaseStages> phases_;
};

}  // namespace spiral::problems
