// First iterates of the many-revolution kind (kinds/manyrev/guess.hpp).
#include <spiral/kinds/manyrev/guess.hpp>

#include <cmath>
#include <stdexcept>

namespace spiral::problems {

PitchLaw pitch_law_from(const std::string& s) {
  if (s == "constant") return PitchLaw::constant;
  if (s == "decrease_inclination") return PitchLaw::decrease_inclination;
  if (s == "increase_inclination") return PitchLaw::increase_inclination;
  throw std::invalid_argument("unknown pitch law '" + s + "'");
}

const char* to_string(PitchLaw l) {
  switch (l) {
    case PitchLaw::constant: return "constant";
    case PitchLaw::decrease_inclination: return "decrease_inclination";
    case PitchLaw::increase_inclination: return "increase_inclination";
  }
  return "?";
}

double argument_of_latitude(const Eigen::Vector3d& r, const Eigen::Vector3d& v) {
  const Eigen::Vector3d h = r.cross(v), w = h.normalized();
  Eigen::Vector3d n(-h.y(), h.x(), 0.0);  // e_z x h, towards the ascending node
  if (n.norm() <= 1e-14 * h.norm()) n = Eigen::Vector3d::UnitX();
  n.normalize();
  return std::atan2(w.dot(n.cross(r)), n.dot(r));
}

ddp::PhaseTrajectory manyrev_first_iterate(const ManyRevProblem& p, const InitialGuessConfig& ig, PitchLaw law) {
  const int N = p.stages();
  ddp::PhaseTrajectory g;
  g.u.resize(3, N);
  g.w.resize(0);
  g.lambda.setZero(p.num_constraints());
  const double yaw = ig.yaw_deg * M_PI / 180.0, pitch = ig.pitch_deg * M_PI / 180.0;
  ddp::VectorXd x = p.initial(), xn(ManyRevProblem::nx), u(3);
  for (int k = 0; k < N; ++k) {
    double beta = pitch;
    if (law != PitchLaw::constant) {
      Eigen::Vector3d r, v;
      p.cartesian(x, r, v);
      // d i/dt = r cos(u) F_w / h (Gauss): |F_w| largest with the sign of -cos u (or +).
      const double s = std::cos(argument_of_latitude(r, v)) >= 0.0 ? 1.0 : -1.0;
      beta = (law == PitchLaw::decrease_inclination ? -s : s) * 0.5 * M_PI;
    }
    u << (p.forced_coast(k) ? 0.0 : ig.throttle), yaw, beta;
    g.u.col(k) = u;
    if (law != PitchLaw::constant && k + 1 < N) {
      p.transition(0, k, x, u, g.w, xn);
      if (!xn.allFinite())
        throw std::runtime_error("manyrev_first_iterate: the first iterate's trajectory is not finite at stage " +
                                 std::to_string(k + 1));
      x = xn;
    }
  }
  return g;
}

}  // namespace spiral::problems
