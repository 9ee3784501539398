// Sundman-transformed many-revolution geocentric transfers (thesis ch. 4): GTO
// to GEO in Cartesian (IJK) or modified equinoctial (MEE) augmented states,
// with the independent variable an orbit anomaly (eq. 4.1-4.3, 4.18), the
// transfer fixed to N_rev revolutions (tau in [0, 2 pi N_rev]) and stages
// equally spaced in tau (sec. 4.2.3, 4.4.3). Maximizes final mass (eq. 4.16a)
// subject to GEO terminal constraints (eq. 4.16b, 4.26a).
//
// State x = [t, r, v, m] (IJK, eq. 4.19a) or [t, p, f, g, h, k, L, m] (MEE,
// eq. 4.19b), controls u = [T, alpha, beta] (throttle in [0, 1], RSW angles);
// the thesis' augmented vector [x, u] is the z of the solver (eq. 3.20).
#pragma once

#include <spiral/ddp/options.hpp>
#include <spiral/ddp/problem.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/io/config.hpp>
#include <spiral/astro/ephemeris.hpp>
#include <spiral/dynamics/geocentric.hpp>
#include <spiral/kinds/manyrev/geo_target.hpp>
#include <spiral/kinds/manyrev/path_terms.hpp>
#include <spiral/kinds/manyrev/search_config.hpp>
#include <spiral/phase/integrated_phase.hpp>
#include <spiral/phase/stage_terms.hpp>
#include <spiral/astro/units.hpp>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include <array>
#include <iosfwd>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace spiral::problems {

enum class StateRep { cartesian, mee };
enum class MoonEphemeris { table_4_2, erfa };
enum class ManyRevObjective { mass, time };
const char* to_string(ManyRevObjective o);
const char* to_string(MoonEphemeris e);

// The smoothed eclipse model's settings (eq. 5.12): sharpness c_s (1/rad) and
// transition coefficient c_t, the Earth occulting the Sun.
struct EclipseSpec {
  bool enabled = false;
  double sharpness = 289.78;  // Table 5.2
  double transition = 1.0;
  int mesh_updates = 0;       // penumbra mesh updates after the solve (sec. 5.5, eclipse_mesh.hpp)
};
const char* to_string(StateRep s);
const char* to_string(geo::Anomaly a);
// "true", "eccentric" or "mean" (std::invalid_argument otherwise).
geo::Anomaly anomaly_from(const std::string& s);

