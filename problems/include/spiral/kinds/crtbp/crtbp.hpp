// Low-thrust transfers in the Earth-Moon circular restricted three-body problem (thesis
// ch. 7, sec. 7.3): one phase from a state on a periodic orbit to a state on another, in
// a fixed time of flight, maximizing the final mass,
//   phi = -m_f,   psi = x_f - x_t,   Sigma = I                        (eq. 7.4)
// with the synodic-frame dynamics of eq. 2.31-2.33 (dynamics/crtbp.hpp), RSW spherical
// thrust about the Moon (eq. 2.10-2.11), N equal-time stages of fixed-step RK8 (sec. 7.3),
// and optional minimum distances to the Earth and the Moon as stage penalties
// L_k = c max(0, g_k)^2, g_{1,k} = r_1,min - r_1,k, g_{2,k} = r_2,min - r_2,k (eq. 7.1, 6.2).
//
// The boundary states are points of their orbits: the orbit's initial condition
// propagated ballistically by a phase (days, either sign). Lengths are in R, times in
// 1/omega, masses in m_0 (Table 2.1 by default; [system] may give other constants).
//
// Time variables (sec. 7.2): with free_tof the time of flight t_f, and with free_phase
// the target phase tau, are static parameters, w = [t_f, tau] (either alone, in that
// order, in TU). A free t_f scales every stage, t = s t_f / N on s in [k, k + 1] (eq.
// 3.48-3.49: its updates are spread over the stages and the STMs carry them); a free tau
// makes the target move, psi = x_f - x_t(tau) (eq. 7.2) with x_t the ballistic flow of
// the target orbit, and d psi/d tau = -x_t', d2 psi/d tau2 = -x_t'' exactly (the rhs
// and its directional derivative along it at x_t(tau)).
#pragma once

#include <spiral/astro/units.hpp>
#include <spiral/ddp/options.hpp>
#include <spiral/dynamics/crtbp.hpp>
#include <spiral/io/config.hpp>
#include <spiral/kinds/crtbp/search_config.hpp>
#include <spiral/phase/cartesian_controls.hpp>
#include <spiral/phase/integrated_phase.hpp>
#include <spiral/phase/stage_terms.hpp>

#include <Eigen/Core>

#include <array>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace spiral::problems {

using CrtbpVec6 = Eigen::Matrix<double, 6, 1>;

// The control sets of a CRTBP transfer, by their names in transfer.control:
// - rsw: throttle and the angles of eq. 2.10-2.11 in the RSW frame about the Moon
//   (CrtbpThrust);
// - synodic: throttle and two angles in the synodic frame (CrtbpSynodicThrust), which
//   has no singularity where r2 x v vanishes;
// - cartesian: thrust components in the synodic frame (eq. 2.4) with the mass-leak norm
//   of eq. 2.9 (CrtbpCartesianThrust) and the stage penalty c (|u|^2 - 1)^2 where
//   |u| > 1 (c = thrust_norm_weight).
enum class CrtbpControl { rsw, synodic, cartesian };
inline constexpr std::array<std::pair<const char*, CrtbpControl>, 3> kCrtbpControls{
    {{"rsw", CrtbpControl::rsw}, {"synodic", CrtbpControl::synodic}, {"cartesian", CrtbpControl::cartesian}}};
// Their names alone, for the config reader (transfer.control).
inline constexpr auto kCrtbpControlNames = [] {
  std::array<std::string_view, kCrtbpControls.size()> names{};
  for (std::size_t i = 0; i < names.size(); ++i) names[i] = kCrtbpControls[i].first;
  return names;
}();

// One phase of a multi-phase transfer (sec. 7.3.3-7.3.6; CrtbpSpec::phases): its time
// of flight, free or not (its duration is then the first of its parameters), its
// stages, and for every phase after the first the first iterate of its initial state
// (w's last 7 entries, eq. 7.5): the target state by default (the thesis' choice), or a
// given state, with the initial mass.
struct CrtbpPhaseSpec {
  double tof_days = 0.0;
  int stages = 0;
  bool free_tof = false;
  double tof_min_days = 0.0, tof_max_days = 0.0;
  bool guess_at_target = true;
  CrtbpVec6 guess_state = CrtbpVec6::Zero();  // when !guess_at_target
  double throttle = 0.0, yaw_deg = 0.0, pitch_deg = 0.0;  // the phase's first iterate
};

