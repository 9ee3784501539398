// First iterates of the many-revolution kind: constant controls, or an out-of-plane
// steering law along the orbit (thesis sec. 6.1: the Case E first iterate is ballistic
// with beta_k = -sgn[cos(omega + nu)] pi/2, which maximizes the rate of decrease of the
// inclination, di/dt < 0, with respect to beta).
#pragma once

#include <spiral/io/config.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>

#include <string>

namespace spiral::problems {

// [initial_guess] pitch_law: "constant" (pitch_deg on every stage), "decrease_inclination"
// (beta = -sgn[cos u] pi/2) or "increase_inclination" (beta = +sgn[cos u] pi/2), u = omega
// + nu the argument of latitude of the stage's initial state.
enum class PitchLaw { constant, decrease_inclination, increase_inclination };
PitchLaw pitch_law_from(const std::string& s);  // std::invalid_argument for another name
const char* to_string(PitchLaw l);

// The argument of latitude u = omega + nu of a position and velocity (radians): the angle
// from the ascending node to r about h; for an equatorial orbit from the x axis.
double argument_of_latitude(const Eigen::Vector3d& r, const Eigen::Vector3d& v);

// Controls [throttle, yaw, pitch] for every stage of p, the pitch from `law` evaluated on
// the first iterate's own trajectory (propagated stage by stage with these controls).
ddp::PhaseTrajectory manyrev_first_iterate(const ManyRevProblem& p, const InitialGuessConfig& ig, PitchLaw law);

}  // namespace spiral::problems
