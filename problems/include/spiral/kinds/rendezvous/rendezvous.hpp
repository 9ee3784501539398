// Heliocentric low-thrust rendezvous (thesis sec. 3.9): from a departure state
// to a target's state after the time of flight, maximizing final mass,
//   phi = -m_f,   psi = [r_f - r_T; v_f - v_T]                     (eq. 3.47)
// with two-body dynamics and RSW spherical thrust control (eq. 2.3, 2.10-2.11),
// N equal-time stages integrated by fixed-step RK8 (sec. 3.9).
#pragma once

#include <spiral/ddp/problem.hpp>
#include <spiral/kinds/rendezvous/config.hpp>
#include <spiral/dynamics/heliocentric.hpp>
#include <spiral/phase/integrated_phase.hpp>
#include <spiral/astro/units.hpp>

#include <Eigen/Core>

namespace spiral::problems {

using Vec6 = Eigen::Matrix<double, 6, 1>;

// Everything needed to rebuild the problem without the config, in SI-like units.
struct RendezvousSpec {
  double mass_kg = 1000.0;
  double thrust_n = 0.5;
  double isp_s = 2000.0;
  double mu_sun_km3s2 = 1.32712440018e11;
  Epoch departure;                 // TDB
  double tof_days = 0.0;
  int stages = 40;
  int steps_per_stage = 2;
  Vec6 departure_state_km;         // [r km, v km/s], heliocentric ecliptic J2000
  Vec6 arrival_state_km;
  std::string departure_body, arrival_body;  // labels
};

// Resolves the config's boundaries (explicit states, else ERFA ephemerides).
RendezvousSpec make_rendezvous_spec(const RendezvousConfig& cfg);

// Its stages are HeliocentricThrust with RSW spherical controls on an IntegratedPhase.
class RendezvousProblem final : public IntegratedPhase {
 public:
  static constexpr int nx = 7, nu = 3, nc = 6;

  explicit RendezvousProblem(const RendezvousSpec& spec);

  [[nodiscard]] const RendezvousSpec& spec() const { return spec_; }
  [[nodiscard]] const Units& units() const { return units_; }
  [[nodiscard]] const HeliocentricThrust& model() const { return model_; }
  [[nodiscard]] double stage_duration_nd() const { return stage_spacing(); }  // TU; t = 0 at departure
  [[nodiscard]] const Vec6& departure_nd() const { return x0_; }
  [[nodiscard]] const Vec6& arrival_nd() const { return xf_; }

  int num_phases() const override { return 1; }
  ddp::PhaseDims dims(int) const override { return {nx, nu, 0, nc, spec_.stages}; }
  void initial_state(int, const ddp::VectorXd& w, ddp::VectorExpansion& out, bool derivs) const override;
  void phase_objective(int, const ddp::VectorXd& y, ddp::ScalarExpansion& out, bool derivs) const override;
  void phase_constraints(int, const ddp::VectorXd& y, ddp::VectorExpansion& out, bool derivs) const override;

 private:
  RendezvousSpec spec_;
  Units units_;
  HeliocentricThrust model_;
  Vec6 x0_, xf_;    // nondimensional boundary states
};

}  // namespace spiral::problems
