// Running costs as a sum of terms: L_k(x_k, u_k) of thesis eq. 3.9 is the sum of the
// active terms of the stage, each with exact first and second derivatives over
// z = [x, u]. A term is written once over the scalar type (`value<T>` for T = double and
// ad::Dual2) and ScalarStageTerm derives its gradient and Hessian; a problem holds a
// StageCost and asks it for L_k, its gradient and its Hessian (ddp::Problem::stage_cost).
//
// Terms of the many-revolution problems (x = [t, 6 elements, m], u = [T, alpha, beta]):
//   - EnergyToFuelTerm: the energy-to-fuel homotopy of the continuation;
//   - ApsisPenaltyTerm (periapsis_min, apoapsis_max): the path inequality constraints
//     r_per >= r_per,min and r_apo <= r_apo,max (eq. 6.3a-b) on the osculating orbit of
//     the stage's state, with the quadratic penalty L = c g^2 for g > 0 (eq. 6.2).
// The penalty terms derive from PenaltyWeightControl, so that a solve can scale their
// weights (the many-revolution kind's penalty continuation).
// A new term is a class here (or in its own header) and one line where its problem
// builds its StageCost; tests/stage_terms_test.cpp checks every term of
// all_manyrev_stage_terms() against finite differences.
#pragma once

#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "spiral/astro/elements.hpp"
#include "spiral/ddp/problem.hpp"
#include "spiral/dynamics/dual2.hpp"
#include "spiral/dynamics/geocentric.hpp"

namespace spiral::problems {

// Where a stage is: its index, the independent variable at its start (the anomaly tau
// of a Sundman-transformed problem) and its length.
struct StageAt {
  int k = 0;
  double s = 0.0;
  double ds = 0.0;
};

template <int NX, int NU>
class StageTerm {
 public:
  static constexpr int nx = NX, nu = NU, nz = NX + NU;
  using X = std::array<double, NX>;
  using U = std::array<double, NU>;
  virtual ~StageTerm() = default;
  [[nodiscard]] virtual std::string name() const = 0;
  // False when the term is zero at every stage (a zero weight or epsilon).
  [[nodiscard]] virtual bool active() const = 0;
  // Adds L(x, u) to out.value and, with derivs, its gradient and Hessian over z = [x, u]
  // to out.grad and out.hess (sized nz by the caller).
  virtual void add(const StageAt& at, const X& x, const U& u, ddp::ScalarExpansion& out, bool derivs) const = 0;
};

namespace detail {
template <class T> double value_of(const T& v) {
  if constexpr (std::is_same_v<T, double>) return v;
  else return v.v;
}
}  // namespace detail

// A term written once over the scalar type: Derived provides
//   template <class T> T value(const StageAt&, const std::array<T, NX>& x, const std::array<T, NU>& u) const;
template <class Derived, int NX, int NU>
class ScalarStageTerm : public StageTerm<NX, NU> {
  using Base = StageTerm<NX, NU>;

 public:
  void add(const StageAt& at, const typename Base::X& x, const typename Base::U& u, ddp::ScalarExpansion& out,
           bool derivs) const override {
    const auto& self = static_cast<const Derived&>(*this);
    if (!derivs) {
      out.value += self.template value<double>(at, x, u);
      return;
    }
    using D = ad::Dual2<Base::nz>;
    std::array<D, NX> xs;
    std::array<D, NU> us;
    for (int i = 0; i < NX; ++i) xs[static_cast<std::size_t>(i)] = D::variable(x[static_cast<std::size_t>(i)], i);
    for (int i = 0; i < NU; ++i) us[static_cast<std::size_t>(i)] = D::variable(u[static_cast<std::size_t>(i)], NX + i);
    const D L = self.template value<D>(at, xs, us);
    out.value += L.v;
    out.grad += L.g;
    out.hess += L.h;
  }
};

// The sum of a stage's terms.
template <int NX, int NU>
class StageCost {
 public:
  using Term = StageTerm<NX, NU>;
  // Adds a term; returns it, for terms with settings that change between solves.
  template <class T, class... Args> T& add(Args&&... args) {
    auto t = std::make_unique<T>(std::forward<Args>(args)...);
    T& ref = *t;
    terms_.push_back(std::move(t));
    return ref;
  }
  [[nodiscard]] bool active() const {
    for (const auto& t : terms_)
      if (t->active()) return true;
    return false;
  }
  [[nodiscard]] const std::vector<std::unique_ptr<Term>>& terms() const { return terms_; }
  // L_k and, with derivs, its gradient and Hessian over z = [x, u] (out is resized to nz).
  void evaluate(const StageAt& at, const typename Term::X& x, const typename Term::U& u, ddp::ScalarExpansion& out,
                bool derivs) const {
    out.resize(Term::nz);
    for (const auto& t : terms_)
      if (t->active()) t->add(at, x, u, out, derivs);
  }

