// Every stage map the problem kinds build (phase/integrated_phase.hpp), whatever its
// model, through the one interface the solver sees: the STM against central
// differences of the discrete transition (propagate), the STT against central
// differences of the STM, and x_next of derivatives() against propagate(). One list,
// every_stage_map(), holds every model as a kind instantiates it from a shipped config:
// a new model or representation is one more entry.
#include <catch2/catch.hpp>

#include "test_files.hpp"

#include <Eigen/Core>

#include <functional>
#include <random>
#include <string>
#include <vector>

#include "spiral/kinds/crtbp/crtbp.hpp"
#include "spiral/kinds/manyrev/manyrev.hpp"
#include "spiral/kinds/rendezvous/config.hpp"
#include "spiral/kinds/rendezvous/rendezvous.hpp"
#include "spiral/kinds/rendezvous/rendezvous_tv.hpp"
#include "spiral/kinds/rendezvous/search_config.hpp"

using namespace spiral::problems;
using spiral::ddp::MatrixXd;
using spiral::ddp::VectorXd;

namespace {

using spiral_test::config_path;

// A problem holding its stage map, a point z = [x, u, w] of a stage and the stage.
struct Case {
  std::string name;
  std::shared_ptr<const IntegratedPhase> problem;
  VectorXd x, u, w;
  int stage = 0;
  bool cartesian = false;  // the Cartesian control set (phase/cartesian_controls.hpp), else RSW
};

Case manyrev_case(const std::string& name, const std::string& config, StateRep rep, geo::Anomaly anomaly) {
  ManyRevSpec spec = load_manyrev_config(config_path(config)).spec;
  spec.state = rep;
  spec.anomaly = anomaly;
  auto p = std::make_shared<const ManyRevProblem>(spec);
  Case c{name, p, p->initial(), VectorXd(3), VectorXd(0), 0};
  c.u << 0.8, 0.3, -0.2;
  return c;
}

std::vector<Case> every_stage_map() {
  std::vector<Case> cases;
  {
    const auto cfg = load_rendezvous_config(config_path("earth_mars_2007.toml"));
    auto p = std::make_shared<const RendezvousProblem>(make_rendezvous_spec(cfg));
    Case c{"rendezvous: HeliocentricThrust", p, VectorXd(7), VectorXd(3), VectorXd(0), 7};
    c.x << p->departure_nd(), 1.0;
    c.u << 0.9, 0.4, 0.1;
    cases.push_back(c);
  }
  {
    const auto cfg = load_search_config(config_path("earth_mars_search.toml"));
    auto p = std::make_shared<const VariableTimeRendezvousProblem>(make_variable_time_spec(cfg));
    const double t0 = p->time_nd(p->spec().t0_min);
    Case c{"search: TimeScaledStage<HeliocentricThrust>", p, VectorXd(7), VectorXd(3), VectorXd(2), 11};
    c.x << 0.99, 0.05, 0.0, -0.05, 1.0, 0.01, 0.97;
    c.u << 0.7, -0.3, 0.2;
    c.w << t0, t0 + 3.5;
    cases.push_back(c);
  }
  {
    // The same transfer with the angles in the synodic frame (CrtbpSynodicThrust).
    auto cfg = parse_crtbp_config(load_config_document(config_path("crtbp_halo_l2_l1.toml")));
    REQUIRE(cfg.spec.set_control("synodic"));
    auto p = std::make_shared<const CrtbpTransferProblem>(cfg.spec);
    Case c{"crtbp: CrtbpSynodicThrust (angles in the synodic frame)", p, VectorXd(7), VectorXd(3), VectorXd(0), 3};
    c.x << p->departure_nd(), 0.97;
    c.u << 0.6, 0.4, -0.3;
    cases.push_back(c);
  }
  {
    // The Earth-Moon CRTBP with RSW thrust about the Moon (thesis ch. 7), at the halo
    // transfer's departure with a thrusting control.
    const auto cfg = parse_crtbp_config(load_config_document(config_path("crtbp_halo_l2_l1.toml")));
    auto p = std::make_shared<const CrtbpTransferProblem>(cfg.spec);
    Case c{"crtbp: CrtbpThrust (RSW about the Moon)", p, VectorXd(7), VectorXd(3), VectorXd(0), 3};
    c.x << p->departure_nd(), 0.97;
    c.u << 0.6, 0.4, -0.3;
    cases.push_back(c);
  }
  {
    // Cartesian thrust (eq. 2.4) with the mass-leak norm (eq. 2.9), at a small thrust
    // where the leak's curvature matters.
    auto cfg = parse_crtbp_config(load_config_document(config_path("crtbp_lyapunov_l1_l2.toml")));
    cfg.spec.phases.clear();
    cfg.spec.tof_days = 18.8;
    cfg.spec.stages = 80;
    auto p = std::make_shared<const CrtbpTransferProblem>(cfg.spec);
    Case c{"crtbp: CrtbpCartesianThrust (eps_T 1e-8)", p, VectorXd(7), VectorXd(3), VectorXd(0), 2};
    c.x << p->departure_nd(), 0.99;
    c.u << 0.02, -0.01, 0.005;
    c.cartesian = true;
    cases.push_back(c);
  }
  {
    // The same with the time variables of sec. 7.2, w = [t_f, tau]: the stages scaled
    // by t_f / N (tau does not enter them).
    auto cfg = parse_crtbp_config(load_config_document(config_path("crtbp_dro_dro_free_time.toml")));
    auto p = std::make_shared<const CrtbpTransferProblem>(cfg.spec);
    Case c{"crtbp: CrtbpTimeVariables<CrtbpThrust, t_f, tau>", p, VectorXd(7), VectorXd(3), p->initial_parameters(), 5};
    c.x << p->departure_nd(), 0.98;
    c.u << 0.8, -0.5, 0.2;
    cases.push_back(c);
  }
  for (const auto& [an, a] : {std::pair{"true", geo::Anomaly::true_anomaly}, std::pair{"eccentric", geo::Anomaly::eccentric},
                              std::pair{"mean", geo::Anomaly::mean}}) {
    cases.push_back(manyrev_case(std::string("manyrev: MeeSundman, J2 + Moon, ") + an + " anomaly",
                                 "gto_geo_mee24_j2_moon.toml", StateRep::mee, a));
    cases.push_back(manyrev_case(std::string("manyrev: CartesianSundman, J2 + Moon, ") + an + " anomaly",
                                 "gto_geo_mee24_j2_moon.toml", StateRep::cartesian, a));
  }
  cases.push_back(manyrev_case("manyrev: CartesianSundman, two-body (Case B's config)", "case_b_500_true_ijk100.toml",
                               StateRep::cartesian, geo::Anomaly::true_anomaly));
  // The smoothed eclipse model with the Sun, the Moon and J2-J4 (LEO-GEO, sec. 5.3): the
  // stage starts on the LEO at the longitude where gamma_L crosses 0.5, so that the
  // transition (eq. 5.12) lies inside the stage.
  for (const auto rep : {StateRep::mee, StateRep::cartesian}) {
    Case c = manyrev_case(std::string("manyrev: ") + (rep == StateRep::mee ? "MeeSundman" : "CartesianSundman") +
                              ", J2-J4 + Moon + Sun + smoothed eclipses, true anomaly",
                          "leo_geo_mee60_248_eclipse.toml", rep, geo::Anomaly::true_anomaly);
    const auto& mp = dynamic_cast<const ManyRevProblem&>(*c.problem);
    const auto& shadow = mp.cartesian_model().shadow;
    // The initial orbit's MEE (nondimensional), its longitude scanned.
    const auto& m0 = mp.spec().initial_mee;
    geo::Mee e;
    e << mp.units().length_nd(m0[0]), m0[1], m0[2], m0[3], m0[4], m0[5];
    Eigen::Vector3d r, v;
    double L = 0.0, last = 1.0;
    for (double l = 0.0; l < 2 * M_PI; l += 1e-3) {
      e[5] = l;
      geo::mee_to_cartesian(e, mp.mu(), r, v);
      const double g = shadow.sunlight_at(0.0, r);
      if (last >= 0.5 && g < 0.5) {
        L = l - 0.02;  // 1.1 deg before the crossing: the stage (6 deg) spans it
        break;
      }
      last = g;
    }
    e[5] = L;
    geo::mee_to_cartesian(e, mp.mu(), r, v);
    c.x = mp.from_cartesian(0.0, r, v, mp.initial()[7]);
    cases.push_back(c);
  }
  return cases;
}

// Scaled error: max |a - b| / max(1, max |b|).
double scaled(const MatrixXd& a, const MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

}  // namespace

TEST_CASE("every stage map: STM and STT are the derivatives of the discrete transition", "[phase][stm]") {
  const auto cases = every_stage_map();
  REQUIRE(cases.size() == 15);
  std::mt19937 rng(20181);
  std::uniform_real_distribution<double> U(-1.0, 1.0);
  for (const Case& c : cases) {
    const StageMap& map = c.problem->stage_map();
    const int nx = map.nx(), nu = map.nu(), nw = map.nw(), nz = nx + nu + nw;
    REQUIRE(c.x.size() == nx);
    REQUIRE(c.u.size() == nu);
    REQUIRE(c.w.size() == nw);
    const double t0 = c.problem->stage_start(c.stage), t1 = c.problem->stage_start(c.stage + 1);
    for (int trial = 0; trial < 2; ++trial) {
      VectorXd z(nz);
      z << c.x, c.u, c.w;
      // A nearby point: relative 1e-3 on the state, 0.1 on the angles.
      for (int i = 0; i < nx; ++i) z[i] *= 1.0 + 1e-3 * U(rng);
      z[nx + 1] += 0.1 * U(rng);
      z[nx + 2] += 0.1 * U(rng);
      const auto split = [&](const VectorXd& q, VectorXd& x, VectorXd& u, VectorXd& w) {
        x = q.head(nx);
        u = q.segment(nx, nu);
        w = q.tail(nw);
      };
      const auto flow = [&](const VectorXd& q) {
        VectorXd x, u, w, out(nx);
        split(q, x, u, w);
        map.propagate(x, u, w, t0, t1, out);
        return out;
      };
      VectorXd xn(nx);
      MatrixXd stm(nx, nz), stt(nz, nx * nz);
      const auto derivs = [&](const VectorXd& q) {
        VectorXd x, u, w;
        split(q, x, u, w);
        spiral::ddp::TransitionOut out{Eigen::Map<VectorXd>(xn.data(), nx), Eigen::Map<MatrixXd>(stm.data(), nx, nz),
                                       Eigen::Map<MatrixXd>(stt.data(), nz, nx * nz)};
        map.derivatives(x, u, w, t0, t1, out);
      };
      derivs(z);
      const VectorXd x1 = xn;
      const MatrixXd P = stm, T = stt;
      INFO(c.name << ", trial " << trial);
      // The forward pass' value: the same arithmetic up to contractions. GCC contracts
      // a*b + c into FMAs across statements after inlining (its default
      // -ffp-contract=fast), differently in the double and the jet instantiations:
      // at most 4 ulp.
      INFO("value differences / ulp: " << ((x1 - flow(z)).array().abs() / (2.2e-16 * x1.array().abs().max(1.0))).transpose());
      CHECK(((x1 - flow(z)).array().abs() <= 4.0 * 2.2e-16 * x1.array().abs().max(1.0)).all());
      // STM against central differences of propagate and STT against central
      // differences of the STM, each Richardson-extrapolated from steps h and h/2
      // (truncation O(h^4)), h_j = 1e-6 max(1, |z_j|). The mean-anomaly stage from the
      // GTO's perigee sweeps most of the orbit in one RK8 step: there |STM| ~ 2e3 and the
      // plain central difference's error is 1e-2 at h = 1e-6, falling as h^2 (measured),
      // so the map is smooth but its third derivatives are ~1e10. Rounding: 1e-16 x
      // |F| / h ~ 1e-9 for the STM, 1e-16 x |STM| / h ~ 2e-7 for the STT, both well
      // below the budgets relative to the derivatives' scale.
      MatrixXd Pfd(nx, nz), Tfd(nz, nx * nz);
      const auto central = [&](int j, double h, MatrixXd& dP, VectorXd& dx) {
        VectorXd zp = z, zm = z;
        zp[j] += h;
        zm[j] -= h;
        dx = (flow(zp) - flow(zm)) / (2.0 * h);
        derivs(zp);
        const MatrixXd Pp = stm;
        derivs(zm);
        dP = (Pp - stm) / (2.0 * h);
      };
      for (int j = 0; j < nz; ++j) {
        const double h = 1e-6 * std::max(1.0, std::abs(z[j]));
        MatrixXd dP1, dP2;
        VectorXd dx1, dx2;
        central(j, h, dP1, dx1);
        central(j, 0.5 * h, dP2, dx2);
        Pfd.col(j) = (4.0 * dx2 - dx1) / 3.0;
        const MatrixXd dP = (4.0 * dP2 - dP1) / 3.0;
        for (int i = 0; i < nx; ++i) Tfd.block(0, i * nz + j, nz, 1) = dP.row(i).transpose();
      }
      CHECK(scaled(P, Pfd) < 1e-7);
      CHECK(scaled(T, Tfd) < 1e-6);
    }
  }
}

TEST_CASE("every stage map: bounds and coast steering of its control set", "[phase]") {
  for (const Case& c : every_stage_map()) {
    INFO(c.name);
    VectorXd lo(3), hi(3);
    c.problem->control_bounds(0, c.stage, lo, hi);
    if (c.cartesian) {
      // Each component in [-1, 1]; a coast needs no steering (the vector has its direction).
      CHECK((lo.array() == -1.0).all());
      CHECK((hi.array() == 1.0).all());
      VectorXd u = VectorXd::Zero(3);
      CHECK_FALSE(c.problem->orient_idle_controls(0, c.stage, c.x, c.w, VectorXd::Ones(7), u));
      continue;
    }
    CHECK(lo[0] == 0.0);
    CHECK(hi[0] == 1.0);
    CHECK(std::isinf(lo[1]));
    CHECK(std::isinf(hi[2]));
    // A coasting stage with a cost-to-go gradient along +v (mass last, no mass cost):
    // the angles turn to the best direction; a thrusting stage is left alone.
    const int nx = c.problem->stage_map().nx();
    VectorXd vx = VectorXd::Zero(nx);
    vx[nx == 7 ? 3 : 1] = 1.0;
    VectorXd u = c.u;
    u[0] = 0.0;
    const VectorXd before = u;
    const bool changed = c.problem->orient_idle_controls(0, c.stage, c.x, c.w, vx, u);
    CHECK(changed == (u != before));
    CHECK(u[0] == 0.0);
    VectorXd thrusting = c.u;
    CHECK_FALSE(c.problem->orient_idle_controls(0, c.stage, c.x, c.w, vx, thrusting));
    CHECK(thrusting == c.u);
  }
}
