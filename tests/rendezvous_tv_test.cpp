// Variable-date rendezvous (thesis sec. 3.9.1): boundary-function derivatives,
// accordion-mesh STM/STT (eq. 3.48-3.50) against finite differences, the
// equivalence with the fixed-date problem, and a DDP solve over the dates.
#include <catch2/catch.hpp>

#include <spiral/ddp/solver.hpp>
#include <spiral/astro/ephemeris.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/kinds/rendezvous/rendezvous_tv.hpp>

#include <cstdio>

using namespace spiral;
using problems::VariableTimeRendezvousProblem;
using problems::VariableTimeSpec;

namespace {

constexpr int nx = 7, nu = 3, nw = 2, nz = nx + nu + nw;
constexpr double kTofDays = 348.79;  // REFERENCE.md, sec. 3.9

// REFERENCE.md case: EMB 2007-04-10 12:00 TDB -> Mars after 348.79 days, dates free by +-30 days.
VariableTimeSpec em_spec(int steps_per_stage = 1) {
  VariableTimeSpec s;
  s.stages = 40;
  s.steps_per_stage = steps_per_stage;
  s.reference = problems::parse_epoch("2007-04-10T12:00:00", "TDB");
  s.t0_min = s.reference.plus_days(-30.0);
  s.t0_max = s.reference.plus_days(30.0);
  const problems::Epoch arr = s.reference.plus_days(kTofDays);
  s.tf_min = arr.plus_days(-30.0);
  s.tf_max = arr.plus_days(30.0);
  return s;
}

ddp::VectorXd nominal_w(const VariableTimeRendezvousProblem& p) {
  ddp::VectorXd w(nw);
  w << p.time_nd(p.spec().reference), p.time_nd(p.spec().reference.plus_days(kTofDays));
  return w;
}

struct StageEval {
  ddp::VectorXd xn = ddp::VectorXd(nx), stm = ddp::VectorXd(nx * nz), stt = ddp::VectorXd(nz * nx * nz);
  ddp::TransitionOut out{Eigen::Map<ddp::VectorXd>(xn.data(), nx), Eigen::Map<ddp::MatrixXd>(stm.data(), nx, nz),
                         Eigen::Map<ddp::MatrixXd>(stt.data(), nz, nx * nz)};
  StageEval() = default;
  StageEval(const StageEval&) = delete;
};

// Deterministic, varied controls for stage k.
ddp::VectorXd control(int k) {
  ddp::VectorXd u(nu);
  u << 0.5 + 0.4 * std::sin(0.7 * k), 0.3 + 0.2 * std::cos(1.3 * k), 0.1 * std::sin(2.1 * k);
  return u;
}

// Forward simulation x_N(w) with the given per-stage controls.
ddp::VectorXd simulate(const ddp::Problem& p, const ddp::VectorXd& w, const ddp::MatrixXd& u) {
  ddp::VectorExpansion g;
  p.initial_state(0, w, g, false);
  ddp::VectorXd x = g.value, xn(nx);
  for (int k = 0; k < u.cols(); ++k) {
    p.transition(0, k, x, u.col(k), w, xn);
    x = xn;
  }
  return x;
}

}  // namespace

