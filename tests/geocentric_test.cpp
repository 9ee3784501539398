// Geocentric many-revolution models of thesis chapter 4 (geocentric.hpp):
// CartesianSundman, MeeSundman, CartesianTime, the J2/J3/J4 and lunar
// perturbations, the Moon's two-body orbit, element conversions and the GEO
// terminal constraints.
//
// Units: eq. 4.27 (DU = 42164 km, TU = 10 sqrt(DU^3/mu), FU = 0.25 N, MU =
// FU TU^2/DU), in which mu = 100, T_max = 1, c = Isp g0 = 62.2 (Isp 1950 s)
// and m0 = 2000 kg = 17.9 MU. A GTO-like state: a = 0.6 DU, e = 0.7, i =
// 28.5 deg (perigee radius 0.18 DU, 1.14 Earth radii).
//
// Finite differences: central, with a step per variable proportional to its
// scale s_a (|r| for positions, |v| for velocities, m for mass, p for the
// semilatus rectum, 1 for time, elements, angles and throttle). Errors are
// measured per output row relative to the row's scale: the largest of |f_i|,
// |df_i/dz_a| s_a and |d2f_i/dz_a dz_b| s_a s_b. With relative steps e1
// (first) and e2 (second derivatives), Richardson-extrapolated from e and
// 2e, the truncation errors are ~(c e1)^4 and ~(c e2)^4 with c the relative
// sensitivity of the function (up to ~15 here), and the rounding errors
// ~1e-16/e1 and ~1e-16/e2^2 of the row scale. Derivative tests inflate J3,
// J4 and the Moon's mass so that each perturbation is resolved; the
// trajectory tests use the physical values.
#include <catch2/catch.hpp>

#include "model_eval.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include <spiral/dynamics/geocentric.hpp>
#include <spiral/kinds/manyrev/geo_target.hpp>
#include <spiral/dynamics/rk8.hpp>

using namespace spiral::problems;
using namespace spiral::problems::geo;

