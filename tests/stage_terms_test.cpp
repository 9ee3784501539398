// Stage terms: every term of every_manyrev_stage_term() on each state representation
// against central differences and against its closed form; the sum a problem asks for;
// the [path_constraints] table.
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "spiral/dynamics/geocentric.hpp"
#include "spiral/kinds/manyrev/manyrev.hpp"
#include "spiral/phase/stage_terms.hpp"

using namespace spiral::problems;
using namespace spiral::problems::geo;
using Catch::Matchers::StartsWith;

namespace {

constexpr double kMu = 100.0;  // eq. 4.27 units: mu = 100 DU^3/TU^2
constexpr double kThrust = 1.0, kExhaust = 30.0;

template <class M> M model() {
  M m;
  m.mu = kMu;
  m.thrust = kThrust;
  m.exhaust_velocity = kExhaust;
  m.anomaly = Anomaly::eccentric;
  return m;
}

// The state of an orbit (a, e, i, raan, argp, nu) in a representation: [t, elements, m].
std::array<double, 8> state(const std::string& rep, const Classical& c) {
  Vec3 r, v;
  classical_to_cartesian(c, kMu, r, v);
  std::array<double, 8> x{};
  x[0] = 0.3;
  x[7] = 0.9;
  if (rep == "cartesian") {
    for (int i = 0; i < 3; ++i) {
      x[static_cast<std::size_t>(1 + i)] = r[i];
      x[static_cast<std::size_t>(4 + i)] = v[i];
    }
  } else {
    const Mee m = cartesian_to_mee(r, v, kMu);
    for (int i = 0; i < 6; ++i) x[static_cast<std::size_t>(1 + i)] = m[i];
  }
  return x;
}

struct Eval {
  double value;
  Eigen::VectorXd grad;
  Eigen::MatrixXd hess;
};
Eval eval(const ManyRevStageTerm& t, const StageAt& at, const std::array<double, 8>& x, const std::array<double, 3>& u,
          bool derivs) {
  spiral::ddp::ScalarExpansion out;
  out.resize(11);
  t.add(at, x, u, out, derivs);
  return {out.value, out.grad, out.hess};
}
void split(const Eigen::VectorXd& z, std::array<double, 8>& x, std::array<double, 3>& u) {
  for (int i = 0; i < 8; ++i) x[static_cast<std::size_t>(i)] = z[i];
  for (int i = 0; i < 3; ++i) u[static_cast<std::size_t>(i)] = z[8 + i];
}

// Test orbits (DU): GTO-like, a moderately eccentric one and a nearly circular one, at
// several anomalies.
const std::vector<Classical> kOrbits = {{0.6, 0.7, 28.5 * kDeg, 0.3, 0.5, 0.4},
                                        {0.6, 0.7, 28.5 * kDeg, 0.3, 0.5, 2.9},
                                        {1.0, 0.2, 60.0 * kDeg, 1.0, 2.0, 5.0},
                                        {0.3, 1e-3, 5.0 * kDeg, 0.1, 0.2, 1.0}};

}  // namespace