 private:
  std::vector<std::unique_ptr<Term>> terms_;
};

// ---------------------------------------------------------------------------------------
// Many-revolution terms. `Model` is geo::MeeSundman or geo::CartesianSundman.

inline constexpr int kManyRevNx = 8, kManyRevNu = 3;
using ManyRevStageTerm = StageTerm<kManyRevNx, kManyRevNu>;
using ManyRevStageCost = StageCost<kManyRevNx, kManyRevNu>;

// Energy-to-fuel homotopy: L_k = -epsilon (T_max / c) T_k (1 - T_k) eta(x_k) dtau, so that
// J = -m_f + sum L_k ~ (T_max/c) int [(1 - epsilon) T + epsilon T^2] dt (epsilon = 1: the
// quadratic "energy" cost; 0: the fuel-optimal problem of eq. 4.16a). eta(x) dtau is the
// stage's duration to first order (eq. 4.6); `eta_model` is the problem's model without
// thrust and perturbations, whose first rhs component is eta = dt/dtau (eq. 4.2, 4.18).
class EnergyToFuelControl {  // the continuation's handle on the term, whatever the model
 public:
  virtual ~EnergyToFuelControl() = default;
  void set_epsilon(double epsilon) { epsilon_ = epsilon; }
  [[nodiscard]] double epsilon() const { return epsilon_; }

 protected:
  double epsilon_ = 0.0;
};

template <class Model>
class EnergyToFuelTerm final : public ScalarStageTerm<EnergyToFuelTerm<Model>, kManyRevNx, kManyRevNu>,
                               public EnergyToFuelControl {
 public:
  EnergyToFuelTerm(const Model& eta_model, double thrust_over_c) : model_(eta_model), thrust_over_c_(thrust_over_c) {}
  [[nodiscard]] std::string name() const override { return "energy_to_fuel"; }
  [[nodiscard]] bool active() const override { return epsilon_ > 0.0; }

  template <class T>
  T value(const StageAt& at, const std::array<T, kManyRevNx>& x, const std::array<T, kManyRevNu>& u) const {
    std::array<T, kManyRevNx> dx;
    model_.rhs(x, u, at.s, dx);
    const T& eta = dx[0];
    const double w = -epsilon_ * thrust_over_c_ * at.ds;
    const T& thr = u[0];
    // The two association orders are those of the code this replaced, so that the
    // reproductions stay bit for bit (forward pass: double; backward sweep: Dual2).
    if constexpr (std::is_same_v<T, double>) return w * thr * (1.0 - thr) * eta;
    else return w * (thr * (1.0 - thr) * eta);
  }

 private:
  Model model_;
  double thrust_over_c_;
};

// The handle of a penalty term's weight c (eq. 6.2), for a continuation that solves with
// c scaled down first (s c, s < 1) and re-solves from that solution up to s = 1. Why: a
// stiff penalty c g^2 (Case E's c_0 = 1e6 on g in DU) whose curvature jumps from 0 to 2c
// where g crosses 0 breaks the quadratic model of every step that moves a stage across
// the bound, so the trust region shrinks until hardly any stage does. With hundreds of
// stages riding the bounds that holds the radius near 1e-5 for thousands of iterations.
class PenaltyWeightControl {
 public:
  virtual ~PenaltyWeightControl() = default;
  void set_weight_scale(double s) { scale_ = s; }
  [[nodiscard]] double weight_scale() const { return scale_; }