namespace {

const Units kU = thesis_units_4_27(0.25);
const double kMu = kU.mu_nd(kMuEarth_km3_s2);
const double kThrust = kU.thrust_nd(0.25);
const double kExhaust = kU.exhaust_velocity_nd(1950.0);
const double kMass = kU.mass_nd(2000.0);
// t = 0 at 2000-01-01 12:00 TDB (eq. 4.25a); the Moon's elements (Table
// 4.2) are 12 h earlier.
const double kMoonEpoch = -0.5 * 86400.0 / kU.tu_s;

static_assert(StageModel<CartesianSundman> && StageModel<MeeSundman> && StageModel<CartesianTime>);

constexpr std::array<Anomaly, 3> kAnomalies = {Anomaly::true_anomaly, Anomaly::eccentric,
                                               Anomaly::mean};
const char* name(Anomaly a) {
  return a == Anomaly::true_anomaly ? "true" : a == Anomaly::eccentric ? "eccentric" : "mean";
}

struct PertCase {
  const char* name;
  bool j2, j3, j4, moon;
};
constexpr std::array<PertCase, 6> kPertCases = {{{"none", false, false, false, false},
                                                 {"J2", true, false, false, false},
                                                 {"J3", false, true, false, false},
                                                 {"J4", false, false, true, false},
                                                 {"Moon", false, false, false, true},
                                                 {"J2+J3+J4+Moon", true, true, true, true}}};

// Table 4.1 / 4.2 values. `inflated` sets J3 = J4 = -1e-3 and mu_moon x 300,
// so that at the test states (r = 0.2 and 0.9 DU) J2..J4 are 1e-6..1e-3 and
// the lunar tide 4e-5..4e-3 of the central gravity (physically J3, J4 ~1e-6
// and the tide ~1e-7..1e-5 of it), which lets the derivative checks resolve
// them; the formulas are linear in these coefficients.
Perturbations perturbations(const PertCase& c, bool inflated) {
  Perturbations P = Perturbations::table_4_1(kU.du_km, kU.tu_s, kMoonEpoch);
  P.j2 = c.j2;
  P.j3 = c.j3;
  P.j4 = c.j4;
  P.moon = c.moon;
  if (inflated) {
    P.J3 = -1e-3;
    P.J4 = -1e-3;
    P.mu_moon *= 300.0;
  }
  return P;
}

template <class M>
M make_model(Anomaly an, const Perturbations& P, double thrust = kThrust) {
  M m;
  m.mu = kMu;
  m.thrust = thrust;
  m.exhaust_velocity = kExhaust;
  if constexpr (requires { m.anomaly; }) m.anomaly = an;
  m.perturbations = P;
  return m;
}

// GTO-like orbit, true anomaly nu; t = 0.3 TU.
Classical gto(double nu) { return {0.6, 0.7, 28.5 * kDeg, 0.3, 0.5, nu}; }

State8 cartesian_state(const Classical& c, double t = 0.3, double m = kMass) {
  Vec3 r, v;
  classical_to_cartesian(c, kMu, r, v);
  State8 x;
  x << t, r, v, m;
  return x;
}
State8 mee_state(const Classical& c, double t = 0.3, double m = kMass) {
  State8 x;
  x << t, classical_to_mee(c), m;
  return x;
}

using spiral_test::Z;

// Variable scales s_a (see the header comment).
template <class M>
Z<M> scales(const Z<M>& z) {
  Z<M> s = Z<M>::Ones();
  if constexpr (std::is_same_v<M, MeeSundman>) {
    s[1] = z[1];
    s[7] = z[7];
  } else if constexpr (std::is_same_v<M, CartesianSundman>) {
    s.template segment<3>(1).setConstant(z.template segment<3>(1).norm());
    s.template segment<3>(4).setConstant(z.template segment<3>(4).norm());
    s[7] = z[7];
  } else {
    s.template segment<3>(0).setConstant(z.template segment<3>(0).norm());
    s.template segment<3>(3).setConstant(z.template segment<3>(3).norm());
    s[6] = z[6];
  }
  return s;
}

using spiral_test::flow_of;
using spiral_test::rhs_of;

// Central differences with per-variable steps h1 (first) and h2 (second
// derivatives), Richardson-extrapolated from steps h and 2h: D = (4 D(h) -
// D(2h))/3 cancels the h^2 term, leaving truncation O(h^4) and rounding
// ~1.4x that of D(h).
template <int n, int m, class G>
void central_differences(const G& g, const Eigen::Matrix<double, m, 1>& z,
                         const Eigen::Matrix<double, m, 1>& h1,
                         const Eigen::Matrix<double, m, 1>& h2, Eigen::Matrix<double, n, 1>& g0,
                         Eigen::Matrix<double, n, m>& jac,
                         std::array<Eigen::Matrix<double, m, m>, n>& hess) {
  using V = Eigen::Matrix<double, m, 1>;
  using W = Eigen::Matrix<double, n, 1>;
  g0 = g(z);
  const auto rich = [](const W& dh, const W& d2h) { return ((4.0 * dh - d2h) / 3.0).eval(); };
  for (int a = 0; a < m; ++a) {
    auto d1 = [&](double k) {
      const V e = V::Unit(a) * (k * h1[a]);
      return ((g(z + e) - g(z - e)) / (2.0 * k * h1[a])).eval();
    };
    jac.col(a) = rich(d1(1.0), d1(2.0));
  }
  for (int a = 0; a < m; ++a) {
    auto d2 = [&](double k) {
      const V ea = V::Unit(a) * (k * h2[a]);
      return ((g(z + ea) - 2.0 * g0 + g(z - ea)) / (k * k * h2[a] * h2[a])).eval();
    };
    const W daa = rich(d2(1.0), d2(2.0));
    for (int i = 0; i < n; ++i) hess[i](a, a) = daa[i];
    for (int b = a + 1; b < m; ++b) {
      auto dm = [&](double k) {
        const V ea = V::Unit(a) * (k * h2[a]), eb = V::Unit(b) * (k * h2[b]);
        return ((g(z + ea + eb) - g(z + ea - eb) - g(z - ea + eb) + g(z - ea - eb)) /
                (4.0 * k * k * h2[a] * h2[b]))
            .eval();
      };
      const W dab = rich(dm(1.0), dm(2.0));
      for (int i = 0; i < n; ++i) hess[i](a, b) = hess[i](b, a) = dab[i];
    }
  }
}

// Row-scaled errors (header comment): first and second derivatives.
template <int n, int m>
struct RowErrors {
  double jac = 0.0, hess = 0.0;
};
template <int n, int m>
RowErrors<n, m> row_errors(const Eigen::Matrix<double, n, 1>& f,
                           const Eigen::Matrix<double, n, m>& A,
                           const std::array<Eigen::Matrix<double, m, m>, n>& H,
                           const Eigen::Matrix<double, n, m>& Afd,
                           const std::array<Eigen::Matrix<double, m, m>, n>& Hfd,
                           const Eigen::Matrix<double, m, 1>& s) {
  RowErrors<n, m> e;
  const Eigen::Matrix<double, m, m> ss = s * s.transpose();
  for (int i = 0; i < n; ++i) {
    const Eigen::Matrix<double, 1, m> a = A.row(i).cwiseProduct(s.transpose());
    const Eigen::Matrix<double, 1, m> afd = Afd.row(i).cwiseProduct(s.transpose());
    const Eigen::Matrix<double, m, m> h = H[i].cwiseProduct(ss), hfd = Hfd[i].cwiseProduct(ss);
    const double ref = std::max({std::fabs(f[i]), a.cwiseAbs().maxCoeff(), h.cwiseAbs().maxCoeff(),
                                 std::numeric_limits<double>::min()});
    e.jac = std::max(e.jac, (a - afd).cwiseAbs().maxCoeff() / ref);
    e.hess = std::max(e.hess, (h - hfd).cwiseAbs().maxCoeff() / ref);
  }
  return e;
}

template <class M>
RowErrors<M::nx, M::nx + M::np> rhs_derivative_errors(const M& model, const Z<M>& z, double tau,
                                                      double e1, double e2) {
  constexpr int nx = M::nx, nz = M::nx + M::np;
  typename ModelTypes<M>::State f, f0;
  typename ModelTypes<M>::Jacobian A, Afd;
  typename ModelTypes<M>::Tensor H, Hfd;
  evaluate_derivatives(model, typename ModelTypes<M>::State(z.template head<nx>()),
                       typename ModelTypes<M>::Inputs(z.template tail<M::np>()), tau, f, A, H);
  const Z<M> s = scales<M>(z);
  central_differences<nx, nz>([&](const Z<M>& q) { return rhs_of(model, q, tau); }, z,
                              (e1 * s).eval(), (e2 * s).eval(), f0, Afd, Hfd);
  return row_errors<nx, nz>(f0, A, H, Afd, Hfd, s);
}

// The same for g = rhs(on) - rhs(off): the perturbation's own derivatives.
template <class M>
RowErrors<M::nx, M::nx + M::np> difference_derivative_errors(const M& on, const M& off,
                                                             const Z<M>& z, double tau, double e1,
                                                             double e2) {
  constexpr int nx = M::nx, nz = M::nx + M::np;
  typename ModelTypes<M>::State f1, f2, f0;
  typename ModelTypes<M>::Jacobian A1, A2, Afd;
  typename ModelTypes<M>::Tensor H1, H2, Hfd;
  const typename ModelTypes<M>::State x = z.template head<nx>();
  const typename ModelTypes<M>::Inputs p = z.template tail<M::np>();
  evaluate_derivatives(on, x, p, tau, f1, A1, H1);
  evaluate_derivatives(off, x, p, tau, f2, A2, H2);
  for (int i = 0; i < nx; ++i) H1[i] -= H2[i];
  const Z<M> s = scales<M>(z);
  central_differences<nx, nz>(
      [&](const Z<M>& q) { return (rhs_of(on, q, tau) - rhs_of(off, q, tau)).eval(); }, z,
      (e1 * s).eval(), (e2 * s).eval(), f0, Afd, Hfd);
  return row_errors<nx, nz>(f0, (A1 - A2).eval(), H1, Afd, Hfd, s);
}

template <class M>
RowErrors<M::nx, M::nx + M::np> stage_derivative_errors(const M& model, const Z<M>& z, double t0,
                                                        double t1, int steps, double e1,
                                                        double e2) {
  constexpr int nx = M::nx, nz = M::nx + M::np;
  StageDerivatives<M> d;
  rk8_propagate_stt(model, typename ModelTypes<M>::State(z.template head<nx>()),
                    typename ModelTypes<M>::Inputs(z.template tail<M::np>()), t0, t1, steps, d);
  typename ModelTypes<M>::State x1;
  typename ModelTypes<M>::Jacobian Pfd;
  typename ModelTypes<M>::Tensor Tfd;
  const Z<M> s = scales<M>(z);
  central_differences<nx, nz>([&](const Z<M>& q) { return flow_of(model, q, t0, t1, steps); }, z,
                              (e1 * s).eval(), (e2 * s).eval(), x1, Pfd, Tfd);
  // The state is the forward pass' arithmetic, up to contractions: GCC forms FMAs across
  // statements after inlining (its default -ffp-contract=fast), differently in the
  // double and the jet instantiations.
  INFO("value differences / ulp: " << ((d.x1 - x1).array().abs() / (2.2e-16 * x1.array().abs())).transpose());
  CHECK(((d.x1 - x1).array().abs() <= 4.0 * 2.2e-16 * x1.array().abs()).all());
  // Output rows are scaled like the inputs (a stage map's value is a state).
  Eigen::Matrix<double, nx, 1> sx = s.template head<nx>();
  typename ModelTypes<M>::Jacobian P = d.stm;
  typename ModelTypes<M>::Tensor T = d.stt;
  for (int i = 0; i < nx; ++i) {
    P.row(i) /= sx[i];
    Pfd.row(i) /= sx[i];
    T[i] /= sx[i];
    Tfd[i] /= sx[i];
    x1[i] /= sx[i];
  }
  return row_errors<nx, nz>(x1, P, T, Pfd, Tfd, s);
}

const Eigen::Vector3d kControls(0.7, 0.4, -0.3);

template <class M>
Z<M> z_of(const State8& x) {
  Z<M> z;
  z << x, kControls;
  return z;
}

// Analytic Kepler ellipse at eccentric anomaly E (independent of geocentric.hpp):
// perifocal frame rotated by Rz(raan) Rx(i) Rz(argp).
void ellipse_state(const Classical& c, double E, double mu, Vec3& r, Vec3& v) {
  const Eigen::Matrix3d R = (Eigen::AngleAxisd(c.raan, Vec3::UnitZ()) *
                             Eigen::AngleAxisd(c.i, Vec3::UnitX()) *
                             Eigen::AngleAxisd(c.argp, Vec3::UnitZ()))
                                .toRotationMatrix();
  const double b = c.a * std::sqrt(1.0 - c.e * c.e), n = std::sqrt(mu / (c.a * c.a * c.a));
  const double Edot = n / (1.0 - c.e * std::cos(E));
  r = R * Vec3(c.a * (std::cos(E) - c.e), b * std::sin(E), 0.0);
  v = R * Vec3(-c.a * std::sin(E) * Edot, b * std::cos(E) * Edot, 0.0);
}
double eccentric_from_true(double e, double nu) {
  return 2.0 * std::atan(std::sqrt((1.0 - e) / (1.0 + e)) * std::tan(0.5 * nu));
}

double angle_diff(double a, double b) { return std::remainder(a - b, 2.0 * kPi); }

}  // namespace

// ---------------------------------------------------------------------------
TEST_CASE("geo: units of eq. 4.27", "[geo]") {
  // TU = 10 sqrt(DU^3/mu) gives mu = 100 DU^3/TU^2 (eq. 4.27b).
  CHECK(std::fabs(kMu - 100.0) < 1e-12);
  CHECK(std::fabs(kThrust - 1.0) < 1e-15);  // FU = T_max
  // MU = FU TU^2/DU = 111.5 kg; c = 1950 s * 9.80665 m/s^2 / (DU/TU).
  CHECK(std::fabs(kU.mu_kg - 0.25e-3 * kU.tu_s * kU.tu_s / 42164.0) < 1e-9);
  CHECK(std::fabs(kExhaust - 1950.0 * 9.80665e-3 / (42164.0 / kU.tu_s)) < 1e-12);
}