struct ManyRevSpec {
  std::string name;
  StateRep state = StateRep::mee;
  geo::Anomaly anomaly = geo::Anomaly::eccentric;
  double revolutions = 0.0;      // N_rev; tau runs over [0, 2 pi N_rev] (backward: [0, -2 pi N_rev])
  // Backward in time (sec. 6.2.6): the stages run the anomaly down from the given state,
  // so the time falls, the mass grows while thrusting, and the mass objective minimizes
  // the mass at the far end (the transfer's true initial mass).
  bool backward = false;
  int stages_per_revolution = 24;
  int steps_per_stage = 1;       // fixed RK8 steps per stage
  double mass_kg = 0.0, thrust_n = 0.0, isp_s = 0.0;
  // The central body ("earth" or "mars", [central_body]; the frame and the Sun's orbit
  // follow it: sun_planetocentric) and its constants, here named for the Earth, the
  // chapter 4-5 body: Table 4.1 (J3, J4 EGM96-like, see geocentric.hpp) or Table 6.4.
  std::string central_body = "earth";
  double mu_earth_km3s2 = 398600.44;
  double r_earth_km = 6378.136;
  bool j2 = false, j3 = false, j4 = false, moon = false, sun = false;
  double J2 = 1.0826265e-3, J3 = -2.5327e-6, J4 = -1.6196e-6;
  double mu_moon_km3s2 = 4904.928372;
  Epoch epoch;                   // t = 0 (TDB)
  // The Moon's Kepler orbit: Table 4.2's elements at their epoch (ch. 4), or the
  // osculating orbit of ERFA's Moon at `epoch` (sec. 5.3.2).
  MoonEphemeris moon_ephemeris = MoonEphemeris::table_4_2;
  Epoch moon_elements_epoch{2451544.5, 0.0};  // Table 4.2: 2000-01-01 00:00:00 TDB
  // The Sun (Table 5.2): its gravity when `sun`, and the shadow model's light source;
  // always the osculating orbit of ERFA's Sun about the Earth at `epoch` (sec. 5.3.2).
  double mu_sun_km3s2 = 132712440018.0;
  double r_sun_km = 695500.0;
  // [sun] time: "physical" puts the Sun where it is at the state's time (earlier, backward
  // in time); "mirrored" where it is at epoch + |t|, the Kepler orbit run the other way.
  // The thesis' Mars transfer (sec. 6.2.6) reports beta angles from -33.48 deg at the
  // start to 23.59 deg at the end and an eclipse season mid-transfer: the Sun run forward
  // gives -33.50 deg and 23.5 deg (102 days on), the Sun run backward never nears 0 deg.
  bool sun_time_mirrored = false;
  // [eclipse]: the smoothed conical eclipse model (sec. 5.1-5.2), T_a = gamma_L T_max.
  EclipseSpec eclipse;
  // Initial orbit as MEE [p km, f, g, h, k, L rad] (eq. 4.25b) and the same
  // orbit in Cartesian [r km, v km/s] (eq. 4.25a); both are kept so that each
  // representation starts from the value written in the config.
  std::array<double, 6> initial_mee{};
  std::array<double, 6> initial_rv{};
  // GEO target (eq. 4.16b, 4.26a).
  double target_radius_km = 42164.169972;
  double target_velocity_kms = 0.0;  // IJK constraint; 0: circular sqrt(mu/r)
  // Or any target orbit in MEE [p km, f, g, h, k], the final longitude free (eq. 6.5c;
  // Case E), for the MEE state only. Empty: the GEO of target_radius_km.
  std::optional<std::array<double, 5>> target_mee;
  // Elements of target_mee left free ([target] free, e.g. h and k: the plane of sec.
  // 6.2.6): their constraint rows are identically zero. Order p, f, g, h, k.
  std::array<bool, 5> target_free{};
  // Scaling (eq. 4.17, 4.27): DU, TU = time_factor sqrt(DU^3/mu), FU = T_max, MU = FU TU^2/DU.
  double du_km = 42164.0;
  double time_factor = 10.0;
  // [path_constraints] (eq. 6.2-6.3): bounds on the osculating orbit of every stage.
  PathConstraints path;
  // [transfer] objective (sec. 5.3.3): "mass" maximizes the final mass (eq. 4.16a), "time"
  // minimizes the time of flight at the fixed number of revolutions. target_time_days
  // adds the constraint t_f = t_target (with the mass objective), to trade fuel against
  // time of flight at a fixed number of revolutions.
  ManyRevObjective objective = ManyRevObjective::mass;
  std::optional<double> target_time_days;
  // A refined mesh (sec. 5.5, eclipse_mesh.hpp): tau_0 = 0 < ... < tau_N = 2 pi N_rev and
  // one forced-coast flag per stage. Empty: N_rev x stages_per_revolution equal stages.
  // It is the anomaly travelled: backward in time the stages run over -mesh.
  std::vector<double> mesh;
  std::vector<char> forced_coast;

  // N_rev * stages_per_revolution (an integer, checked), or the refined mesh's stages.
  [[nodiscard]] int stages() const;
  void validate() const;             // std::invalid_argument naming the field
};

// The thesis' scaling: DU, TU, FU = T_max, MU (eq. 4.17, 4.27).
Units manyrev_units(const ManyRevSpec& s);

// Its stages are the Sundman model of the chosen representation (MeeSundman or
// CartesianSundman) with RSW spherical controls on an IntegratedPhase of spacing dtau;
// the representation (its model, conversions and GEO constraints) is chosen once, when
// the problem is built (manyrev.cpp, kRepresentations).
class ManyRevProblem final : public IntegratedPhase {
 public:
  // nc: the target orbit's constraints (eq. 4.16b, 4.26a, 6.5c); the problem has one
  // more, t_f - t_target, with a target time (num_constraints()).
  static constexpr int nx = 8, nu = 3, nc = 5;
  using State = Eigen::Matrix<double, nx, 1>;

