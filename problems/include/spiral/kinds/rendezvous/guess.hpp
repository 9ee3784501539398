// A first iterate for a fixed-time heliocentric rendezvous that winds a chosen
// number of revolutions, and the swept heliocentric angle that counts them.
//
// The solver single-shoots (the stage controls are the decision variables, the
// states follow from them), so the iterate is a control history: thrust along
// (or against) the velocity, throttle a(s) = clamp(c0 - c1 s, -1, 1) of the
// normalised time s = 2 t / t_f - 1 (a < 0: against the velocity), no
// out-of-plane thrust. The mean c0 sets the final orbital energy and the tilt
// c1 the timing: c1 > 0 raises the orbit first and lowers it later, so the
// spacecraft sweeps less angle to the same final orbit. Two nested root
// searches (sampled, then the sign change nearest c = 0 refined by regula
// falsi) pick (c0, c1) so that at t_f
//   v^2/2 - mu/r = E_T  and  theta = 2 pi N + theta_T,
// where theta is the angle swept about the angular momentum of the departure
// orbit, theta_T in [0, 2 pi) the angle from the departure to the target
// position about the same axis and E_T the target's energy (the energy, not the
// radius: it grows with c0, where the radius also depends on the phase of the
// eccentricity the stage-wise constant yaw leaves). Yaw and pitch are those of
// eq. 2.10-2.11 (yaw alpha = atan2(v_r, v_s) points the thrust along the
// velocity), evaluated at the start of each stage; the states are propagated
// with the problem's own fixed-step RK8 stages, so the solver's first forward
// pass reproduces them. Members that spiral so deep that a stage spans a large
// part of an orbit are discarded (their RK8 error, not the thrust, would set the
// energy). Measured: 0.25 s for TOPS P1 (40 stages of 4 RK8 steps).
#pragma once

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace spiral::problems {

// Angle swept by the positions r.col(0), r.col(1), ... about the unit vector
// `axis` (positive counter-clockwise about it), accumulated column to column, of
// their projections on the plane normal to `axis`.
// Each step must sweep less than half a revolution, which holds for any stage
// shorter than half an orbital period.
double swept_angle(const Eigen::Ref<const Eigen::Matrix3Xd>& r, const Eigen::Vector3d& axis);

// Angle from `from` to `to` about the unit vector `axis`, in [0, 2 pi).
double angle_about(const Eigen::Vector3d& from, const Eigen::Vector3d& to, const Eigen::Vector3d& axis);

// Unit angular momentum of the departure orbit: the axis revolutions are counted about.
Eigen::Vector3d departure_normal(const RendezvousProblem& problem);

// Revolutions of a rendezvous trajectory (its states, nx x (N+1)): the angle
// swept about departure_normal() over 2 pi.
double trajectory_revolutions(const RendezvousProblem& problem, const Eigen::Ref<const Eigen::MatrixXd>& x);

struct RevolutionGuess {
  ddp::PhaseTrajectory trajectory;  // controls, propagated states, zero multipliers
  double mean_throttle = 0.0;       // c0
  double throttle_tilt = 0.0;       // c1
  double swept_angle_rad = 0.0;     // at t_f, of the propagated iterate
  double target_angle_rad = 0.0;    // 2 pi N + theta_T
  double semi_major_axis_au = 0.0;         // osculating, at t_f
  double target_semi_major_axis_au = 0.0;  // of the target state
  // Whether both conditions hold (angle to 1e-6 rad, energy to 1e-6 relative);
  // when the family cannot reach them, the closest member is returned instead.
  bool matched = false;
};

// The iterate above for `revolutions` >= 0 complete revolutions beyond theta_T.
// Throws std::invalid_argument for a negative count.
RevolutionGuess revolution_guess(const RendezvousProblem& problem, int revolutions);

}  // namespace spiral::problems