 protected:
  double scale_ = 1.0;
};

namespace detail {
// Semi-latus rectum p and eccentricity squared of the osculating orbit of a
// many-revolution state (nondimensional, gravitational parameter mu).
template <class T>
void osculating_p_e2(const geo::MeeSundman*, double, const std::array<T, kManyRevNx>& x, T& p, T& e2) {
  p = x[1];
  e2 = x[2] * x[2] + x[3] * x[3];  // f^2 + g^2 (eq. 2.14)
}
template <class T>
void osculating_p_e2(const geo::CartesianSundman*, double mu, const std::array<T, kManyRevNx>& x, T& p, T& e2) {
  const geo::OsculatingVectors<T> o = geo::osculating_vectors<T>({x[1], x[2], x[3]}, {x[4], x[5], x[6]}, mu);
  p = (o.h[0] * o.h[0] + o.h[1] * o.h[1] + o.h[2] * o.h[2]) / mu;
  e2 = o.e[0] * o.e[0] + o.e[1] * o.e[1] + o.e[2] * o.e[2];
}
// sqrt(e^2 + d^2): the eccentricity, smooth at e = 0, where sqrt(e^2) has no derivative
// (a circular orbit below r_per,min). With d = 1e-6 it is e + d^2/(2e) for e >> d (5e-13
// more at e = 1, 5e-10 at e = 1e-3) and d at e = 0.
inline constexpr double kEccentricitySmoothing = 1e-6;
template <class T> T smooth_eccentricity(const T& e2) {
  using std::sqrt;
  return sqrt(e2 + kEccentricitySmoothing * kEccentricitySmoothing);
}
}  // namespace detail

// The apsis bounds of eq. 6.3 on the osculating orbit of the stage's state, by the
// quadratic penalty L = c g^2 for g > 0 (eq. 6.2):
//   periapsis_min: g = r_min - r_per (eq. 6.3a), r_per = p / (1 + e);
//   apoapsis_max:  g = r_apo - r_max (eq. 6.3b), r_apo = p / (1 - e). An open orbit
//   (e >= 1) has no apoapsis: its cost is +inf, the limit of c g^2 as e -> 1, so the
//   forward pass rejects an iterate that escapes.
// Lengths nondimensional (DU); c is the weight of g^2 in the nondimensional cost.
enum class Apsis { periapsis_min, apoapsis_max };

template <class Model>
class ApsisPenaltyTerm final : public ScalarStageTerm<ApsisPenaltyTerm<Model>, kManyRevNx, kManyRevNu>,
                               public PenaltyWeightControl {
 public:
  ApsisPenaltyTerm(Apsis which, double mu, double bound, double weight)
      : which_(which), mu_(mu), bound_(bound), c_(weight) {}
  [[nodiscard]] std::string name() const override {
    return which_ == Apsis::periapsis_min ? "periapsis_min" : "apoapsis_max";
  }
  [[nodiscard]] bool active() const override { return c_ > 0.0; }
  template <class T>
  T value(const StageAt&, const std::array<T, kManyRevNx>& x, const std::array<T, kManyRevNu>&) const {
    T p, e2;
    detail::osculating_p_e2(static_cast<const Model*>(nullptr), mu_, x, p, e2);
    const T e = detail::smooth_eccentricity(e2);
    T g;
    if (which_ == Apsis::periapsis_min) {
      g = bound_ - p / (1.0 + e);
    } else {
      if (!(detail::value_of(e) < 1.0)) return T(std::numeric_limits<double>::infinity());
      g = p / (1.0 - e) - bound_;
    }
    if (!(detail::value_of(g) > 0.0)) return T(0.0);
    return (c_ * scale_) * (g * g);
  }

 private:
  Apsis which_;
  double mu_, bound_, c_;
};

// One of every many-revolution term on each state representation, with settings that
// make each active (penalty bounds that bind for orbits between 0.2 and 1.5 DU, weights
// of 1): the finite-difference test checks every entry. A new term adds its lines here.
struct NamedManyRevTerm {
  std::string model;  // "mee" or "cartesian"
  std::unique_ptr<ManyRevStageTerm> term;
};
inline std::vector<NamedManyRevTerm> every_manyrev_stage_term(const geo::MeeSundman& mee,
                                                              const geo::CartesianSundman& cart) {
  std::vector<NamedManyRevTerm> out;
  const auto both = [&](auto make) {
    out.push_back({"mee", make(mee)});
    out.push_back({"cartesian", make(cart)});
  };
  both([](const auto& m) -> std::unique_ptr<ManyRevStageTerm> {
    using M = std::decay_t<decltype(m)>;
    auto t = std::make_unique<EnergyToFuelTerm<M>>(m, m.thrust / m.exhaust_velocity);
    t->set_epsilon(0.7);
    return t;
  });
  both([](const auto& m) -> std::unique_ptr<ManyRevStageTerm> {
    return std::make_unique<ApsisPenaltyTerm<std::decay_t<decltype(m)>>>(Apsis::periapsis_min, m.mu, 2.0, 1.0);
  });
  both([](const auto& m) -> std::unique_ptr<ManyRevStageTerm> {
    return std::make_unique<ApsisPenaltyTerm<std::decay_t<decltype(m)>>>(Apsis::apoapsis_max, m.mu, 0.1, 1.0);
  });
  return out;
}

}  // namespace spiral::problems