TEST_CASE("Variable-date rendezvous: Gamma and psi derivatives match finite differences", "[rendezvous_tv]") {
  const VariableTimeRendezvousProblem p(em_spec());
  ddp::VectorXd w = nominal_w(p);
  w[0] += 0.123;  // off the grid of whole days
  w[1] -= 0.071;
  // In nondimensional units r, v, a and jerk are O(1) (1 TU = 58 days ~ 1 rad of
  // the Earth's orbit). Central differences with h = 3e-4 TU (0.017 d): truncation
  // h^2/6 |d3/dt3| ~ 2e-8, rounding ~1e-16/h (r, v) and ~1e-13/h (a, itself a
  // finite difference in ephemeris.cpp) ~ 1e-9. The jerk is the exact derivative of
  // a for Mars (the ephemeris' interpolant) and a 5-point difference for EMB (~1e-8).
  // Measured worst: 1.3e-7. Hence 1e-6.
  const double h = 3e-4, tol = 1e-6;

  ddp::VectorExpansion g, gp, gm;
  p.initial_state(0, w, g, true);
  CHECK(g.value[6] == 1.0);
  CHECK(g.jac.col(1).isZero(0.0));  // Gamma does not depend on tf
  ddp::VectorXd wp = w, wm = w;
  wp[0] += h;
  wm[0] -= h;
  p.initial_state(0, wp, gp, true);
  p.initial_state(0, wm, gm, true);
  const ddp::VectorXd dg = (gp.value - gm.value) / (2 * h);
  const ddp::VectorXd d2g = (gp.jac.col(0) - gm.jac.col(0)) / (2 * h);
  // FD of the jerk-free second derivative too: (G(t+h) - 2 G + G(t-h)) / h^2.
  const ddp::VectorXd d2g_val = (gp.value - 2 * g.value + gm.value) / (h * h);
  double e1 = (dg - g.jac.col(0)).cwiseAbs().maxCoeff(), e2 = 0.0, e2v = 0.0;
  for (int i = 0; i < nx; ++i) {
    e2 = std::max(e2, std::abs(d2g[i] - g.hess[i](0, 0)));
    e2v = std::max(e2v, std::abs(d2g_val[i] - g.hess[i](0, 0)));
    CHECK(g.hess[i](0, 1) == 0.0);
    CHECK(g.hess[i](1, 1) == 0.0);
  }
  std::printf("Gamma: |dG/dt0 - FD| = %.2e, |d2G/dt0^2 - FD(jac)| = %.2e, - FD2(value) = %.2e\n", e1, e2, e2v);
  CHECK(e1 <= tol);
  CHECK(e2 <= tol);
  CHECK(e2v <= tol);  // second difference of r, v: rounding 1e-16/h^2 = 1e-9, truncation h^2/12 ~ 1e-8

  // psi over y = [x_N, t0, tf]; x_N arbitrary.
  ddp::VectorXd y(nx + nw);
  y << 1.1, -0.3, 0.02, 0.2, 0.9, -0.01, 0.7, w;
  ddp::VectorExpansion c, cp, cm;
  p.phase_constraints(0, y, c, true);
  for (int a = 0; a < nx + nw; ++a) {
    ddp::VectorXd yp = y, ym = y;
    yp[a] += h;
    ym[a] -= h;
    p.phase_constraints(0, yp, cp, true);
    p.phase_constraints(0, ym, cm, true);
    const double ej = ((cp.value - cm.value) / (2 * h) - c.jac.col(a)).cwiseAbs().maxCoeff();
    const ddp::MatrixXd dj = (cp.jac - cm.jac) / (2 * h);
    double eh = 0.0;
    for (int i = 0; i < 6; ++i) eh = std::max(eh, (dj.row(i).transpose() - c.hess[i].col(a)).cwiseAbs().maxCoeff());
    if (a == nx + 1) std::printf("psi: |dpsi/dtf - FD| = %.2e, |d2psi/dtf2 - FD(jac)| = %.2e\n", ej, eh);
    CHECK(ej <= tol);
    CHECK(eh <= tol);
  }
  CHECK(c.jac.col(nx).isZero(0.0));  // psi does not depend on t0
  ddp::ScalarExpansion phi;
  p.phase_objective(0, y, phi, true);
  CHECK(phi.value == -y[6]);
  CHECK(phi.grad[6] == -1.0);

  // The jerk itself vs a wider, independent FD of the ephemeris acceleration (1 day):
  // truncation (w h)^2/6 with w = 0.017 rad/day (Earth) is 5e-5 relative.
  const problems::Epoch e = p.epoch_of(w[0]);
  const auto a_of = [&](double d) { return problems::body_state("emb", e.plus_days(d)).a_kms2; };
  const Eigen::Vector3d jerk_fd = (a_of(1.0) - a_of(-1.0)) / (2.0 * problems::kDay_s);
  const double jerk_unit = p.units().au_km_s2() / p.units().tu_s;
  Eigen::Vector3d jerk;
  for (int i = 0; i < 3; ++i) jerk[i] = g.hess[i + 3](0, 0) * jerk_unit;
  CHECK((jerk - jerk_fd).norm() <= 2e-4 * jerk_fd.norm());
}

