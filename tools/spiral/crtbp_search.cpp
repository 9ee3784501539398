// `spiral search` on a CRTBP config (kind = "crtbp" with a [search] table, one phase or several):
// monotonic basin hopping (thesis sec. 3.9.2, Algorithm 1) over the transfer's controls,
// for the better of the many local optima a CRTBP transfer has (search_config.hpp says
// why). Every feasible optimum goes to the archive.
//
// - MBH's decision vector is every stage's controls (throttle, yaw, pitch; or the three
//   Cartesian components), column by column, phase after phase, then the free time
//   variables in days: t_f and tau of one phase (sec. 7.2), or each phase's free duration
//   and tau (eq. 7.9). A hop's random step on a control is search.step / d times a
//   Pareto, Cauchy or uniform draw, d the control's trust-region scaling
//   (solver.control_scaling, eq. 7.7-7.8); on a time variable search.step times the draw
//   in the nondimensional time unit (1/omega, the parameters' trust-region scaling being
//   the identity); each clipped to its bounds.
// - Each hop solves from the incumbent's solution with the perturbed controls: its
//   multipliers, t_f and tau (with several phases: their durations, the target phase and
//   the later phases' initial states), through the attempts of `spiral solve --initial-guess`
//   (crtbp_cmd.hpp, solve_crtbp_transfer). The first solve is the config's cold start
//   (or its [initial_guess] file), as `spiral solve` runs it.
// - A result is feasible when the solve converged and the independent re-integration of
//   `spiral solve` (adaptive RK8(7), rtol 1e-12) meets ||psi|| <= 1e-7. The objective is
//   the propellant over the initial mass; a hop is accepted when it is lower.
// - The archive's records have no epoch (the CRTBP has none): departure JD 0 and
//   arrival JD t_f in days, so `spiral archive list --departure-from` does not apply.
// - One solve at a time by default, and a seed then reproduces a search;
//   search.concurrency K > 1 runs K solves at once (MBH's task arena), each with its share
//   of the cores (the first solve, alone, with all of them).
// - SIGINT, SIGTERM or SIGHUP abandons the solve in flight at its next DDP iteration (not
//   a result) and ends the run 'interrupted', every result before it archived; --resume
//   starts from the archive's heaviest CRTBP solution, re-verified; --hop-log as for the
//   other searches (hop_log.hpp).
#include "crtbp_cmd.hpp"
#include "hop_log.hpp"
#include "kinds.hpp"
#include "search.hpp"
#include "search_run.hpp"
#include "signals.hpp"

#include <spiral/archive/archive.hpp>
#include <spiral/archive/queue.hpp>
#include <spiral/io/memory.hpp>
#include <spiral/kinds/crtbp/crtbp.hpp>
#include <spiral/kinds/crtbp/solution.hpp>
#include <spiral/mbh/mbh.hpp>
#include <spiral/search/hop.hpp>
#include <spiral/search/sink.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <omp.h>
#include <optional>
#include <string>