  explicit ManyRevProblem(const ManyRevSpec& spec);

  [[nodiscard]] const ManyRevSpec& spec() const { return spec_; }
  [[nodiscard]] const Units& units() const { return units_; }
  [[nodiscard]] int stages() const { return n_; }
  [[nodiscard]] double dtau() const { return stage_spacing(); }  // the uniform mesh's spacing
  [[nodiscard]] double final_tau() const { return (spec_.backward ? -2.0 : 2.0) * M_PI * spec_.revolutions; }
  // The time of flight in days (|t_f - t_0|: t_f < 0 backward in time).
  [[nodiscard]] double time_of_flight_days(const State& xf) const { return std::abs(units_.time_days(xf[0])); }
  [[nodiscard]] const State& initial() const { return x0_; }
  [[nodiscard]] const geo::Perturbations& perturbations() const { return pert_; }
  [[nodiscard]] double mu() const { return mu_; }
  [[nodiscard]] double thrust() const { return thrust_; }
  [[nodiscard]] double exhaust_velocity() const { return c_; }
  // The Sundman-transformed Cartesian model of this problem (eq. 4.13): its
  // constants, anomaly and perturbations, whatever the state representation.
  [[nodiscard]] const geo::CartesianSundman& cartesian_model() const { return cart_; }
  // Position and velocity (nondimensional) of a state of this representation.
  void cartesian(const State& x, Eigen::Vector3d& r, Eigen::Vector3d& v) const;
  // psi of eq. 4.16b / 4.26a at a state (nondimensional).
  [[nodiscard]] Eigen::Matrix<double, nc, 1> terminal_constraints(const State& x) const;
  // A state of this representation from time, Cartesian r, v and mass (nondimensional).
  [[nodiscard]] State from_cartesian(double t, const Eigen::Vector3d& r, const Eigen::Vector3d& v, double m) const;

  int num_phases() const override { return 1; }
  [[nodiscard]] int num_constraints() const { return nc_; }
  ddp::PhaseDims dims(int) const override { return {nx, nu, 0, nc_, n_}; }
  void initial_state(int, const ddp::VectorXd& w, ddp::VectorExpansion& out, bool derivs) const override;
  void phase_objective(int, const ddp::VectorXd& y, ddp::ScalarExpansion& out, bool derivs) const override;
  void phase_constraints(int, const ddp::VectorXd& y, ddp::VectorExpansion& out, bool derivs) const override;

  // Energy-to-fuel continuation: with epsilon > 0 every stage adds
  //   L_k = -epsilon (T_max / c) T_k (1 - T_k) eta(x_k) dtau,
  // so that J = -m_f + sum L_k ~ (T_max/c) int [(1 - epsilon) T + epsilon T^2] dt
  // (epsilon = 1: the quadratic "energy" cost, smooth in the throttle;
  // epsilon = 0: the fuel-optimal problem of eq. 4.16a). eta(x_k) dtau is
  // the stage's duration to first order (eq. 4.6). Only a path to the
  // fuel-optimal problem: results are reported at epsilon = 0.
  void set_energy_homotopy(double epsilon);
  [[nodiscard]] double energy_homotopy() const { return energy_->epsilon(); }
  // Penalty continuation (PathConstraints::continuation): every path-constraint weight c
  // becomes s c. 1 is the problem as specified.
  void set_penalty_scale(double s);
  [[nodiscard]] double penalty_scale() const { return penalty_scale_; }
  bool has_stage_cost(int) const override { return stage_cost_.active(); }
  // The stage's running cost: the sum of the terms (stage_terms.hpp): the energy-to-fuel
  // homotopy, and the apsis penalties of [path_constraints] (eq. 6.2-6.3).
  [[nodiscard]] const ManyRevStageCost& stage_terms() const { return stage_cost_; }
  void stage_cost(int, int k, const ddp::VectorXd& x, const ddp::VectorXd& u, const ddp::VectorXd& w,
                  ddp::ScalarExpansion& out, bool derivs) const override;

