// `spiral solve` for rendezvous configs (see rendezvous_cmd.hpp).
//
// One attempt = one set of solver options: a DDP solve from the first iterate and,
// while the converged solution does not re-integrate (adaptive RK8(7), 10 km and
// 1 mm/s, as `spiral verify`), a solve from it with twice the RK8 steps per stage, up
// to transfer.max_steps_per_stage. An attempt succeeds when its solution converged
// and re-integrates. The [solver] options are attempt 0; the [portfolio] entries
// follow, run `concurrent` at a time by mbh::run_portfolio (the lowest index that
// succeeds wins, later ones are cancelled).
#include "rendezvous_cmd.hpp"

#include "search.hpp"

#include <spiral/ddp/solver.hpp>
#include <spiral/mbh/portfolio.hpp>
#include <spiral/kinds/rendezvous/config.hpp>
#include <spiral/io/memory.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/kinds/rendezvous/guess.hpp>
#include <spiral/kinds/rendezvous/rendezvous_tv.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>

#include <fmt/core.h>
#include <omp.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <thread>
#include <vector>

namespace spiral::tool {
namespace {

namespace sp = spiral::problems;
namespace dd = spiral::ddp;

// Prints an iteration table and stops the solve when the portfolio cancels it.
class AttemptObserver final : public dd::Observer {
 public:
  AttemptObserver(std::ostream* table, const std::function<bool()>* cancelled)
      : printer_(table ? std::optional<dd::TablePrinter>(std::in_place, *table) : std::nullopt), cancelled_(cancelled) {}
  void on_start(const dd::Problem& p, const dd::Options& o) override {
    if (printer_) printer_->on_start(p, o);
  }
  void on_iteration(const dd::IterationInfo& info) override {
    if (printer_) printer_->on_iteration(info);
  }
  void on_finish(const dd::Summary& s) override {
    if (printer_) printer_->on_finish(s);
  }
  [[nodiscard]] bool should_stop() const override { return cancelled_ && (*cancelled_)(); }

