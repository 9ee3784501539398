// One integrated phase, written once for every model and control set: the stage
// transition x_{k+1} = F(x_k, u_k, w) of eq. 3.2 as N fixed steps of RK8 over the
// stage's interval of the independent variable, its exact first- and second-order
// derivatives (STM and STT over z = [x, u, w], eq. 3.20-3.22, as the derivatives of
// the discrete RK map that the forward pass uses: rk8.hpp), the control bounds and the
// steering of coasting stages.
//
// A problem kind derives from IntegratedPhase, hands it a StageMap for its model
// (make_stage_map<Controls>(model, steps)) and the mesh spacing, and writes only its
// boundary conditions, objective and constraints. Models follow the concept of rk8.hpp;
// the model's inputs are the controls followed by the static parameters it reads
// (np = nu + nw, as TimeScaledStage appends [t0, tf]). Which state representation a
// kind integrates (Cartesian, MEE, CRTBP, ...) is the model it instantiates the map
// with, chosen once when the problem is built, not a branch in the hot loop.
#pragma once

#include <spiral/ddp/problem.hpp>
#include <spiral/dynamics/rk8.hpp>
#include <spiral/dynamics/steering.hpp>

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <memory>
#include <stdexcept>
#include <utility>
#include <vector>

namespace spiral::problems {

// ---------------------------------------------------------------------------
// Control sets: the control vector's size, its box bounds and how a coasting stage
// steers (orient_idle), for a model whose inputs start with these controls.

// RSW spherical thrust u = [T, alpha, beta] (eq. 2.10-2.11): throttle in [0, 1] (sec.
// 2.1, 6), angles unbounded (sec. 2.1.2); a coasting stage points along the primer
// vector (steering.hpp). A forced coast (sec. 5.5: T_max = 0 in an eclipse) bounds the
// throttle to 0.
struct RswSphericalControls {
  static constexpr int nu = 3;
  static void bounds(Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) {
    constexpr double inf = std::numeric_limits<double>::infinity();
    lo << 0.0, -inf, -inf;
    hi << 1.0, inf, inf;
  }
  static void coast_bounds(Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) {
    bounds(lo, hi);
    hi[0] = 0.0;
  }
  template <class Model>
  static bool orient_idle(const Model& model, const ddp::VectorXd& x, const ddp::VectorXd& w, double tau,
                          double dtau, const Eigen::Ref<const ddp::VectorXd>& vx_next, Eigen::Ref<ddp::VectorXd> u) {
    return orient_coasting_steering(model, x, w, tau, dtau, vx_next, u);
  }
};

// ---------------------------------------------------------------------------
// The discrete stage map of one model, behind a virtual interface so that a problem
// holds whichever model its config chose (one virtual call per stage, next to an RK8
// integration with jets).
class StageMap {
 public:
  virtual ~StageMap() = default;
  [[nodiscard]] virtual int nx() const = 0;
  [[nodiscard]] virtual int nu() const = 0;
  [[nodiscard]] virtual int nw() const = 0;
  // x_next = F(x, u, w) over [tau0, tau1].
  virtual void propagate(const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w, double tau0,
                         double tau1, Eigen::Ref<ddp::VectorXd> x_next) const = 0;
  // x_next, STM and STT over z = [x, u, w] (ddp::TransitionOut's layout).
  virtual void derivatives(const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w, double tau0,
                           double tau1, ddp::TransitionOut& out) const = 0;
  virtual void bounds(Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const = 0;
  // The bounds of a stage forced to coast (no thrust, whatever the other controls).
  virtual void coast_bounds(Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const = 0;
  virtual bool orient_idle(const ddp::VectorXd& x, const ddp::VectorXd& w, double tau0, double dtau,
                           const Eigen::Ref<const ddp::VectorXd>& vx_next, Eigen::Ref<ddp::VectorXd> u) const = 0;
};

template <class Model, class Controls>
class RkStageMap final : public StageMap {
 public:
  static constexpr int kNx = Model::nx, kNu = Controls::nu, kNw = Model::np - Controls::nu;
  static_assert(kNw >= 0, "the model's inputs start with the control set's controls");
  using Types = ModelTypes<Model>;

  RkStageMap(Model model, int steps) : model_(std::move(model)), steps_(steps) {
    if (steps < 1) throw std::invalid_argument("RkStageMap: at least one RK8 step per stage");
  }

  [[nodiscard]] int nx() const override { return kNx; }
  [[nodiscard]] int nu() const override { return kNu; }
  [[nodiscard]] int nw() const override { return kNw; }

  void propagate(const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w, double tau0, double tau1,
                 Eigen::Ref<ddp::VectorXd> x_next) const override {
    const typename Types::State x0 = x;
    typename Types::State x1;
    rk8_propagate(model_, x0, inputs(u, w), tau0, tau1, steps_, x1);
    x_next = x1;
  }

  void derivatives(const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w, double tau0,
                   double tau1, ddp::TransitionOut& out) const override {
    const typename Types::State x0 = x;
    StageDerivatives<Model> d;
    rk8_propagate_stt(model_, x0, inputs(u, w), tau0, tau1, steps_, d);
    constexpr int nz = kNx + Model::np;
    out.x_next = d.x1;
    out.stm = d.stm;
    for (int i = 0; i < kNx; ++i) out.stt.middleCols(i * nz, nz) = d.stt[static_cast<std::size_t>(i)];
  }

  void bounds(Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const override { Controls::bounds(lo, hi); }
  void coast_bounds(Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const override {
    Controls::coast_bounds(lo, hi);
  }

  bool orient_idle(const ddp::VectorXd& x, const ddp::VectorXd& w, double tau0, double dtau,
                   const Eigen::Ref<const ddp::VectorXd>& vx_next, Eigen::Ref<ddp::VectorXd> u) const override {
    return Controls::orient_idle(model_, x, w, tau0, dtau, vx_next, u);
  }

 private:
  static typename Types::Inputs inputs(const ddp::VectorXd& u, const ddp::VectorXd& w) {
    typename Types::Inputs p;
    p.template head<kNu>() = u.head<kNu>();
    if constexpr (kNw > 0) p.template tail<kNw>() = w.head<kNw>();
    return p;
  }

  Model model_;
  int steps_;
};

template <class Controls, class Model>
std::shared_ptr<const StageMap> make_stage_map(Model model, int steps) {
  return std::make_shared<const RkStageMap<Model, Controls>>(std::move(model), steps);
}

// ---------------------------------------------------------------------------
// A one-phase ddp::Problem whose stages are a StageMap on a mesh of the independent
// variable: uniform, tau_k = k dtau, or (after a mesh refinement, sec. 5.5) any
// monotone tau_0 < ... < tau_N (> for dtau < 0), with stages that may be forced to coast. The kind
// supplies the rest of the ddp::Problem interface.
class IntegratedPhase : public ddp::Problem {
 public:
  [[nodiscard]] const StageMap& stage_map() const { return *map_; }
  // The uniform mesh's spacing (the nominal one when a mesh was given).
  [[nodiscard]] double stage_spacing() const { return dtau_; }
  [[nodiscard]] double stage_start(int k) const { return mesh_.empty() ? k * dtau_ : mesh_[static_cast<std::size_t>(k)]; }
  [[nodiscard]] double stage_length(int k) const {
    return mesh_.empty() ? dtau_ : mesh_[static_cast<std::size_t>(k) + 1] - mesh_[static_cast<std::size_t>(k)];
  }
  [[nodiscard]] bool forced_coast(int k) const { return !coast_.empty() && coast_[static_cast<std::size_t>(k)] != 0; }

  void transition(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w,
                  Eigen::Ref<ddp::VectorXd> x_next) const final {
    if (mesh_.empty()) map_->propagate(x, u, w, k * dtau_, (k + 1) * dtau_, x_next);
    else map_->propagate(x, u, w, stage_start(k), stage_start(k + 1), x_next);
  }
  void transition_derivatives(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w,
                              ddp::TransitionOut& out) const final {
    if (mesh_.empty()) map_->derivatives(x, u, w, k * dtau_, (k + 1) * dtau_, out);
    else map_->derivatives(x, u, w, stage_start(k), stage_start(k + 1), out);
  }
  void control_bounds(int, int k, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const final {
    if (forced_coast(k)) map_->coast_bounds(lo, hi);
    else map_->bounds(lo, hi);
  }
  bool orient_idle_controls(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& w,
                            const Eigen::Ref<const ddp::VectorXd>& vx_next,
                            Eigen::Ref<ddp::VectorXd> u) const final {
    return map_->orient_idle(x, w, stage_start(k), stage_length(k), vx_next, u);
  }

 protected:
  IntegratedPhase() = default;
  // The stages: `map` on tau_k = k dtau.
  void set_stages(std::shared_ptr<const StageMap> map, double dtau) {
    map_ = std::move(map);
    dtau_ = dtau;
  }
  // A non-uniform mesh (N + 1 strictly monotone points, finite) and per-stage forced
  // coasts (N flags, or empty for none); an empty mesh restores the uniform one.
  void set_mesh(std::vector<double> mesh, std::vector<char> coast) {
    // Strictly monotone: increasing, or decreasing for a phase whose independent
    // variable runs down (a transfer backward in time, dtau < 0).
    const bool down = mesh.size() > 1 && mesh[1] < mesh[0];
    for (std::size_t i = 0; i < mesh.size(); ++i)
      if (!std::isfinite(mesh[i]) || (i > 0 && !(down ? mesh[i] < mesh[i - 1] : mesh[i] > mesh[i - 1])))
        throw std::invalid_argument("IntegratedPhase: the mesh must be finite and strictly monotone");
    if (mesh.size() == 1) throw std::invalid_argument("IntegratedPhase: a mesh needs at least one stage");
    const std::size_t n = mesh.empty() ? 0 : mesh.size() - 1;
    if (!coast.empty() && coast.size() != n)
      throw std::invalid_argument("IntegratedPhase: one forced-coast flag per stage of the mesh");
    mesh_ = std::move(mesh);
    coast_ = std::move(coast);
  }

 private:
  std::shared_ptr<const StageMap> map_;  // immutable: copies of a problem share it
  double dtau_ = 0.0;
  std::vector<double> mesh_;  // empty: uniform
  std::vector<char> coast_;   // empty: no forced coasts
};

}  // namespace spiral::problems
