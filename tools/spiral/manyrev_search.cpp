// `spiral search` on a many-revolution config (kind = "manyrev" with a [search] table):
// monotonic basin hopping (thesis sec. 3.9.2, Algorithm 1) over the number of
// revolutions N_rev, the thesis' future work and a way to trace fuel against time of
// flight (sec. 5.3.3, Fig. 5.7). Every feasible optimum goes to the archive with its
// N_rev, propellant and time of flight; `spiral archive pareto` prints the
// non-dominated ones.
//
// - MBH's decision vector is N_rev, a real number in [revolutions_min, revolutions_max]:
//   a hop's random step (step_revolutions times a Pareto, Cauchy or uniform draw) is
//   rounded to the grid revolutions_min + k revolution_step, and moved one grid step
//   further when it would land on the incumbent's N_rev again (a solve it has done).
// - Each hop warm-starts from the incumbent's solution, its controls and multipliers
//   resampled to the new number of revolutions with each control at its phase in the
//   orbit (manyrev_guess_from_json, resample_manyrev_controls), and solves the
//   fuel-optimal problem; the first solve starts from the config's first iterate with
//   its [continuation].
// - A result is feasible when the solve converged and an independent re-integration
//   (adaptive RK8(7), the transformed equations in the anomaly, rtol 1e-13, as `spiral
//   verify`) meets ||psi|| <= 1e-7. The objective is the propellant.
// - One solve at a time (each solve uses [solver] threads); a seed reproduces a search.
//   Signals, --resume (from the archive's heaviest solution), --hop-log (hop_log.hpp) and
//   the archive's queue as for the date search; the islands of mpirun are for the date
//   search only.
#include "hop_log.hpp"
#include "kinds.hpp"
#include "manyrev_cmd.hpp"
#include "search.hpp"
#include "search_run.hpp"
#include "signals.hpp"

#include <spiral/archive/archive.hpp>
#include <spiral/archive/queue.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/io/json.hpp>
#include <spiral/io/memory.hpp>
#include <spiral/kinds/manyrev/guess.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>
#include <spiral/mbh/mbh.hpp>
#include <spiral/search/hop.hpp>
#include <spiral/search/sink.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <optional>
#include <string>