 // A state representation: its model, its conversions to and from Cartesian and its
  // GEO constraints (manyrev.cpp).
  struct Representation;

 private:
  template <class Model> void add_stage_terms(const Model& eta_model);
  // Called by the Representation while the problem is built: the stages integrate
  // `model`, and the energy term takes eta(x) from it.
  template <class Model> void install_model(const Model& model);
  void constraints(const State& x, geo::Constraint5& psi, geo::ConstraintJac& J, geo::ConstraintHess& H) const;
  ManyRevSpec spec_;
  Units units_;
  geo::Perturbations pert_;
  geo::CartesianSundman cart_;
  std::shared_ptr<const Representation> rep_;
  double mu_ = 0.0, thrust_ = 0.0, c_ = 0.0;
  int n_ = 0;
  double r_target_ = 0.0, v_target_ = 0.0;
  int nc_ = nc;
  double t_target_ = 0.0;  // nondimensional, with a target time
  std::array<double, 5> mee_target_{};  // nondimensional p; GEO: [r_target, 0, 0, 0, 0]
  std::array<bool, 5> target_free_{};
  ManyRevStageCost stage_cost_;
  EnergyToFuelControl* energy_ = nullptr;  // a term of stage_cost_
  std::vector<PenaltyWeightControl*> penalty_weights_;  // terms of stage_cost_
  double penalty_scale_ = 1.0;
  State x0_;
};

// Solves `traj` once per epsilon of `energy_to_fuel` (empty: {0}) with the path
// penalties at the first factor of the problem's penalty continuation, then once per
// further factor at epsilon = 0; each solve is warm-started from the last one's controls
// and multipliers, and the problem is left at epsilon = 0 (fuel-optimal) and the
// weights as specified (factor 1). Returns the last solve's summary
// with iterations and seconds totalled over the steps. `log`, if given,
// receives a line per step; `observer` sees every iteration.
ddp::Summary solve_manyrev(ManyRevProblem& problem, const std::vector<double>& energy_to_fuel,
                           const ddp::Options& options, ddp::Trajectory& traj, ddp::Observer* observer = nullptr,
                           std::ostream* log = nullptr);

// ---------------------------------------------------------------------------
// Config (kind = "manyrev"): [problem], [spacecraft], [transfer], [earth],
// [perturbations], [moon], [sun], [eclipse], [initial_orbit], [target], [units],
// [path_constraints], [initial_guess], [solver], [continuation], [search]. See configs/gto_geo_*.toml
// and configs/leo_geo_*.toml.
struct ManyRevConfig {
  std::string source, text;
  ManyRevSpec spec;
  InitialGuessConfig initial_guess;
  // [initial_guess] pitch_law (guess.hpp): "constant", "decrease_inclination" or
  // "increase_inclination".
  std::string pitch_law = "constant";
  // The library's defaults, except that apsis bounds ([path_constraints]) make the
  // feedback gains bounded only where a stage's model is not convex
  // (ddp::Options::bound_convex_gains = false), before [solver] is read.
  ddp::Options solver;
  // [continuation] energy_to_fuel: epsilons of successive solves, ending at
  // 0; empty: one fuel-optimal solve.
  std::vector<double> energy_to_fuel;
  // [transfer] max_steps_per_stage: a converged solve that does not re-integrate (as
  // `spiral verify` judges it) is solved again from itself with twice the RK8 steps per
  // stage, up to this; steps_per_stage: never. As the rendezvous and CRTBP kinds.
  int max_steps_per_stage = 8;
  // [search]: `spiral search` hops in the number of revolutions (search_config.hpp).
  std::optional<ManyRevSearchOptions> search;
};
ManyRevConfig parse_manyrev_config(const ConfigDocument& doc);
ManyRevConfig parse_manyrev_config(std::string_view text, std::string source_name);
ManyRevConfig load_manyrev_config(const std::string& path);