TEST_CASE("geo: rhs Jacobian and Hessian against finite differences", "[geo][derivatives]") {
  // Steps e1 = 1e-4, e2 = 1e-3 of each variable's scale, extrapolated: the
  // truncation is ~(c e)^4 where c, the relative sensitivity of the rhs,
  // reaches ~15 for the vis-viva Sundman factors near perigee (w = 2 mu/r -
  // v^2 = mu/a is a difference of terms 6x larger than itself), hence e2 =
  // 3e-4 for the mean anomaly; rounding ~1e-12 and ~1e-10. Observed maxima
  // 1.2e-11 (first) and 6.9e-8 (second derivatives, Cartesian eccentric at
  // perigee: truncation); the bounds allow ~30x.
  for (double nu : {0.7, 2.8}) {
    for (Anomaly an : kAnomalies) {
      for (const PertCase& pc : kPertCases) {
        const Perturbations P = perturbations(pc, true);
        const Classical c = gto(nu);
        INFO("nu " << nu << " anomaly " << name(an) << " perturbations " << pc.name);
        {
          const auto m = make_model<CartesianSundman>(an, P);
          const auto e = rhs_derivative_errors(m, z_of<CartesianSundman>(cartesian_state(c)), 0.0, 1e-4, an == Anomaly::mean ? 3e-4 : 1e-3);
          INFO("Cartesian: jac " << e.jac << " hess " << e.hess);
          CHECK(e.jac < 1e-9);
          CHECK(e.hess < 2e-6);
        }
        {
          const auto m = make_model<MeeSundman>(an, P);
          const auto e = rhs_derivative_errors(m, z_of<MeeSundman>(mee_state(c)), 0.0, 1e-4, an == Anomaly::mean ? 3e-4 : 1e-3);
          INFO("MEE: jac " << e.jac << " hess " << e.hess);
          CHECK(e.jac < 1e-9);
          CHECK(e.hess < 2e-6);
        }
        if (an == Anomaly::true_anomaly) {
          const auto m = make_model<CartesianTime>(an, P);
          const State8 xs = cartesian_state(c);
          Z<CartesianTime> z;
          z << xs.segment<7>(1), kControls;
          const auto e = rhs_derivative_errors(m, z, 0.3, 1e-4, 1e-3);
          INFO("CartesianTime: jac " << e.jac << " hess " << e.hess);
          CHECK(e.jac < 1e-9);
          CHECK(e.hess < 2e-6);
        }
      }
    }
  }
}

TEST_CASE("geo: perturbation derivatives alone (rhs with minus without)", "[geo][derivatives]") {
  // g = rhs(P) - rhs(none) is down to ~1e-6 of rhs (inflated J4 at apogee,
  // lunar tide at perigee), and the rounding of both rhs evaluations, ~1e-16
  // of rhs, is then ~1e-10 of g: with e1 = 3e-4 and e2 = 3e-3 (1e-3 for the
  // mean anomaly, truncation as above) it reaches ~1e-10/e1 = 3e-7 and
  // ~1e-10/e2^2 = 1e-5 of g's scale in the worst cases. Observed maxima
  // 1.6e-8 and 1.6e-5 (J4 at apogee); bounds 2e-7 and 1e-4.
  const Perturbations none = perturbations(kPertCases[0], true);
  for (double nu : {0.7, 2.8}) {
    for (Anomaly an : kAnomalies) {
      for (std::size_t ic = 1; ic < kPertCases.size(); ++ic) {
        const PertCase& pc = kPertCases[ic];
        const Perturbations P = perturbations(pc, true);
        const Classical c = gto(nu);
        INFO("nu " << nu << " anomaly " << name(an) << " perturbations " << pc.name);
        {
          const auto on = make_model<CartesianSundman>(an, P), off = make_model<CartesianSundman>(an, none);
          const auto e = difference_derivative_errors(on, off, z_of<CartesianSundman>(cartesian_state(c)), 0.0, 3e-4, an == Anomaly::mean ? 1e-3 : 3e-3);
          INFO("Cartesian: jac " << e.jac << " hess " << e.hess);
          CHECK(e.jac < 2e-7);
          CHECK(e.hess < 1e-4);
        }
        {
          const auto on = make_model<MeeSundman>(an, P), off = make_model<MeeSundman>(an, none);
          const auto e = difference_derivative_errors(on, off, z_of<MeeSundman>(mee_state(c)), 0.0, 3e-4, an == Anomaly::mean ? 1e-3 : 3e-3);
          INFO("MEE: jac " << e.jac << " hess " << e.hess);
          CHECK(e.jac < 2e-7);
          CHECK(e.hess < 1e-4);
        }
      }
    }
  }
}

TEST_CASE("geo: SymJet2 and Dual2 evaluations of the rhs agree", "[geo][derivatives]") {
  // Same derivatives by different association orders: rounding only.
  const Perturbations P = perturbations(kPertCases[5], true);
  for (Anomaly an : kAnomalies) {
    INFO("anomaly " << name(an));
    const auto cm = make_model<CartesianSundman>(an, P);
    const auto mm = make_model<MeeSundman>(an, P);
    auto check = [&](const auto& model, const State8& x) {
      using M = std::decay_t<decltype(model)>;
      using J = jet::SymJet2<11>;
      std::array<J, 8> xj, fj;
      std::array<J, 3> pj;
      for (int i = 0; i < 8; ++i) xj[i] = J::variable(x[i], i);
      for (int j = 0; j < 3; ++j) pj[j] = J::variable(kControls[j], 8 + j);
      model.rhs(xj, pj, 0.0, fj);
      typename ModelTypes<M>::State f;
      typename ModelTypes<M>::Jacobian A;
      typename ModelTypes<M>::Tensor H;
      evaluate_derivatives(model, x, typename ModelTypes<M>::Inputs(kControls), 0.0, f, A, H);
      for (int i = 0; i < 8; ++i) {
        const double sc = std::max({1.0, A.row(i).cwiseAbs().maxCoeff(), H[i].cwiseAbs().maxCoeff()});
        CHECK(std::fabs(fj[i].val() - f[i]) <= 1e-14 * std::max(1.0, std::fabs(f[i])));
        for (int a = 0; a < 11; ++a) {
          CHECK(std::fabs(fj[i].grad(a) - A(i, a)) <= 1e-13 * sc);
          for (int b = 0; b < 11; ++b) CHECK(std::fabs(fj[i].hess(a, b) - H[i](a, b)) <= 1e-12 * sc);
        }
      }
    };
    check(cm, cartesian_state(gto(1.3)));
    check(mm, mee_state(gto(1.3)));
  }
}