TEST_CASE("Every stage term: value, gradient and Hessian against central differences", "[stage_terms]") {
  const auto terms = every_manyrev_stage_term(model<MeeSundman>(), model<CartesianSundman>());
  REQUIRE(terms.size() == 6);
  const StageAt at{7, 7 * 0.26, 0.26};
  const std::array<double, 3> u{0.4, 0.3, -0.2};
  for (const auto& nt : terms) {
    for (const Classical& orbit : kOrbits) {
      INFO(nt.term->name() << " on " << nt.model << ", a = " << orbit.a << ", e = " << orbit.e << ", nu = " << orbit.nu);
      REQUIRE(nt.term->active());
      const std::array<double, 8> x = state(nt.model, orbit);
      const Eval e0 = eval(*nt.term, at, x, u, true);
      const Eval v0 = eval(*nt.term, at, x, u, false);
      REQUIRE(std::isfinite(e0.value));
      CHECK(e0.value != 0.0);  // the settings make every term bind at every test orbit
      // The double path (forward pass) and the Dual2 path (backward sweep) agree to
      // rounding (Dual2 divides by a constant as a product with its reciprocal).
      CHECK(std::abs(e0.value - v0.value) <= 1e-13 * std::abs(e0.value));
      Eigen::VectorXd z(11);
      for (int i = 0; i < 8; ++i) z[i] = x[static_cast<std::size_t>(i)];
      for (int i = 0; i < 3; ++i) z[8 + i] = u[static_cast<std::size_t>(i)];
      // Central differences with a relative step 1e-6 (times e: near a circle e varies on
      // the scale e itself): truncation ~h^2 of the third derivatives, rounding
      // ~1e-16 |L| / h, so 1e-6 relative to the column's scale leaves a wide margin.
      const double scale_g = std::max(1.0, e0.grad.cwiseAbs().maxCoeff());
      const double scale_h = std::max(1.0, e0.hess.cwiseAbs().maxCoeff());
      for (int a = 0; a < 11; ++a) {
        const double h = 1e-6 * std::min(1.0, orbit.e) * std::max(1.0, std::abs(z[a]));
        Eigen::VectorXd zp = z, zm = z;
        zp[a] += h;
        zm[a] -= h;
        std::array<double, 8> xp, xm;
        std::array<double, 3> up, um;
        split(zp, xp, up);
        split(zm, xm, um);
        const Eval ep = eval(*nt.term, at, xp, up, true), em = eval(*nt.term, at, xm, um, true);
        const double dg = (ep.value - em.value) / (2 * h);
        INFO("z[" << a << "]: analytic " << e0.grad[a] << ", central difference " << dg);
        CHECK(std::abs(dg - e0.grad[a]) <= 1e-6 * scale_g);
        const Eigen::VectorXd dh = (ep.grad - em.grad) / (2 * h);
        CHECK((dh - e0.hess.col(a)).cwiseAbs().maxCoeff() <= 1e-6 * scale_h);
      }
      CHECK((e0.hess - e0.hess.transpose()).cwiseAbs().maxCoeff() <= 1e-12 * scale_h);
    }
  }
}

TEST_CASE("Apsis penalties equal c g^2 of the osculating orbit, and nothing where the bound holds",
          "[stage_terms]") {
  const StageAt at{0, 0.0, 0.1};
  const std::array<double, 3> u{0.5, 0.0, 0.0};
  for (const std::string rep : {"mee", "cartesian"}) {
    for (const Classical& o : kOrbits) {
      INFO(rep << ", a = " << o.a << ", e = " << o.e);
      const auto x = state(rep, o);
      const double r_per = o.a * (1 - o.e), r_apo = o.a * (1 + o.e);
      const auto check_value = [&](const ManyRevStageTerm& t, double g, double c) {
        // The smoothed eccentricity (d = 1e-6) moves r_per and r_apo by about a d^2/(2e)
        // (5e-10 a at e = 1e-3); the rest is the rounding of the element conversions.
        const double expected = g > 0 ? c * g * g : 0.0;
        CHECK(eval(t, at, x, u, false).value == Approx(expected).epsilon(1e-8));
      };
      if (rep == "mee") {
        check_value(ApsisPenaltyTerm<MeeSundman>(Apsis::periapsis_min, kMu, 2.0, 3.0), 2.0 - r_per, 3.0);
        check_value(ApsisPenaltyTerm<MeeSundman>(Apsis::periapsis_min, kMu, 0.05, 3.0), 0.05 - r_per, 3.0);
        check_value(ApsisPenaltyTerm<MeeSundman>(Apsis::apoapsis_max, kMu, 0.2, 5.0), r_apo - 0.2, 5.0);
        check_value(ApsisPenaltyTerm<MeeSundman>(Apsis::apoapsis_max, kMu, 5.0, 5.0), r_apo - 5.0, 5.0);
      } else {
        check_value(ApsisPenaltyTerm<CartesianSundman>(Apsis::periapsis_min, kMu, 2.0, 3.0), 2.0 - r_per, 3.0);
        check_value(ApsisPenaltyTerm<CartesianSundman>(Apsis::periapsis_min, kMu, 0.05, 3.0), 0.05 - r_per, 3.0);
        check_value(ApsisPenaltyTerm<CartesianSundman>(Apsis::apoapsis_max, kMu, 0.2, 5.0), r_apo - 0.2, 5.0);
        check_value(ApsisPenaltyTerm<CartesianSundman>(Apsis::apoapsis_max, kMu, 5.0, 5.0), r_apo - 5.0, 5.0);
      }
    }
  }
  // Where the bound holds the term adds nothing, derivatives included.
  const auto x = state("mee", kOrbits[0]);
  const Eval e = eval(ApsisPenaltyTerm<MeeSundman>(Apsis::periapsis_min, kMu, 0.01, 3.0), at, x, u, true);
  CHECK(e.value == 0.0);
  CHECK(e.grad.isZero(0.0));
  CHECK(e.hess.isZero(0.0));
  // An open orbit has no apoapsis: +inf, which the forward pass rejects.
  std::array<double, 8> hyperbolic{0.3, 1.0, 0.0, 0.0, 0.0, 15.0, 0.0, 0.9};  // v > sqrt(2 mu / r) = 14.1
  CHECK(std::isinf(eval(ApsisPenaltyTerm<CartesianSundman>(Apsis::apoapsis_max, kMu, 5.0, 1.0), at, hyperbolic, u, false).value));
}