TEST_CASE("Variable-date rendezvous: 7x12 STM/STT match finite differences of transition()", "[rendezvous_tv]") {
  for (int steps : {1, 2}) {
    const VariableTimeRendezvousProblem p(em_spec(steps));
    const ddp::VectorXd w = nominal_w(p);
    ddp::VectorExpansion g;
    p.initial_state(0, w, g, false);
    for (int k : {0, 27}) {
      ddp::VectorXd x = g.value;
      x[6] = 0.85;
      x.head(3) *= 1.05;
      const ddp::VectorXd u = control(k);
      StageEval ev;
      p.transition_derivatives(0, k, x, u, w, ev.out);
      ddp::VectorXd f0(nx);
      p.transition(0, k, x, u, w, f0);
      CHECK((f0 - ev.xn).norm() <= 1e-14 * f0.norm());  // same discrete map as the forward pass
      ddp::VectorXd z(nz);
      z << x, u, w;
      // h = 1e-6 on O(1) inputs: truncation O(h^2) ~ 1e-12, rounding 1e-16/h ~ 1e-10
      // (the STM entries reach O(1)); the STT from FD of the STM likewise ~1e-9.
      const double h = 1e-6;
      double es = 0.0, et = 0.0;
      for (int a = 0; a < nz; ++a) {
        ddp::VectorXd zp = z, zm = z;
        zp[a] += h;
        zm[a] -= h;
        ddp::VectorXd fp(nx), fm(nx);
        p.transition(0, k, zp.head(nx), zp.segment(nx, nu), zp.tail(nw), fp);
        p.transition(0, k, zm.head(nx), zm.segment(nx, nu), zm.tail(nw), fm);
        const ddp::VectorXd col = (fp - fm) / (2 * h);
        es = std::max(es, (col - ev.out.stm.col(a)).norm() / std::max(1.0, col.norm()));
        StageEval ep, em;
        p.transition_derivatives(0, k, zp.head(nx), zp.segment(nx, nu), zp.tail(nw), ep.out);
        p.transition_derivatives(0, k, zm.head(nx), zm.segment(nx, nu), zm.tail(nw), em.out);
        const ddp::MatrixXd dstm = (ep.out.stm - em.out.stm) / (2 * h);
        for (int i = 0; i < nx; ++i) {
          const ddp::VectorXd col2 = ev.out.stt.middleCols(i * nz, nz).col(a);
          et = std::max(et, (dstm.row(i).transpose() - col2).norm() / std::max(1.0, col2.norm()));
        }
      }
      std::printf("stage %d, %d step(s): STM rel err %.2e, STT rel err %.2e\n", k, steps, es, et);
      CHECK(es <= 1e-8);
      CHECK(et <= 1e-7);
      // STT symmetry.
      for (int i = 0; i < nx; ++i) {
        const ddp::MatrixXd b = ev.out.stt.middleCols(i * nz, nz);
        CHECK((b - b.transpose()).norm() <= 1e-12 * std::max(1.0, b.norm()));
      }
    }
  }
}

