// Earth-Mars rendezvous of thesis sec. 3.9 (Table 3.1, 3.2): the regression
// that ties the solver, the dynamics and the integrators together, plus a
// finite-difference check of the problem's transition derivatives through the
// ddp::Problem interface (what the solver actually consumes).
#include <catch2/catch.hpp>

#include "problem_fd.hpp"

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/rendezvous/config.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>

#include <random>

using namespace spiral;

namespace {
problems::RendezvousConfig em_config() {
  return problems::load_rendezvous_config(std::string(SPIRAL_SOURCE_DIR) + "/configs/earth_mars_2007.toml");
}
}  // namespace

TEST_CASE("Earth-Mars 2007 rendezvous reproduces Table 3.1 from a coast guess", "[earth_mars][regression]") {
  const auto cfg = em_config();
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  std::vector<ddp::VectorXd> u{ddp::VectorXd::Zero(3)}, w{ddp::VectorXd::Zero(0)};
  ddp::Trajectory t = ddp::make_trajectory(p, u, w);
  ddp::Options o = cfg.solver;
  ddp::Solver s(p, o);
  const ddp::Summary sum = s.solve(t);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  CHECK(sum.constraint_norm <= 1e-8);
  const double mf = t[0].x(6, p.spec().stages) * p.spec().mass_kg;
  // Thesis DDP-FBLT 603.29 kg (EMTG 603.45 kg); the tolerance is 0.3 kg.
  CHECK(mf == Approx(603.29).margin(0.3));
  // Table 3.2 multipliers (DDP-FBLT, nondimensional), to the 4 digits printed:
  // a different local optimum would not match them.
  const double lam[6] = {0.4326, -1.0663, -0.2380, 0.0727, 1.7121, 0.1064};
  for (int i = 0; i < 6; ++i) CHECK(t[0].lambda[i] == Approx(lam[i]).margin(6e-4));
  // Independent re-propagation with the adaptive RK8(7) at rtol 1e-12.
  const auto j = problems::solution_to_json(p, t[0], sum, cfg.text);
  const auto r = problems::verify_solution(j, "in-memory");
  CHECK(r.position_miss_km < 10.0);
  CHECK(r.velocity_miss_kms < 1e-6);
  CHECK(r.final_mass_kg == Approx(mf).margin(1e-6));
}

TEST_CASE("Earth-Mars converges to the same optimum with an anisotropic control trust region",
          "[earth_mars][regression]") {
  // D = diag(1, 0.9, 1.1) in eq. 3.38 changes every step and feedback gain
  // (gains are formed in D-scaled coordinates and mapped back); a mistake in
  // that mapping shows as a stall or a different point. D shapes the path, so
  // far from I it may end in another local optimum of this problem (measured:
  // D = 2 I reaches 583.46 kg, D = I / 2 580.84 kg); this D stays on the
  // path to Table 3.1's.
  const auto cfg = em_config();
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  std::vector<ddp::VectorXd> u{ddp::VectorXd::Zero(3)}, w{ddp::VectorXd::Zero(0)};
  ddp::Trajectory t = ddp::make_trajectory(p, u, w);
  ddp::Options o = cfg.solver;
  o.control_scaling = {1.0, 0.9, 1.1};
  ddp::Solver s(p, o);
  const ddp::Summary sum = s.solve(t);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  const double mf = t[0].x(6, p.spec().stages) * p.spec().mass_kg;
  CHECK(mf == Approx(603.29).margin(0.3));
  // With the primer orientation of coasting stages the path ends 1.2 g from
  // Table 3.1's point (603.3327 kg, multipliers within 1.3e-3 of Table 3.2,
  // measured); a broken gain mapping would end kilograms away or stall.
  const double lam[6] = {0.4326, -1.0663, -0.2380, 0.0727, 1.7121, 0.1064};
  for (int i = 0; i < 6; ++i) CHECK(t[0].lambda[i] == Approx(lam[i]).margin(2e-3));
}

TEST_CASE("Earth-Mars with 400 stages converges from a coast guess and keeps more mass than 40",
          "[earth_mars][regression]") {
  // The finer control mesh can only do better than 40 piecewise-constant
  // controls on the same dynamics (40-stage optimum: 603.334 kg). The coast
  // guess and the library's default options (no [solver] section), as a user
  // would start; measured 603.912 kg in 634 iterations. (With the config's
  // constant-start Sigma = 10 and 1000 iterations, ||psi|| cycles near 6e-8 at
  // the end: 603.9136 kg, not converged.)
  auto cfg = em_config();
  auto spec = problems::make_rendezvous_spec(cfg);
  spec.stages = 400;
  const problems::RendezvousProblem p(spec);
  std::vector<ddp::VectorXd> u{ddp::VectorXd::Zero(3)}, w{ddp::VectorXd::Zero(0)};
  ddp::Trajectory t = ddp::make_trajectory(p, u, w);
  ddp::Solver s(p, ddp::Options{});
  const ddp::Summary sum = s.solve(t);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  CHECK(sum.constraint_norm <= 1e-8);
  const double mf = t[0].x(6, spec.stages) * spec.mass_kg;
  CHECK(mf > 603.3339);
  CHECK(mf >= 603.85);  // the target for 400 stages from a coast
  const auto r = problems::verify_solution(problems::solution_to_json(p, t[0], sum, cfg.text), "in-memory");
  CHECK(r.position_miss_km < 10.0);
  CHECK(r.velocity_miss_kms < 1e-6);
}

TEST_CASE("Earth-Mars problem derivatives match finite differences through ddp::Problem", "[earth_mars][derivatives]") {
  const auto cfg = em_config();
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  constexpr int nx = 7, nu = 3;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  ddp::VectorXd x(nx), u(nu), w(0);
  x.head(6) = p.departure_nd();
  x[6] = 0.8;
  // Steps of 1e-6 on O(1) nondimensional variables: truncation O(h^2 f''') ~
  // 1e-12 and rounding ~1e-16/h ~ 1e-10, hence 1e-8 on STM columns and 1e-7 on
  // the STT's (a difference of differences).
  spiral_test::TransitionFdTolerances tol;
  tol.value = 1e-14;
  tol.stm = 1e-8;
  tol.stt = 1e-7;
  for (int trial = 0; trial < 4; ++trial) {
    u << uni(rng), 6.28 * uni(rng), 1.0 * (uni(rng) - 0.5);
    spiral_test::check_transition_fd(p, 0, trial * 9, x, u, w, tol);
  }
  // Terminal functions: phi = -m_f and psi = [r - r_M, v - v_M] (eq. 3.47).
  ddp::ScalarExpansion phi;
  ddp::VectorExpansion psi;
  ddp::VectorXd y = x;
  p.phase_objective(0, y, phi, true);
  p.phase_constraints(0, y, psi, true);
  CHECK(phi.value == -x[6]);
  CHECK(phi.grad[6] == -1.0);
  for (int a = 0; a < nx; ++a) {
    ddp::VectorXd yp = y;
    yp[a] += 1e-3;
    ddp::VectorExpansion q;
    p.phase_constraints(0, yp, q, false);
    CHECK(((q.value - psi.value) / 1e-3 - psi.jac.col(a)).norm() < 1e-12);  // psi is linear
  }
}
