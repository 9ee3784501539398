#include "manyrev_cmd.hpp"

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/manyrev/eclipse_mesh.hpp>
#include <spiral/kinds/manyrev/guess.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/io/memory.hpp>
#include <spiral/io/json.hpp>

#include <fmt/core.h>
#include <fmt/format.h>

#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <stdexcept>

namespace sp = spiral::problems;
namespace dd = spiral::ddp;

namespace spiral::tool {

std::string ManyRevReintegration::describe() const {
  return error.empty() ? fmt::format("||psi|| {:.3e}", psi_norm) : error;
}

ManyRevReintegration reintegrate_manyrev(const nlohmann::json& solution, const std::string& what) {
  ManyRevReintegration r;
  try {
    r.psi_norm =
        sp::verify_manyrev_solution(solution, what, kManyRevReintegrationRtol, sp::VerifyDomain::anomaly).psi_norm;
  } catch (const std::exception& e) {
    r.error = e.what();
  }
  return r;
}

int run_solve_manyrev(const sp::ConfigDocument& doc, const SolveArgs& args) {
  sp::ManyRevConfig cfg = sp::parse_manyrev_config(doc);
  if (args.stages) {
    // For many-revolution problems --stages sets the stages per revolution.
    if (*args.stages < 1)
      throw sp::ConfigError("--stages", std::to_string(*args.stages), "must be at least 1");
    const double n = cfg.spec.revolutions * *args.stages;
    if (std::abs(n - std::round(n)) > 1e-9 * n)
      throw sp::ConfigError("--stages", std::to_string(*args.stages),
                            fmt::format("{} revolutions x {} stages per revolution is not a whole number",
                                        cfg.spec.revolutions, *args.stages));
    cfg.spec.stages_per_revolution = *args.stages;
  }
  const std::filesystem::path out_dir = std::filesystem::absolute(args.output_path).parent_path();
  if (!std::filesystem::is_directory(out_dir))
    throw sp::ConfigError("--output", args.output_path, "directory " + out_dir.string() + " does not exist");

  const std::string gfile = !args.guess_path.empty() ? args.guess_path : cfg.initial_guess.file;
  // The penalty continuation by default from a first iterate built here (path_terms.hpp).
  if (cfg.spec.path.continuation.empty() && cfg.spec.path.any() && gfile.empty())
    cfg.spec.path.continuation = sp::kPenaltyContinuation;
  sp::ManyRevProblem problem(cfg.spec);
  const auto& s = problem.spec();
  sp::require_solver_memory(problem, 1, args.stages ? "--stages" : "transfer.stages_per_revolution",
                            std::to_string(s.stages_per_revolution));
  dd::PhaseTrajectory guess;
  if (!gfile.empty()) {
    guess = sp::manyrev_guess_from_json(sp::read_json_file(gfile), gfile, problem);
  } else {
    guess = sp::manyrev_first_iterate(problem, cfg.initial_guess, sp::pitch_law_from(cfg.pitch_law));
  }
  dd::Trajectory traj{guess};
  if (!args.quiet) {
    fmt::print("Spiral solve: {}\n", describe_config(doc));
    fmt::print("  {}: {} revolutions, {} state, {} anomaly, {} stages ({} per revolution) x {} RK8 steps\n",
               s.name.empty() ? "many-revolution transfer" : s.name, s.revolutions, sp::to_string(s.state),
               sp::to_string(s.anomaly), problem.stages(), s.stages_per_revolution, s.steps_per_stage);
    std::string pert;
    for (auto [on, nm] : {std::pair{s.j2, "J2"}, {s.j3, "J3"}, {s.j4, "J4"}, {s.moon, "Moon"}, {s.sun, "Sun"}})
      if (on) pert += std::string(pert.empty() ? "" : "+") + nm;
    fmt::print("  about {}, {} in time; {:.1f} kg, {:.4g} N, Isp {:.0f} s, perturbations: {}\n", s.central_body,
               s.backward ? "backward" : "forward", s.mass_kg, s.thrust_n, s.isp_s,
               pert.empty() ? "none (two-body)" : pert);
    if (s.path.continuation.size() > 1)
      fmt::print("  path penalties: continuation over their weights x {}\n", fmt::join(s.path.continuation, ", "));
    if (s.eclipse.enabled)
      fmt::print("  smoothed conical eclipses (c_s {}, c_t {}), T_a = gamma_L T_max; {} penumbra mesh update{}\n",
                 s.eclipse.sharpness, s.eclipse.transition, s.eclipse.mesh_updates,
                 s.eclipse.mesh_updates == 1 ? "" : "s");
    const double bytes = static_cast<double>(dd::Solver::storage_bytes(problem));
    fmt::print("  per-stage storage {:.2f} KiB ({:.1f} MiB in all)\n", bytes / 1024.0 / problem.stages(),
               bytes / 1048576.0);
  }
  std::fflush(stdout);  // the header before the table, also when redirected
  dd::TablePrinter printer(std::cout);
  // Energy-to-fuel continuation if the config asks for it ([continuation]).
  dd::Summary sum =
      sp::solve_manyrev(problem, cfg.energy_to_fuel, cfg.solver, traj, args.quiet ? nullptr : &printer, args.quiet ? nullptr : &std::cout);
  // Penumbra mesh updates (sec. 5.5): stages inserted at the terminator crossings, the
  // eclipse stages forced to coast, re-solved from the previous solution.
  const sp::ManyRevProblem* final_problem = &problem;
  const dd::PhaseTrajectory* final_traj = &traj[0];
  std::optional<sp::EclipseMeshUpdate> last;  // the latest update: its problem and trajectory
  if (s.eclipse.enabled && s.eclipse.mesh_updates > 0) {
    const auto row = [&](int i, const sp::ManyRevProblem& p, const dd::PhaseTrajectory& t, const dd::Summary& su,
                         int crossings, int coasts) {
      const double mf = p.units().mass_kg(t.x(7, p.stages())), tof = std::abs(p.units().time_days(t.x(0, p.stages())));
      fmt::print("  {:>6} {:>9} {:>7} {:>7} {:>12.4f} {:>10.4f} {:>10.2e} {:>6} {:>9.1f}  {}\n", i, crossings,
                 p.stages(), coasts, mf, tof, su.constraint_norm, su.iterations, su.total_seconds,
                 dd::to_string(su.termination));
    };
    fmt::print("penumbra mesh updates (sec. 5.5, Table 5.3):\n  {:>6} {:>9} {:>7} {:>7} {:>12} {:>10} {:>10} {:>6} {:>9}\n",
               "update", "points", "stages", "coasts", "m_f (kg)", "t_f (d)", "||psi||", "iter", "seconds");
    row(0, problem, traj[0], sum, 0, 0);
    std::fflush(stdout);
    int iterations = sum.iterations;
    double seconds = sum.total_seconds;
    for (int i = 1; i <= s.eclipse.mesh_updates; ++i) {
      // The next update starts from the latest one, which it replaces.
      sp::EclipseMeshUpdate next = sp::update_eclipse_mesh(problem.spec(), *final_problem, *final_traj, cfg.solver,
                                                           args.quiet ? nullptr : &printer);
      last = std::move(next);
      const auto& u = *last;
      final_problem = u.problem.get();
      final_traj = &u.trajectory[0];
      row(i, *u.problem, u.trajectory[0], u.summary, u.crossings, u.coast_stages);
      std::fflush(stdout);
      iterations += u.summary.iterations;
      seconds += u.summary.total_seconds;
      sum = u.summary;
    }
    sum.iterations = iterations;
    sum.total_seconds = seconds;
  }
  // Re-integration, as `spiral verify` judges it (adaptive RK8(7) of the transformed
  // equations at rtol 1e-13, ||psi|| <= 1e-7). A converged solution that misses was
  // optimized against the fixed-step error of too few RK8 steps per stage (measured: the
  // mesh-updated eclipsed LEO-GEO transfer, one step per stage, ||psi|| 4.7e-6). It is
  // solved again on the same mesh (with its forced coasts) from itself with twice the
  // steps, up to transfer.max_steps_per_stage, as the rendezvous and CRTBP kinds do; a
  // re-solve that does not converge leaves the solution before it.
  nlohmann::json j = sp::manyrev_solution_to_json(*final_problem, *final_traj, sum, cfg.text);
  std::unique_ptr<sp::ManyRevProblem> finer;  // the problem of the latest re-solve
  dd::Trajectory finer_traj;
  std::optional<ManyRevReintegration> re;  // of the solution written, once converged
  if (sum.converged()) {
    for (;;) {
      re = reintegrate_manyrev(j, args.output_path);
      const int steps = final_problem->spec().steps_per_stage;
      if (re->feasible()) {
        fmt::print("re-integration: ||psi|| {:.3e} with an adaptive RK8(7) (rtol {:.0e}): feasible\n", re->psi_norm,
                   kManyRevReintegrationRtol);
        break;
      }
      if (2 * steps > cfg.max_steps_per_stage) break;
      fmt::print("re-integration: {} above {:.0e} with {} RK8 steps per stage: solving again from this "
                 "solution with {} (transfer.max_steps_per_stage = {})\n",
                 re->describe(), kManyRevReintegrationMaxPsi, steps, 2 * steps, cfg.max_steps_per_stage);
      std::fflush(stdout);
      sp::ManyRevSpec spec2 = final_problem->spec();
      spec2.steps_per_stage = 2 * steps;
      spec2.path.continuation.clear();  // from a solution: the weights as given
      auto p2 = std::make_unique<sp::ManyRevProblem>(spec2);
      dd::Trajectory t2{*final_traj};
      dd::Summary s2 = sp::solve_manyrev(*p2, {}, dd::resumed_options(cfg.solver, sum), t2,
                                         args.quiet ? nullptr : &printer, args.quiet ? nullptr : &std::cout);
      s2.iterations += sum.iterations;
      s2.total_seconds += sum.total_seconds;
      if (!s2.converged()) {
        fmt::print("re-integration: the solve with {} steps per stage did not converge ({}); keeping the solution with "
                   "{}\n", 2 * steps, dd::to_string(s2.termination), steps);
        sum.iterations = s2.iterations;
        sum.total_seconds = s2.total_seconds;
        j["summary"] = sp::summary_to_json(sum);
        break;
      }
      finer_traj = std::move(t2);
      finer = std::move(p2);
      final_problem = finer.get();
      final_traj = &finer_traj[0];
      sum = s2;
      j = sp::manyrev_solution_to_json(*final_problem, *final_traj, sum, cfg.text);
    }
  }
  sp::write_json_file(args.output_path, j);
  fmt::print("final mass {:.4f} kg (propellant {:.4f} kg), time of flight {:.4f} days, ||psi|| {:.3e}, {} iterations, "
             "{:.1f} s -> {}\n",
             j["final_mass_kg"].get<double>(), j["propellant_kg"].get<double>(), j["tof_days"].get<double>(),
             sum.constraint_norm, sum.iterations, sum.total_seconds, args.output_path);
  if (!sum.converged()) {
    fmt::print(stderr, "spiral: the solve did not converge ({}): {}\n", dd::to_string(sum.termination), sum.message);
    return 1;
  }
  if (!re->feasible())
    fmt::print(stderr,
               "spiral: warning: the solution does not re-integrate: an adaptive RK8(7) ends at {} (limit {:.0e}); "
               "raise transfer.max_steps_per_stage (now {}) or the stages per revolution, then solve again\n",
               re->describe(), kManyRevReintegrationMaxPsi, cfg.max_steps_per_stage);
  return 0;
}

int run_verify_manyrev(const nlohmann::json& j, const std::string& path, const VerifyArgs& args) {
  const double rtol = args.rtol, max_psi = args.max_psi;
  // Adaptive RK8(7), Cartesian, the solution's perturbations and controls
  // (see sp::VerifyDomain). The integrator's own global error grows with the
  // number of steps (tens of thousands over a 300-day transfer), so each
  // domain runs at rtol and at rtol/100: their difference is the verifier's
  // error. Feasibility is judged in the anomaly domain at rtol/100, the
  // thesis' check (variable-step re-integration of the transformed
  // equations); the time-domain re-integration is reported beside it.
  using D = sp::VerifyDomain;
  const double tight = rtol * 1e-2;
  fmt::print("verify {}: adaptive RK8(7), Cartesian, the solution's control schedule\n", path);
  std::optional<sp::ManyRevVerifyReport> judged;
  for (const D dom : {D::anomaly, D::time}) {
    std::optional<sp::ManyRevVerifyReport> ra, rb;
    try {
      ra = sp::verify_manyrev_solution(j, path, rtol, dom);
      rb = sp::verify_manyrev_solution(j, path, tight, dom);
    } catch (const sp::ReintegrationFailure& e) {
      fmt::print("  {}\n  NOT FEASIBLE\n", e.what());
      return 1;
    }
    const sp::ManyRevVerifyReport& a = *ra;
    const sp::ManyRevVerifyReport& b = *rb;
    fmt::print("  {} domain ({}):\n", sp::to_string(dom),
               dom == D::anomaly ? "transformed equations in tau, controls over the solution's tau stages"
                                 : "equations in time, controls over the solution's stage times");
    for (const auto* x : {&a, &b})
      fmt::print("    rtol {:.0e} ({} steps): true psi [{:.3e}, {:.3e}, {:.3e}, {:.3e}, {:.3e}], ||psi|| {:.3e}\n",
                 x->rtol, x->steps, x->psi[0], x->psi[1], x->psi[2], x->psi[3], x->psi[4], x->psi_norm);
    fmt::print("    the two passes differ by {:.3e} (verifier error at rtol {:.0e}); final state differs from the "
               "solution's by {:.4f} km, {:.4f} mm/s; final mass {:.4f} kg, time of flight {:.4f} days\n",
               (a.psi - b.psi).norm(), rtol, b.position_diff_km, b.velocity_diff_kms * 1e6, b.final_mass_kg,
               b.tof_days);
    if (dom == D::anomaly) judged = b;
    else if (b.psi_norm > max_psi)
      fmt::print("    time domain: ||psi|| {:.1e} above {:.1e} (the clock-fixed schedule is sensitive to phase "
                 "errors; informational)\n", b.psi_norm, max_psi);
  }
  fmt::print("  solution file: ||psi|| {:.3e}, final mass {:.4f} kg\n", judged->claimed_psi_norm,
             judged->claimed_final_mass_kg);
  const bool ok = judged->psi_norm <= max_psi;
  fmt::print("  {} (limit ||psi|| <= {:.1e}, anomaly domain at rtol {:.0e})\n", ok ? "FEASIBLE" : "NOT FEASIBLE",
             max_psi, tight);
  return ok ? 0 : 1;
}

}  // namespace spiral::tool