TEST_CASE("geo: STM and STT of a stage against finite differences of rk8_propagate",
          "[geo][stm]") {
  // One stage of 2 pi/50 in the anomaly (thesis: 2 pi/100 for Cartesian,
  // 2 pi/24 for MEE), 1 and 2 RK8 steps; CartesianTime: 1/100 of the
  // period. Same steps as for the rhs; in the mean anomaly a stage near
  // perigee spans ~0.8 rad of true anomaly in one step, a strongly nonlinear
  // map (FD truncation 1e-5 at e2 = 1e-3, 1e-7 at 3e-4, i.e. ~e2^4). Observed
  // maxima 5e-12 (STM) and 1e-7 (STT); bounds 1e-9 and 2e-6.
  for (double nu : {0.7, 2.8}) {
    for (Anomaly an : kAnomalies) {
      for (const PertCase& pc : kPertCases) {
        const Perturbations P = perturbations(pc, true);
        const Classical c = gto(nu);
        const int steps = pc.moon ? 2 : 1;
        INFO("nu " << nu << " anomaly " << name(an) << " perturbations " << pc.name << " steps " << steps);
        {
          const auto m = make_model<CartesianSundman>(an, P);
          const auto e = stage_derivative_errors(m, z_of<CartesianSundman>(cartesian_state(c)), 0.0,
                                                 2.0 * kPi / 50.0, steps, 1e-4, an == Anomaly::mean ? 3e-4 : 1e-3);
          INFO("Cartesian: stm " << e.jac << " stt " << e.hess);
          CHECK(e.jac < 1e-9);
          CHECK(e.hess < 2e-6);
        }
        {
          const auto m = make_model<MeeSundman>(an, P);
          const auto e = stage_derivative_errors(m, z_of<MeeSundman>(mee_state(c)), 0.0,
                                                 2.0 * kPi / 50.0, steps, 1e-4, an == Anomaly::mean ? 3e-4 : 1e-3);
          INFO("MEE: stm " << e.jac << " stt " << e.hess);
          CHECK(e.jac < 1e-9);
          CHECK(e.hess < 2e-6);
        }
        if (an == Anomaly::true_anomaly) {
          const auto m = make_model<CartesianTime>(an, P);
          const State8 xs = cartesian_state(c);
          Z<CartesianTime> z;
          z << xs.segment<7>(1), kControls;
          const double period = 2.0 * kPi * std::sqrt(0.216 / kMu);
          const auto e = stage_derivative_errors(m, z, 0.3, 0.3 + period / 100.0, steps, 1e-4, 1e-3);
          INFO("CartesianTime: stm " << e.jac << " stt " << e.hess);
          CHECK(e.jac < 1e-9);
          CHECK(e.hess < 2e-6);
        }
      }
    }
  }
}

TEST_CASE("geo: MEE rates equal the Cartesian rates mapped through cartesian_to_mee",
          "[geo][mee]") {
  // d(MEE)/dtau = d(MEE)/d(r, v) d(r, v)/dtau: an independent check of the
  // Gauss equations (eq. 2.16-2.19), the Sundman factors (eq. 4.18 against
  // 4.2), the closed-form RSW projection and every perturbation in MEE. The
  // 6x6 Jacobian of cartesian_to_mee is taken by extrapolated central
  // differences (step 1e-4 of |r|, |v|: error ~1e-12 relative). Errors are
  // relative to the largest term of each row of J d(r, v)/dtau.
  const Perturbations none = perturbations(kPertCases[0], true);
  for (double nu : {0.7, 2.8}) {
    const Classical c = gto(nu);
    const State8 xc = cartesian_state(c), xm = mee_state(c);
    const Vec3 r = xc.segment<3>(1), v = xc.segment<3>(4);
    using V6 = Eigen::Matrix<double, 6, 1>;
    V6 y;
    y << r, v;
    V6 sc;
    sc << Vec3::Constant(r.norm()), Vec3::Constant(v.norm());
    auto c2m = [&](const V6& q) {
      Mee m = cartesian_to_mee(q.head<3>(), q.tail<3>(), kMu);
      m[5] = xm[6] + angle_diff(m[5], xm[6]);  // continuous L
      return m;
    };
    Eigen::Matrix<double, 6, 6> J;
    for (int a = 0; a < 6; ++a) {
      auto d = [&](double k) {
        const V6 e = V6::Unit(a) * (k * 1e-4 * sc[a]);
        return ((c2m(y + e) - c2m(y - e)) / (2.0 * k * 1e-4 * sc[a])).eval();
      };
      J.col(a) = (4.0 * d(1.0) - d(2.0)) / 3.0;
    }
    // The MEE of the Cartesian state are the MEE state.
    CHECK((c2m(y) - xm.segment<6>(1)).cwiseAbs().maxCoeff() < 1e-13);
    for (Anomaly an : kAnomalies) {
      for (const PertCase& pc : kPertCases) {
        const Perturbations P = perturbations(pc, true);
        INFO("nu " << nu << " anomaly " << name(an) << " perturbations " << pc.name);
        const auto cm = make_model<CartesianSundman>(an, P), cm0 = make_model<CartesianSundman>(an, none);
        const auto mm = make_model<MeeSundman>(an, P), mm0 = make_model<MeeSundman>(an, none);
        const auto fc = rhs_of(cm, z_of<CartesianSundman>(xc), 0.0);
        const auto fm = rhs_of(mm, z_of<MeeSundman>(xm), 0.0);
        const auto fc0 = rhs_of(cm0, z_of<CartesianSundman>(xc), 0.0);
        const auto fm0 = rhs_of(mm0, z_of<MeeSundman>(xm), 0.0);
        // eta and the mass rate: the same osculating quantities.
        CHECK(std::fabs(fm[0] - fc[0]) < 1e-13 * fc[0]);
        CHECK(std::fabs(fm[7] - fc[7]) < 1e-13 * std::fabs(fc[7]));
        auto rel = [&](const V6& dm, const V6& dc) {
          double e = 0.0;
          for (int i = 0; i < 6; ++i) {
            const double ref = (J.row(i).cwiseProduct(dc.transpose())).cwiseAbs().maxCoeff();
            e = std::max(e, std::fabs(dm[i] - J.row(i).dot(dc)) / ref);
          }
          return e;
        };
        const V6 dc = fc.segment<6>(1), dm = fm.segment<6>(1);
        const double e_full = rel(dm, dc);
        // The perturbation alone: (MEE(P) - MEE(none)) against J (Cart(P) - Cart(none)).
        const double e_pert = pc.j2 || pc.j3 || pc.j4 || pc.moon
                                  ? rel((dm - fm0.segment<6>(1)).eval(), (dc - fc0.segment<6>(1)).eval())
                                  : 0.0;
        INFO("full " << e_full << " perturbation " << e_pert);
        // J's relative error ~1e-12, amplified by the rows' cancellation
        // (a rate can be ~100x smaller than its largest term): observed
        // 2.4e-12 (full) and 8e-11 (perturbation alone); bound 1e-9.
        CHECK(e_full < 1e-9);
        CHECK(e_pert < 1e-9);
      }
    }
  }
}