TEST_CASE("Variable-date rendezvous: chained stage STMs give dx_N/dw (eq. 3.48-3.49)", "[rendezvous_tv]") {
  const VariableTimeRendezvousProblem p(em_spec());
  const int N = p.spec().stages;
  const ddp::VectorXd w = nominal_w(p);
  for (bool constant : {false, true}) {
    ddp::MatrixXd u(nu, N);
    for (int k = 0; k < N; ++k) u.col(k) = constant ? control(3) : control(k);
    // Chain rule over the stages: G_{k+1} = Phi_x G_k + Phi_w, G_0 = Gamma_w.
    ddp::VectorExpansion g;
    p.initial_state(0, w, g, true);
    ddp::VectorXd x = g.value;
    ddp::MatrixXd G = g.jac;
    for (int k = 0; k < N; ++k) {
      StageEval ev;
      p.transition_derivatives(0, k, x, u.col(k), w, ev.out);
      G = ev.out.stm.leftCols(nx) * G + ev.out.stm.rightCols(nw);
      x = ev.xn;
    }
    // FD of whole forward simulations: dx_N/dw entries are O(10) (one year of
    // two-body divergence); h = 1e-4 TU gives truncation h^2/6 |x'''| ~ 1e-8 and
    // rounding 1e-16/h ~ 1e-12. The ephemeris' v, a consistency (~1e-7) enters
    // through Gamma_w. Hence 1e-6 relative.
    const double h = 1e-4;
    for (int j = 0; j < nw; ++j) {
      ddp::VectorXd wp = w, wm = w;
      wp[j] += h;
      wm[j] -= h;
      const ddp::VectorXd fd = (simulate(p, wp, u) - simulate(p, wm, u)) / (2 * h);
      const double err = (fd - G.col(j)).norm() / fd.norm();
      std::printf("%s controls: |dx_N/d%s| = %.3e, rel err vs FD = %.2e\n", constant ? "constant" : "varying",
                  j == 0 ? "t0" : "tf", fd.norm(), err);
      CHECK(err <= 1e-6);
    }
    if (constant) {
      // Eq. 3.49d with one control over the whole mesh and Gamma independent of tf:
      // dx_N/dtf = x'(t_N) N/N = f(x_N, u), the physical-time rhs at the arrival.
      problems::HeliocentricThrust m =
          problems::HeliocentricThrust::from_si(p.units(), p.spec().mu_sun_km3s2, p.spec().thrust_n, p.spec().isp_s);
      std::array<double, 7> xa{}, f{};
      std::array<double, 3> pa{};
      for (int i = 0; i < nx; ++i) xa[i] = x[i];
      for (int i = 0; i < nu; ++i) pa[i] = u(i, 0);
      m.rhs(xa, pa, 0.0, f);
      const Eigen::Map<const Eigen::Matrix<double, 7, 1>> fv(f.data());
      const double err = (G.col(1) - fv).norm() / fv.norm();
      std::printf("eq. 3.49d: |dx_N/dtf - f(x_N)| / |f| = %.2e\n", err);
      // Equal for the exact flow; the RK map differs by d/dtf of its global error
      // E ~ 1e-9 DU (verify: 0.12 km at one step per stage), ~8 E / T ~ 1e-9. Measured 9e-12.
      CHECK(err <= 1e-8);
    }
  }
}

TEST_CASE("Variable-date rendezvous: fixed_spec(w) is the same stage map", "[rendezvous_tv]") {
  const VariableTimeRendezvousProblem p(em_spec(2));
  ddp::VectorXd w = nominal_w(p);
  w[0] += 3.7 / 58.0;
  w[1] -= 11.2 / 58.0;
  const problems::RendezvousSpec fs = p.fixed_spec(w);
  CHECK(fs.stages == p.spec().stages);
  CHECK(fs.steps_per_stage == 2);
  CHECK(fs.departure_body == "emb");
  CHECK(fs.arrival_body == "mars");
  CHECK(p.units().days_nd(fs.tof_days) == Approx(w[1] - w[0]).epsilon(1e-14));
  CHECK(p.time_nd(fs.departure) == Approx(w[0]).margin(1e-13));
  const problems::RendezvousProblem q(fs);
  const int N = p.spec().stages;
  ddp::MatrixXd u(nu, N);
  for (int k = 0; k < N; ++k) u.col(k) = control(k);
  const ddp::VectorXd xa = simulate(p, w, u);
  const ddp::VectorXd xb = simulate(q, ddp::VectorXd::Zero(0), u);
  const double rel = (xa - xb).norm() / xa.norm();
  std::printf("fixed_spec: |x_N(tv) - x_N(fixed)| / |x_N| = %.2e\n", rel);
  CHECK(rel <= 1e-10);
  // The fixed problem's target is psi's target at tf.
  ddp::VectorExpansion c;
  ddp::VectorXd y(nx + nw);
  y << xa, w;
  p.phase_constraints(0, y, c, false);
  CHECK((c.value - (xa.head(6) - q.arrival_nd())).norm() <= 1e-14);

  ddp::VectorXd lo(nw), hi(nw);
  p.parameter_bounds(0, lo, hi);
  CHECK(hi[0] - lo[0] == Approx(p.units().days_nd(60.0)).epsilon(1e-12));
  CHECK(lo[1] == Approx(w[1] + 11.2 / 58.0 - p.units().days_nd(30.0)).epsilon(1e-12));
  CHECK(p.epoch_of(p.time_nd(fs.departure)).jd() == Approx(fs.departure.jd()).margin(1e-9));
}