// Everything needed to rebuild the problem without the config.
struct CrtbpSpec {
  std::string name;
  // The system (Table 2.1): mass ratio, distance between the primaries, 1/omega.
  double mu = EarthMoonTable21::mu;
  double length_km = EarthMoonTable21::length_km;
  double time_s = EarthMoonTable21::time_s;
  double mass_kg = 2000.0;
  double thrust_n = 0.25;
  double isp_s = 1950.0;
  double tof_days = 0.0;
  int stages = 80;
  int steps_per_stage = 1;
  // Initial conditions of the departure and target orbits (nondimensional, synodic)
  // and the ballistic phase by which each is propagated to the boundary state.
  CrtbpVec6 departure_orbit = CrtbpVec6::Zero();
  double departure_phase_days = 0.0;
  CrtbpVec6 arrival_orbit = CrtbpVec6::Zero();
  double arrival_phase_days = 0.0;
  // Eq. 7.1: minimum distances (km; 0 = none) and the penalty weight c of eq. 6.2.
  double earth_distance_min_km = 0.0;
  double moon_distance_min_km = 0.0;
  double distance_penalty = 1000.0;
  // Time variables (see above): bounds of t_f and of tau (days), the starting values
  // being tof_days and arrival_phase_days.
  bool free_tof = false;
  double tof_min_days = 0.0, tof_max_days = 0.0;
  bool free_phase = false;
  double phase_min_days = 0.0, phase_max_days = 0.0;
  [[nodiscard]] int time_variables() const { return (free_tof ? 1 : 0) + (free_phase ? 1 : 0); }
  // [transfer] objective = "time": phi = t_f (TU) instead of -m_f (eq. 7.4a), with a free
  // t_f (a single phase). The fastest transfer the thrust allows between the boundary
  // points; a fixed-time transfer shorter than it is infeasible.
  bool minimum_time = false;
  // The control set (visit_crtbp_model maps it to its dynamics).
  CrtbpControl control = CrtbpControl::rsw;
  [[nodiscard]] bool cartesian() const { return control == CrtbpControl::cartesian; }
  [[nodiscard]] bool synodic() const { return control == CrtbpControl::synodic; }
  // The control set by name (transfer.control, a solution file's "control"): "rsw",
  // "synodic" or "cartesian". set_control returns false, setting nothing, for another.
  [[nodiscard]] const char* control_name() const {
    for (const auto& [name, c] : kCrtbpControls)
      if (c == control) return name;
    return "rsw";
  }
  bool set_control(std::string_view name) {
    for (const auto& [n, c] : kCrtbpControls)
      if (name == n) {
        control = c;
        return true;
      }
    return false;
  }
  double mass_leak = 1e-8;  // eps_T of eq. 2.9 (Cartesian only)
  double thrust_norm_weight = 1000.0;
  // The trust-region scaling of each later phase's initial mass in its parameters
  // (transfer.mass_parameter_scaling; sec. 7.3.6: 0.1, an order of magnitude below the
  // identity's, for larger steps in m_{1,0}). Multi-phase transfers only.
  double mass_parameter_scaling = 1.0;
  // Two or more: a multi-phase transfer (CrtbpMultiPhaseProblem, multi_phase.hpp), whose
  // phases replace tof_days, stages and free_tof (tof_days is then their sum and stages
  // theirs); empty: one phase.
  std::vector<CrtbpPhaseSpec> phases;
  // The energy-to-fuel homotopy's epsilon of this problem (ThrottleEnergyTerm; 0: the
  // fuel-optimal problem of eq. 7.4). A solve's steps set it (CrtbpConfig::energy_to_fuel).
  double energy_homotopy = 0.0;
};

// A model whose inputs [p, t_f?, tau?] append the time variables to the inner model's
// (stage map layout: the model's inputs are the controls then all of w). With a free
// t_f the rhs is scaled by t_f / N on the mesh coordinate s; tau does not enter it.
template <class Inner, bool kFreeTf, bool kFreeTau>
struct CrtbpTimeVariables {
  static_assert(Inner::autonomous, "a scaled time needs an autonomous model");
  static constexpr int nx = Inner::nx;
  static constexpr int np = Inner::np + (kFreeTf ? 1 : 0) + (kFreeTau ? 1 : 0);
  static constexpr bool autonomous = true;
  static constexpr bool generic_scalar = true;
  Inner inner;
  int stages = 1;
  template <class T>
  void rhs(const std::array<T, nx>& x, const std::array<T, np>& p, double s, std::array<T, nx>& dx) const {
    std::array<T, Inner::np> pin;
    for (int j = 0; j < Inner::np; ++j) pin[static_cast<std::size_t>(j)] = p[static_cast<std::size_t>(j)];
    inner.rhs(x, pin, s, dx);
    if constexpr (kFreeTf) {
      const T scale = p[Inner::np] * (1.0 / stages);
      for (int i = 0; i < nx; ++i) dx[static_cast<std::size_t>(i)] = scale * dx[static_cast<std::size_t>(i)];
    }
  }
};