TEST_CASE("geo: closed-form RSW basis from MEE equals eq. 2.10", "[geo][mee]") {
  for (const Classical& c : {gto(0.7), gto(2.8), Classical{1.0, 0.01, 0.001, 1.0, 2.0, 3.0},
                             Classical{0.58, 0.725, 7.0 * kDeg, 4.0, 1.0, 5.5},
                             Classical{2.0, 0.3, 120.0 * kDeg, 0.2, 0.4, 0.6}}) {
    Vec3 r, v;
    const Mee m = classical_to_mee(c);
    mee_to_cartesian(m, kMu, r, v);
    const Eigen::Matrix3d Qc = rsw_basis(r, v), Qm = rsw_basis_mee(m);
    CHECK((Qc - Qm).cwiseAbs().maxCoeff() < 1e-14);
    CHECK((Qm.transpose() * Qm - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-14);
    CHECK(Qm.determinant() == Approx(1.0).epsilon(1e-14));
  }
}

TEST_CASE("geo: Sundman factors: one ballistic revolution in tau returns after one period",
          "[geo][sundman]") {
  // Ballistic GTO, tau from 0 to 2 pi in each anomaly. The elapsed time is
  // integral eta dtau = the Kepler period 2 pi sqrt(a^3/mu) and the state is
  // periodic. Cartesian: 1000 RK8 steps; observed errors ~5e-15 (true,
  // eccentric) and 1.5e-13 (mean: each step spans up to 0.04 rad of true
  // anomaly near perigee). MEE: p..k are exactly constant (A Delta = 0) and
  // t, L integrate smooth periodic functions: 100 steps (observed 1e-14),
  // 400 for the mean anomaly, where L' = q^2/(1-e^2)^(3/2) peaks at 8x its
  // mean at perigee (100 steps: 3.4e-11).
  const Classical c = gto(0.7);
  const double period = 2.0 * kPi * std::sqrt(c.a * c.a * c.a / kMu);
  const Perturbations none;
  for (Anomaly an : kAnomalies) {
    INFO("anomaly " << name(an));
    {
      const auto m = make_model<CartesianSundman>(an, none, 0.0);
      const State8 x0 = cartesian_state(c);
      State8 x1;
      rk8_propagate(m, x0, Eigen::Vector3d::Zero(), 0.0, 2.0 * kPi, 1000, x1);
      const double er = (x1.segment<3>(1) - x0.segment<3>(1)).norm() / x0.segment<3>(1).norm();
      const double ev = (x1.segment<3>(4) - x0.segment<3>(4)).norm() / x0.segment<3>(4).norm();
      const double et = std::fabs(x1[0] - x0[0] - period) / period;
      INFO("Cartesian: r " << er << " v " << ev << " t " << et);
      CHECK(er < 1e-11);
      CHECK(ev < 1e-11);
      CHECK(et < 1e-12);
      CHECK(x1[7] == x0[7]);
    }
    {
      const auto m = make_model<MeeSundman>(an, none, 0.0);
      const State8 x0 = mee_state(c);
      State8 x1;
      rk8_propagate(m, x0, Eigen::Vector3d::Zero(), 0.0, 2.0 * kPi, an == Anomaly::mean ? 400 : 100, x1);
      const double et = std::fabs(x1[0] - x0[0] - period) / period;
      INFO("MEE: L " << x1[6] - x0[6] - 2.0 * kPi << " t " << et);
      CHECK(x1.segment<5>(1) == x0.segment<5>(1));
      CHECK(std::fabs(x1[6] - x0[6] - 2.0 * kPi) < 1e-12);
      CHECK(et < 1e-13);
      CHECK(x1[7] == x0[7]);
    }
  }
}

TEST_CASE("geo: quarter revolution in eccentric anomaly against Kepler's equation",
          "[geo][sundman]") {
  // tau = E: from E0 to E0 + pi/2 the time is (M1 - M0)/n with M = E - e sin E
  // and the state is the analytic ellipse. 100 RK8 steps: errors ~1e-14.
  const Classical c = gto(0.7);
  const double n = std::sqrt(kMu / (c.a * c.a * c.a));
  const double E0 = eccentric_from_true(c.e, c.nu), E1 = E0 + 0.5 * kPi;
  const double dt = ((E1 - c.e * std::sin(E1)) - (E0 - c.e * std::sin(E0))) / n;
  Vec3 r0, v0, r1, v1;
  ellipse_state(c, E0, kMu, r0, v0);
  ellipse_state(c, E1, kMu, r1, v1);
  const Perturbations none;
  {
    const auto m = make_model<CartesianSundman>(Anomaly::eccentric, none, 0.0);
    State8 x0 = cartesian_state(c), x1;
    CHECK((x0.segment<3>(1) - r0).norm() < 1e-14 * r0.norm());  // the two ellipse codes agree
    CHECK((x0.segment<3>(4) - v0).norm() < 1e-14 * v0.norm());
    rk8_propagate(m, x0, Eigen::Vector3d::Zero(), 0.0, 0.5 * kPi, 100, x1);
    CHECK((x1.segment<3>(1) - r1).norm() < 1e-12 * r1.norm());
    CHECK((x1.segment<3>(4) - v1).norm() < 1e-12 * v1.norm());
    CHECK(std::fabs(x1[0] - x0[0] - dt) < 1e-12 * dt);
  }
  {
    const auto m = make_model<MeeSundman>(Anomaly::eccentric, none, 0.0);
    State8 x0 = mee_state(c), x1;
    rk8_propagate(m, x0, Eigen::Vector3d::Zero(), 0.0, 0.5 * kPi, 100, x1);
    Vec3 r, v;
    mee_to_cartesian(Mee(x1.segment<6>(1)), kMu, r, v);
    CHECK((r - r1).norm() < 1e-12 * r1.norm());
    CHECK((v - v1).norm() < 1e-12 * v1.norm());
    CHECK(std::fabs(x1[0] - x0[0] - dt) < 1e-12 * dt);
    const double nu1 = 2.0 * std::atan(std::sqrt((1.0 + c.e) / (1.0 - c.e)) * std::tan(0.5 * E1));
    CHECK(std::fabs(angle_diff(x1[6], c.raan + c.argp + nu1)) < 1e-12);
  }
}

TEST_CASE("geo: element conversions round trip", "[geo][conversions]") {
  // Several orbits: GTO-like, Case B initial orbit (24505.9 km, e = 0.725,
  // i = 7 deg) in DU, near-circular near-equatorial, high inclination,
  // eccentric retrograde-free polar. Relative 1e-12 (a dozen operations on
  // well-conditioned trigonometry; the near-circular, near-equatorial orbit
  // has ill-defined classical angles, so its classical check compares the
  // Cartesian state instead of the angles).
  const std::vector<Classical> orbits = {gto(0.7), gto(2.8),
                                         {24505.9 / 42164.0, 0.725, 7.0 * kDeg, 1.2, 4.0, 0.3},
                                         {1.0, 1e-3, 0.05 * kDeg, 5.0, 2.0, 1.0},
                                         {1.3, 0.2, 120.0 * kDeg, 2.5, 5.9, 3.1},
                                         {0.9, 0.5, 90.0 * kDeg, 0.1, 0.2, 6.0}};
  for (const Classical& c : orbits) {
    INFO("a " << c.a << " e " << c.e << " i " << c.i);
    const Mee m = classical_to_mee(c);
    Vec3 r, v;
    mee_to_cartesian(m, kMu, r, v);
    // MEE -> Cartesian -> MEE
    const Mee m2 = cartesian_to_mee(r, v, kMu);
    CHECK(std::fabs(m2[0] - m[0]) < 1e-12 * m[0]);
    for (int j = 1; j < 5; ++j) CHECK(std::fabs(m2[j] - m[j]) < 1e-12 * std::max(1.0, std::fabs(m[j])));
    CHECK(std::fabs(angle_diff(m2[5], m[5])) < 1e-12);
    // Cartesian -> classical -> Cartesian
    const Classical c2 = cartesian_to_classical(r, v, kMu);
    Vec3 r2, v2;
    classical_to_cartesian(c2, kMu, r2, v2);
    CHECK((r2 - r).norm() < 1e-12 * r.norm());
    CHECK((v2 - v).norm() < 1e-12 * v.norm());
    CHECK(std::fabs(c2.a - c.a) < 1e-12 * c.a);
    CHECK(std::fabs(c2.e - c.e) < 1e-12);
    CHECK(std::fabs(c2.i - c.i) < 1e-12);
    if (c.e > 0.01 && c.i > 1.0 * kDeg) {
      CHECK(std::fabs(angle_diff(c2.raan, c.raan)) < 1e-12);
      CHECK(std::fabs(angle_diff(c2.argp, c.argp)) < 1e-11);
      CHECK(std::fabs(angle_diff(c2.nu, c.nu)) < 1e-11);
    }
    // MEE -> classical -> MEE
    const Mee m3 = classical_to_mee(mee_to_classical(m));
    CHECK(std::fabs(m3[0] - m[0]) < 1e-12 * m[0]);
    for (int j = 1; j < 5; ++j) CHECK(std::fabs(m3[j] - m[j]) < 1e-12);
    CHECK(std::fabs(angle_diff(m3[5], m[5])) < 1e-12);
    // Model states and plot helpers.
    State8 xm;
    xm << 0.3, m, 5.0;
    const State8 xc = mee_state_to_cartesian(xm, kMu);
    const State8 xm2 = cartesian_state_to_mee(xc, kMu);
    CHECK(xc[0] == 0.3);
    CHECK(xc[7] == 5.0);
    CHECK(std::fabs(angle_diff(xm2[6], xm[6])) < 1e-12);
    const ApsisRadii ar = apsis_radii(r, v, kMu), am = apsis_radii_mee(m);
    CHECK(std::fabs(ar.periapsis - c.a * (1.0 - c.e)) < 1e-12 * c.a);
    CHECK(std::fabs(ar.apoapsis - c.a * (1.0 + c.e)) < 1e-12 * c.a);
    CHECK(std::fabs(am.periapsis - c.a * (1.0 - c.e)) < 1e-12 * c.a);
    CHECK(std::fabs(am.apoapsis - c.a * (1.0 + c.e)) < 1e-12 * c.a);
    CHECK(std::fabs(inclination(r, v) - c.i) < 1e-12);
    CHECK(std::fabs(inclination_mee(m) - c.i) < 1e-12);
  }
  // Retrograde equatorial orbits have no prograde MEE.
  CHECK_THROWS_AS(cartesian_to_mee(Vec3(1, 0, 0), Vec3(0, -10, 0), kMu), std::domain_error);
}

TEST_CASE("geo: the GTO of eq. 4.25a maps to the MEE of eq. 4.25b", "[geo][conversions]") {
  // Dimensional (km, km/s, mu = 398600.44). Eq. 4.25b prints truncated (not
  // rounded) digits: h = 0.2539676464 -> 0.25396764. p and f printed are the
  // geometric values from the 300 km perigee and the 42164.169972 km apogee
  // (p = 2 ra rp/(ra + rp) = 11530.0892010, e = 0.72654295795), while the
  // printed velocity corresponds to mu = 398600.4413 (|v| = 10.1514935371
  // km/s; with 398600.4415 it differs by 2e-9 km/s, the rounding of its
  // 8-decimal components): with mu = 398600.44 the state maps to p =
  // 11530.089239 (3.3e-9 relative above the printed value) and f =
  // 0.7265429636. Tolerances: p 5e-5 km, f 2e-8, h 1e-8 (truncation).
  const double mu = 398600.44;
  const Vec3 r(6678.1363, 0.0, 0.0), v(0.0, 8.92130624, 4.84387407);
  const Mee m = cartesian_to_mee(r, v, mu);
  CHECK(std::fabs(m[0] - 11530.089201) < 5e-5);
  CHECK(std::fabs(m[1] - 0.72654295) < 2e-8);
  CHECK(std::fabs(m[2]) < 1e-15);
  CHECK(std::fabs(m[3] - 0.25396764) < 1e-8);
  CHECK(std::fabs(m[4]) < 1e-15);
  CHECK(std::fabs(m[5]) < 1e-15);
  // 28.5 deg inclination, apogee radius 42164.169972 km (to the mu offset: 1e-3 km).
  CHECK(std::fabs(inclination_mee(m) - 28.5 * kDeg) < 1e-9);
  CHECK(std::fabs(apsis_radii_mee(m).apoapsis - 42164.169972) < 2e-3);
  // ... and back.
  Vec3 r2, v2;
  mee_to_cartesian(m, mu, r2, v2);
  CHECK((r2 - r).norm() < 1e-11 * r.norm());
  CHECK((v2 - v).norm() < 1e-12 * v.norm());
}

TEST_CASE("geo: zonal accelerations are the gradients of their potentials", "[geo][zonal]") {
  // a = grad U_n with U_n = -(mu/r) J_n (R/r)^n P_n(z/r): central differences
  // of U (step 1e-4 |r|, extrapolated: truncation ~1e-16 x ratios, rounding
  // ~1e-16 |U|/1e-4 = 1e-12 of |a|), relative 1e-9. Both code paths: the
  // Cartesian A r + B e_z and the spherical (U_r, B) used by MEE.
  const double R = kREarth_km / 42164.0, J[5] = {0, 0, 1.0826265e-3, -2.5327e-6, -1.6196e-6};
  for (const Vec3& r : {Vec3(0.16, 0.05, 0.08), Vec3(-0.3, 0.6, -0.5), Vec3(0.9, -0.2, 0.01),
                        Vec3(0.01, 0.02, -0.2), Vec3(0.5, 0.5, 0.0)}) {
    for (int n = 2; n <= 4; ++n) {
      INFO("r " << r.transpose() << " n " << n);
      Perturbations P;
      P.r_earth = R;
      P.j2 = n == 2;
      P.j3 = n == 3;
      P.j4 = n == 4;
      Vec3 grad;
      const double h = 1e-4 * r.norm();
      for (int a = 0; a < 3; ++a) {
        auto d = [&](double k) {
          const Vec3 e = Vec3::Unit(a) * (k * h);
          return (zonal_potential(n, J[n], kMu, R, r + e) - zonal_potential(n, J[n], kMu, R, r - e)) / (2.0 * k * h);
        };
        grad[a] = (4.0 * d(1.0) - d(2.0)) / 3.0;
      }
      const double r2 = r.squaredNorm(), ir = 1.0 / std::sqrt(r2);
      double A = 0.0, B = 0.0;
      detail::zonal_cartesian(P, kMu, r2, r.z(), ir, A, B);
      const Vec3 ac = A * r + B * Vec3::UnitZ();
      double Ur = 0.0, Bs = 0.0;
      const double s = r.z() * ir;
      detail::zonal_spherical(P, kMu, std::sqrt(r2), s, Ur, Bs);
      const Vec3 as = (Ur - s * Bs) * ir * r + Bs * Vec3::UnitZ();
      CHECK((ac - grad).norm() < 1e-9 * grad.norm());
      CHECK((as - grad).norm() < 1e-9 * grad.norm());
      if (n == 2) {  // eq. 4.14c
        const double rn = std::sqrt(r2), z2 = r.z() * r.z() / r2;
        const double k = -1.5 * J[2] * kMu * R * R / std::pow(rn, 5);
        const Vec3 a414(k * r.x() * (1.0 - 5.0 * z2), k * r.y() * (1.0 - 5.0 * z2), k * r.z() * (3.0 - 5.0 * z2));
        CHECK((ac - a414).norm() < 1e-14 * a414.norm());
      }
    }
  }
}

TEST_CASE("geo: the Moon's orbit (Table 4.2) and its position jet", "[geo][moon]") {
  const MoonOrbit mo = MoonOrbit::table_4_2(kU.du_km, kU.tu_s, kMuEarth_km3_s2, kMuMoon_km3_s2, kMoonEpoch);
  // Period 2 pi sqrt(a^3/(mu_E + mu_M)) = 26.95 days (the osculating
  // two-body value; the mean sidereal month, 27.32 days, includes solar
  // perturbations), computed here in km and s.
  const double a_km = 381218.68756119, e = 0.06476694;
  const double period_s = 2.0 * kPi * std::sqrt(a_km * a_km * a_km / (kMuEarth_km3_s2 + kMuMoon_km3_s2));
  const double period = period_s / kU.tu_s;
  CHECK(std::fabs(2.0 * kPi / mo.n - period) < 1e-12 * period);
  CHECK(period_s / 86400.0 > 26.9);
  CHECK(period_s / 86400.0 < 27.0);
  // Kepler's equation to machine precision, also far from the epoch (M =
  // M0 + n (t - t0) itself carries a rounding of ~|M| 1e-16, and so does its
  // reduction to [-pi, pi]).
  for (double t : {kMoonEpoch, 0.3, 7.1, 250.0, -40.0}) {
    const double E = mo.eccentric_anomaly(t);
    const double Mt = mo.M0 + mo.n * (t - mo.t_elements), M = std::remainder(Mt, 2.0 * kPi);
    INFO("t " << t << " M " << Mt);
    CHECK(std::fabs(E) <= kPi + 1e-12);
    CHECK(std::fabs(E - e * std::sin(E) - M) < 1e-15 + 4e-16 * std::fabs(Mt));
  }
  // At the epoch: the elements' own ellipse (independent code).
  {
    double E0 = mo.M0;
    for (int it = 0; it < 60; ++it) E0 -= (E0 - e * std::sin(E0) - mo.M0) / (1.0 - e * std::cos(E0));
    const Classical c{mo.a, e, 20.94024252 * kDeg, 12.23324045 * kDeg, 60.78357549 * kDeg, 0.0};
    Vec3 re, ve, r, v;
    ellipse_state(c, E0, mo.mu, re, ve);
    mo.state(kMoonEpoch, r, v);
    CHECK((r - re).norm() < 1e-14 * re.norm());
    CHECK((v - ve).norm() < 1e-14 * ve.norm());
    CHECK(std::fabs(r.norm() * kU.du_km - a_km * (1.0 - e * std::cos(E0))) < 1e-8);
  }
  // Periodic; |r| ranges over [a(1 - e), a(1 + e)] (2000 samples: the
  // extremes are sampled to ~e (pi/1000)^2/2 ~ 3e-7 relative).
  {
    Vec3 r0, v0, r1, v1;
    mo.state(0.3, r0, v0);
    mo.state(0.3 + period, r1, v1);
    CHECK((r1 - r0).norm() < 1e-12 * r0.norm());
    CHECK((v1 - v0).norm() < 1e-12 * v0.norm());
    double rmin = std::numeric_limits<double>::infinity(), rmax = 0.0;
    for (int k = 0; k < 2000; ++k) {
      Vec3 r, v;
      mo.state(k * period / 2000.0, r, v);
      rmin = std::min(rmin, r.norm());
      rmax = std::max(rmax, r.norm());
    }
    CHECK(std::fabs(rmin * kU.du_km / (a_km * (1.0 - e)) - 1.0) < 1e-6);
    CHECK(std::fabs(rmax * kU.du_km / (a_km * (1.0 + e)) - 1.0) < 1e-6);
    CHECK(mo.P.dot(mo.Q) == Approx(0.0).margin(1e-15));
    CHECK(std::fabs(std::acos(mo.P.cross(mo.Q).z()) - 20.94024252 * kDeg) < 1e-12);
  }
  // Kinematics and the jet against finite differences of state(t) (step
  // 1e-2 TU against a 17 TU period, extrapolated: truncation ~(1e-2 n)^4 =
  // 2e-10, rounding ~1e-16/(1e-2 n) and 1e-16/(1e-2 n)^2 = 1e-11; bounds
  // 1e-10 and 1e-8).
  for (double t : {0.3, 5.0}) {
    INFO("t " << t);
    const double h = 1e-2;
    auto pos = [&](double s) { Vec3 r, v; mo.state(s, r, v); return r; };
    auto gfun = [&](double s) { const Vec3 r = pos(s); return Vec3(r / std::pow(r.norm(), 3)); };
    auto d1 = [&](auto&& F, double k) { return Vec3((F(t + k * h) - F(t - k * h)) / (2.0 * k * h)); };
    auto d2 = [&](auto&& F, double k) { return Vec3((F(t + k * h) - 2.0 * F(t) + F(t - k * h)) / (k * k * h * h)); };
    auto rich = [](const Vec3& a, const Vec3& b) { return Vec3((4.0 * a - b) / 3.0); };
    const Vec3 v_fd = rich(d1(pos, 1.0), d1(pos, 2.0)), a_fd = rich(d2(pos, 1.0), d2(pos, 2.0));
    const Vec3 gd_fd = rich(d1(gfun, 1.0), d1(gfun, 2.0)), gdd_fd = rich(d2(gfun, 1.0), d2(gfun, 2.0));
    const MoonKinematics k = mo.kinematics(t);
    CHECK((k.v - v_fd).norm() < 1e-10 * k.v.norm());
    CHECK((k.a - a_fd).norm() < 1e-8 * k.a.norm());
    CHECK((k.g - gfun(t)).norm() < 1e-15 * k.g.norm());
    CHECK((k.gd - gd_fd).norm() < 1e-10 * k.gd.norm());
    CHECK((k.gdd - gdd_fd).norm() < 1e-8 * k.gdd.norm());
    // Jet of a seeded t: value, dr/dt, d2r/dt2.
    using D1 = spiral::ad::Dual2<1>;
    std::array<D1, 3> rj;
    mo.position(D1::variable(t, 0), rj);
    for (int c = 0; c < 3; ++c) {
      CHECK(rj[c].v == pos(t)[c]);
      CHECK(std::fabs(rj[c].g[0] - v_fd[c]) < 1e-10 * k.v.norm());
      CHECK(std::fabs(rj[c].h(0, 0) - a_fd[c]) < 1e-8 * k.a.norm());
    }
    // A composite time jet t(z) = t + z0 + z0 z1/2 at z = (0.2, 0.3), as a
    // SymJet2 (chain step) and as the explicit expansion r + v d + a d^2/2.
    using J2 = jet::SymJet2<2>;
    const J2 z0 = J2::variable(0.2, 0), z1 = J2::variable(0.3, 1);
    const J2 tj = (t - 0.2 - 0.03) + z0 + 0.5 * (z0 * z1);
    std::array<J2, 3> rs;
    mo.position(tj, rs);
    const J2 d = tj - tj.val();
    for (int c = 0; c < 3; ++c) {
      const J2 ex = pos(t)[c] + k.v[c] * d + (0.5 * k.a[c]) * (d * d);
      CHECK(std::fabs(rs[c].val() - ex.val()) < 1e-15);
      for (int i = 0; i < 2; ++i) {
        CHECK(std::fabs(rs[c].grad(i) - ex.grad(i)) < 1e-15 * k.v.norm());
        for (int j = 0; j < 2; ++j) CHECK(std::fabs(rs[c].hess(i, j) - ex.hess(i, j)) < 1e-15 * (k.v.norm() + k.a.norm()));
      }
      // Chain rule by hand: dt/dz = (1 + z1/2, z0/2), d2t/dz0dz1 = 1/2.
      CHECK(std::fabs(rs[c].grad(0) - k.v[c] * 1.15) < 1e-14 * k.v.norm());
      CHECK(std::fabs(rs[c].grad(1) - k.v[c] * 0.1) < 1e-14 * k.v.norm());
      CHECK(std::fabs(rs[c].hess(0, 1) - (k.a[c] * 1.15 * 0.1 + k.v[c] * 0.5)) < 1e-14 * (k.v.norm() + k.a.norm()));
    }
  }
}

TEST_CASE("geo: MEE, Cartesian Sundman and time-domain models fly the same trajectory",
          "[geo][trajectory]") {
  // One revolution (tau 0 -> 2 pi) of the GTO with constant controls
  // (throttle 0.7), J2 and the Moon at Table 4.1/4.2 values. Both Sundman
  // models use the osculating anomaly, so the tau-to-t maps agree and the
  // end states must coincide. Steps: Cartesian 1000 (4000 for the mean
  // anomaly), MEE 200 (800), where one revolution is converged to ~1e-14
  // (1e-13) by the ballistic test above; observed agreement 7e-16, 1e-14,
  // 1e-13 (true, eccentric, mean); bound 1e-11. The time-domain model
  // integrates adaptively (rtol = atol = 1e-13, ~120 steps) over the elapsed
  // time: observed 3e-12; bound 1e-10.
  Perturbations P = perturbations(kPertCases[0], false);
  P.j2 = P.moon = true;
  const Classical c = gto(0.7);
  const State8 xc0 = cartesian_state(c, 0.3), xm0 = mee_state(c, 0.3);
  for (Anomaly an : kAnomalies) {
    INFO("anomaly " << name(an));
    const auto cm = make_model<CartesianSundman>(an, P);
    const auto mm = make_model<MeeSundman>(an, P);
    State8 xc1, xm1;
    rk8_propagate(cm, xc0, kControls, 0.0, 2.0 * kPi, an == Anomaly::mean ? 4000 : 1000, xc1);
    rk8_propagate(mm, xm0, kControls, 0.0, 2.0 * kPi, an == Anomaly::mean ? 800 : 200, xm1);
    const State8 xm1c = mee_state_to_cartesian(xm1, kMu);
    const double er = (xm1c.segment<3>(1) - xc1.segment<3>(1)).norm() / xc1.segment<3>(1).norm();
    const double ev = (xm1c.segment<3>(4) - xc1.segment<3>(4)).norm() / xc1.segment<3>(4).norm();
    const double et = std::fabs(xm1[0] - xc1[0]) / (xc1[0] - xc0[0]);
    INFO("MEE vs Cartesian: r " << er << " v " << ev << " t " << et);
    CHECK(er < 1e-11);
    CHECK(ev < 1e-11);
    CHECK(et < 1e-11);
    CHECK(std::fabs(xm1[7] - xc1[7]) < 1e-12 * xc1[7]);
    // m' = eta (-T_max T/c) and t' = eta: m - m0 = -(T_max T/c)(t - t0) exactly.
    CHECK(std::fabs((xc1[7] - xc0[7]) + kThrust * kControls[0] / kExhaust * (xc1[0] - xc0[0])) < 1e-13 * xc0[7]);
    // The thrust and the perturbations act (> 1e-4 of the orbit).
    State8 xb;
    rk8_propagate(make_model<CartesianSundman>(an, Perturbations{}, 0.0), xc0, kControls, 0.0, 2.0 * kPi, 1000, xb);
    CHECK((xb.segment<3>(1) - xc1.segment<3>(1)).norm() > 1e-4 * xc1.segment<3>(1).norm());

    if (an == Anomaly::true_anomaly) {
      const auto tm = make_model<CartesianTime>(an, P);
      Eigen::Matrix<double, 7, 1> y0 = xc0.segment<7>(1), y1;
      AdaptiveStats st;
      rk87_adaptive(tm, y0, kControls, xc0[0], xc1[0], 1e-13, 1e-13, y1, &st);
      const double tr = (y1.head<3>() - xc1.segment<3>(1)).norm() / xc1.segment<3>(1).norm();
      const double tv = (y1.segment<3>(3) - xc1.segment<3>(4)).norm() / xc1.segment<3>(4).norm();
      INFO("time domain vs Cartesian Sundman: r " << tr << " v " << tv << " steps " << st.accepted);
      CHECK(tr < 1e-10);
      CHECK(tv < 1e-10);
      CHECK(std::fabs(y1[6] - xc1[7]) < 1e-12 * xc1[7]);
    }
  }
}

TEST_CASE("geo: GEO terminal constraints, Jacobians and Hessians", "[geo][constraints]") {
  // Exact derivatives against extrapolated central differences (step 1e-4
  // of each component's scale): errors ~1e-12.
  using C5 = Eigen::Matrix<double, 5, 1>;
  const double rt = 1.0, vt = std::sqrt(kMu / rt);
  // At GEO (circular, equatorial) both vanish.
  State8 geo_c;
  geo_c << 2.0, rt * std::cos(0.4), rt * std::sin(0.4), 0.0, -vt * std::sin(0.4), vt * std::cos(0.4), 0.0, 15.0;
  Constraint5 psi;
  ConstraintJac J, Jfd;
  ConstraintHess H, Hfd;
  geo_constraints_cartesian(geo_c, rt, vt, psi, J, H);
  CHECK(psi.cwiseAbs().maxCoeff() < 1e-14 * vt);
  const State8 geo_m = cartesian_state_to_mee(geo_c, kMu);
  geo_constraints_mee(geo_m, rt, psi, J, H);
  CHECK(psi.cwiseAbs().maxCoeff() < 1e-14);

  const State8 x = cartesian_state(gto(1.1));
  State8 s = State8::Ones();
  s.segment<3>(1).setConstant(x.segment<3>(1).norm());
  s.segment<3>(4).setConstant(x.segment<3>(4).norm());
  C5 g0;
  central_differences<5, 8>([&](const State8& q) {
    Constraint5 p; ConstraintJac j; ConstraintHess hh;
    geo_constraints_cartesian(q, rt, vt, p, j, hh);
    return C5(p);
  }, x, (1e-4 * s).eval(), (1e-3 * s).eval(), g0, Jfd, Hfd);
  geo_constraints_cartesian(x, rt, vt, psi, J, H);
  CHECK(psi[0] == Approx(x.segment<3>(1).norm() - rt));
  CHECK(psi[2] == Approx(x.segment<3>(1).dot(x.segment<3>(4))));
  const auto e = row_errors<5, 8>(g0, J, H, Jfd, Hfd, s);
  CHECK(e.jac < 1e-10);
  CHECK(e.hess < 1e-8);

  const State8 xm = mee_state(gto(1.1));
  central_differences<5, 8>([&](const State8& q) {
    Constraint5 p; ConstraintJac j; ConstraintHess hh;
    geo_constraints_mee(q, rt, p, j, hh);
    return C5(p);
  }, xm, State8::Constant(1e-4), State8::Constant(1e-3), g0, Jfd, Hfd);
  geo_constraints_mee(xm, rt, psi, J, H);
  CHECK(psi[0] == xm[1] - rt);
  const auto em = row_errors<5, 8>(g0, J, H, Jfd, Hfd, State8::Ones());
  CHECK(em.jac < 1e-10);
  CHECK(em.hess < 1e-8);
}

TEST_CASE("geo: one-revolution fixed-step errors reproduce thesis Tables 4.9 and 4.10",
          "[geo][trajectory]") {
  // The GTO of eq. 4.25a (t = 0 at 2000-01-01 12:00 TDB), ballistic, one
  // revolution in eccentric anomaly with 100 (IJK_100) and 24 (MEE_24) RK8
  // steps, against a converged MEE run (400 steps: error ~1e-10 km, set by
  // rounding). Thesis values: two-body (Table 4.9) and J2 + Moon (Table
  // 4.10) position (km), velocity (km/s) and time (s) errors. Observed
  // agreement to the printed 5 digits (up to 1.3e-4 relative, the last
  // digit); bound 1e-3. This checks units, the eq. 4.25a state, the
  // Sundman factors, J2, the Moon's orbit and epoch end to end.
  struct Row {
    double pos, vel, time;
  };
  const Row thesis[2][2] = {{{5.6944e-7, 3.0947e-10, -1.9470e-6}, {1.1581e-6, 1.0196e-9, 7.1531e-7}},
                            {{5.7255e-7, 3.1171e-10, -1.9394e-6}, {1.4067e-6, 1.2474e-9, -9.3065e-6}}};
  State8 xc;
  xc << 0.0, kU.length_nd(6678.1363), 0.0, 0.0, 0.0, kU.speed_nd(8.92130624), kU.speed_nd(4.84387407), kMass;
  const State8 xm = cartesian_state_to_mee(xc, kMu);
  const Eigen::Vector3d coast = Eigen::Vector3d::Zero();
  for (int pert = 0; pert < 2; ++pert) {
    Perturbations P = perturbations(kPertCases[0], false);
    P.j2 = P.moon = pert == 1;
    INFO((pert ? "J2 + Moon" : "two-body"));
    const auto cm = make_model<CartesianSundman>(Anomaly::eccentric, P);
    const auto mm = make_model<MeeSundman>(Anomaly::eccentric, P);
    State8 ref, x_ijk, x_mee;
    rk8_propagate(mm, xm, coast, 0.0, 2.0 * kPi, 400, ref);
    const State8 refc = mee_state_to_cartesian(ref, kMu);
    rk8_propagate(cm, xc, coast, 0.0, 2.0 * kPi, 100, x_ijk);
    rk8_propagate(mm, xm, coast, 0.0, 2.0 * kPi, 24, x_mee);
    const State8 x_meec = mee_state_to_cartesian(x_mee, kMu);
    auto row = [&](const State8& x) {
      return Row{(x - refc).segment<3>(1).norm() * kU.du_km, (x - refc).segment<3>(4).norm() * kU.vu_km_s(),
                 (x[0] - refc[0]) * kU.tu_s};
    };
    const Row ijk = row(x_ijk), mee = row(x_meec);
    INFO("IJK_100 " << ijk.pos << " km " << ijk.vel << " km/s " << ijk.time << " s");
    INFO("MEE_24 " << mee.pos << " km " << mee.vel << " km/s " << mee.time << " s");
    auto close = [](double a, double b) { return std::fabs(a / b - 1.0) < 1e-3; };
    CHECK(close(ijk.pos, thesis[pert][0].pos));
    CHECK(close(ijk.vel, thesis[pert][0].vel));
    CHECK(close(ijk.time, thesis[pert][0].time));
    CHECK(close(mee.pos, thesis[pert][1].pos));
    CHECK(close(mee.vel, thesis[pert][1].vel));
    CHECK(close(mee.time, thesis[pert][1].time));
  }
}