TEST_CASE("The energy-to-fuel term is -epsilon (T_max/c) T (1 - T) eta dtau", "[stage_terms]") {
  const auto m = model<MeeSundman>();
  EnergyToFuelTerm<MeeSundman> t(m, kThrust / kExhaust);
  CHECK_FALSE(t.active());
  t.set_epsilon(0.25);
  CHECK(t.active());
  const auto x = state("mee", kOrbits[2]);
  const std::array<double, 3> u{0.3, 0.1, 0.2};
  const StageAt at{3, 0.9, 0.3};
  std::array<double, 8> dx;
  m.rhs(x, u, at.s, dx);
  const double expected = -0.25 * (kThrust / kExhaust) * 0.3 * 0.3 * 0.7 * dx[0];
  CHECK(eval(t, at, x, u, false).value == Approx(expected).epsilon(1e-14));
}

TEST_CASE("A many-revolution problem's stage cost is the sum of its terms", "[stage_terms][manyrev]") {
  ManyRevSpec s;
  s.mass_kg = 2000;
  s.thrust_n = 0.25;
  s.isp_s = 1950;
  s.revolutions = 3;
  s.stages_per_revolution = 8;
  s.initial_mee = {11530.089201, 0.72654295, 0.0, 0.25396764, 0.0, 0.0};
  s.initial_rv = {6678.136, 0, 0, 0, 9.6, 5.2};
  ManyRevProblem plain(s);
  CHECK_FALSE(plain.has_stage_cost(0));
  CHECK(plain.stage_terms().terms().size() == 1);  // the homotopy, at epsilon 0
  s.path.periapsis_min_km = 6578.0;
  s.path.periapsis_weight = 1e6;
  s.path.apoapsis_max_km = 40000.0;
  s.path.apoapsis_weight = 1e3;
  ManyRevProblem p(s);
  CHECK(p.has_stage_cost(0));
  p.set_energy_homotopy(0.5);
  REQUIRE(p.stage_terms().terms().size() == 3);
  const spiral::ddp::VectorXd x = p.initial();
  spiral::ddp::VectorXd u(3);
  u << 0.6, 0.1, -0.3;
  spiral::ddp::ScalarExpansion out;
  p.stage_cost(0, 2, x, u, spiral::ddp::VectorXd(), out, true);
  std::array<double, 8> xs;
  std::array<double, 3> us{0.6, 0.1, -0.3};
  for (int i = 0; i < 8; ++i) xs[static_cast<std::size_t>(i)] = x[i];
  double sum = 0.0;
  for (const auto& t : p.stage_terms().terms()) sum += eval(*t, {2, 2 * p.dtau(), p.dtau()}, xs, us, false).value;
  CHECK(out.value == Approx(sum).epsilon(1e-14));
  // The GTO's perigee (6678 km) is above 6578 km and its apogee above 40,000 km: the
  // apoapsis penalty and the homotopy contribute, the periapsis one adds zero.
  CHECK(out.value != 0.0);
  // The penalty continuation scales the penalties' weights and leaves the homotopy.
  p.set_penalty_scale(0.01);
  spiral::ddp::ScalarExpansion scaled;
  p.stage_cost(0, 2, x, u, spiral::ddp::VectorXd(), scaled, true);
  const double homotopy = eval(*p.stage_terms().terms()[0], {2, 2 * p.dtau(), p.dtau()}, xs, us, false).value;
  CHECK(homotopy != 0.0);
  CHECK(scaled.value - homotopy == Approx(0.01 * (out.value - homotopy)).epsilon(1e-12));
  CHECK_THROWS_AS(p.set_penalty_scale(0.0), std::invalid_argument);
  CHECK_THROWS_AS(p.set_penalty_scale(1.5), std::invalid_argument);
}

