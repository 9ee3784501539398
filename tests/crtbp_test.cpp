// The Earth-Moon CRTBP (dynamics/crtbp.hpp, thesis sec. 2.3): the Jacobi constant on
// ballistic arcs and under thrust, and the periodic orbits of Tables 7.1, 7.3 and 7.5,
// which decide between the mu Table 2.1 prints and the usual one.
#include <catch2/catch.hpp>

#include <spiral/dynamics/crtbp.hpp>
#include <spiral/dynamics/rk8.hpp>

#include <Eigen/Core>

#include <cmath>
#include <string>
#include <vector>

using namespace spiral::problems;
using State = ModelTypes<CrtbpThrust>::State;

namespace {

constexpr double kRtol = 1e-13;
const ModelTypes<CrtbpThrust>::Inputs kCoast = ModelTypes<CrtbpThrust>::Inputs::Zero();
constexpr double kDay = 86400.0 / EarthMoonTable21::time_s;  // one day in TU

CrtbpThrust ballistic(double mu) {
  CrtbpThrust m;
  m.mu = mu;
  m.thrust = 0.0;
  return m;
}

State flow(const CrtbpThrust& m, State x, double t0, double t1) {
  State x1;
  rk87_adaptive(m, x, kCoast, t0, t1, kRtol, kRtol * 1e-2, x1);
  return x1;
}

struct Orbit {
  std::string name;
  std::array<double, 6> x0;
  double period_days;  // as tabled (0.1 day)
  double jacobi;       // as tabled (0 when not given)
  double closes;       // |x(T) - x0| bound with Table 2.1's mu (measured, see below)
};

// Tables 7.1, 7.3 and 7.5. Every orbit starts on the x axis with x' = 0: symmetric about
// the xz plane, so its period T is the time of its second crossing of y = 0. The bounds
// are 3-5x the measured residuals of the six-digit initial conditions; the unstable
// Lyapunov and halo orbits amplify that rounding most.
const std::vector<Orbit> kOrbits = {
    {"DRO initial (Table 7.1)", {1.171359, 0.0, 0.0, 0.0, -0.489458, 0.0}, 13.4, 0.0, 2e-6},
    {"DRO target (Table 7.1)", {1.301844, 0.0, 0.0, 0.0, -0.642177, 0.0}, 21.6, 0.0, 5e-6},
    {"L1 Lyapunov (Table 7.3)", {0.811446, 0.0, 0.0, 0.0, 0.264541, 0.0}, 12.9, 3.1241, 1e-2},
    {"L2 Lyapunov (Table 7.3)", {1.19, 0.0, 0.0, 0.0, -0.234023, 0.0}, 15.2, 3.1241, 5e-4},
    {"L2 halo (Table 7.5)", {1.16, 0.0, -0.122697, 0.0, -0.207128, 0.0}, 14.2, 3.0931, 5e-4},
    {"L1 halo (Table 7.5)", {0.85, 0.0, 0.173890, 0.0, 0.262114, 0.0}, 11.2, 3.0090, 1e-4},
};

State start(const Orbit& o) {
  State x;
  for (int i = 0; i < 6; ++i) x[i] = o.x0[static_cast<std::size_t>(i)];
  x[6] = 1.0;
  return x;
}

// The n-th crossing of y = 0 after t = 0: coarse steps of 0.01 TU, then bisection to 1e-13.
double crossing(const CrtbpThrust& m, const State& x0, int n) {
  double t = 0.0;
  State x = x0;
  int seen = 0;
  const double h = 0.01;
  while (t < 20.0) {
    const State x1 = flow(m, x, t, t + h);
    if (t > 0.0 && x[1] * x1[1] <= 0.0 && x1[1] != x[1] && ++seen == n) {
      double a = t, b = t + h;
      const State xa = x;
      while (b - a > 1e-13) {
        const double c = 0.5 * (a + b);
        const State xc = flow(m, xa, t, c);
        (xc[1] * xa[1] <= 0.0 ? b : a) = c;
      }
      return 0.5 * (a + b);
    }
    x = x1;
    t += h;
  }
  return NAN;
}

}  // namespace