// Ballistic propagation in the CRTBP by `days` (either sign), adaptive RK8(7) at rtol
// 1e-13: the boundary states of a spec. std::runtime_error if the integration fails.
CrtbpVec6 crtbp_propagate_ballistic(const CrtbpSpec& spec, const CrtbpVec6& x0, double days);

// The minimum-distance penalty of eq. 7.1 about one primary at (x_c, 0, 0): L = c g^2
// for g = r_min - |r - r_c| > 0, else 0 (eq. 6.2). Lengths nondimensional.
inline constexpr int kCrtbpNx = 7, kCrtbpNu = 3;
class DistancePenaltyTerm final : public ScalarStageTerm<DistancePenaltyTerm, kCrtbpNx, kCrtbpNu> {
 public:
  DistancePenaltyTerm(std::string name, double center_x, double r_min, double weight)
      : name_(std::move(name)), cx_(center_x), r_min_(r_min), c_(weight) {}
  [[nodiscard]] std::string name() const override { return name_; }
  [[nodiscard]] bool active() const override { return r_min_ > 0.0 && c_ > 0.0; }
  template <class T>
  T value(const StageAt&, const std::array<T, kCrtbpNx>& x, const std::array<T, kCrtbpNu>&) const {
    using std::sqrt;
    const T dx = x[0] - cx_;
    const T r = sqrt(dx * dx + x[1] * x[1] + x[2] * x[2]);
    const T g = r_min_ - r;
    if (detail::value_of(g) <= 0.0) return T(0.0);
    return c_ * (g * g);
  }

 private:
  std::string name_;
  double cx_, r_min_, c_;
};

// The stage map of a CRTBP phase: the spec's model and control set (CrtbpThrust with
// RSW controls, or CrtbpCartesianThrust with Cartesian ones), its inputs extended by a
// free duration (stages scaled by it) and a free target phase (not in the rhs).
std::shared_ptr<const StageMap> make_crtbp_stage_map(const CrtbpSpec& spec, const Units& units, int stages,
                                                     bool free_tof, bool free_phase);
CrtbpThrust crtbp_rsw_model(const CrtbpSpec& spec, const Units& units);
CrtbpCartesianThrust crtbp_cartesian_model(const CrtbpSpec& spec, const Units& units);
CrtbpSynodicThrust crtbp_synodic_model(const CrtbpSpec& spec, const Units& units);

// The one place a control set becomes its dynamics: f(model, std::type_identity<Controls>{})
// with the spec's model (its constants and spacecraft) and the control bounds that go
// with it; what f returns. The stage map, spiral verify and export all go through it.
template <class F>
decltype(auto) visit_crtbp_model(const CrtbpSpec& spec, const Units& units, F&& f) {
  switch (spec.control) {
    case CrtbpControl::cartesian:
      return f(crtbp_cartesian_model(spec, units), std::type_identity<CartesianThrustControls>{});
    case CrtbpControl::synodic:
      return f(crtbp_synodic_model(spec, units), std::type_identity<RswSphericalControls>{});
    case CrtbpControl::rsw:
      break;
  }
  return f(crtbp_rsw_model(spec, units), std::type_identity<RswSphericalControls>{});
}

// The energy-to-fuel homotopy of a throttle control set (rsw, synodic):
//   L_k = -epsilon (T_max / c) u_k (1 - u_k) dt_k,
// so that J = -m_f + sum L_k ~ (T_max / c) int [(1 - epsilon) u + epsilon u^2] dt, the
// fuel-optimal problem (eq. 7.4a) at epsilon = 0 and the quadratic ("energy") cost at 1
// (the many-revolution kind's EnergyToFuelTerm in time rather than anomaly). dt_k is
// StageAt::ds, the stage's duration at the config's t_f (a free t_f is not in the term:
// the steps with epsilon > 0 only lead the solve to a start for epsilon = 0). Why: the
// fuel-optimal problem's bang-bang optima are many, and a cold start from a coast ends in
// whichever basin its first steps reach; the energy-optimal throttle is smooth. It is
// not used from the start (on 16 cold starts it reached a heavier optimum once and
// lighter ones nine times: CHANGELOG.md, tools/bench/crtbp_stages.sh energy), only when
// the config asks for it and as the last resort of a cold start nothing else solves
// (tools/spiral/crtbp_cmd.cpp).
class ThrottleEnergyTerm final : public ScalarStageTerm<ThrottleEnergyTerm, kCrtbpNx, kCrtbpNu> {
 public:
  ThrottleEnergyTerm(double epsilon, double thrust_over_c) : epsilon_(epsilon), thrust_over_c_(thrust_over_c) {}
  [[nodiscard]] std::string name() const override { return "energy_to_fuel"; }
  [[nodiscard]] bool active() const override { return epsilon_ > 0.0; }
  template <class T>
  T value(const StageAt& at, const std::array<T, kCrtbpNx>&, const std::array<T, kCrtbpNu>& u) const {
    return (-epsilon_ * thrust_over_c_ * at.ds) * (u[0] * (1.0 - u[0]));
  }

