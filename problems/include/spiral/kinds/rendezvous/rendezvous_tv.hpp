// Heliocentric rendezvous with variable departure and arrival times (thesis
// sec. 3.9.1): static parameters w = [t0, tf] (TU from a reference epoch),
// accordion mesh (eq. 3.48) through TimeScaledStage, boundary states that
// follow the ERFA ephemeris as the dates move:
//   x_0 = Gamma(w) = [r_dep(t0), v_dep(t0), 1]                    (eq. 3.6)
//   phi = -m_f,  psi = [r_f - r_arr(tf); v_f - v_arr(tf)]          (eq. 3.47)
// or, for a minimum-time transfer, phi = (tf - t0) / 2 pi (years) with the same psi.
// with the t0/tf derivatives of Gamma and psi from the ephemeris' velocity,
// acceleration and jerk (eq. 3.49-3.50 arise from the chained STMs).
#pragma once

#include <spiral/ddp/problem.hpp>
#include <spiral/astro/ephemeris.hpp>
#include <spiral/dynamics/heliocentric.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/phase/integrated_phase.hpp>
#include <spiral/astro/units.hpp>

namespace spiral::problems {

// What the transfer optimizes: the final mass (phi = -m_f, eq. 3.47) or the time of
// flight in years (phi = (tf - t0) / 2 pi, TU = year / 2 pi), O(1) like -m_f.
enum class VariableTimeObjective { final_mass, time_of_flight };

struct VariableTimeSpec {
  double mass_kg = 1000.0;
  double thrust_n = 0.5;
  double isp_s = 2000.0;
  double mu_sun_km3s2 = 1.32712440018e11;
  int stages = 40;
  int steps_per_stage = 1;
  std::string departure_body = "emb";
  std::string arrival_body = "mars";
  Epoch reference;  // t = 0 of the nondimensional time
  // Box bounds on the dates, as TDB epochs.
  Epoch t0_min, t0_max, tf_min, tf_max;
  double tof_min_days = 1.0, tof_max_days = 1e4;  // checked on results, not a DDP bound
  VariableTimeObjective objective = VariableTimeObjective::final_mass;
};

// The minimum-time problem of a rendezvous config with `[transfer] objective = "time"`:
// t0 fixed at the departure epoch (equal bounds), tf in [t0 + 1 d, t0 + tof_max_days];
// both boundaries follow their bodies' ephemerides.
VariableTimeSpec make_min_time_spec(const RendezvousConfig& cfg);

// Its stages are TimeScaledStage<HeliocentricThrust> (inputs [u, t0, tf]) with RSW
// spherical controls on an IntegratedPhase of unit spacing (stage k is s in [k, k+1]).
class VariableTimeRendezvousProblem final : public IntegratedPhase {
 public:
  static constexpr int nx = 7, nu = 3, nw = 2, nc = 6;
  explicit VariableTimeRendezvousProblem(const VariableTimeSpec& spec);

  [[nodiscard]] const VariableTimeSpec& spec() const { return spec_; }
  [[nodiscard]] const Units& units() const { return units_; }
  // Nondimensional time (TU since spec().reference) <-> TDB epoch.
  [[nodiscard]] double time_nd(const Epoch& e) const;
  [[nodiscard]] Epoch epoch_of(double t_nd) const;

  int num_phases() const override { return 1; }
  ddp::PhaseDims dims(int) const override { return {nx, nu, nw, nc, spec_.stages}; }
  void initial_state(int, const ddp::VectorXd& w, ddp::VectorExpansion& out, bool derivs) const override;
  void phase_objective(int, const ddp::VectorXd& y, ddp::ScalarExpansion& out, bool derivs) const override;
  void phase_constraints(int, const ddp::VectorXd& y, ddp::VectorExpansion& out, bool derivs) const override;
  void parameter_bounds(int, Eigen::Ref<ddp::VectorXd> lo, Eigen::Ref<ddp::VectorXd> hi) const override;

  // The equivalent fixed-date problem at dates w (for JSON output and `spiral verify`).
  [[nodiscard]] RendezvousSpec fixed_spec(const ddp::VectorXd& w) const;

 private:
  VariableTimeSpec spec_;
  Units units_;
};

}  // namespace spiral::problems
