// Earth-Mars rendezvous of thesis sec. 3.9 (Table 3.1, 3.2): the regression
// that ties the solver, the dynamics and the integrators together, plus a
// finite-difference check of the problem's transition derivatives through the
// ddp::Problem interface (what the solver actually consumes).
#include <catch2/catch.hpp>

#include <spiral/ddp/solver.hpp>
#include <spiral/problems/config.hpp>
#include <spiral/problems/rendezvous.hpp>
#include <spiral/problems/solution_io.hpp>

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

TEST_CASE("Earth-Mars with 400 stages converges from a coast guess and keeps more mass than 40",
          "[earth_mars][regression]") {
  // Issue 2, item 2. The finer control mesh can only do better than 40
  // piecewise-constant controls on the same dynamics (40-stage optimum:
  // 603.334 kg); both the shipped solver settings and the coast guess are used.
  auto cfg = em_config();
  auto spec = problems::make_rendezvous_spec(cfg);
  spec.stages = 400;
  const problems::RendezvousProblem p(spec);
  std::vector<ddp::VectorXd> u{ddp::VectorXd::Zero(3)}, w{ddp::VectorXd::Zero(0)};
  ddp::Trajectory t = ddp::make_trajectory(p, u, w);
  ddp::Solver s(p, cfg.solver);
  const ddp::Summary sum = s.solve(t);
  INFO(sum.brief_report());
  REQUIRE(sum.converged());
  CHECK(sum.constraint_norm <= 1e-8);
  const double mf = t[0].x(6, spec.stages) * spec.mass_kg;
  CHECK(mf > 603.3339);
  const auto r = problems::verify_solution(problems::solution_to_json(p, t[0], sum, cfg.text), "in-memory");
  CHECK(r.position_miss_km < 10.0);
  CHECK(r.velocity_miss_kms < 1e-6);
}

TEST_CASE("Earth-Mars problem derivatives match finite differences through ddp::Problem", "[earth_mars][derivatives]") {
  const auto cfg = em_config();
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  constexpr int nx = 7, nu = 3, nz = 10;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  ddp::VectorXd x(nx), u(nu), w(0);
  x.head(6) = p.departure_nd();
  x[6] = 0.8;
  ddp::VectorXd xn(nx), stm_store(nx * nz), stt_store(nz * nx * nz);
  for (int trial = 0; trial < 4; ++trial) {
    u << uni(rng), 6.28 * uni(rng), 1.0 * (uni(rng) - 0.5);
    const int k = trial * 9;
    ddp::TransitionOut out{Eigen::Map<ddp::VectorXd>(xn.data(), nx), Eigen::Map<ddp::MatrixXd>(stm_store.data(), nx, nz),
                           Eigen::Map<ddp::MatrixXd>(stt_store.data(), nz, nx * nz)};
    p.transition_derivatives(0, k, x, u, w, out);
    ddp::VectorXd f0(nx);
    p.transition(0, k, x, u, w, f0);
    CHECK((f0 - xn).norm() <= 1e-14 * f0.norm());  // same discrete map as the forward pass
    // Central differences of the STM columns give the STT; of the transition, the STM.
    const double h = 1e-6;
    for (int a = 0; a < nz; ++a) {
      ddp::VectorXd xp = x, xm = x, up = u, um = u;
      if (a < nx) { xp[a] += h; xm[a] -= h; } else { up[a - nx] += h; um[a - nx] -= h; }
      ddp::VectorXd fp(nx), fm(nx);
      p.transition(0, k, xp, up, w, fp);
      p.transition(0, k, xm, um, w, fm);
      const ddp::VectorXd col = (fp - fm) / (2 * h);
      // Truncation O(h^2 f''') ~ 1e-12 and rounding ~1e-16/h ~ 1e-10 in units of O(1) states.
      CHECK((col - out.stm.col(a)).norm() <= 1e-8 * std::max(1.0, col.norm()));
      ddp::VectorXd sp(nx * nz), sm(nx * nz), ns(nz * nx * nz);
      ddp::VectorXd xnp(nx), xnm(nx);
      ddp::TransitionOut op{Eigen::Map<ddp::VectorXd>(xnp.data(), nx), Eigen::Map<ddp::MatrixXd>(sp.data(), nx, nz),
                            Eigen::Map<ddp::MatrixXd>(ns.data(), nz, nx * nz)};
      p.transition_derivatives(0, k, xp, up, w, op);
      ddp::VectorXd ns2(nz * nx * nz);
      ddp::TransitionOut om{Eigen::Map<ddp::VectorXd>(xnm.data(), nx), Eigen::Map<ddp::MatrixXd>(sm.data(), nx, nz),
                            Eigen::Map<ddp::MatrixXd>(ns2.data(), nz, nx * nz)};
      p.transition_derivatives(0, k, xm, um, w, om);
      const ddp::MatrixXd dstm = (op.stm - om.stm) / (2 * h);
      for (int i = 0; i < nx; ++i) {
        const ddp::VectorXd col2 = out.stt.middleCols(i * nz, nz).col(a);
        CHECK((dstm.row(i).transpose() - col2).norm() <= 1e-7 * std::max(1.0, col2.norm()));
      }
    }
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