namespace spiral::tool {
namespace {

namespace sp = spiral::problems;
namespace ar = spiral::archive;
namespace se = spiral::search;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

// What a hop carries: the solution (the next warm start, and the archive's record).
struct CrtbpPayload {
  json solution;  // spiral-crtbp-solution without the config text
  bool feasible = false;
  double final_mass_kg = 0.0, propellant_kg = 0.0, tof_days = 0.0, verified_psi = 0.0;
  mutable std::shared_ptr<const ar::Ticket> ticket;  // coordinating thread only
};
const CrtbpPayload* payload_of(const std::shared_ptr<const void>& p) {
  return static_cast<const CrtbpPayload*>(p.get());
}

// A free time variable (days) where a solution file holds it, with its bounds and the
// config's value.
struct TimeVariable {
  json::json_pointer at;
  double lo = 0.0, hi = 0.0, config = 0.0;
};
std::vector<TimeVariable> time_variables(const sp::CrtbpSpec& s) {
  std::vector<TimeVariable> v;
  using ptr = json::json_pointer;
  if (s.phases.empty() && s.free_tof) v.push_back({ptr("/tof_days"), s.tof_min_days, s.tof_max_days, s.tof_days});
  for (std::size_t i = 0; i < s.phases.size(); ++i)
    if (const auto& p = s.phases[i]; p.free_tof)
      v.push_back({ptr("/phases/" + std::to_string(i) + "/tof_days"), p.tof_min_days, p.tof_max_days, p.tof_days});
  if (s.free_phase)
    v.push_back({ptr("/arrival/phase_days"), s.phase_min_days, s.phase_max_days, s.arrival_phase_days});
  return v;
}

// A solution as MBH's decision vector: the controls (3 x stages, column by column, phase
// after phase), then the time variables.
Eigen::VectorXd decision_of(const json& solution, const sp::CrtbpConfig& cfg, const std::vector<TimeVariable>& tv) {
  const std::vector<Eigen::MatrixXd> u = crtbp_controls(cfg, solution, "the solution");
  Eigen::Index n = 0;
  for (const auto& m : u) n += m.size();
  Eigen::VectorXd x(n + static_cast<Eigen::Index>(tv.size()));
  n = 0;
  for (const auto& m : u) {
    x.segment(n, m.size()) = Eigen::Map<const Eigen::VectorXd>(m.data(), m.size());
    n += m.size();
  }
  for (const auto& t : tv) x[n++] = solution.at(t.at).get<double>();
  return x;
}

// MBH's decision vector as the controls of each phase (3 x stages).
std::vector<Eigen::MatrixXd> controls_by_phase(const Eigen::VectorXd& x, const std::vector<int>& stages) {
  std::vector<Eigen::MatrixXd> u;
  Eigen::Index at = 0;
  for (const int n : stages) {
    u.push_back(Eigen::Map<const Eigen::MatrixXd>(x.data() + at, sp::CrtbpTransferProblem::nu, n));
    at += static_cast<Eigen::Index>(sp::CrtbpTransferProblem::nu) * n;
  }
  return u;
}

std::string stages_text(const std::vector<int>& stages) {
  std::string t;
  for (const int n : stages) t += (t.empty() ? "" : " + ") + std::to_string(n);
  return t;
}

const char* control_name(sp::CrtbpControl c) {
  for (const auto& [name, value] : sp::kCrtbpControls)
    if (value == c) return name;
  return "?";
}

}  // namespace

int run_search_crtbp(const sp::ConfigDocument& doc, const SearchArgs& args) {
  const SignalScope signals;
  constexpr const char* kWhat = "a CRTBP search";
  refuse_mpirun(kWhat);
  sp::CrtbpConfig cfg = sp::parse_crtbp_config(doc);
  if (!cfg.search)
    throw sp::ConfigError("search", "", "`spiral search` on a CRTBP config needs a [search] table (seed, and max_hops, "
                                        "minutes or max_hops_without_improvement)", doc.source);
  if (cfg.spec.minimum_time)
    throw sp::ConfigError("transfer.objective", "\"time\"",
                          "a search archives and hops on propellant; solve a minimum-time transfer with `spiral solve`",
                          doc.source);
  auto& so = *cfg.search;
  check_one_process_args(args, kWhat);
  apply_search_args(args, so);
  const std::string archive_path = args.archive.empty() ? so.archive : args.archive;
  const std::unique_ptr<ddp::Problem> problem = crtbp_problem(cfg);
  const std::vector<int> stages = crtbp_stage_counts(cfg);
  sp::require_solver_memory(*problem, static_cast<std::uint64_t>(so.concurrency),
                            stages.size() > 1 ? "transfer.phases" : "transfer.stages",
                            stages.size() > 1 ? std::to_string(stages.size()) : std::to_string(cfg.spec.stages));
  // Concurrent solves share the cores: each chooses its OpenMP threads up to its share
  // (as the rendezvous portfolio's), unless [solver] or the entry fixes them. The first
  // solve (the cold start) runs alone, on all of them.
  const sp::CrtbpConfig cfg_alone = cfg;
  if (so.concurrency > 1) {
    const int share = std::max(1, omp_get_max_threads() / so.concurrency);
    auto limit = [&](ddp::Options& o) {
      if (o.threads == 0 && o.max_threads == 0) o.max_threads = share;
    };
    limit(cfg.solver);
    for (auto& e : cfg.portfolio.entries) limit(e.options);
  }
  const int nu = sp::CrtbpTransferProblem::nu;
  int N = 0;  // stages in all
  for (const int n : stages) N += n;
  const std::vector<TimeVariable> times = time_variables(cfg.spec);
  const Eigen::Index n_controls = static_cast<Eigen::Index>(nu) * N;
  const double m0 = cfg.spec.mass_kg;

  const ar::OpenOptions oo = search_open_options(args.resume);
  std::optional<ar::Archive> archive_holder;
  std::shared_ptr<CrtbpPayload> resumed;
  std::int64_t resumed_from = 0;
  std::string notes;
  if (args.resume) {
    archive_holder.emplace(ar::Archive::open(archive_path, oo));
    ar::Filter f;
    f.order = ar::Order::final_mass_desc;
    for (const auto& row : archive_holder->query(f)) {
      const json j = json::parse(row.solution_json, nullptr, false);
      if (!sp::is_crtbp_solution(j) || crtbp_stage_counts(j) != stages) continue;
      resumed = std::make_shared<CrtbpPayload>();
      resumed->solution = j;
      resumed->final_mass_kg = row.final_mass_kg;
      resumed->propellant_kg = j.at("propellant_kg").get<double>();
      resumed->tof_days = row.tof_days;
      resumed_from = row.id;
      resumed->ticket = std::make_shared<const ar::Ticket>(ar::Ticket{resumed_from});
      notes = fmt::format("resumed from solution {} ({:.4f} kg)", row.id, row.final_mass_kg);
      break;
    }
    if (!resumed)
      throw ToolBadInput(fmt::format("--resume: archive {} holds no CRTBP solution on {} stages to resume from",
                                     archive_path, stages_text(stages)));
  }

  const auto start = Clock::now();
  auto seconds = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };

  // A solve: from the incumbent with the start's controls, or (no payload) the cold start.
  const mbh::LocalSolve solve = [&](const mbh::Candidate& c) {
    mbh::LocalResult r;
    const auto t0 = Clock::now();
    if (resumed) {
      // The initial candidate of --resume: the archived solution, re-integrated again.
      const auto v = sp::verify_crtbp_solution(resumed->solution, "the resumed solution", kCrtbpSolveRtol);
      resumed->verified_psi = v.psi_norm;
      resumed->feasible = reintegrates(v);
      r.x = decision_of(resumed->solution, cfg, times);
      r.objective = resumed->propellant_kg / m0;
      r.constraint_norm = resumed->solution.value("constraint_norm", NAN);
      r.feasible = resumed->feasible;
      r.iterations = 0;
      r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
      r.payload = std::move(resumed);
      resumed.reset();
      return r;
    }
    const CrtbpPayload* from = payload_of(c.payload);
    std::optional<std::vector<Eigen::MatrixXd>> u;
    json start;  // the incumbent at the hop's time variables
    if (from) {
      u = controls_by_phase(c.x, stages);
      start = from->solution;
      for (std::size_t i = 0; i < times.size(); ++i)
        start[times[i].at] = c.x[n_controls + static_cast<Eigen::Index>(i)];
    }
    se::StopObserver stop([] { return stop_signalled(); });
    CrtbpSolveOutcome o;
    try {
      o = from ? solve_crtbp_transfer(cfg, &start, &*u, &stop)
               : solve_crtbp_transfer(cfg_alone, nullptr, nullptr, &stop);
    } catch (const se::SolveAbandoned&) {
      r.x = c.x;
      r.iterations = -1;  // abandoned for a stop signal: not a result
      return r;
    }
    auto out = std::make_shared<CrtbpPayload>();
    out->solution = o.solution;
    out->solution.erase("config");  // the run holds it once
    out->final_mass_kg = o.solution.at("final_mass_kg").get<double>();
    out->propellant_kg = o.solution.at("propellant_kg").get<double>();
    out->tof_days = o.solution.at("tof_days").get<double>();
    out->verified_psi = o.verified_psi;
    out->feasible = o.verified;
    r.x = decision_of(out->solution, cfg, times);
    r.iterations = o.summary.iterations;
    r.constraint_norm = o.summary.constraint_norm;
    r.objective = out->propellant_kg / m0;
    r.feasible = out->feasible && std::isfinite(r.objective);
    r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    r.payload = std::move(out);
    return r;
  };