TEST_CASE("Variable-date rendezvous rejects bad specs", "[rendezvous_tv]") {
  auto s = em_spec();
  CHECK_NOTHROW(VariableTimeRendezvousProblem(s));
  auto t = s;
  t.mass_kg = 0;
  CHECK_THROWS_AS(VariableTimeRendezvousProblem(t), std::invalid_argument);
  t = s;
  t.thrust_n = -1;
  CHECK_THROWS_AS(VariableTimeRendezvousProblem(t), std::invalid_argument);
  t = s;
  t.stages = 0;
  CHECK_THROWS_AS(VariableTimeRendezvousProblem(t), std::invalid_argument);
  t = s;
  t.steps_per_stage = 0;
  CHECK_THROWS_AS(VariableTimeRendezvousProblem(t), std::invalid_argument);
  t = s;
  t.arrival_body = "pluto";
  CHECK_THROWS_AS(VariableTimeRendezvousProblem(t), std::invalid_argument);
  t = s;
  t.t0_min = s.t0_max.plus_days(1.0);
  CHECK_THROWS_AS(VariableTimeRendezvousProblem(t), std::invalid_argument);
  t = s;
  t.tf_max = s.tf_min.plus_days(-1.0);
  CHECK_THROWS_AS(VariableTimeRendezvousProblem(t), std::invalid_argument);
  t = s;
  t.tof_min_days = 0.0;
  CHECK_THROWS_AS(VariableTimeRendezvousProblem(t), std::invalid_argument);
  t = s;
  t.t0_min = problems::Epoch{2415020.0, 0.0};  // 1900-01-01, before eraEpv00's range for the EMB
  CHECK_THROWS_AS(VariableTimeRendezvousProblem(t), std::invalid_argument);
  const VariableTimeRendezvousProblem p(s);
  ddp::VectorXd w(2);
  w << 1.0, 0.5;
  CHECK_THROWS_AS(p.fixed_spec(w), std::invalid_argument);
}