 private:
  std::optional<dd::TablePrinter> printer_;
  const std::function<bool()>* cancelled_;
};

struct Outcome {
  std::string log;        // the attempt's iteration tables and messages
  dd::Summary summary;    // of its last solve, iterations and seconds summed over its solves
  nlohmann::json solution;
  bool converged = false;
  bool verified = false;
  double miss_km = 0.0, miss_mms = 0.0;
  int steps_per_stage = 0;
  double wall_seconds = 0.0;
};

// The first iterate: from a file, a winding guess or constant controls.
dd::PhaseTrajectory first_iterate(const sp::RendezvousConfig& cfg, const sp::RendezvousProblem& problem,
                                  const std::optional<sp::VariableTimeRendezvousProblem>& min_time,
                                  const std::string& guess_path, std::optional<sp::RevolutionGuess>& winding) {
  const sp::RendezvousSpec& spec = problem.spec();
  dd::PhaseTrajectory guess;
  const std::string gfile = !guess_path.empty() ? guess_path : cfg.initial_guess.file;
  if (!gfile.empty()) {
    guess = sp::guess_from_json(sp::read_json_file(gfile), gfile, problem);
  } else if (cfg.initial_guess.revolutions) {
    winding = sp::revolution_guess(problem, *cfg.initial_guess.revolutions);
    guess = winding->trajectory;
  } else {
    guess.u.resize(3, spec.stages);
    guess.u.row(0).setConstant(cfg.initial_guess.throttle);
    guess.u.row(1).setConstant(cfg.initial_guess.yaw_deg * M_PI / 180.0);
    guess.u.row(2).setConstant(cfg.initial_guess.pitch_deg * M_PI / 180.0);
    guess.w.resize(0);
    guess.lambda.setZero(6);
  }
  if (min_time) {
    guess.w.resize(2);
    guess.w << min_time->time_nd(spec.departure), min_time->time_nd(spec.departure.plus_days(spec.tof_days));
  }
  return guess;
}

// One attempt (see the file comment). `table`: where its iteration tables go (nullptr: none).
Outcome attempt(sp::RendezvousConfig cfg, const dd::Options& options, const dd::PhaseTrajectory& first,
                const std::string& output_path, std::ostream* table, const std::function<bool()>* cancelled) {
  const auto t0 = std::chrono::steady_clock::now();
  Outcome out;
  dd::PhaseTrajectory guess = first;
  int prior_iterations = 0;
  double prior_seconds = 0.0;
  dd::Options opt = options;
  for (;;) {
    const sp::RendezvousSpec spec = sp::make_rendezvous_spec(cfg);
    const sp::RendezvousProblem problem(spec);
    std::optional<sp::VariableTimeRendezvousProblem> min_time;
    if (cfg.transfer.objective == "time") min_time.emplace(sp::make_min_time_spec(cfg));
    const dd::Problem& solved = min_time ? static_cast<const dd::Problem&>(*min_time) : problem;
    dd::Trajectory traj{guess};
    dd::Solver solver(solved, opt);
    AttemptObserver obs(table, cancelled);
    dd::Summary sum = solver.solve(traj, &obs);
    // The solve again from this solution (more RK8 steps, below) resumes its penalty,
    // as the CRTBP kind's re-solves do.
    opt = dd::resumed_options(opt, sum);
    sum.iterations += prior_iterations;
    sum.total_seconds += prior_seconds;

    // A minimum-time solution is written as the fixed-date problem at its dates (for `spiral verify`).
    std::optional<sp::RendezvousProblem> at_dates;
    if (min_time && traj[0].w.allFinite() && traj[0].w[1] > traj[0].w[0])
      at_dates.emplace(min_time->fixed_spec(traj[0].w));
    out.solution = sp::solution_to_json(at_dates ? *at_dates : problem, traj[0], sum, cfg.text);
    if (min_time) out.solution["transfer_objective"] = "time";
    out.summary = sum;
    out.steps_per_stage = spec.steps_per_stage;
    out.converged = sum.converged();
    if (!out.converged) break;
    // A converged fixed-step solution can still be an artefact of a coarse step (the
    // optimum then exploits the integration error): solve again from it with twice the
    // steps; the controls stay, the model error shrinks 2^8-fold.
    const sp::VerifyReport vr = sp::verify_solution(out.solution, output_path);
    out.miss_km = vr.position_miss_km;
    out.miss_mms = vr.velocity_miss_kms * 1e6;
    out.verified = out.miss_km < sp::kVerifyMaxPositionKm && out.miss_mms < sp::kVerifyMaxVelocityMms;
    const int steps = cfg.transfer.steps_per_stage;
    if (out.verified || 2 * steps > cfg.transfer.max_steps_per_stage) break;
    out.log += fmt::format("re-integration misses by {:.3f} km and {:.4f} mm/s with {} RK8 steps per stage: solving "
                           "again from this solution with {} (transfer.max_steps_per_stage = {})\n",
                           out.miss_km, out.miss_mms, steps, 2 * steps, cfg.transfer.max_steps_per_stage);
    if (table) {
      *table << out.log;
      out.log.clear();
    }
    cfg.transfer.steps_per_stage = 2 * steps;
    guess = traj[0];
    prior_iterations = sum.iterations;
    prior_seconds = sum.total_seconds;
  }
  out.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::string describe(const Outcome& o) {
  if (o.summary.termination == dd::Termination::Cancelled) return "cancelled";
  if (!o.converged) return std::string(dd::to_string(o.summary.termination));
  return o.verified ? fmt::format("converged, {:.4f} kg", o.solution["final_mass_kg"].get<double>())
                    : fmt::format("converged, {:.4f} kg, does not re-integrate", o.solution["final_mass_kg"].get<double>());
}

}  // namespace

int run_solve_rendezvous(const sp::ConfigDocument& doc, const SolveArgs& args) {
  sp::RendezvousConfig cfg = sp::parse_rendezvous_config(doc);
  if (args.stages) {
    if (*args.stages < 1) throw ToolBadInput(fmt::format("--stages = {}: must be at least 1", *args.stages));
    cfg.transfer.stages = *args.stages;
  }
  const std::filesystem::path out_dir = std::filesystem::absolute(args.output_path).parent_path();
  if (!std::filesystem::is_directory(out_dir))
    throw ToolBadInput(fmt::format("--output = {}: directory {} does not exist", args.output_path, out_dir.string()));

  // Attempt 0 is [solver]; the portfolio's entries follow.
  std::vector<sp::PortfolioEntry> entries{{"solver", cfg.solver}};
  if (cfg.portfolio.enabled)
    for (const auto& e : cfg.portfolio.entries) entries.push_back(e);
  const int n = static_cast<int>(entries.size());
  const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const int concurrent = std::min(n, cfg.portfolio.concurrent > 0 ? cfg.portfolio.concurrent : cores);
  // Concurrent solves share the cores: each chooses its threads up to its share.
  for (auto& e : entries)
    if (concurrent > 1 && e.options.threads == 0 && e.options.max_threads == 0)
      e.options.max_threads = std::max(1, omp_get_max_threads() / concurrent);

  const sp::RendezvousSpec spec = sp::make_rendezvous_spec(cfg);
  const sp::RendezvousProblem problem(spec);
  sp::require_solver_memory(problem, static_cast<std::uint64_t>(concurrent), args.stages ? "--stages" : "transfer.stages",
                            std::to_string(spec.stages));
  std::optional<sp::VariableTimeRendezvousProblem> min_time;
  if (cfg.transfer.objective == "time") min_time.emplace(sp::make_min_time_spec(cfg));
  std::optional<sp::RevolutionGuess> winding;
  const dd::PhaseTrajectory first = first_iterate(cfg, problem, min_time, args.guess_path, winding);

  if (!args.quiet) {
    fmt::print("Spiral solve: {}\n", describe_config(doc));
    fmt::print("  {} -> {}, departure {} TDB, {:.2f} days, {} stages x {} RK8 steps\n",
               spec.departure_body.empty() ? "departure state" : spec.departure_body,
               spec.arrival_body.empty() ? "target state" : spec.arrival_body, sp::format_epoch_tdb(spec.departure),
               spec.tof_days, spec.stages, spec.steps_per_stage);
    fmt::print("  {:.1f} kg, {:.3f} N, Isp {:.0f} s\n", spec.mass_kg, spec.thrust_n, spec.isp_s);
    if (winding)
      fmt::print("  first iterate: {} revolutions, signed throttle along the velocity {:.4f} {:+.4f} (2t/tf - 1): "
                 "{:.4f} of {:.4f} revolutions, semi-major axis {:.4f} of {:.4f} AU\n",
                 *cfg.initial_guess.revolutions, winding->mean_throttle, -winding->throttle_tilt,
                 winding->swept_angle_rad / (2 * M_PI), winding->target_angle_rad / (2 * M_PI),
                 winding->semi_major_axis_au, winding->target_semi_major_axis_au);
    if (min_time)
      fmt::print("  minimum time of flight over [{:.0f}, {:.2f}] days, from {:.2f} days\n", sp::kMinTimeTofMinDays,
                 cfg.transfer.tof_max_days, spec.tof_days);
    fmt::print("  per-stage storage {:.1f} KiB\n", dd::Solver::storage_bytes(problem) / 1024.0 / spec.stages);
    if (n > 1) {
      std::string names;
      for (int i = 1; i < n; ++i) names += (i > 1 ? ", " : "") + entries[static_cast<std::size_t>(i)].name;
      fmt::print("  portfolio: [solver], then {} ({}); {} at a time; the first in this order that converges and "
                 "re-integrates wins\n",
                 names, cfg.portfolio.builtin ? "built in" : "[portfolio]", concurrent);
    }
  }
  if (winding && !winding->matched)
    fmt::print(stderr, "spiral: warning: the first iterate winds {:.4f} revolutions to a semi-major axis of {:.4f} AU, "
               "not the {:.4f} to {:.4f} AU asked for (initial_guess.revolutions = {}): tangential thrust cannot "
               "reach them\n",
               winding->swept_angle_rad / (2 * M_PI), winding->semi_major_axis_au,
               winding->target_angle_rad / (2 * M_PI), winding->target_semi_major_axis_au,
               *cfg.initial_guess.revolutions);
  std::fflush(stdout);

  // A single attempt prints its table live; a portfolio's attempts write to buffers,
  // and the one whose solution is kept is printed afterwards.
  std::vector<Outcome> outcomes(static_cast<std::size_t>(n));
  std::vector<std::ostringstream> tables(static_cast<std::size_t>(n));
  const auto t0 = std::chrono::steady_clock::now();
  const mbh::PortfolioResult pr =
      mbh::run_portfolio(n, concurrent, [&](int i, const std::function<bool()>& cancelled) {
        const auto k = static_cast<std::size_t>(i);
        std::ostream* table = args.quiet ? nullptr : (n == 1 ? static_cast<std::ostream*>(&std::cout) : &tables[k]);
        outcomes[k] = attempt(cfg, entries[k].options, first, args.output_path, table, &cancelled);
        return outcomes[k].converged && outcomes[k].verified;
      });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // The solution kept: the winner; else the first that converged; else the attempt nearest
  // a solution, as the CRTBP kind keeps (crtbp_cmd.cpp, better()): within the feasibility
  // tolerance with the lowest objective, or else with the smallest ||psi||. Before, attempt
  // 0's, however far the others got.
  int keep = pr.winner;
  if (keep < 0)
    for (int i = 0; i < n && keep < 0; ++i)
      if (outcomes[static_cast<std::size_t>(i)].converged) keep = i;
  if (keep < 0) {
    const double tol = cfg.solver.feasibility_tolerance;
    const auto nearer = [&](const dd::Summary& a, const dd::Summary& b) {
      const bool fa = a.constraint_norm <= tol, fb = b.constraint_norm <= tol;
      if (fa != fb) return fa;
      return fa ? a.objective < b.objective : a.constraint_norm < b.constraint_norm;
    };
    keep = 0;
    for (int i = 1; i < n; ++i) {
      const auto k = static_cast<std::size_t>(i);
      if (pr.states[k] == mbh::AttemptState::Failed &&
          nearer(outcomes[k].summary, outcomes[static_cast<std::size_t>(keep)].summary))
        keep = i;
    }
  }
  Outcome& o = outcomes[static_cast<std::size_t>(keep)];
  if (n > 1 && !args.quiet) fmt::print("{}", tables[static_cast<std::size_t>(keep)].str());
  fmt::print("{}", o.log);
  if (n > 1) {
    fmt::print("portfolio ({:.3f} s):\n", wall);
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<std::size_t>(i);
      const Outcome& a = outcomes[k];
      const bool ran = pr.states[k] != mbh::AttemptState::NotRun;
      fmt::print("  {} {:<14} {:<44} {}\n", i == keep ? "*" : " ", entries[k].name,
                 ran ? describe(a) : std::string("not run"),
                 ran ? fmt::format("{:5d} it {:8.3f} s", a.summary.iterations, a.wall_seconds) : std::string());
    }
  }
  nlohmann::json& j = o.solution;
  if (n > 1) {
    nlohmann::json arr = nlohmann::json::array();
    for (int i = 0; i < n; ++i) {
      const auto k = static_cast<std::size_t>(i);
      const Outcome& a = outcomes[k];
      const bool ran = pr.states[k] != mbh::AttemptState::NotRun;
      arr.push_back({{"name", entries[k].name},
                     {"state", ran ? describe(a) : std::string("not run")},
                     {"termination", ran ? dd::to_string(a.summary.termination) : "not_run"},
                     {"verified", a.verified},
                     {"iterations", a.summary.iterations},
                     {"wall_seconds", a.wall_seconds},
                     {"kept", i == keep}});
    }
    j["portfolio"] = {{"attempts", arr}, {"concurrent", concurrent}, {"wall_seconds", wall}, {"kept", entries[static_cast<std::size_t>(keep)].name}};
  }
  if (min_time)
    fmt::print("minimum time of flight {:.4f} days (arrival {} TDB)\n", j["tof_days"].get<double>(),
               j["arrival"]["epoch"].get<std::string>());
  sp::write_json_file(args.output_path, j);
  const dd::Summary& sum = o.summary;
  fmt::print("final mass {:.4f} kg, ||psi|| {:.3e} (miss {:.3f} km, {:.3e} km/s), {:.4f} revolutions, {} iterations, "
             "{:.3f} s -> {}\n",
             j["final_mass_kg"].get<double>(), sum.constraint_norm, j["miss_position_km"].get<double>(),
             j["miss_velocity_kms"].get<double>(), j["revolutions"].get<double>(), sum.iterations, sum.total_seconds,
             args.output_path);
  if (!o.converged) {
    fmt::print(stderr, "spiral: the solve did not converge ({}): {}\n", dd::to_string(sum.termination), sum.message);
    return 1;
  }
  if (!o.verified)
    fmt::print(stderr,
               "spiral: warning: the solution does not re-integrate: an adaptive RK8(7) misses the target by "
               "{:.3f} km and {:.4f} mm/s; raise transfer.max_steps_per_stage (now {}) or the stages, then solve "
               "again\n",
               o.miss_km, o.miss_mms, cfg.transfer.max_steps_per_stage);
  return 0;
}

int run_verify_rendezvous(const nlohmann::json& j, const std::string& path, const VerifyArgs& args) {
  const sp::VerifyReport r = sp::verify_solution(j, path, args.rtol);
  fmt::print("verify {}: adaptive RK8(7) at rtol {:.0e}, {} steps\n", path, r.rtol, r.steps);
  if (!r.integration_error.empty()) {
    fmt::print("  the integration failed at {}\n  NOT FEASIBLE\n", r.integration_error);
    return 1;
  }
  fmt::print("  terminal miss: position {:.4f} km, velocity {:.4f} mm/s\n", r.position_miss_km,
             r.velocity_miss_kms * 1e6);
  fmt::print("  final mass {:.4f} kg (solution file: {:.4f} kg)\n", r.final_mass_kg, r.claimed_final_mass_kg);
  const bool ok = r.position_miss_km < args.max_position_km && r.velocity_miss_kms * 1e6 < args.max_velocity_mms;
  fmt::print("  {} (limits {} km, {} mm/s)\n", ok ? "FEASIBLE" : "NOT FEASIBLE", args.max_position_km,
             args.max_velocity_mms);
  return ok ? 0 : 1;
}

}  // namespace spiral::tool
