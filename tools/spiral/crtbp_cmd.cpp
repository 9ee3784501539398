// `spiral solve` for CRTBP configs (see crtbp_cmd.hpp): a DDP solve from the first
// iterate and, while the converged solution does not re-integrate (adaptive RK8(7) at
// rtol 1e-12 to the solve's ||psi|| tolerance, kCrtbpSolveMaxPsi), a solve from it with
// twice the RK8 steps per stage, up to transfer.max_steps_per_stage; a single-phase
// cold start that no attempt solves is sequenced from a coarser mesh (solve_cold), and a
// cold start that nothing solves is solved once more through the energy-to-fuel
// continuation (with_energy_fallback).
#include "crtbp_cmd.hpp"

#include "search.hpp"

#include <spiral/ddp/solver.hpp>
#include <spiral/io/json.hpp>
#include <spiral/io/memory.hpp>
#include <spiral/kinds/crtbp/crtbp.hpp>
#include <spiral/kinds/crtbp/multi_phase.hpp>
#include <spiral/kinds/crtbp/solution.hpp>

#include <fmt/core.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>

namespace sp = spiral::problems;
namespace dd = spiral::ddp;

namespace spiral::tool {

namespace {

// The attempts of a solve: [solver], then, if it does not converge and re-integrate,
// the [portfolio] entries in turn (kinds/crtbp/crtbp.hpp, crtbp_builtin_portfolio),
// each from the config's first iterate.
std::vector<sp::PortfolioEntry> attempts(const sp::CrtbpConfig& cfg) {
  std::vector<sp::PortfolioEntry> out{{"solver", cfg.solver}};
  if (cfg.portfolio.enabled)
    for (const auto& e : cfg.portfolio.entries) out.push_back(e);
  return out;
}

// A message of a solve, unless args.silent (a search's solves print their own rows).
template <class... T>
void say(const SolveArgs& args, fmt::format_string<T...> f, T&&... a) {
  if (args.silent) return;
  fmt::print(f, std::forward<T>(a)...);
}

// The observer of every DDP solve: the caller's (a search's stop), else the iteration
// table unless --quiet.
dd::Observer* observer_of(const SolveArgs& args, dd::TablePrinter& printer) {
  return args.observer ? args.observer : args.quiet ? nullptr : &printer;
}

void announce(const SolveArgs& args, const std::vector<sp::PortfolioEntry>& entries, std::size_t a) {
  say(args, "attempt {} of {}: [portfolio] {} from the first iterate (the settings before did not converge and "
      "re-integrate)\n", a + 1, entries.size(), entries[a].name);
  std::fflush(stdout);
}

struct SolveResult {
  dd::Summary summary;  // of the last solve, iterations and seconds summed over all
  nlohmann::json solution;
  sp::CrtbpVerifyReport verify;
  bool verified = false;
};

int rank(const SolveResult& r) { return r.summary.converged() ? (r.verified ? 2 : 1) : 0; }

// Whether `a` is the better outcome of two solves of one transfer: the higher rank
// (converged and re-integrating, converged, neither); of two that did not converge, the
// one nearer a solution: within the re-integration gate on ||psi|| and lighter in
// objective (heavier at arrival), or else with the smaller ||psi||. Equal ranks that
// converged are not better (callers keep the earlier or the later as they state). Why:
// an attempt that ran to its iteration limit at ||psi|| 4e-9 and 997.46 kg was replaced
// by a later attempt's restart from the first iterate that ended at 997.41 kg (DADDy's
// Lyapunov case with a tight optimality tolerance); the file a user gets back should be
// the iterate nearest a solution, to re-solve from.
bool better(const SolveResult& a, const SolveResult& b) {
  if (rank(a) != rank(b)) return rank(a) > rank(b);
  if (rank(a) > 0) return false;
  const double pa = a.summary.constraint_norm, pb = b.summary.constraint_norm;
  const bool fa = pa <= kCrtbpSolveMaxPsi, fb = pb <= kCrtbpSolveMaxPsi;
  if (fa != fb) return fa;
  if (fa) return a.summary.objective < b.summary.objective;
  return pa < pb;
}

// The attempts (attempts()), each from `first`: a DDP solve, then while it converged
// and does not re-integrate a solve from it with twice the RK8 steps (up to
// transfer.max_steps_per_stage), and with Cartesian thrust one solve per further mass
// leak. With [continuation] energy_to_fuel, each attempt first solves at each epsilon
// before the last (0) in turn, each from the one before (an unconverged step still gives
// the next its start; only the fuel-optimal solves decide the outcome).
// `to_json(problem, trajectory, summary)` writes the solution file's JSON. The first
// attempt that converges and re-integrates ends it; else the best of them (better(), the
// earliest on a tie), with the iterations and seconds of all.
template <class Problem, class ToJson>
SolveResult solve_attempts(const sp::CrtbpConfig& cfg0, const dd::Trajectory& first, const ToJson& to_json,
                           const SolveArgs& args, dd::TablePrinter& printer) {
  SolveResult r, best;
  std::size_t best_attempt = 0;
  int iterations = 0;
  double seconds = 0.0;
  const auto entries = attempts(cfg0);
  for (std::size_t a = 0; a < entries.size(); ++a) {
    if (a > 0) announce(args, entries, a);
    sp::CrtbpConfig cfg = cfg0;
    dd::Trajectory traj = first;
    const std::size_t steps = cfg.energy_to_fuel.size();
    for (std::size_t e = 0; e + 1 < steps; ++e) {
      sp::CrtbpSpec at = cfg.spec;
      at.energy_homotopy = cfg.energy_to_fuel[e];
      say(args, "continuation {}/{}: epsilon = {} (energy-to-fuel homotopy)\n", e + 1, steps, at.energy_homotopy);
      std::fflush(stdout);
      const Problem hp(at);
      dd::Solver solver(hp, entries[a].options);
      const dd::Summary su = solver.solve(traj, observer_of(args, printer));
      iterations += su.iterations;
      seconds += su.total_seconds;
      const auto& last = traj.back().x;
      say(args, "  step {}: final mass {:.4f} kg, ||psi|| {:.3e}, {} iterations, {:.1f} s ({})\n", e + 1,
          last(6, last.cols() - 1) * at.mass_kg, su.constraint_norm, su.iterations, su.total_seconds,
          dd::to_string(su.termination));
    }
    if (steps > 1) {
      say(args, "continuation {}/{}: epsilon = 0 (fuel-optimal)\n", steps, steps);
      std::fflush(stdout);
    }
    auto problem = std::make_unique<Problem>(cfg.spec);
    r.verified = false;
    std::size_t leak = 0;  // index into cfg.mass_leaks
    dd::Options opt = entries[a].options;
    for (;;) {
      dd::Solver solver(*problem, opt);
      r.summary = solver.solve(traj, observer_of(args, printer));
      // The solves below start from this solution on the same transfer (a smaller mass
      // leak, more RK8 steps): they resume its penalty (ddp::resumed_options), which
      // holds its constraints while the problem changes a little. The heteroclinic
      // Lyapunov transfer (sec. 7.3.4) so reaches 1999.9973 kg in 1193 iterations, where
      // restarting at the configured penalty gave 1999.9919 kg in 2971 (CHANGELOG.md).
      opt = dd::resumed_options(opt, r.summary);
      iterations += r.summary.iterations;
      seconds += r.summary.total_seconds;
      r.summary.iterations = iterations;
      r.summary.total_seconds = seconds;
      r.solution = to_json(*problem, traj, r.summary);
      if (!r.summary.converged()) break;
      r.verify = sp::verify_crtbp_solution(r.solution, args.output_path, kCrtbpSolveRtol);
      r.verified = reintegrates(r.verify);
      const int steps = problem->spec().steps_per_stage;
      if (r.verified || 2 * steps > cfg.max_steps_per_stage) {
        // Cartesian thrust: the next mass leak eps_T from this solution (sec. 7.3.4).
        if (leak + 1 >= cfg.mass_leaks.size() || !cfg.spec.cartesian()) break;
        cfg.spec.mass_leak = cfg.mass_leaks[++leak];
        say(args, "mass leak eps_T {:.0e}: {:.6f} kg; solving again from this solution with eps_T {:.0e}\n",
            cfg.mass_leaks[leak - 1], r.solution["final_mass_kg"].get<double>(), cfg.spec.mass_leak);
        problem = std::make_unique<Problem>(cfg.spec);
        continue;
      }
      say(args, "re-integration: ||psi|| {:.3e} above {:.0e} with {} RK8 steps per stage: solving again from this "
          "solution with {} (transfer.max_steps_per_stage = {})\n",
          r.verify.psi_norm, kCrtbpSolveMaxPsi, steps, 2 * steps, cfg.max_steps_per_stage);
      cfg.spec.steps_per_stage = 2 * steps;
      problem = std::make_unique<Problem>(cfg.spec);
    }
    if (r.summary.converged() && r.verified) return r;
    if (a == 0 || better(r, best)) {
      best = std::move(r);
      best_attempt = a;
    }
  }
  if (entries.size() > 1) {
    say(args, "no attempt converged and re-integrated: keeping attempt {} ({}): {:.4f} kg, ||psi|| {:.3e}, {}\n",
        best_attempt + 1, entries[best_attempt].name, best.solution["final_mass_kg"].get<double>(),
        best.summary.constraint_norm, dd::to_string(best.summary.termination));
    std::fflush(stdout);
  }
  best.summary.iterations = iterations;
  best.summary.total_seconds = seconds;
  best.solution["summary"] = sp::summary_to_json(best.summary);
  return best;
}

// A single-phase first iterate from a solution file `sol` on `spec`'s transfer (its
// stages, control set): its controls and multipliers, and w (initial_parameters) at the
// t_f and tau it found.
dd::PhaseTrajectory guess_at_solution(const sp::CrtbpSpec& spec, const nlohmann::json& sol, const std::string& src) {
  sp::CrtbpSpec at = spec;
  at.tof_days = sol["tof_days"].get<double>();
  at.arrival_phase_days = sol["arrival"]["phase_days"].get<double>();
  return sp::crtbp_guess_from_json(sol, src, sp::CrtbpTransferProblem(at));
}

// `r` with the iterations and seconds of `other` (a solve whose result is not kept) added.
SolveResult& add_effort(SolveResult& r, const SolveResult& other) {
  r.summary.iterations += other.summary.iterations;
  r.summary.total_seconds += other.summary.total_seconds;
  r.solution["summary"] = sp::summary_to_json(r.summary);
  return r;
}

// Of a solve's result and its fallback's, the fallback's if better() (else the first),
// with the iterations and seconds of both.
SolveResult keep_better(SolveResult res, SolveResult fb) {
  if (better(fb, res)) return std::move(add_effort(fb, res));
  return std::move(add_effort(res, fb));
}

// `cfg` set up to solve from the solution `sol`: its control set, and no continuation
// (a start from a solution does not go through the energy-to-fuel steps again).
sp::CrtbpConfig config_from_solution(sp::CrtbpConfig cfg, const nlohmann::json& sol) {
  cfg.spec.set_control(sol.value("control", std::string("rsw")));
  cfg.energy_to_fuel.clear();
  return cfg;
}

// The last resort of a cold start (the config's first iterate) that nothing solved: when
// the config has no [continuation], its throttle controls and the portfolio on, the
// whole solve (`solve`, a callable taking the config) once more with the energy-to-fuel
// continuation epsilon = 1, 0 (CrtbpConfig::energy_to_fuel). The better of the two
// results (better(), the first on a tie), with the iterations and seconds of both. Why
// (CHANGELOG.md): not as the default, which it is not better as (16 cold starts:
// heavier once, lighter nine times), but where every attempt fails: the thesis'
// two-phase halo at its own durations ends not re-integrating (||psi|| 2e-3) with the
// attempts and converges through the continuation (1967.43 kg).
template <class Solve>
SolveResult with_energy_fallback(const sp::CrtbpConfig& cfg, SolveResult res, const Solve& solve,
                                 const SolveArgs& args) {
  if (rank(res) == 2 || !cfg.energy_to_fuel.empty() || cfg.spec.cartesian() || !cfg.portfolio.enabled) return res;
  say(args, "energy-to-fuel continuation: no attempt converged and re-integrated; solving again from the first "
      "iterate through epsilon = 1, 0 ([continuation] energy_to_fuel; [portfolio] enabled = false turns this "
      "off)\n");
  std::fflush(stdout);
  sp::CrtbpConfig ce = cfg;
  ce.energy_to_fuel = {1.0, 0.0};
  return keep_better(std::move(res), solve(ce));
}

// Whether the config's first iterate coasts on every stage (of every phase): then it is
// the same whichever frame its angles are read in.
bool coasting_first_iterate(const sp::CrtbpConfig& cfg) {
  if (cfg.spec.phases.empty()) return cfg.initial_guess.throttle == 0.0;
  for (const auto& p : cfg.spec.phases)
    if (p.throttle != 0.0) return false;
  return true;
}

// The last resort of a cold start with RSW angles that nothing solved, the energy-to-fuel
// fallback included: the whole solve (`solve`, a callable taking the config) once more
// with the thrust angles in the synodic frame (transfer.control = "synodic"), when the
// first iterate coasts (the same iterate in either frame) and the portfolio is on. The
// better of the two results (better(), the first on a tie); a synodic solution file says
// so in its "control". Why (CHANGELOG.md): the RSW frame about the Moon (eq. 2.10-2.11)
// turns with r2 x v and is singular where that vanishes; through a close or radial lunar
// passage the thrust direction of fixed angles then swings with the state, the closed-loop
// forward pass departs from its quadratic model at any trust-region radius, and the solve
// stalls at the minimum radius. On tools/bench/crtbp_robustness.sh's 30 generated
// transfers the RSW cold starts converged on 12 and stalled on 10 (8 of the 10 planar
// Lyapunov ones); synodic angles converged on 16, 5 of them where RSW had stalled, and
// on every RSW success but one. A transfer RSW angles solve is solved exactly as before.
template <class Solve>
SolveResult with_synodic_fallback(const sp::CrtbpConfig& cfg, SolveResult res, const Solve& solve,
                                  const SolveArgs& args, bool allowed) {
  if (!allowed || rank(res) == 2 || cfg.spec.control != sp::CrtbpControl::rsw || !cfg.portfolio.enabled ||
      !coasting_first_iterate(cfg))
    return res;
  say(args, "synodic angles: nothing converged and re-integrated with RSW angles about the Moon; solving again from "
      "the first iterate with the thrust angles in the synodic frame (transfer.control = \"synodic\"; the RSW frame "
      "is singular where r2 x v vanishes; [portfolio] enabled = false turns this off)\n");
  std::fflush(stdout);
  sp::CrtbpConfig cs = cfg;
  cs.spec.control = sp::CrtbpControl::synodic;
  return keep_better(std::move(res), solve(cs));
}

// The last step of a cold start: when its best result stopped at the iteration limit
// within 100 times the feasibility tolerance (the augmented Lagrangian's end game,
// crawling one small cost step per iteration), the attempts once more from that iterate
// (`restart`, a callable taking the config and the solution), as `spiral solve
// --initial-guess FILE` runs them: its control set, controls, multipliers and time
// variables, no continuation, a fresh trust region and penalty. The better result
// (better()). Why (CHANGELOG.md): four of tools/bench/crtbp_robustness.sh's Lyapunov
// transfers stopped at the 2000-iteration limit at ||psi|| 8e-8 to 3e-7, each accepted
// step lowering the cost by about 1.5e-8; from its iterate one (c29) converged in 677
// iterations, at 1966.91 kg (1963.54 kg at the limit).
template <class Restart>
SolveResult with_restart(const sp::CrtbpConfig& cfg, SolveResult res, const Restart& restart, const SolveArgs& args) {
  if (rank(res) > 0 || res.summary.termination != dd::Termination::IterationLimit ||
      !(res.summary.constraint_norm <= 100.0 * cfg.solver.feasibility_tolerance))
    return res;
  say(args, "restart: the best attempt stopped at its iteration limit at ||psi|| {:.3e}, near a solution; solving "
      "again from it as --initial-guess would\n", res.summary.constraint_norm);
  std::fflush(stdout);
  SolveResult fb = restart(config_from_solution(cfg, res.solution), res.solution);
  return keep_better(std::move(res), std::move(fb));
}

// A cold start's fallbacks, in their order, after `solve` (a callable taking the config:
// the attempts, and for one phase mesh sequencing): the energy-to-fuel continuation,
// then synodic angles (`control_fallback`: not in a search, whose hops keep the config's
// control set), each a whole solve again, and last the restart from a result stopped at
// its iteration limit (`restart`, taking the config and the solution).
template <class Solve, class Restart>
SolveResult with_cold_fallbacks(const sp::CrtbpConfig& cfg, const Solve& solve, const Restart& restart,
                                const SolveArgs& args, bool control_fallback) {
  const auto with_energy = [&](const sp::CrtbpConfig& c) { return with_energy_fallback(c, solve(c), solve, args); };
  return with_restart(cfg, with_synodic_fallback(cfg, with_energy(cfg), with_energy, args, control_fallback), restart,
                      args);
}

// The last resort of a fixed-time single-phase cold start from a coast that nothing else
// solved: a homotopy in the time of flight from the fastest transfer. (1) The
// minimum-time transfer (objective = "time", t_f free in [tof / 4, 2 tof], starting at
// tof; longer than tof, it ends here, saying the transfer is most likely infeasible) by the cold
// start `cold` (a callable taking the config); (2) from it (`from`, a callable taking the
// config and a solution, as the restart), the fuel-optimal transfer with t_f free in
// [t_min, tof]; (3) from that, the config's fixed-time transfer. A fuel optimum at t_f =
// tof, the bound, is a solution of the fixed-time problem, which (3) then polishes in a
// few iterations; one inside the interval is only a start for (3). The better of the
// result and (3)'s (better()); the minimum-time and free-time results are never kept,
// their iterations and seconds are counted. Why (CHANGELOG.md): case c27 of
// tools/bench/crtbp_robustness.sh (seed 1; a DRO transfer of 15.83 d at 0.527 N) ends
// locally infeasible at full thrust on every path above, yet its fastest transfer takes
// 14.80 d, and from it the fuel optimum with t_f free up to 15.83 d converges at 15.83 d.
template <class Cold, class From>
SolveResult with_time_fallback(const sp::CrtbpConfig& cfg, SolveResult res, const Cold& cold, const From& from,
                               const SolveArgs& args, bool allowed) {
  const sp::CrtbpSpec& s = cfg.spec;
  if (!allowed || rank(res) == 2 || !s.phases.empty() || s.free_tof || !cfg.portfolio.enabled ||
      !coasting_first_iterate(cfg))
    return res;
  say(args, "time of flight: nothing converged and re-integrated in {:.4f} d; solving for the fastest transfer "
      "(transfer.objective = \"time\", t_f free in [{:.4f}, {:.4f}] d), then, if it is no longer, from it for the "
      "fuel-optimal one with t_f free up to {:.4f} d, then from that in {:.4f} d ([portfolio] enabled = false turns "
      "this off)\n",
      s.tof_days, s.tof_days / 4, 2 * s.tof_days, s.tof_days, s.tof_days);
  std::fflush(stdout);
  sp::CrtbpConfig mt = cfg;
  mt.energy_to_fuel.clear();
  mt.spec.free_tof = true;
  mt.spec.minimum_time = true;
  mt.spec.tof_min_days = s.tof_days / 4;
  mt.spec.tof_max_days = 2 * s.tof_days;  // room to find the target first: the start t_f = tof may be too short
  const SolveResult rm = cold(mt);
  if (rank(rm) < 2) {
    say(args, "time of flight: the fastest transfer did not converge and re-integrate ({})\n",
        dd::to_string(rm.summary.termination));
    return add_effort(res, rm);
  }
  const double t_min = rm.solution["tof_days"].get<double>();
  if (t_min > s.tof_days) {
    say(args, "time of flight: the fastest transfer found takes {:.4f} d, longer than the config's {:.4f} d: the "
        "transfer is most likely infeasible with this thrust\n", t_min, s.tof_days);
    return add_effort(res, rm);
  }
  say(args, "time of flight: the fastest transfer takes {:.4f} d; the fuel-optimal one with t_f in [{:.4f}, {:.4f}] d "
      "from it\n", t_min, t_min, s.tof_days);
  std::fflush(stdout);
  sp::CrtbpConfig ff = config_from_solution(mt, rm.solution);
  ff.spec.minimum_time = false;
  ff.spec.tof_min_days = t_min;
  ff.spec.tof_max_days = s.tof_days;
  SolveResult rf = from(ff, rm.solution);
  add_effort(rf, rm);
  if (rank(rf) == 0) {
    say(args, "time of flight: that did not converge ({})\n", dd::to_string(rf.summary.termination));
    return add_effort(res, rf);
  }
  say(args, "time of flight: {:.4f} kg at t_f {:.4f} d; solving in {:.4f} d from it\n",
      rf.solution["final_mass_kg"].get<double>(), rf.solution["tof_days"].get<double>(), s.tof_days);
  std::fflush(stdout);
  SolveResult r3 = from(config_from_solution(cfg, rf.solution), rf.solution);
  add_effort(r3, rf);
  return keep_better(std::move(res), std::move(r3));
}

// A cold start (constant controls `guess`): the attempts (solve_attempts) and, when none
// converges and re-integrates, mesh sequencing (CrtbpConfig::coarse_mesh_factor): the
// same on stages / factor stages (at least kCrtbpMinCoarseStages, sequenced in turn
// while coarser meshes are left), then the attempts on the full mesh from that solution
// (its controls resampled piecewise constant in time, crtbp_guess_from_json, and its t_f
// and tau). Returns the better of the two full-mesh results (better(); the later of two
// that converged alike), with the iterations and seconds of every solve.
template <class ToJson>
SolveResult solve_cold(const sp::CrtbpConfig& cfg, const dd::PhaseTrajectory& guess, const ToJson& to_json,
                       const SolveArgs& args, dd::TablePrinter& printer) {
  SolveResult res = solve_attempts<sp::CrtbpTransferProblem>(cfg, dd::Trajectory{guess}, to_json, args, printer);
  const int n = cfg.spec.stages;
  if ((res.summary.converged() && res.verified) || cfg.coarse_mesh_factor <= 1) return res;
  const int coarse = std::max(sp::kCrtbpMinCoarseStages, n / cfg.coarse_mesh_factor);
  if (coarse >= n) return res;
  say(args, "coarse mesh: no attempt on {} stages converged and re-integrated; solving on {} stages from the first "
      "iterate, then on {} from that solution (transfer.coarse_mesh_factor = {})\n",
      n, coarse, n, cfg.coarse_mesh_factor);
  std::fflush(stdout);
  sp::CrtbpConfig cc = cfg;
  cc.spec.stages = coarse;
  dd::PhaseTrajectory cg = guess;
  cg.u = guess.u.leftCols(coarse);  // the cold start's controls are the same on every stage
  const SolveResult rc = solve_cold(cc, cg, to_json, args, printer);
  int iterations = res.summary.iterations + rc.summary.iterations;
  double seconds = res.summary.total_seconds + rc.summary.total_seconds;
  SolveResult out = std::move(res);
  if (rc.summary.converged()) {
    // On the full mesh, from the t_f and tau the coarse solve found.
    const dd::PhaseTrajectory fg = guess_at_solution(cfg.spec, rc.solution, "the coarse mesh's solution");
    say(args, "coarse mesh: {:.4f} kg on {} stages{}; solving on {} stages from it\n",
        rc.solution["final_mass_kg"].get<double>(), coarse, rc.verified ? "" : " (not re-integrating)", n);
    std::fflush(stdout);
    sp::CrtbpConfig warm = cfg;  // a start from a solution: no continuation again
    warm.energy_to_fuel.clear();
    SolveResult rf = solve_attempts<sp::CrtbpTransferProblem>(warm, dd::Trajectory{fg}, to_json, args, printer);
    iterations += rf.summary.iterations;
    seconds += rf.summary.total_seconds;
    if (better(rf, out) || (rank(rf) == rank(out) && rank(rf) > 0)) out = std::move(rf);
  } else {
    say(args, "coarse mesh: the solve on {} stages did not converge either\n", coarse);
  }
  out.summary.iterations = iterations;
  out.summary.total_seconds = seconds;
  out.solution["summary"] = sp::summary_to_json(out.summary);
  return out;
}

// A line when the solution's control set is not the config's (with_synodic_fallback).
void note_control(const nlohmann::json& j, const sp::CrtbpSpec& s0) {
  const std::string c = j.value("control", std::string("rsw"));
  if (c != s0.control_name())
    fmt::print("controls: \"{}\", not the config's \"{}\" (transfer.control): the solution file's \"control\" says "
               "so; solve from it with that control set\n", c, s0.control_name());
}

// Exit 0 converged (a warning when it does not re-integrate), 1 not converged.
int exit_code(const SolveResult& r, int max_steps_per_stage) {
  const dd::Summary& sum = r.summary;
  if (!sum.converged()) {
    fmt::print(stderr, "spiral: the solve did not converge ({}): {}\n", dd::to_string(sum.termination), sum.message);
    // The stages at full thrust (throttle, or |u| for Cartesian controls, at its bound
    // of 1): when every stage is, the solver has no thrust left to meet the constraints.
    int stages = 0, full = 0;
    for (const auto& row : r.solution.at("trajectory"))
      if (row.contains("throttle")) {
        ++stages;
        if (row["throttle"].get<double>() >= 1.0 - 1e-9) ++full;
      }
    if (stages > 0)
      fmt::print(stderr, "spiral: the thrust is at its maximum on {} of {} stages{}\n", full, stages,
                 full == stages ? ": this transfer likely needs more thrust (spacecraft.thrust_n) or another time "
                                  "of flight (transfer.free_tof = true finds the fuel-optimal one near it, and with "
                                  "transfer.objective = \"time\" the shortest the thrust allows; a longer one is not "
                                  "always possible with the arrival point fixed)"
                                : "");
    return 1;
  }
  if (!r.verified)
    fmt::print(stderr,
               "spiral: warning: the solution does not re-integrate: an adaptive RK8(7) (phase by phase) ends at "
               "||psi|| {:.3e} (limit {:.0e}){}; raise transfer.max_steps_per_stage (now {}) or the stages, then "
               "solve again\n",
               r.verify.psi_norm, kCrtbpSolveMaxPsi,
               r.verify.integration_error.empty() ? "" : " (" + r.verify.integration_error + ")", max_steps_per_stage);
  return 0;
}

// The multi-phase solution file, with which time variables were free.
nlohmann::json multi_phase_json(const sp::CrtbpMultiPhaseProblem& p, const dd::Trajectory& t, const dd::Summary& su,
                                const sp::CrtbpSpec& s0, const std::string& text) {
  nlohmann::json out = sp::crtbp_solution_to_json(p, t, su, text);
  out["time_variables"] = {{"free_phase", s0.free_phase}};
  return out;
}

// The first iterate of a multi-phase solve: the solution file `gfile` (controls,
// multipliers, durations, target phase, later phases' initial states) or, with none, the
// problem's own (CrtbpMultiPhaseProblem::first_iterate, a cold start).
dd::Trajectory first_iterate(const sp::CrtbpMultiPhaseProblem& problem, const std::string& gfile) {
  return gfile.empty() ? problem.first_iterate() : sp::crtbp_guess_from_json(sp::read_json_file(gfile), gfile, problem);
}

// A multi-phase solve from `traj`: a cold start (`cold`) through the attempts and
// with_cold_fallbacks, any other first iterate through the attempts.
template <class ToJson>
SolveResult solve_phases(const sp::CrtbpConfig& cfg, const dd::Trajectory& traj, bool cold, const ToJson& to_json,
                         const SolveArgs& args, dd::TablePrinter& printer, bool control_fallback) {
  const auto solve = [&](const sp::CrtbpConfig& c) {
    return solve_attempts<sp::CrtbpMultiPhaseProblem>(c, traj, to_json, args, printer);
  };
  if (!cold) return solve(cfg);
  const auto restart = [&](const sp::CrtbpConfig& c, const nlohmann::json& sol) {
    const dd::Trajectory t = sp::crtbp_guess_from_json(sol, "the best attempt", sp::CrtbpMultiPhaseProblem(c.spec));
    return solve_attempts<sp::CrtbpMultiPhaseProblem>(c, t, to_json, args, printer);
  };
  return with_cold_fallbacks(cfg, solve, restart, args, control_fallback);
}

// The multi-phase solve (kinds/crtbp/multi_phase.hpp), with the same re-solve rule.
int solve_multi_phase(const sp::ConfigDocument& doc, sp::CrtbpConfig cfg, const SolveArgs& args) {
  if (args.stages) throw ToolBadInput("--stages: a multi-phase config sets the stages of each [phase_N]");
  auto problem = std::make_unique<sp::CrtbpMultiPhaseProblem>(cfg.spec);
  sp::require_solver_memory(*problem, 1, "transfer.phases", std::to_string(cfg.spec.phases.size()));
  const std::string gfile = !args.guess_path.empty() ? args.guess_path : cfg.initial_guess.file;
  const dd::Trajectory traj = first_iterate(*problem, gfile);
  const sp::CrtbpSpec s0 = cfg.spec;
  if (!args.quiet) {
    fmt::print("Spiral solve: {}\n", describe_config(doc));
    fmt::print("  {}: Earth-Moon CRTBP (mu {}), {} phases, {:.4f} days, {} stages x {} RK8 steps\n",
               s0.name.empty() ? "CRTBP transfer" : s0.name, s0.mu, s0.phases.size(), s0.tof_days, s0.stages,
               s0.steps_per_stage);
    for (std::size_t i = 0; i < s0.phases.size(); ++i) {
      const auto& p = s0.phases[i];
      fmt::print("  phase {}: {:.4f} days{}, {} stages, first iterate throttle {}{}\n", i + 1, p.tof_days,
                 p.free_tof ? fmt::format(" (free in [{:.4f}, {:.4f}])", p.tof_min_days, p.tof_max_days) : "",
                 p.stages, p.throttle, i == 0 ? "" : (p.guess_at_target ? ", starting on the target state" : ", starting on the given state"));
    }
    if (s0.free_phase)
      fmt::print("  moving target: phase free in [{:+.4f}, {:+.4f}] days (eq. 7.2)\n", s0.phase_min_days, s0.phase_max_days);
    if (problem->path_cost().active())
      fmt::print("  minimum distances (eq. 7.1): Earth {:.0f} km, Moon {:.0f} km, weight {}\n",
                 s0.earth_distance_min_km, s0.moon_distance_min_km, s0.distance_penalty);
    if (!gfile.empty()) fmt::print("  first iterate: {}\n", gfile);
  }
  std::fflush(stdout);
  dd::TablePrinter printer(std::cout);
  const auto to_json = [&](const sp::CrtbpMultiPhaseProblem& p, const dd::Trajectory& t, const dd::Summary& su) {
    return multi_phase_json(p, t, su, s0, cfg.text);
  };
  const SolveResult res = solve_phases(cfg, traj, gfile.empty(), to_json, args, printer, true);
  const dd::Summary& sum = res.summary;
  const nlohmann::json& j = res.solution;
  sp::write_json_file(args.output_path, j);
  std::string phases;
  for (const auto& ph : j["phases"])
    phases += fmt::format("{}{:.4f}", phases.empty() ? "" : " + ", ph["tof_days"].get<double>());
  note_control(j, s0);
  fmt::print("phases {} = {:.4f} days, target phase {:+.4f} days\n", phases, j["tof_days"].get<double>(),
             j["arrival"]["phase_days"].get<double>());
  fmt::print("final mass {:.4f} kg (propellant {:.4f} kg), ||psi|| {:.3e} (target miss {:.3f} km, {:.3e} km/s), "
             "closest to the Moon {:.0f} km (stage points), {} iterations, {:.3f} s -> {}\n",
             j["final_mass_kg"].get<double>(), j["propellant_kg"].get<double>(), sum.constraint_norm,
             j["miss_position_km"].get<double>(), j["miss_velocity_kms"].get<double>(),
             j["min_moon_distance_km"].get<double>(), sum.iterations, sum.total_seconds, args.output_path);
  return exit_code(res, cfg.max_steps_per_stage);
}

// The single-phase solution file: the fixed-time problem at the t_f and tau found (for
// verify), with which time variables were free.
nlohmann::json single_phase_json(const sp::CrtbpTransferProblem& p, const dd::Trajectory& t, const dd::Summary& su,
                                 const sp::CrtbpSpec& s0, const std::string& text) {
  const sp::CrtbpTransferProblem fixed(p.fixed_spec(t[0].w));
  nlohmann::json out = sp::crtbp_solution_to_json(fixed, t[0], su, text);
  out["time_variables"] = {{"free_tof", s0.free_tof}, {"free_phase", s0.free_phase}};
  return out;
}

// The first iterate of a single-phase solve: the solution file `gfile` (its controls and
// multipliers) or, with none, the config's constant controls on every stage (a cold
// start); w = [t_f, tau] at the config's values either way.
dd::PhaseTrajectory first_iterate(const sp::CrtbpConfig& cfg, const sp::CrtbpTransferProblem& problem,
                                  const std::string& gfile) {
  dd::PhaseTrajectory guess;
  if (!gfile.empty()) {
    guess = sp::crtbp_guess_from_json(sp::read_json_file(gfile), gfile, problem);
  } else {
    guess.u.resize(3, cfg.spec.stages);
    guess.u.row(0).setConstant(cfg.initial_guess.throttle);
    guess.u.row(1).setConstant(cfg.initial_guess.yaw_deg * M_PI / 180.0);
    guess.u.row(2).setConstant(cfg.initial_guess.pitch_deg * M_PI / 180.0);
    guess.lambda.setZero(6);
  }
  guess.w = problem.initial_parameters();
  return guess;
}

// A single-phase solve from `guess`: a cold start (`cold`, the config's constant
// controls) through mesh sequencing and with_cold_fallbacks, any other first iterate
// through the attempts.
template <class ToJson>
SolveResult solve_single_phase(const sp::CrtbpConfig& cfg, const dd::PhaseTrajectory& guess, bool cold,
                               const ToJson& to_json, const SolveArgs& args, dd::TablePrinter& printer,
                               bool control_fallback) {
  if (!cold) return solve_attempts<sp::CrtbpTransferProblem>(cfg, dd::Trajectory{guess}, to_json, args, printer);
  const auto solve = [&](const sp::CrtbpConfig& c) { return solve_cold(c, guess, to_json, args, printer); };
  const auto restart = [&](const sp::CrtbpConfig& c, const nlohmann::json& sol) {
    const dd::Trajectory t{guess_at_solution(c.spec, sol, "the best attempt")};
    return solve_attempts<sp::CrtbpTransferProblem>(c, t, to_json, args, printer);
  };
  // The fastest transfer's cold start: the attempts and mesh sequencing, then synodic angles.
  const auto fastest = [&](const sp::CrtbpConfig& c) {
    dd::PhaseTrajectory g = guess;  // w = [t_f] at the start
    g.w = sp::CrtbpTransferProblem(c.spec).initial_parameters();
    const auto cold = [&](const sp::CrtbpConfig& cc) { return solve_cold(cc, g, to_json, args, printer); };
    return with_synodic_fallback(c, cold(c), cold, args, control_fallback);
  };
  return with_time_fallback(cfg, with_cold_fallbacks(cfg, solve, restart, args, control_fallback), fastest, restart,
                            args, control_fallback);
}

}  // namespace

std::vector<int> crtbp_stage_counts(const sp::CrtbpConfig& cfg) {
  std::vector<int> n;
  for (const auto& p : cfg.spec.phases) n.push_back(p.stages);
  if (n.empty()) n.push_back(cfg.spec.stages);
  return n;
}

std::vector<int> crtbp_stage_counts(const nlohmann::json& solution) {
  std::vector<int> n;
  if (solution.contains("phases"))
    for (const auto& p : solution.at("phases")) n.push_back(p.at("stages").get<int>());
  else
    n.push_back(solution.at("stages").get<int>());
  return n;
}

std::unique_ptr<dd::Problem> crtbp_problem(const sp::CrtbpConfig& cfg) {
  if (cfg.spec.phases.empty()) return std::make_unique<sp::CrtbpTransferProblem>(cfg.spec);
  return std::make_unique<sp::CrtbpMultiPhaseProblem>(cfg.spec);
}

std::vector<Eigen::MatrixXd> crtbp_controls(const sp::CrtbpConfig& cfg, const nlohmann::json& solution,
                                            const std::string& source) {
  if (cfg.spec.phases.empty())
    return {sp::crtbp_guess_from_json(solution, source, sp::CrtbpTransferProblem(cfg.spec)).u};
  std::vector<Eigen::MatrixXd> u;
  for (const auto& ph : sp::crtbp_guess_from_json(solution, source, sp::CrtbpMultiPhaseProblem(cfg.spec)))
    u.push_back(ph.u);
  return u;
}

CrtbpSolveOutcome solve_crtbp_transfer(const sp::CrtbpConfig& cfg, const nlohmann::json* from,
                                       const std::vector<Eigen::MatrixXd>* controls, dd::Observer* observer) {
  SolveArgs args;
  args.quiet = true;
  args.silent = true;
  args.observer = observer;
  args.output_path = "the search's solve";
  dd::TablePrinter printer(std::cout);
  const sp::CrtbpSpec s0 = cfg.spec;
  SolveResult res;
  if (!s0.phases.empty()) {
    const sp::CrtbpMultiPhaseProblem problem(s0);
    const auto to_json = [&](const sp::CrtbpMultiPhaseProblem& p, const dd::Trajectory& t, const dd::Summary& su) {
      return multi_phase_json(p, t, su, s0, "");
    };
    // From the incumbent: its durations, target phase and later phases' initial states too.
    dd::Trajectory traj = from ? sp::crtbp_guess_from_json(*from, "the incumbent", problem)
                               : first_iterate(problem, cfg.initial_guess.file);
    if (controls)
      for (std::size_t i = 0; i < traj.size(); ++i) traj[i].u = (*controls)[i];
    res = solve_phases(cfg, traj, !from && cfg.initial_guess.file.empty(), to_json, args, printer, false);
  } else {
    const auto to_json = [&](const sp::CrtbpTransferProblem& p, const dd::Trajectory& t, const dd::Summary& su) {
      return single_phase_json(p, t, su, s0, "");
    };
    if (from) {
      // As the coarse mesh's solution starts the full mesh (solve_cold): its t_f and tau.
      sp::CrtbpSpec at = cfg.spec;
      at.tof_days = from->at("tof_days").get<double>();
      at.arrival_phase_days = from->at("arrival").at("phase_days").get<double>();
      dd::PhaseTrajectory guess = sp::crtbp_guess_from_json(*from, "the incumbent", sp::CrtbpTransferProblem(at));
      if (controls) guess.u = controls->front();
      res = solve_attempts<sp::CrtbpTransferProblem>(cfg, dd::Trajectory{guess}, to_json, args, printer);
    } else {
      const dd::PhaseTrajectory guess = first_iterate(cfg, sp::CrtbpTransferProblem(cfg.spec), cfg.initial_guess.file);
      res = solve_single_phase(cfg, guess, cfg.initial_guess.file.empty(), to_json, args, printer, false);
    }
  }
  CrtbpSolveOutcome out;
  out.summary = res.summary;
  out.converged = res.summary.converged();
  out.verified = out.converged && res.verified;
  out.verified_psi = out.converged ? res.verify.psi_norm : std::numeric_limits<double>::quiet_NaN();
  out.solution = std::move(res.solution);
  return out;
}

int run_solve_crtbp(const sp::ConfigDocument& doc, const SolveArgs& args) {
  sp::CrtbpConfig cfg = sp::parse_crtbp_config(doc);
  const std::filesystem::path out_dir = std::filesystem::absolute(args.output_path).parent_path();
  if (!std::filesystem::is_directory(out_dir))
    throw ToolBadInput(fmt::format("--output = {}: directory {} does not exist", args.output_path, out_dir.string()));
  if (!cfg.spec.phases.empty()) return solve_multi_phase(doc, std::move(cfg), args);
  if (args.stages) {
    if (*args.stages < 1) throw ToolBadInput(fmt::format("--stages = {}: must be at least 1", *args.stages));
    cfg.spec.stages = *args.stages;
  }

  auto problem = std::make_unique<sp::CrtbpTransferProblem>(cfg.spec);
  sp::require_solver_memory(*problem, 1, args.stages ? "--stages" : "transfer.stages", std::to_string(cfg.spec.stages));
  const std::string gfile = !args.guess_path.empty() ? args.guess_path : cfg.initial_guess.file;
  const dd::PhaseTrajectory guess = first_iterate(cfg, *problem, gfile);
  const sp::CrtbpSpec s0 = problem->spec();  // a copy: the problem is rebuilt below
  if (!args.quiet) {
    fmt::print("Spiral solve: {}\n", describe_config(doc));
    fmt::print("  {}: Earth-Moon CRTBP (mu {}), {:.4f} days, {} stages x {} RK8 steps\n",
               s0.name.empty() ? "CRTBP transfer" : s0.name, s0.mu, s0.tof_days, s0.stages, s0.steps_per_stage);
    fmt::print("  {:.1f} kg, {:.4g} N, Isp {:.0f} s; departure phase {:+.4f} d, target phase {:+.4f} d\n", s0.mass_kg,
               s0.thrust_n, s0.isp_s, s0.departure_phase_days, s0.arrival_phase_days);
    if (s0.free_tof)
      fmt::print("  time of flight free in [{:.4f}, {:.4f}] days (sec. 7.2)\n", s0.tof_min_days, s0.tof_max_days);
    if (s0.free_phase)
      fmt::print("  moving target: phase free in [{:+.4f}, {:+.4f}] days (eq. 7.2)\n", s0.phase_min_days, s0.phase_max_days);
    if (problem->path_cost().active())
      fmt::print("  minimum distances (eq. 7.1): Earth {:.0f} km, Moon {:.0f} km, weight {}\n",
                 s0.earth_distance_min_km, s0.moon_distance_min_km, s0.distance_penalty);
    if (gfile.empty())
      fmt::print("  first iterate: throttle {}, yaw {} deg, pitch {} deg on every stage\n", cfg.initial_guess.throttle,
                 cfg.initial_guess.yaw_deg, cfg.initial_guess.pitch_deg);
    else
      fmt::print("  first iterate: {}\n", gfile);
  }
  std::fflush(stdout);

  dd::TablePrinter printer(std::cout);
  const auto to_json = [&](const sp::CrtbpTransferProblem& p, const dd::Trajectory& t, const dd::Summary& su) {
    return single_phase_json(p, t, su, s0, cfg.text);
  };
  const SolveResult res = solve_single_phase(cfg, guess, gfile.empty(), to_json, args, printer, true);
  const dd::Summary& sum = res.summary;
  const nlohmann::json& j = res.solution;
  sp::write_json_file(args.output_path, j);
  note_control(j, s0);
  if (s0.free_tof || s0.free_phase)
    fmt::print("time of flight {:.4f} days, target phase {:+.4f} days ({:+.4f} from the config's)\n",
               j["tof_days"].get<double>(), j["arrival"]["phase_days"].get<double>(),
               j["arrival"]["phase_days"].get<double>() - s0.arrival_phase_days);
  fmt::print("final mass {:.4f} kg (propellant {:.4f} kg), ||psi|| {:.3e} (miss {:.3f} km, {:.3e} km/s), closest to "
             "the Moon {:.0f} km, to the Earth {:.0f} km (stage points), {} iterations, {:.3f} s -> {}\n",
             j["final_mass_kg"].get<double>(), j["propellant_kg"].get<double>(), sum.constraint_norm,
             j["miss_position_km"].get<double>(), j["miss_velocity_kms"].get<double>(),
             j["min_moon_distance_km"].get<double>(), j["min_earth_distance_km"].get<double>(), sum.iterations,
             sum.total_seconds, args.output_path);
  return exit_code(res, cfg.max_steps_per_stage);
}

int run_verify_crtbp(const nlohmann::json& j, const std::string& path, const VerifyArgs& args) {
  const sp::CrtbpVerifyReport r = sp::verify_crtbp_solution(j, path, args.rtol);
  fmt::print("verify {}: adaptive RK8(7) in the CRTBP at rtol {:.0e}, {} steps\n", path, r.rtol, r.steps);
  if (!r.integration_error.empty()) {
    fmt::print("  the integration failed at {}\n  NOT FEASIBLE\n", r.integration_error);
    return 1;
  }
  fmt::print("  terminal miss: ||psi|| {:.3e} (solution file {:.3e}), position {:.4f} km, velocity {:.4f} mm/s\n",
             r.psi_norm, r.claimed_psi_norm, r.position_miss_km, r.velocity_miss_kms * 1e6);
  if (j.contains("phases"))
    fmt::print("  {} phases, each integrated from its own initial state: inter-phase ||psi|| {:.3e} (in ||psi||)\n",
               j["phases"].size(), r.continuity_norm);
  fmt::print("  final mass {:.4f} kg (solution file: {:.4f} kg); closest to the Moon {:.1f} km, to the Earth {:.1f} km\n",
             r.final_mass_kg, r.claimed_final_mass_kg, r.min_moon_distance_km, r.min_earth_distance_km);
  const bool ok = r.psi_norm <= args.max_psi && r.position_miss_km < args.max_position_km &&
                  r.velocity_miss_kms * 1e6 < args.max_velocity_mms;
  fmt::print("  {} (limits ||psi|| <= {:.1e}, {} km, {} mm/s)\n", ok ? "FEASIBLE" : "NOT FEASIBLE", args.max_psi,
             args.max_position_km, args.max_velocity_mms);
  return ok ? 0 : 1;
}

}  // namespace spiral::tool