// ---------------------------------------------------------------------------
// Solution files (format "spiral-manyrev-solution"): self-contained, with the
// spec, units, the state, Cartesian position/velocity, time and mass at every
// stage boundary and the controls of every stage.
nlohmann::json manyrev_solution_to_json(const ManyRevProblem& p, const ddp::PhaseTrajectory& t,
                                        const ddp::Summary& sum, const std::string& config_text);
ManyRevSpec manyrev_spec_from_json(const nlohmann::json& j, const std::string& source);
bool is_manyrev_solution(const nlohmann::json& j);
// Controls and multipliers of a solution for `p` (so a solution on another mesh, stage
// count or number of revolutions is resampled; see resample_manyrev_controls).
// The controls u (3 x n) of a trajectory whose stage boundaries are at the anomalies
// `tau` (n + 1, from its start), on p's stages: each stage of `p` takes the controls of
// the source stage holding the anomaly at the same phase in the orbit as its midpoint
// (equal mod 2 pi), in the source revolution nearest the proportional one. With the
// same span (a new mesh or stage count) that is the source stage at the same fraction
// of the span; with another number of revolutions, revolutions are dropped or repeated
// where the proportional map crosses a half revolution, and the thrust arcs keep their
// places about the apsides. A stage `p` forces to coast gets throttle 0.
Eigen::MatrixXd resample_manyrev_controls(const std::vector<double>& tau, const Eigen::MatrixXd& u,
                                          const ManyRevProblem& p);
ddp::PhaseTrajectory manyrev_guess_from_json(const nlohmann::json& j, const std::string& source,
                                             const ManyRevProblem& p);

// Two independent re-integrations of a solution's control schedule with the
// adaptive RK8(7), both in Cartesian coordinates with the solution's
// perturbations, so independent of the MEE representation and of the
// fixed-step discretization the solve used:
//  - anomaly: the Sundman-transformed equations (eq. 4.13) in tau, the
//    controls held over the solution's tau stages; the thesis' check (sec.
//    4.2.5, Fig. 4.5, Table 4.5: variable-step re-integration at rtol 1e-11).
//  - time: the untransformed equations in time, the controls held over the
//    solution's stage times. Stricter than the thesis: the schedule is then
//    tied to the clock instead of the orbit position, so a phase error moves
//    the thrust arcs; for trajectories with many low-perigee thrust arcs this
//    re-integration is ill-conditioned (its own error decreases slowly with
//    rtol) and may disagree where the anomaly-domain one agrees.
enum class VerifyDomain { anomaly, time };
const char* to_string(VerifyDomain d);

struct ManyRevVerifyReport {
  VerifyDomain domain = VerifyDomain::anomaly;
  double rtol = 0.0;
  long steps = 0;
  Eigen::Matrix<double, 5, 1> psi;  // true terminal constraints (nondimensional, the solve's units)
  double psi_norm = 0.0;
  double claimed_psi_norm = 0.0;
  double position_diff_km = 0.0;   // |r_f(adaptive) - r_f(solution)|
  double velocity_diff_kms = 0.0;
  double final_mass_kg = 0.0, claimed_final_mass_kg = 0.0;
  double tof_days = 0.0;           // of the re-integration (anomaly) or of the solution (time)
};
// The per-stage arrays of a solution file's "trajectory": N + 1 boundary values, N stage
// controls. SolutionError naming the file when one is missing, mistyped, or of another
// length than `stages` asks for.
struct ManyRevTrajectoryArrays {
  std::vector<double> t_days, throttle, alpha_rad, beta_rad, mass_kg;
  std::vector<std::array<double, 3>> r_km, v_kms;
};
ManyRevTrajectoryArrays read_manyrev_trajectory(const nlohmann::json& j, const std::string& source, int stages);

ManyRevVerifyReport verify_manyrev_solution(const nlohmann::json& j, const std::string& source, double rtol = 1e-11,
                                            VerifyDomain domain = VerifyDomain::anomaly);

}  // namespace spiral::problems