 private:
  double epsilon_, thrust_over_c_;
};

// |u| <= 1 of the Cartesian control set as the stage penalty L = c (u.u - 1)^2 for
// u.u > 1 (zero inside the unit ball, with continuous first derivatives on it).
class ThrustNormPenaltyTerm final : public ScalarStageTerm<ThrustNormPenaltyTerm, kCrtbpNx, kCrtbpNu> {
 public:
  explicit ThrustNormPenaltyTerm(double weight) : c_(weight) {}
  [[nodiscard]] std::string name() const override { return "thrust_norm"; }
  [[nodiscard]] bool active() const override { return c_ > 0.0; }
  template <class T>
  T value(const StageAt&, const std::array<T, kCrtbpNx>&, const std::array<T, kCrtbpNu>& u) const {
    const T g = u[0] * u[0] + u[1] * u[1] + u[2] * u[2] - 1.0;
    if (detail::value_of(g) <= 0.0) return T(0.0);
    return c_ * (g * g);
  }

 private:
  double c_;
};

// The pieces the one-phase and the multi-phase problems share:
// the units of a spec (DU = R, TU = 1/omega, MU = m_0);
Units crtbp_units(const CrtbpSpec& spec);
// the checks of its system, spacecraft, steps, distances, target phase, mass leak and
// energy homotopy (std::invalid_argument, the message starting with `who`);
void check_crtbp_spec(const CrtbpSpec& spec, const char* who);
// the last phase's psi over y = [x_N (7), w...]: x_N - x_t (eq. 7.4b), or, with the free
// target phase at y[tau_index], x_N - x_t(tau) with its exact tau-derivatives (eq.
// 7.2-7.3), x_t the ballistic flow from `target` (the target at the spec's phase);
void crtbp_target_constraints(const CrtbpSpec& spec, const Units& units, const CrtbpVec6& target,
                              const ddp::VectorXd& y, int tau_index, ddp::VectorExpansion& out, bool derivs);
// the bounds of a phase's time variables [duration if free, tau if free_phase] from
// w's first entry; returns how many there are.
int crtbp_time_bounds(const Units& units, bool free_tof, double tof_min_days, double tof_max_days,
                      const CrtbpSpec* free_phase_of, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi);

// The stage terms of a spec (the penalties of eq. 7.1, the Cartesian thrust norm's and
// the energy-to-fuel homotopy's), and a stage's L_k with them over z = [x, u, w] (nw
// trailing parameters the terms do not depend on; no allocation once warm). `at.ds` is
// the stage's duration in TU at the spec's time of flight.
void add_crtbp_stage_terms(const CrtbpSpec& spec, const Units& units, StageCost<kCrtbpNx, kCrtbpNu>& cost);
void evaluate_crtbp_stage_cost(const StageCost<kCrtbpNx, kCrtbpNu>& cost, const StageAt& at, const ddp::VectorXd& x,
                               const ddp::VectorXd& u, int nw, ddp::ScalarExpansion& out, bool derivs);

// The [solver] defaults of the kind: the thesis' tolerances for ch. 7 (||psi|| < 1e-7,
// ER < 1e-8, sec. 7.3), the trust-region scaling of eq. 7.7, D = diag(1, 1/pi, 1/pi)
// on [throttle, alpha, beta] (the throttle is the thrust normalized by its maximum),
// Delta_0 = 0.01 and model_error_floor = 0.1 (crtbp.cpp says why).
ddp::Options crtbp_default_solver_options();