  if (!archive_holder) archive_holder.emplace(ar::Archive::open(archive_path, oo));
  ar::Archive& archive = *archive_holder;
  const std::int64_t run_id = begin_search_run(
      archive, cfg.text, so.seed,
      fmt::format("CRTBP controls, {} steps of {}{}", so.distribution, so.step, notes.empty() ? "" : "; " + notes));
  ar::SolutionQueue queue(archive, {});
  se::ArchiveSink sink(queue, {run_id, so.distribution, [] { return stop_signalled(); }, nullptr});
  const auto& s = cfg.spec;
  if (!args.quiet) {
    fmt::print("Spiral search over the controls: {} -> run {} in {}\n", describe_config(doc), run_id, archive_path);
    fmt::print("  {}: {} stages over {:.4f} days, {} controls{}; {} steps of {} (trust-region units); seed {}, max "
               "hops {}, minutes {}{}\n",
               s.name.empty() ? "CRTBP transfer" : s.name, stages_text(stages), s.tof_days, control_name(s.control),
               times.empty() ? "" : fmt::format(" and {} time variable(s)", times.size()), so.distribution, so.step,
               so.seed, so.max_hops, so.minutes,
               so.concurrency > 1 ? fmt::format("; {} solves at once", so.concurrency) : std::string());
    if (!notes.empty()) fmt::print("  {}\n", notes);
    fmt::print("  {:>5} {:>12} {:>12} {:>10} {:>6} {:>8} {:>10}  {}\n", "hop", "m_f (kg)", "prop. (kg)", "t_f (d)",
               "iter", "seconds", "verify", "result");
    std::fflush(stdout);
  }