TEST_CASE("Variable-date rendezvous: DDP over the dates from the 2007 case", "[rendezvous_tv][slow]") {
  const VariableTimeRendezvousProblem p(em_spec(1));
  const ddp::VectorXd w0 = nominal_w(p);
  ddp::Options o;
  o.penalty = {10.0};
  o.trust_region_initial = 0.1;
  o.max_iterations = 1000;
  const auto report = [&](const char* what, const ddp::Summary& sum, const ddp::PhaseTrajectory& t) {
    const double mf = t.x(6, p.spec().stages) * p.spec().mass_kg;
    std::printf("%s: %s\n  m_f = %.4f kg, departure %s (%+.3f d), arrival %s, TOF %.3f d, ||psi|| = %.2e\n", what,
                sum.brief_report().c_str(), mf, problems::format_epoch_tdb(p.epoch_of(t.w[0])).c_str(),
                p.units().time_days(t.w[0] - w0[0]), problems::format_epoch_tdb(p.epoch_of(t.w[1])).c_str(),
                p.units().time_days(t.w[1] - t.w[0]), sum.constraint_norm);
    return mf;
  };

  // Cold start: coast guess at the reference dates. Reported, not required: the
  // outcome is sensitive to rounding-level changes (measured: converged to the
  // date bounds at 659.30 kg with one jerk stencil, hit the iteration limit with another).
  std::vector<ddp::VectorXd> u{ddp::VectorXd::Zero(nu)}, w{w0};
  {
    ddp::Trajectory t = ddp::make_trajectory(p, u, w);
    ddp::Solver s(p, o);
    const ddp::Summary sum = s.solve(t);
    report("variable dates, coast guess", sum, t[0]);
  }

  // The fixed-date ERFA problem at the reference dates (the 603.39 kg optimum).
  const problems::RendezvousProblem q0(p.fixed_spec(w0));
  std::vector<ddp::VectorXd> w_none{ddp::VectorXd::Zero(0)};
  ddp::Trajectory tq = ddp::make_trajectory(q0, u, w_none);
  ddp::Solver sq(q0, o);
  const ddp::Summary sumq = sq.solve(tq);
  const double mf_fixed = tq[0].x(6, q0.spec().stages) * q0.spec().mass_kg;
  std::printf("fixed dates (ERFA), coast guess: %s\n  m_f = %.4f kg\n", sumq.brief_report().c_str(), mf_fixed);
  REQUIRE(sumq.converged());
  CHECK(mf_fixed == Approx(603.39).margin(0.05));

  // Warm start of the variable-date problem from that solution: its controls and
  // multipliers with w at the fixed dates. Varying the dates can only help.
  ddp::Trajectory t = ddp::make_trajectory(p, u, w);
  t[0].u = tq[0].u;
  t[0].lambda = tq[0].lambda;
  ddp::forward_simulate(p, t);
  ddp::Solver s(p, o);
  const ddp::Summary sum = s.solve(t);
  const double mf = report("variable dates, warm start", sum, t[0]);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  CHECK(sum.constraint_norm <= 1e-8);
  CHECK(mf >= 603.39 - 0.05);
  CHECK(mf >= mf_fixed - 0.05);
  ddp::VectorXd lo(nw), hi(nw);
  p.parameter_bounds(0, lo, hi);
  CHECK((t[0].w.array() >= lo.array() - 1e-12).all());
  CHECK((t[0].w.array() <= hi.array() + 1e-12).all());
  // The equivalent fixed-date problem, with the solution's controls, arrives with the same mass.
  const problems::RendezvousProblem q(p.fixed_spec(t[0].w));
  const ddp::VectorXd xq = simulate(q, ddp::VectorXd::Zero(0), t[0].u);
  std::printf("  fixed_spec re-simulation: m_f = %.6f kg, |x_N - x_T| = %.3e\n", xq[6] * p.spec().mass_kg,
              (xq.head(6) - q.arrival_nd()).norm());
  CHECK(xq[6] * p.spec().mass_kg == Approx(mf).margin(1e-8));
  CHECK((xq.head(6) - q.arrival_nd()).norm() <= 1e-8);
}