struct CrtbpConfig {
  std::string source, text;
  CrtbpSpec spec;
  int max_steps_per_stage = 8;  // re-solve with doubled steps until it re-integrates
  // Mesh sequencing of a cold start (single phase): when every attempt from the
  // config's first iterate fails, the transfer is solved on stages / coarse_mesh_factor
  // stages (at least kCrtbpMinCoarseStages) from it, and the full mesh from that
  // solution; 1 turns it off. Why (CHANGELOG.md): DADDy's 600-stage Lyapunov transfer
  // (configs/crtbp_daddy_lyapunov.toml) ends locally infeasible from a coast in every
  // attempt, and converges on 150 stages, from which the 600 converge.
  int coarse_mesh_factor = 4;
  std::vector<double> mass_leaks;  // Cartesian thrust: eps_T of each solve in turn
  // [continuation] energy_to_fuel: with a throttle control set, the epsilon of each
  // solve of an attempt in turn (CrtbpSpec::energy_homotopy), the last 0; empty: one
  // solve at 0. Each attempt from the config's first iterate runs them all.
  std::vector<double> energy_to_fuel;
  InitialGuessConfig initial_guess;
  ddp::Options solver = crtbp_default_solver_options();
  // Tried one after another when [solver] does not converge and re-integrate; the
  // built-in entries unless [portfolio] names its own (enabled = false: none).
  PortfolioConfig portfolio;
  // [search]: `spiral search` hops over the controls (search_config.hpp); single phase.
  std::optional<CrtbpSearchOptions> search;
};

// The built-in alternatives to `solver`, in the order tried (crtbp.cpp says why).
std::vector<PortfolioEntry> crtbp_builtin_portfolio(const ddp::Options& solver);

// Fewest stages of the coarse mesh of CrtbpConfig::coarse_mesh_factor.
inline constexpr int kCrtbpMinCoarseStages = 20;

// [problem] kind = "crtbp", name; [system] mu, length_km, time_s (optional, Table 2.1);
// [spacecraft]; [transfer] tof_days, stages, steps_per_stage, max_steps_per_stage,
// coarse_mesh_factor;
// [departure] and [arrival] state (6 numbers) and phase_days; [path]
// earth_distance_min_km, moon_distance_min_km, weight; [initial_guess]; [solver];
// [continuation] energy_to_fuel; [search] (search_config.hpp).
CrtbpConfig parse_crtbp_config(const ConfigDocument& doc);

class CrtbpTransferProblem final : public IntegratedPhase {
 public:
  static constexpr int nx = kCrtbpNx, nu = kCrtbpNu, nc = 6;
  using StageCostT = StageCost<kCrtbpNx, kCrtbpNu>;

  explicit CrtbpTransferProblem(const CrtbpSpec& spec);

  [[nodiscard]] const CrtbpSpec& spec() const { return spec_; }
  [[nodiscard]] const Units& units() const { return units_; }
  [[nodiscard]] const CrtbpThrust& model() const { return model_; }
  // The stage duration at the spec's t_f (a free t_f's stages are s in [k, k + 1]).
  [[nodiscard]] double stage_duration_nd() const { return units_.days_nd(spec_.tof_days) / spec_.stages; }
  [[nodiscard]] const CrtbpVec6& departure_nd() const { return x0_; }
  // The target at the spec's phase.
  [[nodiscard]] const CrtbpVec6& target_nd() const { return xt_; }
  // w = [t_f, tau] (or either) at the spec's values, in TU.
  [[nodiscard]] ddp::VectorXd initial_parameters() const;
  // The spec with t_f and the target phase set from w (time variables off): the
  // fixed-time problem of a solution, for its file and `spiral verify`.
  [[nodiscard]] CrtbpSpec fixed_spec(const ddp::VectorXd& w) const;
  [[nodiscard]] const StageCostT& path_cost() const { return cost_; }

  int num_phases() const override { return 1; }
  ddp::PhaseDims dims(int) const override { return {nx, nu, nw_, nc, spec_.stages}; }
  void parameter_bounds(int, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const override;
  void initial_state(int, const ddp::VectorXd& w, ddp::VectorExpansion& out, bool derivs) const override;
  [[nodiscard]] bool has_stage_cost(int) const override { return cost_.active(); }
  void stage_cost(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w,
                  ddp::ScalarExpansion& out, bool derivs) const override;
  void phase_objective(int, const ddp::VectorXd& y, ddp::ScalarExpansion& out, bool derivs) const override;
  void phase_constraints(int, const ddp::VectorXd& y, ddp::VectorExpansion& out, bool derivs) const override;

 private:
  CrtbpSpec spec_;
  Units units_;
  CrtbpThrust model_;
  CrtbpVec6 x0_, xt_;
  int nw_ = 0;
  // phi = objective_sign_ * y[objective_index_]: -m_f (index 6), or t_f (index nx, w's first).
  int objective_index_ = 6;
  double objective_sign_ = -1.0;
  StageCostT cost_;
};

}  // namespace spiral::problems
