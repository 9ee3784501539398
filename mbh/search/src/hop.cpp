// The date search's hop (hop.hpp).
#include "spiral/search/hop.hpp"

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace spiral::search {

namespace dd = spiral::ddp;
namespace sp = spiral::problems;
using json = nlohmann::json;

namespace {

mbh::LocalResult solve_hop(const HopSolver& h, const mbh::Candidate& c) {
  mbh::LocalResult r;
  r.x = c.x;
  StopObserver observer(h.stop);
  const HopPayload* in = c.payload ? payload_of(c) : h.fallback.get();
  const auto& p = *h.problem;
  Eigen::VectorXd x = c.x;
  const double tof = x[1] - x[0];
  if (!(tof >= h.tof_min)) x[1] = x[0] + h.tof_min;
  else if (tof > h.tof_max) x[1] = x[0] + h.tof_max;

  auto out = std::make_shared<HopPayload>();
  out->traj = in->traj;
  out->traj[0].w = w_of_days(p, x);
  dd::Summary s;
  {
    dd::Solver solver(p, h.solver);
    s = solver.solve(out->traj, &observer);
  }
  // A time of flight outside [tof_min, tof_max] (converged or not): solve again from
  // there in a small box around its t0 in which every point has an admissible time of
  // flight (the bound becomes active).
  {
    const Eigen::VectorXd xr = days_of_w(p, out->traj[0].w);
    const double tof_r = xr[1] - xr[0];
    if (xr.allFinite() && out->traj[0].u.allFinite() && (tof_r < h.tof_min || tof_r > h.tof_max)) {
      const double a = std::min(1.0, 0.25 * (h.tof_max - h.tof_min));
      const double t0_lo = std::max(0.0, xr[0] - a), t0_hi = std::min(h.span, xr[0] + a);
      const double tf_lo = t0_hi + h.tof_min, tf_hi = t0_lo + h.tof_max;
      sp::VariableTimeSpec sub = p.spec();
      sub.t0_min = sub.reference.plus_days(t0_lo);
      sub.t0_max = sub.reference.plus_days(t0_hi);
      sub.tf_min = sub.reference.plus_days(tf_lo);
      sub.tf_max = sub.reference.plus_days(tf_hi);
      const sp::VariableTimeRendezvousProblem boxed(sub);
      Eigen::VectorXd xs(2);
      xs[0] = std::clamp(xr[0], t0_lo, t0_hi);
      xs[1] = std::clamp(xr[1], tf_lo, tf_hi);
      out->traj[0].w = w_of_days(p, xs);
      dd::Solver solver(boxed, h.solver);
      dd::Summary s2 = solver.solve(out->traj, &observer);
      s2.iterations += s.iterations;
      s2.total_seconds += s.total_seconds;
      s = std::move(s2);
    }
  }
  const dd::PhaseTrajectory& t = out->traj[0];
  r.x = days_of_w(p, t.w);
  r.objective = s.objective;
  r.constraint_norm = s.constraint_norm;
  r.iterations = s.iterations;
  r.seconds = s.total_seconds;
  const double tof_days = r.x[1] - r.x[0];
  bool ok = s.converged() && std::isfinite(s.objective) && std::isfinite(s.constraint_norm) &&
            s.constraint_norm <= h.solver.feasibility_tolerance && t.x.allFinite() && t.u.allFinite() &&
            t.w.allFinite() && tof_days >= h.tof_min - 1e-9 && tof_days <= h.tof_max + 1e-9;
  if (ok) {
    try {
      const sp::RendezvousProblem fixed(p.fixed_spec(t.w));
      // The config text is stored once, with the run; `spiral archive export` puts it back.
      json j = sp::solution_to_json(fixed, t, s, h.config_text);
      j.erase("config");
      const sp::VerifyReport rep = sp::verify_solution(j, "search hop", 1e-12);
      if (h.trace)
        fmt::print(stderr, "  verify: miss {:.3f} km, {:.4f} mm/s\n", rep.position_miss_km, rep.velocity_miss_kms * 1e6);
      ok = rep.position_miss_km < sp::kVerifyMaxPositionKm && rep.velocity_miss_kms * 1e6 < sp::kVerifyMaxVelocityMms &&
           std::isfinite(rep.final_mass_kg);
      j["verification"] = {{"rtol", rep.rtol},
                           {"position_miss_km", rep.position_miss_km},
                           {"velocity_miss_kms", rep.velocity_miss_kms},
                           {"final_mass_kg", rep.final_mass_kg}};
      if (ok) {
        out->final_mass_kg = j["final_mass_kg"].get<double>();
        out->t0_jd = fixed.spec().departure.jd();
        out->tf_jd = p.epoch_of(t.w[1]).jd();
        out->tof_days = fixed.spec().tof_days;
        out->solution_json = j.dump();
        ok = std::isfinite(out->final_mass_kg);
      }
    } catch (const sp::SolutionError&) {
      ok = false;  // a solution the verifier cannot read is not verified; anything else is an error
    } catch (const sp::EphemerisError&) {
      ok = false;
    }
  }
  out->feasible = ok;
  r.feasible = ok;
  if (h.trace)
    fmt::print(stderr, "  solve [{:.2f}, {:.2f}] -> [{:.2f}, {:.2f}] d: {} after {} it, ||psi|| {:.3e}, J {:.6f}, {}\n",
               c.x[0], c.x[1], r.x[0], r.x[1], dd::to_string(s.termination), s.iterations, s.constraint_norm,
               s.objective, ok ? "feasible" : "infeasible");
  r.payload = out;
  return r;
}

}  // namespace

const HopPayload* payload_of(const mbh::Candidate& c) { return static_cast<const HopPayload*>(c.payload.get()); }
const HopPayload* payload_of(const mbh::LocalResult& r) { return static_cast<const HopPayload*>(r.payload.get()); }

Eigen::VectorXd w_of_days(const sp::VariableTimeRendezvousProblem& p, const Eigen::VectorXd& days) {
  Eigen::VectorXd w(2);
  for (int i = 0; i < 2; ++i) w[i] = p.time_nd(p.spec().reference.plus_days(days[i]));
  return w;
}

Eigen::VectorXd days_of_w(const sp::VariableTimeRendezvousProblem& p, const Eigen::VectorXd& w) {
  Eigen::VectorXd x(2);
  for (int i = 0; i < 2; ++i) x[i] = p.epoch_of(w[i]).days_since(p.spec().reference);
  return x;
}

dd::Trajectory trajectory_from_json(const sp::VariableTimeRendezvousProblem& p, const json& j,
                                    const std::string& source, const Eigen::VectorXd& w) {
  const sp::RendezvousProblem fixed(p.fixed_spec(w));
  const dd::PhaseTrajectory g = sp::guess_from_json(j, source, fixed);
  dd::Trajectory traj = dd::make_trajectory(p, {Eigen::VectorXd::Zero(3)}, {w});
  traj[0].u = g.u;
  traj[0].lambda = g.lambda;
  return traj;
}

mbh::LocalResult HopSolver::operator()(const mbh::Candidate& c) const {
  try {
    if (!(stop && stop())) return solve_hop(*this, c);
  } catch (const SolveAbandoned&) {
  }
  mbh::LocalResult r;
  r.x = c.x;
  r.iterations = -1;
  return r;
}

}  // namespace spiral::search