TEST_CASE("[path_constraints]: bounds, weights and what is refused", "[stage_terms][config]") {
  const std::string base = std::string(SPIRAL_SOURCE_DIR) + "/configs/gto_geo_mee24_two_body.toml";
  const std::string text = read_config_file(base);
  const auto parse = [&](const std::string& table) { return parse_manyrev_config(text + "\n" + table, base); };
  const ManyRevConfig c = parse("[path_constraints]\nperiapsis_min_km = 6498.0\napoapsis_max_km = 60000\n");
  CHECK(c.spec.path.periapsis_min_km == 6498.0);
  CHECK(c.spec.path.periapsis_weight == 1e6);  // sec. 6.1: c_0 = 1e6
  CHECK(c.spec.path.apoapsis_max_km == 60000.0);
  CHECK(c.spec.path.apoapsis_weight == 1e3);   // c_1 = 1e3
  CHECK(parse("[path_constraints]\napoapsis_max_km = 60000\napoapsis_weight = 10\n").spec.path.apoapsis_weight == 10.0);
  const auto message = [&](const std::string& table) -> std::string {
    try {
      parse(table);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "(no error)";
  };
  CHECK(message("[path_constraints]\nperiapsis_min_km = -1\n") ==
        "config error: path_constraints.periapsis_min_km = -1: must be positive");
  CHECK(message("[path_constraints]\nperiapsis_weight = 5\n") ==
        "config error: path_constraints.periapsis_min_km: missing (required with path_constraints.periapsis_weight)");
  CHECK(message("[path_constraints]\nperiapsis_min_km = 7000\napoapsis_max_km = 6000\n") ==
        "config error: path_constraints.apoapsis_max_km = 6000: must exceed path_constraints.periapsis_min_km = 7000");
  // The penalty continuation: not written, empty (spiral solve then chooses); refused
  // when it cannot end at the weights given.
  CHECK(c.spec.path.continuation.empty());
  CHECK(parse("[path_constraints]\napoapsis_max_km = 60000\ncontinuation = [0.001, 1.0]\n").spec.path.continuation ==
        std::vector<double>{0.001, 1.0});
  CHECK(message("[path_constraints]\napoapsis_max_km = 60000\ncontinuation = [0.1, 0.5]\n") ==
        "config error: path_constraints.continuation = [0.1, 0.5]: must end at 1 (the weights given), not 0.5");
  CHECK(message("[path_constraints]\napoapsis_max_km = 60000\ncontinuation = [0.1, 0.01, 1.0]\n") ==
        "config error: path_constraints.continuation = [0.1, 0.01, 1.0]: must increase strictly (0.01 follows 0.1)");
  CHECK(message("[path_constraints]\napoapsis_max_km = 60000\ncontinuation = [-1.0, 1.0]\n") ==
        "config error: path_constraints.continuation = [-1.0, 1.0]: factor -1 is outside (0, 1]");
  CHECK(message("[path_constraints]\ncontinuation = [0.1, 1.0]\n") ==
        "config error: path_constraints.continuation = [0.1, 1.0]: scales the penalty weights, but no bound is given");
  CHECK_THAT(message("[path_constraints]\napoapsis_max = 6000\n"),
             StartsWith("config error: path_constraints.apoapsis_max: unknown key (did you mean 'apoapsis_max_km'?)"));
}