TEST_CASE("Minimum-time rendezvous: phi = (tf - t0) / 2 pi and its derivatives match finite differences",
          "[rendezvous_tv]") {
  VariableTimeSpec s = em_spec();
  s.objective = problems::VariableTimeObjective::time_of_flight;
  const VariableTimeRendezvousProblem p(s);
  const VariableTimeRendezvousProblem pm(em_spec());  // mass objective, same dynamics and psi
  ddp::VectorXd y(nx + nw);
  y << 1.1, -0.3, 0.02, 0.2, 0.9, -0.01, 0.7, nominal_w(p);
  y[nx] += 0.123;
  y[nx + 1] -= 0.071;
  ddp::ScalarExpansion phi, pp, pmi;
  p.phase_objective(0, y, phi, true);
  CHECK(phi.value == Approx(p.units().time_days(y[nx + 1] - y[nx]) / 365.25).epsilon(1e-4));  // years
  // phi is linear: central differences are exact up to rounding (1e-16 / h).
  const double h = 1e-4;
  for (int a = 0; a < nx + nw; ++a) {
    ddp::VectorXd yp = y, ym = y;
    yp[a] += h;
    ym[a] -= h;
    p.phase_objective(0, yp, pp, true);
    p.phase_objective(0, ym, pmi, true);
    CHECK(std::abs((pp.value - pmi.value) / (2 * h) - phi.grad[a]) <= 1e-10);
    CHECK(((pp.grad - pmi.grad) / (2 * h) - phi.hess.col(a)).cwiseAbs().maxCoeff() <= 1e-10);
  }
  CHECK(phi.grad[6] == 0.0);  // the final mass does not enter
  CHECK(phi.hess.isZero(0.0));
  // Constraints, first state and stages are those of the mass problem (checked above).
  ddp::VectorExpansion c, cm;
  p.phase_constraints(0, y, c, true);
  pm.phase_constraints(0, y, cm, true);
  CHECK(c.value == cm.value);
  CHECK(c.jac == cm.jac);
  StageEval a, b;
  const ddp::VectorXd w = y.tail(nw);
  ddp::VectorExpansion g;
  p.initial_state(0, w, g, false);
  p.transition_derivatives(0, 3, g.value, control(3), w, a.out);
  pm.transition_derivatives(0, 3, g.value, control(3), w, b.out);
  CHECK(a.stm == b.stm);
  CHECK(a.stt == b.stt);
}

TEST_CASE("Minimum-time rendezvous: the 2007 Earth-Mars case arrives well before 348.79 days", "[rendezvous_tv][slow]") {
  // t0 fixed by equal bounds, tf in [t0 + 1 d, t0 + 700 d], from full throttle at the
  // case's dates. Measured: converged to 288.13 days with penalty 10, radius 0.1
  // (other settings find local minima at 293-336 days; all are below 348.79).
  VariableTimeSpec s;
  s.stages = 40;
  s.steps_per_stage = 1;
  s.reference = problems::parse_epoch("2007-04-10T12:00:00", "TDB");
  s.t0_min = s.t0_max = s.reference;
  s.tof_min_days = 1.0;
  s.tof_max_days = 700.0;
  s.tf_min = s.reference.plus_days(1.0);
  s.tf_max = s.reference.plus_days(700.0);
  s.objective = problems::VariableTimeObjective::time_of_flight;
  const VariableTimeRendezvousProblem p(s);
  ddp::VectorXd lo(nw), hi(nw);
  p.parameter_bounds(0, lo, hi);
  CHECK(lo[0] == hi[0]);
  ddp::VectorXd u0(nu);
  u0 << 1.0, 0.0, 0.0;
  std::vector<ddp::VectorXd> u{u0}, w{nominal_w(p)};
  ddp::Trajectory t = ddp::make_trajectory(p, u, w);
  ddp::Options o;
  o.penalty = {10.0};
  o.trust_region_initial = 0.1;
  o.max_iterations = 1000;
  ddp::Solver solver(p, o);
  const ddp::Summary sum = solver.solve(t);
  const double tof = p.units().time_days(t[0].w[1] - t[0].w[0]);
  std::printf("minimum time, 2007 Earth-Mars: %s\n  TOF %.4f d, m_f %.4f kg, ||psi|| %.2e\n",
              sum.brief_report().c_str(), tof, t[0].x(6, s.stages) * s.mass_kg, sum.constraint_norm);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  CHECK(sum.constraint_norm <= 1e-8);
  CHECK(t[0].w[0] == lo[0]);  // t0 stays fixed
  CHECK(tof < 340.0);
  CHECK(tof == Approx(288.13).margin(1.0));
  // The same controls on the fixed-date problem at the solution's dates reach Mars.
  const problems::RendezvousProblem q(p.fixed_spec(t[0].w));
  const ddp::VectorXd xq = simulate(q, ddp::VectorXd::Zero(0), t[0].u);
  CHECK((xq.head(6) - q.arrival_nd()).norm() <= 1e-7);
}