TEST_CASE("CRTBP: the Jacobi constant is conserved on ballistic arcs", "[crtbp]") {
  const CrtbpThrust m = ballistic(EarthMoonTable21::mu);
  for (const Orbit& o : kOrbits) {
    INFO(o.name);
    const State x0 = start(o);
    const double C0 = m.jacobi(x0);
    // Adaptive RK8(7) at rtol 1e-13 over 3 periods: C to ~1e-12.
    const State x1 = flow(m, x0, 0.0, 3.0 * o.period_days * kDay);
    CHECK(std::abs(m.jacobi(x1) - C0) < 1e-11);
    // The fixed-step RK8 the solver uses, 80 steps per period (the DRO transfer's
    // stage length): C to ~1e-9, an eighth-order method on a smooth arc.
    State xf;
    rk8_propagate(m, x0, kCoast, 0.0, o.period_days * kDay, 80, xf);
    CHECK(std::abs(m.jacobi(xf) - C0) < 1e-8);
    if (o.jacobi > 0.0) CHECK(std::abs(C0 - o.jacobi) < 1e-4);  // tabled to 4 decimals
  }
}

TEST_CASE("CRTBP: thrust changes the Jacobi constant at the rate -2 v . a", "[crtbp]") {
  const CrtbpThrust m = CrtbpThrust::from_si(EarthMoonTable21::units(2000.0), EarthMoonTable21::mu, 1.5, 1950.0);
  State x = start(kOrbits[4]);
  const ModelTypes<CrtbpThrust>::Inputs u(0.8, 0.4, -0.3);
  std::array<double, 7> xa, f, f0;
  std::array<double, 3> ua{u[0], u[1], u[2]}, zero{0.0, 0.0, 0.0};
  for (int i = 0; i < 7; ++i) xa[static_cast<std::size_t>(i)] = x[i];
  m.rhs(xa, ua, 0.0, f);
  m.rhs(xa, zero, 0.0, f0);
  // The thrust acceleration a = f - f(u = 0) has the magnitude T_max u / m.
  Eigen::Vector3d a(f[3] - f0[3], f[4] - f0[4], f[5] - f0[5]), v(x[3], x[4], x[5]);
  CHECK(a.norm() == Approx(m.thrust * u[0] / x[6]).epsilon(1e-14));
  // dC/dt from a central difference of C along the thrust arc.
  const double h = 1e-4;
  State xp, xm;
  rk87_adaptive(m, x, u, 0.0, h, kRtol, kRtol * 1e-2, xp);
  rk87_adaptive(m, x, u, 0.0, -h, kRtol, kRtol * 1e-2, xm);
  CHECK((m.jacobi(xp) - m.jacobi(xm)) / (2.0 * h) == Approx(-2.0 * v.dot(a)).epsilon(1e-6));
  // Mass: eq. 2.6, linear in time at constant throttle.
  CHECK(xp[6] - x[6] == Approx(-m.thrust / m.exhaust_velocity * u[0] * h).epsilon(1e-10));
}

TEST_CASE("CRTBP: the orbits of Tables 7.1, 7.3 and 7.5 are periodic with Table 2.1's mu, not the usual one",
          "[crtbp]") {
  constexpr double kUsualMu = 0.012150585609624;  // DE405 Earth-Moon mass ratio
  for (const Orbit& o : kOrbits) {
    INFO(o.name);
    const State x0 = start(o);
    double residual[2] = {0.0, 0.0};
    for (int k = 0; k < 2; ++k) {
      const CrtbpThrust m = ballistic(k == 0 ? EarthMoonTable21::mu : kUsualMu);
      const double T = crossing(m, x0, 2);
      REQUIRE(std::isfinite(T));
      residual[k] = (flow(m, x0, 0.0, T) - x0).head<6>().norm();
      if (k == 0) {
        // The period the table gives, to its 0.1 day, and back where it started.
        INFO("period " << T / kDay << " d, |x(T) - x0| = " << residual[0]);
        CHECK(std::abs(T / kDay - o.period_days) < 0.05);
        CHECK(residual[0] < o.closes);
        // Half way round it crosses the x axis perpendicularly, as a symmetric orbit must.
        const State xh = flow(m, x0, 0.0, crossing(m, x0, 1));
        CHECK(std::abs(xh[3]) < 10.0 * o.closes);
      }
    }
    // With mu = 0.01215 the same states miss by at least 100x more (measured: 143x for
    // the L1 Lyapunov orbit, 1,600-11,000x for the others, 15,600x for the first DRO).
    INFO("residuals: Table 2.1 mu " << residual[0] << ", usual mu " << residual[1]);
    CHECK(residual[1] > 100.0 * residual[0]);
  }
}

