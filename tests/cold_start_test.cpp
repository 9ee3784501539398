// Cold starts: the mechanisms that let a rendezvous converge from a coast with
// the library's defaults (issue: solves that converge on cases nobody tuned).
//   - coasting stages steer along the primer vector (dynamics/steering.hpp,
//     ddp::Problem::orient_idle_controls);
//   - the penalty grows when ||psi|| stalls (Options::penalty_growth);
//   - a case that cannot be met ends as locally infeasible, quickly.
// Each is tested by switching it off and seeing the case fail.
#include <catch2/catch.hpp>

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/rendezvous/config.hpp>
#include <spiral/dynamics/heliocentric.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/dynamics/rk8.hpp>
#include <spiral/dynamics/steering.hpp>

#include <cmath>
#include <numbers>

using namespace spiral;

namespace {

problems::RendezvousConfig em_config() {
  return problems::load_rendezvous_config(std::string(SPIRAL_SOURCE_DIR) + "/configs/earth_mars_2007.toml");
}

// The wrapped problem with orient_idle_controls left at the default (no change).
class WithoutOrientation final : public ddp::Problem {
 public:
  explicit WithoutOrientation(const ddp::Problem& p) : p_(p) {}
  int num_phases() const override { return p_.num_phases(); }
  ddp::PhaseDims dims(int i) const override { return p_.dims(i); }
  void initial_state(int i, const ddp::VectorXd& w, ddp::VectorExpansion& out, bool d) const override {
    p_.initial_state(i, w, out, d);
  }
  void transition(int i, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w,
                  Eigen::Ref<ddp::VectorXd> xn) const override {
    p_.transition(i, k, x, u, w, xn);
  }
  void transition_derivatives(int i, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w,
                              ddp::TransitionOut& out) const override {
    p_.transition_derivatives(i, k, x, u, w, out);
  }
  void phase_objective(int i, const ddp::VectorXd& y, ddp::ScalarExpansion& out, bool d) const override {
    p_.phase_objective(i, y, out, d);
  }
  void phase_constraints(int i, const ddp::VectorXd& y, ddp::VectorExpansion& out, bool d) const override {
    p_.phase_constraints(i, y, out, d);
  }
  void control_bounds(int i, int k, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const override {
    p_.control_bounds(i, k, lo, hi);
  }

 private:
  const ddp::Problem& p_;
};

ddp::Trajectory coast(const ddp::Problem& p, double yaw_rad) {
  ddp::VectorXd u0(3);
  u0 << 0.0, yaw_rad, 0.0;
  std::vector<ddp::VectorXd> u{u0}, w{ddp::VectorXd::Zero(0)};
  return ddp::make_trajectory(p, u, w);
}

}  // namespace

TEST_CASE("coasting steering points along -B^T V_x and leaves the transition unchanged", "[cold_start][steering]") {
  problems::HeliocentricThrust m;
  m.mu = 1.0;
  m.thrust = 0.05;
  m.exhaust_velocity = 2.0;
  // Circular orbit in the ecliptic: R = +x, S = +y, W = +z.
  const std::array<double, 7> x = {1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0};
  const double h = 0.05;
  struct Case {
    ddp::VectorXd vx;
    double dr, ds, dw;  // expected direction in RSW
  };
  ddp::VectorXd a = ddp::VectorXd::Zero(7), b = ddp::VectorXd::Zero(7), c = ddp::VectorXd::Zero(7);
  a[4] = 1.0;            // the cost grows with along-track velocity: thrust along -S
  b[0] = 1.0;            // ... with the x position (R): thrust along -R
  c[5] = -2.0;           // ... falls with +z velocity (W): thrust along +W
  for (const Case& cs : {Case{a, 0, -1, 0}, Case{b, -1, 0, 0}, Case{c, 0, 0, 1}}) {
    std::array<double, 3> p = {0.0, 0.3, -0.2};
    Eigen::Matrix<double, 7, 1> xs = Eigen::Map<const Eigen::Matrix<double, 7, 1>>(x.data());
    Eigen::Matrix<double, 7, 1> out_a, out_b;
    problems::rk8_propagate(m, xs, Eigen::Vector3d(p[0], p[1], p[2]), 0.0, h, 1, out_a);
    REQUIRE(problems::orient_coasting_steering(m, x, p, 0.0, h, cs.vx));
    const double cb = std::cos(p[2]);
    // Position-only gradients act through h^2/2 against h for velocity: the
    // direction is exact for these axis-aligned cases to first order in h.
    CHECK(cb * std::sin(p[1]) == Approx(cs.dr).margin(0.02));
    CHECK(cb * std::cos(p[1]) == Approx(cs.ds).margin(0.02));
    CHECK(std::sin(p[2]) == Approx(cs.dw).margin(0.02));
    problems::rk8_propagate(m, xs, Eigen::Vector3d(p[0], p[1], p[2]), 0.0, h, 1, out_b);
    CHECK((out_a - out_b).cwiseAbs().maxCoeff() == 0.0);  // T = 0: the angles do nothing
    // Already oriented: no change reported.
    CHECK_FALSE(problems::orient_coasting_steering(m, x, p, 0.0, h, cs.vx));
  }
  // A thrusting stage is never touched.
  std::array<double, 3> p = {0.2, 0.3, -0.2};
  CHECK_FALSE(problems::orient_coasting_steering(m, x, p, 0.0, h, a));
  CHECK(p[1] == 0.3);
  CHECK(p[2] == -0.2);
}

TEST_CASE("a coast steered backwards converges only with primer orientation", "[cold_start][steering]") {
  // From a coast with every thrust direction against the velocity, dJ/dT > 0
  // on most stages: without orientation the throttle stays at its bound.
  const auto cfg = em_config();
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  ddp::Options o;  // library defaults
  o.max_iterations = 400;
  o.threads = 1;
  const WithoutOrientation plain(p);
  ddp::Trajectory t0 = coast(plain, std::numbers::pi);
  const ddp::Summary s0 = ddp::Solver(plain, o).solve(t0);
  INFO("without orientation: " << s0.brief_report());
  CHECK_FALSE(s0.converged());
  ddp::Trajectory t1 = coast(p, std::numbers::pi);
  const ddp::Summary s1 = ddp::Solver(p, o).solve(t1);
  INFO("with orientation: " << s1.brief_report());
  REQUIRE(s1.converged());
  // Table 3.1 (DDP-FBLT 603.29 kg; tolerance as in earth_mars_test.cpp).
  CHECK(t1[0].x(6, p.spec().stages) * p.spec().mass_kg == Approx(603.29).margin(0.3));
}

TEST_CASE("the penalty grows when ||psi|| stalls, and only then", "[cold_start][penalty]") {
  // Sigma = 1 (the library's starting value) is too small for Earth-Mars: held
  // constant, ||psi|| stalls near 3e-4 for thousands of iterations.
  const auto cfg = em_config();
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  ddp::Options o;
  o.threads = 1;
  o.max_iterations = 400;
  REQUIRE(o.penalty == std::vector<double>{1.0});
  ddp::Options fixed = o;
  fixed.penalty_growth = 1.0;
  ddp::Trajectory t0 = coast(p, 0.0);
  const ddp::Summary s0 = ddp::Solver(p, fixed).solve(t0);
  INFO("constant Sigma: " << s0.brief_report());
  CHECK_FALSE(s0.converged());
  CHECK(s0.penalty_updates == 0);
  CHECK(s0.penalty == 1.0);
  ddp::Trajectory t1 = coast(p, 0.0);
  const ddp::Summary s1 = ddp::Solver(p, o).solve(t1);
  INFO("growing Sigma: " << s1.brief_report());
  REQUIRE(s1.converged());
  CHECK(s1.penalty_updates >= 1);
  CHECK(s1.penalty == Approx(std::pow(o.penalty_growth, s1.penalty_updates)));
  CHECK(t1[0].x(6, p.spec().stages) * p.spec().mass_kg == Approx(603.29).margin(0.3));
  // A solve that converges before the first check never raises it.
  ddp::Options big = o;
  big.penalty = {10.0};
  big.penalty_check_iterations = 1000;
  ddp::Trajectory t2 = coast(p, 0.0);
  const ddp::Summary s2 = ddp::Solver(p, big).solve(t2);
  CHECK(s2.penalty_updates == 0);
  CHECK(s2.penalty == 10.0);
}

TEST_CASE("a time of flight too short ends locally infeasible, quickly", "[cold_start][penalty]") {
  // 100 days at 0.5 N / 1000 kg give at most 4.3 km/s of delta-v; Earth to
  // Mars needs more than 5.5 km/s even over a Hohmann transfer's 259 days.
  auto cfg = em_config();
  cfg.transfer.tof_days = 100.0;
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  ddp::Options o;
  o.threads = 1;
  ddp::Trajectory t = coast(p, 0.0);
  const ddp::Summary s = ddp::Solver(p, o).solve(t);
  INFO(s.brief_report());
  CHECK(s.termination == ddp::Termination::LocallyInfeasible);
  CHECK(s.iterations < 500);
  CHECK(s.penalty == o.penalty_max);
  CHECK(s.constraint_norm > 1e-2);
}

TEST_CASE("an observer's should_stop ends the solve as cancelled, keeping the best iterate", "[cold_start][portfolio]") {
  const auto cfg = em_config();
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  struct StopAfter final : ddp::Observer {
    int seen = 0;
    int limit = 0;
    void on_iteration(const ddp::IterationInfo&) override { ++seen; }
    [[nodiscard]] bool should_stop() const override { return seen >= limit; }
  } obs;
  obs.limit = 5;
  ddp::Options o;
  o.threads = 1;
  ddp::Trajectory t = coast(p, 0.0);
  const ddp::Summary s = ddp::Solver(p, o).solve(t, &obs);
  INFO(s.brief_report());
  CHECK(s.termination == ddp::Termination::Cancelled);
  CHECK(std::string(ddp::to_string(s.termination)) == "cancelled");
  CHECK(s.iterations == 5);  // polled before each iteration: 5 ran, the 6th was refused
  CHECK(t[0].x.allFinite());
  CHECK(s.constraint_norm > 0.0);
}