namespace spiral::tool {
namespace {

namespace sp = spiral::problems;
namespace dd = spiral::ddp;
namespace ar = spiral::archive;
namespace se = spiral::search;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

// What a hop carries: the solution (for the next warm start and the archive).
struct RevPayload {
  double revolutions = 0.0;
  json solution;            // spiral-manyrev-solution without the config text
  bool feasible = false;
  double final_mass_kg = 0.0, propellant_kg = 0.0, tof_days = 0.0, verified_psi = 0.0;
  mutable std::shared_ptr<const ar::Ticket> ticket;  // coordinating thread only
};
const RevPayload* payload_of(const std::shared_ptr<const void>& p) { return static_cast<const RevPayload*>(p.get()); }

// The independent re-integration of `out.solution` (`spiral verify`'s tighter pass): sets
// verified_psi and feasible. Returns "" or what made the re-integration fail (then not
// feasible: not verified).
std::string verify_payload(RevPayload& out, const std::string& what) {
  const ManyRevReintegration r = reintegrate_manyrev(out.solution, what);
  if (r.error.empty()) out.verified_psi = r.psi_norm;
  out.feasible = r.feasible();
  return r.error;
}

struct RevGrid {
  double lo, hi, step;
  [[nodiscard]] double snap(double x) const {
    const double k = std::round((x - lo) / step);
    return std::clamp(lo + k * step, lo, hi);
  }
};

}  // namespace

int run_search_manyrev(const sp::ConfigDocument& doc, const SearchArgs& args) {
  const SignalScope signals;
  constexpr const char* kWhat = "a search over the number of revolutions";
  refuse_mpirun(kWhat);
  sp::ManyRevConfig cfg = sp::parse_manyrev_config(doc);
  if (!cfg.search)
    throw sp::ConfigError("search", "", "`spiral search` on a many-revolution config needs a [search] table "
                                        "(seed, revolutions = [min, max], max_hops or minutes)", doc.source);
  auto& so = *cfg.search;
  check_one_process_args(args, kWhat);
  apply_search_args(args, so);
  const std::string archive_path = args.archive.empty() ? so.archive : args.archive;
  const RevGrid grid{so.revolutions_min, so.revolutions_max, so.revolution_step};
  {
    // The largest problem of the range must fit in memory.
    sp::ManyRevSpec big = cfg.spec;
    big.revolutions = so.revolutions_max;
    sp::require_solver_memory(sp::ManyRevProblem(big), 1, "search.revolutions", fmt::format("{}", so.revolutions_max));
  }

  // The archive: opened after every input has been read, except for --resume.
  const ar::OpenOptions oo = search_open_options(args.resume);
  std::optional<ar::Archive> archive_holder;
  // --resume starts from the archive's heaviest solution as it is: the search's first
  // "solve" is that solution, re-verified, not a new solve from it (which on Case B costs
  // as long as a hop and moves the optimum by a gram).
  std::shared_ptr<RevPayload> resumed;
  double start_revs = cfg.spec.revolutions;
  std::int64_t resumed_from = 0;
  std::string notes;
  if (args.resume) {
    archive_holder.emplace(ar::Archive::open(archive_path, oo));
    ar::Filter f;
    f.order = ar::Order::final_mass_desc;
    f.limit = 1;
    const auto rows = archive_holder->query(f);
    if (rows.empty() || !rows[0].revolutions)
      throw ToolBadInput(fmt::format("--resume: archive {} holds no many-revolution solution to resume from",
                                     archive_path));
    const auto best = archive_holder->get(rows[0].id);
    resumed = std::make_shared<RevPayload>();
    resumed->solution = json::parse(best->solution_json);
    resumed->revolutions = *best->revolutions;
    resumed->final_mass_kg = best->final_mass_kg;
    resumed->propellant_kg = resumed->solution.at("propellant_kg").get<double>();
    resumed->tof_days = best->tof_days;
    start_revs = *best->revolutions;
    resumed_from = best->id;
    resumed->ticket = std::make_shared<const ar::Ticket>(ar::Ticket{resumed_from});
    notes = fmt::format("resumed from solution {} ({} revolutions, {:.3f} kg)", best->id, *best->revolutions,
                        best->final_mass_kg);
  }

  const auto start = Clock::now();
  auto seconds = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  const double m0 = cfg.spec.mass_kg;

  // One solve at N_rev from `from` (null: the config's first iterate and continuation).
  auto solve_at = [&](double revs, const RevPayload* from) {
    mbh::LocalResult r;
    r.x = Eigen::VectorXd::Constant(1, revs);
    sp::ManyRevSpec spec = cfg.spec;
    spec.revolutions = revs;
    sp::ManyRevProblem p(spec);
    dd::PhaseTrajectory guess;
    const json* src = from ? &from->solution : nullptr;
    if (src)
      guess = sp::manyrev_guess_from_json(*src, "the incumbent", p);
    else if (!cfg.initial_guess.file.empty())
      guess = sp::manyrev_guess_from_json(sp::read_json_file(cfg.initial_guess.file), cfg.initial_guess.file, p);
    else
      guess = sp::manyrev_first_iterate(p, cfg.initial_guess, sp::pitch_law_from(cfg.pitch_law));
    dd::Trajectory traj{guess};
    se::StopObserver observer([] { return stop_signalled(); });
    dd::Summary sum;
    const auto t0 = Clock::now();
    try {
      sum = sp::solve_manyrev(p, src ? std::vector<double>{} : cfg.energy_to_fuel, cfg.solver, traj, &observer);
    } catch (const se::SolveAbandoned&) {
      r.iterations = -1;
      return r;
    }
    auto out = std::make_shared<RevPayload>();
    out->revolutions = revs;
    out->solution = sp::manyrev_solution_to_json(p, traj[0], sum, "");
    out->solution.erase("config");  // the run holds it once; `spiral archive export` puts it back
    out->final_mass_kg = out->solution.at("final_mass_kg").get<double>();
    out->propellant_kg = out->solution.at("propellant_kg").get<double>();
    out->tof_days = out->solution.at("tof_days").get<double>();
    r.iterations = sum.iterations;
    r.constraint_norm = sum.constraint_norm;
    r.objective = out->propellant_kg / m0;
    if (sum.converged() && std::isfinite(r.objective)) verify_payload(*out, "the hop");  // a failure: not feasible
    r.feasible = out->feasible;
    r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    r.payload = std::move(out);
    return r;
  };

  // A hop: the start's N_rev on the grid, never the incumbent's own. The same N_rev from
  // the same incumbent is the same deterministic solve: its result is reused (the
  // archive counts it again as a duplicate), with the seconds of the original solve.
  std::shared_ptr<const void> cache_owner;
  std::map<long long, mbh::LocalResult> cache;  // by grid index, for cache_owner
  const mbh::LocalSolve solve = [&](const mbh::Candidate& c) {
    if (resumed) {
      // The initial candidate of --resume: the archived solution, verified again.
      mbh::LocalResult r;
      r.x = Eigen::VectorXd::Constant(1, resumed->revolutions);
      r.iterations = 0;
      r.constraint_norm = resumed->solution.value("constraint_norm", NAN);
      r.objective = resumed->propellant_kg / m0;
      const auto t0 = Clock::now();
      r.error = verify_payload(*resumed, "the resumed solution");
      r.feasible = resumed->feasible;
      r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
      r.payload = std::move(resumed);
      resumed.reset();
      return r;
    }
    const RevPayload* from = payload_of(c.payload);
    double revs = grid.snap(c.x[0]);
    if (from && std::abs(revs - from->revolutions) < 0.5 * grid.step) {
      const double dir = c.x[0] >= from->revolutions ? 1.0 : -1.0;
      revs = grid.snap(from->revolutions + dir * grid.step);
      if (std::abs(revs - from->revolutions) < 0.5 * grid.step) revs = grid.snap(from->revolutions - dir * grid.step);
    }
    if (c.payload != cache_owner) {
      cache.clear();
      cache_owner = c.payload;
    }
    const long long k = std::llround((revs - grid.lo) / grid.step);
    if (const auto it = cache.find(k); it != cache.end()) return it->second;
    mbh::LocalResult r = solve_at(revs, from);
    if (r.iterations >= 0) cache.emplace(k, r);
    return r;
  };

  if (!archive_holder) archive_holder.emplace(ar::Archive::open(archive_path, oo));
  ar::Archive& archive = *archive_holder;
  const std::int64_t run_id =
      begin_search_run(archive, cfg.text, so.seed,
                       fmt::format("revolutions {} to {} by {}{}", so.revolutions_min, so.revolutions_max,
                                   so.revolution_step, notes.empty() ? "" : "; " + notes));
  ar::SolutionQueue queue(archive, {});
  // Pushes wait for room in a full queue rather than drop a result (sink.hpp).
  se::ArchiveSink sink(queue, {run_id, so.distribution, [] { return stop_signalled(); }, nullptr});
  const auto& s = cfg.spec;
  if (!args.quiet) {
    fmt::print("Spiral search over revolutions: {} -> run {} in {}\n", describe_config(doc), run_id, archive_path);
    fmt::print("  N_rev in [{}, {}] by {}, first {}; {} steps of {} revolutions; seed {}, max hops {}, minutes {}\n",
               so.revolutions_min, so.revolutions_max, so.revolution_step, start_revs, so.distribution,
               so.step_revolutions, so.seed, so.max_hops, so.minutes);
    fmt::print("  {} stages per revolution, {} state, {} anomaly; {:.1f} kg, {:.4g} N, Isp {:.0f} s\n",
               s.stages_per_revolution, sp::to_string(s.state), sp::to_string(s.anomaly), s.mass_kg, s.thrust_n,
               s.isp_s);
    if (!notes.empty()) fmt::print("  {}\n", notes);
    fmt::print("  {:>5} {:>8} {:>12} {:>12} {:>10} {:>6} {:>8} {:>10}  {}\n", "hop", "N_rev", "m_f (kg)",
               "prop. (kg)", "t_f (d)", "iter", "seconds", "verify", "result");
    std::fflush(stdout);
  }

  mbh::Options mo;
  mo.lower = Eigen::VectorXd::Constant(1, so.revolutions_min);
  mo.upper = Eigen::VectorXd::Constant(1, so.revolutions_max);
  mo.step_scale = Eigen::VectorXd::Constant(1, so.step_revolutions);
  mo.distribution = mbh::step_distribution(so.distribution);
  mo.pareto_alpha = so.pareto_alpha;
  set_search_stops(mo, so);
  int feasible = 0;
  double best_mass = 0.0;
  HopLog hop_log;
  if (!args.hop_log.empty()) hop_log.open(args.hop_log);
  mo.on_event = [&](const mbh::Event& e) {
    if (e.kind != mbh::EventKind::Initial && e.kind != mbh::EventKind::HopResult) return;
    queue.flush();
    if (e.result.iterations == -1) return;  // abandoned for a stop signal
    const RevPayload* out = payload_of(e.result.payload);
    if (!e.result.error.empty()) fmt::print(stderr, "spiral: hop {}: the solve failed: {}\n", e.hop, e.result.error);
    std::shared_ptr<const ar::Ticket> ticket;
    const bool resumed_start = e.kind == mbh::EventKind::Initial && resumed_from > 0;
    if (resumed_start && out && out->feasible) {
      ticket = out->ticket;  // --resume's start: in the archive already
      ++feasible;
      best_mass = std::max(best_mass, out->final_mass_kg);
    } else if (out && out->feasible && e.result.feasible) {
      ar::SolutionRecord rec = hop_record(e, run_id, seconds(), so.distribution);
      rec.final_mass_kg = out->final_mass_kg;
      const double epoch = s.epoch.jd();
      rec.t0_jd = s.backward ? epoch - out->tof_days : epoch;
      rec.tf_jd = s.backward ? epoch : epoch + out->tof_days;
      rec.tof_days = out->tof_days;
      rec.revolutions = out->revolutions;
      rec.solution_json = out->solution.dump();
      std::shared_ptr<const ar::Ticket> parent;
      if (const RevPayload* from = payload_of(e.start.payload)) parent = from->ticket;
      ticket = sink.push(rec, parent);
      out->ticket = ticket;
      queue.flush();
      ++feasible;
      best_mass = std::max(best_mass, out->final_mass_kg);
    }
    if (!args.hop_log.empty()) {
      const bool ok = out && out->feasible && e.result.feasible;
      auto num = [](double x) { return std::isfinite(x) ? json(x) : json(); };
      json line = hop_line(seconds(), e);
      // The warm start's N_rev (null: the first iterate of the config or of --resume).
      const RevPayload* from = payload_of(e.start.payload);
      line["start"] = {{"revolutions", from ? json(from->revolutions) : json()}};
      json& r = line["result"];
      r["revolutions"] = out ? json(out->revolutions) : e.result.x.size() ? json(e.result.x[0]) : json();
      r["final_mass_kg"] = ok ? json(out->final_mass_kg) : json();
      r["propellant_kg"] = ok ? json(out->propellant_kg) : json();
      r["tof_days"] = ok ? json(out->tof_days) : json();
      r["verify_psi"] = out && out->verified_psi > 0.0 ? num(out->verified_psi) : json();
      close_hop_line(line, ok, e, ticket, feasible, best_mass);
      hop_log.write(line);
    }
    if (!args.quiet) {
      const double revs = e.result.x.size() ? e.result.x[0] : 0.0;
      const std::string what = !out ? "failed" : out->feasible ? (e.accepted ? "feasible, accepted" : "feasible")
                                                : "not converged or not verified";
      fmt::print("  {:>5} {:>8.2f} {:>12.4f} {:>12.4f} {:>10.4f} {:>6} {:>8.1f} {:>10.1e}  {}{}\n", e.hop, revs,
                 out ? out->final_mass_kg : NAN, out ? out->propellant_kg : NAN, out ? out->tof_days : NAN,
                 e.result.iterations, e.result.seconds, out ? out->verified_psi : NAN, what,
                 ticket && ticket->id > 0 ? fmt::format(", id {}", ticket->id) : std::string());
      std::fflush(stdout);
    }
  };

  mbh::Candidate initial{Eigen::VectorXd::Constant(1, start_revs), nullptr};
  const SearchEnd end = run_search_to_end(solve, initial, mo, archive, queue, sink, run_id);
  const int sig = end.signal;
  fmt::print("search over revolutions {}: run {} {}, {} hops, {} feasible, {} solution(s) archived ({} duplicate(s) "
             "counted) in {}; best {:.4f} kg. `spiral archive pareto --archive {}` prints the front.\n",
             sig ? fmt::format("interrupted ({})", signal_name(sig)) : "done", run_id, ar::to_string(end.status),
             end.result.hops, feasible, queue.written(), queue.duplicates(), archive_path, best_mass, archive_path);
  return search_exit_code(end, feasible);
}

}  // namespace spiral::tool