TEST_CASE("CRTBP, Cartesian controls: the mass leak and the Jacobi rate", "[crtbp]") {
  const auto m = CrtbpCartesianThrust::from_si(EarthMoonTable21::units(2000.0), EarthMoonTable21::mu, 1.5, 1950.0,
                                               1e-8);
  std::array<double, 7> x{1.16, 0.0, -0.122697, 0.0, -0.207128, 0.0, 1.0}, f, f0;
  // A coast: no acceleration, and the leak's mass flow T sqrt(eps_T) / c.
  m.rhs(x, {0.0, 0.0, 0.0}, 0.0, f0);
  CHECK(f0[6] == Approx(-m.thrust / m.exhaust_velocity * 1e-4).epsilon(1e-14));
  // A burn: a = T u / m, and dC/dt = -2 v . a.
  m.rhs(x, {0.3, -0.4, 0.5}, 0.0, f);
  const Eigen::Vector3d a(f[3] - f0[3], f[4] - f0[4], f[5] - f0[5]);
  CHECK((a - m.thrust * Eigen::Vector3d(0.3, -0.4, 0.5)).norm() < 1e-15);
  CHECK(f[6] == Approx(-m.thrust / m.exhaust_velocity * std::sqrt(0.5 + 1e-8)).epsilon(1e-14));
  State s0, sp, sm;
  for (int i = 0; i < 7; ++i) s0[i] = x[static_cast<std::size_t>(i)];
  const ModelTypes<CrtbpCartesianThrust>::Inputs u(0.3, -0.4, 0.5);
  rk87_adaptive(m, s0, u, 0.0, 1e-4, kRtol, kRtol * 1e-2, sp);
  rk87_adaptive(m, s0, u, 0.0, -1e-4, kRtol, kRtol * 1e-2, sm);
  const Eigen::Vector3d v(x[3], x[4], x[5]);
  CHECK((m.jacobi(sp) - m.jacobi(sm)) / 2e-4 == Approx(-2.0 * v.dot(a)).epsilon(1e-6));
}

TEST_CASE("CRTBP, synodic-frame angles: the stated direction, and no jump where the RSW frame flips", "[crtbp]") {
  const Units units = EarthMoonTable21::units(1000.0);
  const double mu = EarthMoonTable21::mu;
  const auto syn = CrtbpSynodicThrust::from_si(units, mu, 0.5, 2000.0);
  const auto rsw = CrtbpThrust::from_si(units, mu, 0.5, 2000.0);
  // A planar state moving straight away from the Moon: h = r2 x v = 0, the RSW frame's
  // singularity. Either side of it (v_y -+ 1e-9) the RSW direction S = W x R flips.
  const double x2 = 0.1;
  const auto at = [&](double vy) { return std::array<double, 7>{1.0 - mu + x2, 0.0, 0.0, 0.2, vy, 0.0, 0.9}; };
  const auto accel = [](const auto& m, const std::array<double, 7>& x, const std::array<double, 3>& u) {
    std::array<double, 7> f, f0;
    m.rhs(x, u, 0.0, f);
    m.rhs(x, {0.0, 0.0, 0.0}, 0.0, f0);
    return Eigen::Vector3d(f[3] - f0[3], f[4] - f0[4], f[5] - f0[5]);
  };
  const std::array<double, 3> u{0.8, 0.3, 0.2};  // alpha 0.3, beta 0.2
  // Synodic: T u / m along cos(beta) [cos(alpha) x + sin(alpha) y] + sin(beta) z.
  const Eigen::Vector3d d(std::cos(0.2) * std::cos(0.3), std::cos(0.2) * std::sin(0.3), std::sin(0.2));
  const double k = syn.thrust * 0.8 / 0.9;
  // (Tolerance 1e-14: the rounding of (gravity + thrust) - gravity, |gravity| ~ 2 here.)
  CHECK((accel(syn, at(1e-9), u) - k * d).norm() < 1e-14);
  // Across h = 0: the synodic direction does not move; the RSW one turns by more than
  // a radian (its in-plane part S and out-of-plane part W both change sign).
  CHECK((accel(syn, at(1e-9), u) - accel(syn, at(-1e-9), u)).norm() < 1e-14);
  CHECK((accel(rsw, at(1e-9), u) - accel(rsw, at(-1e-9), u)).norm() > k);
  // The mass flow is the throttle's, as with RSW angles (eq. 2.6).
  std::array<double, 7> f;
  syn.rhs(at(0.0), u, 0.0, f);
  CHECK(f[6] == Approx(-syn.thrust / syn.exhaust_velocity * 0.8).epsilon(1e-15));
}