  // Bounds and step scales per control, stage by stage, phase by phase.
  Eigen::VectorXd lo(nu), hi(nu), d = Eigen::VectorXd::Ones(nu);
  const auto& cs = cfg.solver.control_scaling;
  for (int i = 0; i < nu; ++i)
    if (!cs.empty()) d[i] = cs.size() == 1 ? cs[0] : cs[static_cast<std::size_t>(i)];
  mbh::Options mo;
  mo.lower.resize(n_controls + static_cast<Eigen::Index>(times.size()));
  mo.upper.resize(mo.lower.size());
  mo.step_scale.resize(mo.lower.size());
  Eigen::Index at = 0;
  for (std::size_t i = 0; i < stages.size(); ++i) {
    problem->control_bounds(static_cast<int>(i), 0, lo, hi);  // the same on every stage of a phase
    const Eigen::Index n = static_cast<Eigen::Index>(nu) * stages[i];
    mo.lower.segment(at, n) = lo.replicate(stages[i], 1);
    mo.upper.segment(at, n) = hi.replicate(stages[i], 1);
    at += n;
  }
  mo.step_scale.head(n_controls) = (so.step * d.cwiseInverse()).replicate(N, 1);
  const double time_unit_days = cfg.spec.time_s / 86400.0;
  for (std::size_t i = 0; i < times.size(); ++i) {
    const Eigen::Index k = n_controls + static_cast<Eigen::Index>(i);
    mo.lower[k] = times[i].lo;
    mo.upper[k] = times[i].hi;
    mo.step_scale[k] = so.step * time_unit_days;
  }
  mo.distribution = mbh::step_distribution(so.distribution);
  mo.pareto_alpha = so.pareto_alpha;
  set_search_stops(mo, so);
  mo.concurrency = so.concurrency;
  int feasible = 0;
  double best_mass = 0.0;
  HopLog hop_log;
  if (!args.hop_log.empty()) hop_log.open(args.hop_log);
  mo.on_event = [&](const mbh::Event& e) {
    if (e.kind != mbh::EventKind::Initial && e.kind != mbh::EventKind::HopResult) return;
    queue.flush();
    if (e.result.iterations == -1) return;  // abandoned for a stop signal
    const CrtbpPayload* out = payload_of(e.result.payload);
    if (!e.result.error.empty()) fmt::print(stderr, "spiral: hop {}: the solve failed: {}\n", e.hop, e.result.error);
    std::shared_ptr<const ar::Ticket> ticket;
    const bool resumed_start = e.kind == mbh::EventKind::Initial && resumed_from > 0;
    const bool ok = out && out->feasible && e.result.feasible;
    if (resumed_start && ok) {
      ticket = out->ticket;  // --resume's start: in the archive already
    } else if (ok) {
      ar::SolutionRecord rec = hop_record(e, run_id, seconds(), so.distribution);
      rec.final_mass_kg = out->final_mass_kg;
      rec.t0_jd = 0.0;  // no epoch in the CRTBP: days from departure
      rec.tf_jd = out->tof_days;
      rec.tof_days = out->tof_days;
      rec.solution_json = out->solution.dump();
      std::shared_ptr<const ar::Ticket> parent;
      if (const CrtbpPayload* from = payload_of(e.start.payload)) parent = from->ticket;
      ticket = sink.push(rec, parent);
      out->ticket = ticket;
      queue.flush();
    }
    if (ok) {
      ++feasible;
      best_mass = std::max(best_mass, out->final_mass_kg);
    }
    if (!args.hop_log.empty()) {
      auto num = [](double x) { return std::isfinite(x) ? json(x) : json(); };
      json line = hop_line(seconds(), e);
      const CrtbpPayload* from = payload_of(e.start.payload);
      line["start"] = {{"final_mass_kg", from ? json(from->final_mass_kg) : json()}};
      if (!times.empty() && from) {
        // The hop's time variables (days), in time_variables' order; the result's are in its solution.
        json t = json::array();
        for (std::size_t i = 0; i < times.size(); ++i)
          t.push_back(e.start.x[n_controls + static_cast<Eigen::Index>(i)]);
        line["start"]["time_variables_days"] = t;
      }
      json& r = line["result"];
      r["final_mass_kg"] = ok ? json(out->final_mass_kg) : json();
      r["propellant_kg"] = ok ? json(out->propellant_kg) : json();
      r["tof_days"] = ok ? json(out->tof_days) : json();
      r["verify_psi"] = out ? num(out->verified_psi) : json();
      close_hop_line(line, ok, e, ticket, feasible, best_mass);
      hop_log.write(line);
    }
    if (!args.quiet) {
      const std::string what = !out ? "failed" : ok ? (e.accepted ? "feasible, accepted" : "feasible")
                                                    : "not converged or not verified";
      fmt::print("  {:>5} {:>12.4f} {:>12.4f} {:>10.4f} {:>6} {:>8.1f} {:>10.1e}  {}{}\n", e.hop,
                 out ? out->final_mass_kg : NAN, out ? out->propellant_kg : NAN, out ? out->tof_days : NAN,
                 e.result.iterations, e.result.seconds, out ? out->verified_psi : NAN, what,
                 ticket && ticket->id > 0 ? fmt::format(", id {}", ticket->id) : std::string());
      std::fflush(stdout);
    }
  };

  mbh::Candidate initial{Eigen::VectorXd::Zero(mo.lower.size()), nullptr};  // the cold start's: not read
  for (std::size_t i = 0; i < times.size(); ++i) initial.x[n_controls + static_cast<Eigen::Index>(i)] = times[i].config;
  const SearchEnd end = run_search_to_end(solve, initial, mo, archive, queue, sink, run_id);
  const int sig = end.signal;
  fmt::print("CRTBP search {}: run {} {}, {} hops, {} feasible, {} solution(s) archived ({} duplicate(s) counted) in "
             "{}; best {:.4f} kg. `spiral archive best --archive {}` prints it.\n",
             sig ? fmt::format("interrupted ({})", signal_name(sig)) : "done", run_id, ar::to_string(end.status),
             end.result.hops, feasible, queue.written(), queue.duplicates(), archive_path, best_mass, archive_path);
  return search_exit_code(end, feasible);
}

}  // namespace spiral::tool
