// `spiral search`: monotonic basin hopping (thesis sec. 3.9.2, Algorithm 1) over the
// departure and arrival dates w = [t0, tf] of the variable-time rendezvous (sec. 3.9.1).
//
// - MBH's decision vector is w in days since the start of the departure window; the
//   payload carries the DDP trajectory (controls and multipliers) through each hop.
// - One hop is a spiral::search::HopSolver call (mbh/search/include/spiral/search/hop.hpp):
//   the DDP solve, its re-solve when the time of flight leaves the window, and the
//   feasibility criteria (converged, within the window, verified by re-propagation).
// - Every feasible hop result (the initial solve included, not only improvements) is
//   archived by a spiral::search::ArchiveSink (mbh/search/include/spiral/search/sink.hpp)
//   on the coordinating thread, with its parent (the incumbent it was
//   perturbed from) when that one is archived too.
// - A start whose time of flight is outside [tof_min, tof_max] (after the perturbation
//   or a restart) is repaired by moving tf, before the solve.
// - Archived through an archive::SolutionQueue: while another client holds the
//   archive's lock or the disk is full, verified results wait in memory (at most
//   search.archive_queue; then the search waits for the archive) and are written
//   once it can be written again; the status line says so. After
//   search.archive_retry_minutes without a single write the search gives up
//   (exit 4, the unwritten count in the message). Near-identical optima of the run
//   (archive::DuplicateTolerance) are counted in the first one's row. The solution
//   JSON is stored without the config text, which the run row holds once.
// - SIGINT, SIGTERM, SIGHUP: the solves in flight are abandoned at their next DDP
//   iteration, every verified result is written, the run is marked 'interrupted'
//   and the exit code is 128 + the signal (130, 143, 129). A second such signal
//   ends the process at once (the archive stays consistent; the next writer marks
//   the run 'interrupted'). SIGPIPE is ignored: a closed stdout (`| head`) only
//   silences the progress lines.
// - A solve that throws (std::bad_alloc included) is an infeasible hop, reported
//   on stderr and counted on the status line; at the 10th the run ends as failed
//   (exit 3). The problem's memory (K solves x ddp::Solver::storage_bytes) is
//   checked against the memory limit (problems/memory.hpp) before the search starts.
// - --resume starts from the best solution of the whole archive (any run).
// - SPIRAL_SEARCH_TRACE=1 in the environment prints every solve and verification.
// - --hop-log FILE appends one JSON object per line for each hop (HopLog below), flushed
//   line by line, so a killed search leaves whole lines. A write that fails (a full
//   disk) is reported once and ends the log, not the search.
#include "search.hpp"

#include <spiral/archive/archive.hpp>
#include <spiral/archive/queue.hpp>
#include <spiral/ddp/solver.hpp>
#include <spiral/mbh/mbh.hpp>
#include <spiral/astro/ephemeris.hpp>
#include <spiral/io/memory.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>
#include <spiral/kinds/rendezvous/rendezvous_tv.hpp>
#include <spiral/kinds/rendezvous/search_config.hpp>
#include <spiral/kinds/rendezvous/solution.hpp>
#include <spiral/search/hop.hpp>
#include <spiral/search/sink.hpp>

#include <fmt/core.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>

#include <unistd.h>

namespace spiral::tool {
namespace {

namespace sp = spiral::problems;
namespace dd = spiral::ddp;
namespace ar = spiral::archive;
namespace se = spiral::search;
using se::days_of_w;
using se::trajectory_from_json;
using se::w_of_days;
using json = nlohmann::json;
using Clock = std::chrono::steady_clock;

// The first stop signal (SIGINT, SIGTERM or SIGHUP); 0 while none arrived.
std::atomic<int> g_signal{0};
extern "C" void on_stop_signal(int sig) {
  int none = 0;
  if (!g_signal.compare_exchange_strong(none, sig)) {
    // The second one: end at once, by the signal's default action.
    std::signal(sig, SIG_DFL);
    std::raise(sig);
  }
}
bool stop_signalled() { return g_signal.load() != 0; }

// Installs the stop handlers and ignores SIGPIPE for the life of a search.
class SignalScope {
 public:
  SignalScope() {
    g_signal.store(0);
    struct sigaction sa {};
    sa.sa_handler = on_stop_signal;
    sigemptyset(&sa.sa_mask);
    for (int i = 0; i < 3; ++i) sigaction(kStop[i], &sa, &old_[i]);
    struct sigaction ign {};
    ign.sa_handler = SIG_IGN;
    sigemptyset(&ign.sa_mask);
    sigaction(SIGPIPE, &ign, &old_pipe_);
  }
  ~SignalScope() {
    for (int i = 0; i < 3; ++i) sigaction(kStop[i], &old_[i], nullptr);
    sigaction(SIGPIPE, &old_pipe_, nullptr);
  }
  SignalScope(const SignalScope&) = delete;
  SignalScope& operator=(const SignalScope&) = delete;

 private:
  static constexpr int kStop[3] = {SIGINT, SIGTERM, SIGHUP};
  struct sigaction old_[3] {}, old_pipe_ {};
};

// Progress lines on stdout; a write that fails (a closed pipe) silences them
// instead of ending the search.
class Console {
 public:
  void line(const std::string& text) {
    std::lock_guard lk(m_);
    if (closed_) return;
    if (std::fputs(text.c_str(), stdout) < 0 || std::fputc('\n', stdout) == EOF || std::fflush(stdout) != 0) {
      closed_ = true;
      std::clearerr(stdout);
    }
  }

 private:
  std::mutex m_;
  bool closed_ = false;
};

// The search's own connection waits this long for another client's lock; then
// the result waits in the SolutionQueue and the insert is retried with backoff.
constexpr std::chrono::milliseconds kSearchBusyTimeout{250};
// Failed solves (exceptions, std::bad_alloc included) before the run ends as failed.
constexpr int kMaxSolverErrors = 10;
// After a stop signal, how long the queue and the run's end are retried.
constexpr Clock::duration kSignalDrainLimit = std::chrono::seconds(30);
constexpr int kExitInternal = 3;  // as for every internal error (main.cpp)

std::string iso_epoch(const sp::Epoch& e) {
  try {
    return sp::format_epoch_tdb(e);
  } catch (const std::exception&) {
    return "?";
  }
}

std::string iso_date(const sp::Epoch& e) {
  try {
    return sp::format_epoch_tdb(e).substr(0, 10);
  } catch (const std::exception&) {
    return "?";
  }
}

struct Progress {
  std::mutex m;
  int hops = 0;
  int feasible = 0;
  int solver_errors = 0;
  bool have_best = false;
  double best_mass = 0.0;
  std::shared_ptr<const ar::Ticket> best_ticket;
  std::string best_dep, best_arr;
  double best_tof = 0.0;
  Clock::time_point start, last_improvement;
  // A snapshot of the archive queue (owned by the coordinating thread).
  std::size_t queued = 0, duplicates = 0;
  ar::QueueState archive_state = ar::QueueState::writing;
  Clock::time_point refused_since;
};

std::string ticket_text(const std::shared_ptr<const ar::Ticket>& t) {
  return t && t->id > 0 ? fmt::format("id {}", t->id) : std::string("queued");
}

std::string status_line(Progress& pr) {
  std::lock_guard lk(pr.m);
  const auto now = Clock::now();
  const double el = std::chrono::duration<double>(now - pr.start).count();
  std::string s = fmt::format("[{:8.1f} s] hops {} ({:.3f}/s), feasible {}", el, pr.hops,
                              el > 0 ? pr.hops / el : 0.0, pr.feasible);
  if (pr.duplicates) s += fmt::format(" ({} duplicate(s))", pr.duplicates);
  if (pr.have_best)
    s += fmt::format(", best {:.3f} kg ({}) {} -> {} ({:.1f} d), last improvement {:.1f} s ago", pr.best_mass,
                     ticket_text(pr.best_ticket), pr.best_dep, pr.best_arr, pr.best_tof,
                     std::chrono::duration<double>(now - pr.last_improvement).count());
  else
    s += ", no feasible solution yet";
  if (pr.solver_errors) s += fmt::format(", {} solver error(s)", pr.solver_errors);
  if (pr.archive_state != ar::QueueState::writing)
    s += fmt::format(", ARCHIVE {}: {} result(s) queued, retrying for {:.0f} s",
                     pr.archive_state == ar::QueueState::full ? "FULL" : "BUSY", pr.queued,
                     std::chrono::duration<double>(now - pr.refused_since).count());
  else if (pr.queued)
    s += fmt::format(", {} result(s) queued", pr.queued);
  return s;
}

// Runs `write` until the archive takes it, retrying with backoff while it is
// busy or full, for at most `limit`. False when it never did.
template <class Write>
bool persist(Write&& write, Clock::duration limit) {
  const auto deadline = Clock::now() + limit;
  auto backoff = std::chrono::milliseconds(100);
  while (true) {
    try {
      write();
      return true;
    } catch (const ar::ArchiveError& e) {
      if (e.kind() != ar::ArchiveError::Kind::busy && e.kind() != ar::ArchiveError::Kind::disk_full) throw;
      if (Clock::now() >= deadline) return false;
      std::this_thread::sleep_for(backoff);
      backoff = std::min(backoff * 2, std::chrono::milliseconds(10'000));
    }
  }
}

// The machine-readable hop log (--hop-log): one JSON object per line, per hop:
//   time_s, rank (0 until searches span processes), hop, restart, time_hopped,
//   start {departure, arrival, w_days}, result {departure, arrival, w_days, iterations,
//   seconds, constraint_norm, final_mass_kg, tof_days, error}, feasible, accepted,
//   archive_id (null when not archived or still queued), best_kg (null before the first).
// Dates are TDB; w_days are the decision vector, days since the departure window opens.
class HopLog {
 public:
  HopLog() = default;
  HopLog(const HopLog&) = delete;
  HopLog& operator=(const HopLog&) = delete;
  ~HopLog() {
    if (f_) std::fclose(f_);
  }
  // Checks before anything is written that the file can be created or appended to.
  static void check_path(const std::string& path) {
    namespace fs = std::filesystem;
    const fs::path p(path);
    std::error_code ec;
    if (fs::is_directory(p, ec)) throw ToolBadInput(fmt::format("--hop-log = {}: is a directory", path));
    const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
    if (!fs::is_directory(dir, ec))
      throw ToolBadInput(fmt::format("--hop-log = {}: directory {} does not exist", path, dir.string()));
    if (::access(fs::exists(p, ec) ? p.c_str() : dir.c_str(), W_OK) != 0)
      throw ToolBadInput(fmt::format("--hop-log = {}: not writable", path));
  }
  void open(const std::string& path) { path_ = path; }
  void write(const json& line) {
    if (path_.empty() || failed_) return;
    if (!f_ && !(f_ = std::fopen(path_.c_str(), "a"))) return fail();
    const std::string text = line.dump() + "\n";
    if (std::fputs(text.c_str(), f_) < 0 || std::fflush(f_) != 0) fail();
  }

 private:
  void fail() {
    failed_ = true;
    fmt::print(stderr, "spiral: --hop-log {}: cannot write ({}); the hop log stops here, the search goes on\n", path_,
               std::strerror(errno));
  }
  std::string path_;
  std::FILE* f_ = nullptr;
  bool failed_ = false;
};

}  // namespace

int run_search(const SearchArgs& args) {
  // Before any output: a closed stdout must not kill the search, and a signal
  // during setup stops it as cleanly as one during the hops.
  const SignalScope signals;
  Console console;
  sp::SearchConfig cfg = sp::load_search_config(args.config);
  if (args.minutes && !(*args.minutes > 0 && std::isfinite(*args.minutes)))
    throw ToolBadInput(fmt::format("--minutes = {}: must be positive", *args.minutes));
  if (args.hops && *args.hops < 0) throw ToolBadInput(fmt::format("--hops = {}: must be non-negative", *args.hops));
  if (args.seed && *args.seed < 0) throw ToolBadInput(fmt::format("--seed = {}: must be non-negative", *args.seed));
  if (args.minutes) cfg.search.minutes = *args.minutes;
  if (args.hops) cfg.search.max_hops = *args.hops;
  if (args.seed) cfg.search.seed = static_cast<std::uint64_t>(*args.seed);
  if (!args.hop_log.empty()) HopLog::check_path(args.hop_log);
  std::string shard_note;
  if (!args.shard.empty()) {
    // --shard i/N: the i-th of N equal parts of the departure window, seed + i - 1
    // (mt19937_64 streams of adjacent seeds are unrelated), for a scheduler's job array
    // whose archives `spiral archive merge` joins.
    long i = 0, n = 0;
    char slash = 0;
    std::string rest;
    std::istringstream is(args.shard);
    if (!(is >> i >> slash >> n) || slash != '/' || (is >> rest) || n < 1 || n > 1000000 || i < 1 || i > n)
      throw ToolBadInput(fmt::format("--shard = {}: expected i/N with 1 <= i <= N (e.g. 2/8)", args.shard));
    const sp::Epoch lo = cfg.window.departure_min, hi = cfg.window.departure_max;
    const double days = hi.days_since(lo);
    cfg.window.departure_min = lo.plus_days(days * static_cast<double>(i - 1) / static_cast<double>(n));
    cfg.window.departure_max = i == n ? hi : lo.plus_days(days * static_cast<double>(i) / static_cast<double>(n));
    const std::uint64_t seed = cfg.search.seed;
    cfg.search.seed = seed + static_cast<std::uint64_t>(i - 1);
    shard_note = fmt::format("shard {}/{}: departures {} to {}, seed {} (run seed {})", i, n,
                             iso_date(cfg.window.departure_min), iso_date(cfg.window.departure_max), cfg.search.seed,
                             seed);
  }
  const std::string archive_path = args.archive.empty() ? cfg.search.archive : args.archive;

  const sp::VariableTimeSpec spec = sp::make_variable_time_spec(cfg);
  const sp::VariableTimeRendezvousProblem problem(spec);
  // K solves at once, each with its own solver storage: refused before anything of that size is allocated.
  sp::require_solver_memory(problem, static_cast<std::uint64_t>(cfg.search.concurrency), "transfer.stages",
                            std::to_string(cfg.stages));
  const double span = spec.t0_max.days_since(spec.reference);

  se::HopSolver ctx;
  ctx.problem = &problem;
  ctx.stop = [] { return stop_signalled(); };
  ctx.trace = std::getenv("SPIRAL_SEARCH_TRACE") != nullptr;
  ctx.solver = cfg.solver;
  ctx.config_text = cfg.text;
  ctx.tof_min = cfg.window.tof_min_days;
  ctx.tof_max = cfg.window.tof_max_days;
  ctx.span = span;

  // Fallback (restarts) and default start: the configured constant controls.
  Eigen::VectorXd u0(3);
  u0 << cfg.initial_guess.throttle, cfg.initial_guess.yaw_deg * M_PI / 180.0, cfg.initial_guess.pitch_deg * M_PI / 180.0;

  // Start point: the archive's best (--resume), the config's file, or its dates.
  Eigen::VectorXd x0(2);
  dd::Trajectory traj0;
  std::string notes;
  std::int64_t resumed_from = 0;
  auto clip_dates = [&](double dep_days, double tof_days) {
    x0[0] = std::clamp(dep_days, 0.0, span);
    x0[1] = x0[0] + std::clamp(tof_days, ctx.tof_min, ctx.tof_max);
  };
  // The archive is opened after every input has been read (except for --resume, which
  // reads it), so that bad input never creates one.
  std::optional<ar::Archive> archive_holder;
  std::size_t stale = 0;
  const auto retry_limit = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(cfg.search.archive_retry_minutes * 60.0));
  auto open_archive = [&] {
    ar::OpenOptions oo;
    oo.mode = args.resume ? ar::OpenMode::open_existing : ar::OpenMode::open_or_create;
    oo.busy_timeout = kSearchBusyTimeout;
    archive_holder.emplace(ar::Archive::open(archive_path, oo));
    if (!persist([&] { stale = archive_holder->mark_stale_runs(); }, retry_limit))
      throw ToolArchiveUnwritable(fmt::format("archive {}: still busy or full after {} minute(s) (search.archive_retry_minutes)",
                                          archive_path, cfg.search.archive_retry_minutes));
  };
  if (args.resume) {
    open_archive();
    const auto best = archive_holder->best();
    if (!best) throw ToolBadInput(fmt::format("--resume: archive {} holds no solution to resume from", archive_path));
    json j = json::parse(best->solution_json);
    const sp::RendezvousSpec fs = sp::spec_from_json(j, archive_path);
    clip_dates(fs.departure.days_since(spec.reference), fs.tof_days);
    traj0 = trajectory_from_json(problem, j, archive_path, w_of_days(problem, x0));
    resumed_from = best->id;
    notes = fmt::format("resumed from solution {} (run {}, {:.3f} kg)", best->id, best->run_id, best->final_mass_kg);
  } else if (!cfg.initial_guess.file.empty()) {
    json j = sp::read_json_file(cfg.initial_guess.file);
    const sp::RendezvousSpec fs = sp::spec_from_json(j, cfg.initial_guess.file);
    const sp::Epoch dep = cfg.initial_guess.departure.value_or(fs.departure);
    clip_dates(dep.days_since(spec.reference), cfg.initial_guess.tof_days.value_or(fs.tof_days));
    traj0 = trajectory_from_json(problem, j, cfg.initial_guess.file, w_of_days(problem, x0));
  } else {
    clip_dates(cfg.initial_guess.departure->days_since(spec.reference), *cfg.initial_guess.tof_days);
    traj0 = dd::make_trajectory(problem, {u0}, {w_of_days(problem, x0)});
  }
  {
    auto fb = std::make_shared<se::HopPayload>();
    fb->traj = dd::make_trajectory(problem, {u0}, {w_of_days(problem, x0)});
    ctx.fallback = fb;
  }
  if (!archive_holder) open_archive();
  ar::Archive& archive = *archive_holder;
  auto init_payload = std::make_shared<se::HopPayload>();
  init_payload->traj = std::move(traj0);
  if (resumed_from > 0) init_payload->ticket = std::make_shared<const ar::Ticket>(ar::Ticket{resumed_from});
  mbh::Candidate initial{x0, init_payload};

  mbh::Options mo;
  mo.lower = Eigen::Vector2d(0.0, ctx.tof_min);
  mo.upper = Eigen::Vector2d(span, span + ctx.tof_max);
  mo.step_scale = Eigen::Vector2d(cfg.search.step_days[0], cfg.search.step_days[1]);
  mo.distribution = cfg.search.distribution == "cauchy"    ? mbh::StepDistribution::Cauchy
                    : cfg.search.distribution == "uniform" ? mbh::StepDistribution::Uniform
                                                           : mbh::StepDistribution::Pareto;
  mo.pareto_alpha = cfg.search.pareto_alpha;
  mo.time_indices = {0, 1};
  mo.rho_time_hop = cfg.search.rho_time_hop;
  mo.time_hop_period = cfg.search.synodic_period_days;
  mo.time_hop_together = cfg.search.time_hop_together;
  mo.max_hops = cfg.search.max_hops;
  mo.max_seconds = cfg.search.minutes > 0 ? cfg.search.minutes * 60.0 : std::numeric_limits<double>::infinity();
  mo.max_hops_without_improvement = cfg.search.max_hops_without_improvement;
  mo.restart_after_failures = cfg.search.restart_after_failures;
  mo.seed = cfg.search.seed;
  mo.concurrency = cfg.search.concurrency;
  mo.history_limit = 0;  // nothing reads it: the archive is the record
  mo.max_solver_errors = kMaxSolverErrors;

  ar::RunInfo info;
  info.config_text = cfg.text;
  info.seed = cfg.search.seed;
  info.program_version = kProgramVersion;
  info.notes = shard_note.empty() ? notes : notes.empty() ? shard_note : notes + "; " + shard_note;
  std::int64_t run_id = 0;
  if (!persist([&] { run_id = archive.begin_run(info); }, retry_limit))
    throw ToolArchiveUnwritable(fmt::format("archive {}: still busy or full after {} minute(s) (search.archive_retry_minutes)",
                                        archive_path, cfg.search.archive_retry_minutes));

  if (!args.quiet) {
    console.line(fmt::format("Spiral search: {} -> run {} in {}{}", args.config, run_id, archive_path,
                             stale ? fmt::format(" ({} stale run(s) marked interrupted)", stale) : ""));
    console.line(fmt::format("  {} -> {}, departures {} to {}, TOF {} to {} d, {} stages, K = {}, {} thread(s)/solve",
                             spec.departure_body, spec.arrival_body, iso_date(spec.t0_min), iso_date(spec.t0_max),
                             ctx.tof_min, ctx.tof_max, spec.stages, mo.concurrency, cfg.solver.threads));
    console.line(fmt::format("  seed {}, max hops {}, minutes {}, {} steps of [{}, {}] d, time hop p = {} of {:.2f} d",
                             cfg.search.seed, mo.max_hops, cfg.search.minutes, cfg.search.distribution,
                             mo.step_scale[0], mo.step_scale[1], mo.rho_time_hop, mo.time_hop_period));
    if (!notes.empty()) console.line("  " + notes);
    if (!shard_note.empty()) console.line("  " + shard_note);
  }

  ar::SolutionQueue::Options qo;
  qo.capacity = static_cast<std::size_t>(cfg.search.archive_queue);
  qo.give_up_after = std::chrono::duration_cast<std::chrono::milliseconds>(retry_limit);
  qo.max_retry = std::min(qo.max_retry, std::max(qo.first_retry, qo.give_up_after / 4));
  ar::SolutionQueue queue(archive, qo);

  Progress pr;
  pr.start = pr.last_improvement = Clock::now();
  auto snapshot = [&] {
    std::lock_guard lk(pr.m);
    if (pr.archive_state == ar::QueueState::writing && queue.state() != ar::QueueState::writing)
      pr.refused_since = Clock::now() - std::chrono::duration_cast<Clock::duration>(
                                            std::chrono::duration<double>(queue.refused_seconds()));
    pr.queued = queue.size();
    pr.duplicates = queue.duplicates();
    pr.archive_state = queue.state();
  };
  auto flush = [&] {
    queue.flush();
    snapshot();
  };

  HopLog hop_log;
  if (!args.hop_log.empty()) hop_log.open(args.hop_log);
  se::ArchiveSink sink(queue, {run_id, cfg.search.distribution, [] { return stop_signalled(); }, snapshot});

  mo.stop_requested = [&] { return stop_signalled() || queue.gave_up(); };
  mo.on_event = [&](const mbh::Event& e) {
    if (e.kind != mbh::EventKind::Initial && e.kind != mbh::EventKind::HopResult) return;
    flush();  // what waits for the archive goes first, once its backoff has passed
    if (e.result.iterations == -1) return;  // abandoned for a stop signal: not a result
    {
      std::lock_guard lk(pr.m);
      pr.hops = e.hop;
      if (!e.result.error.empty()) ++pr.solver_errors;
    }
    if (!e.result.error.empty())
      fmt::print(stderr, "spiral: hop {}: the solve failed: {}\n", e.hop, e.result.error);
    // The hop log's line, once the archive has the result (its id) or refused it.
    auto log_hop = [&](const std::shared_ptr<const ar::Ticket>& ticket) {
      if (args.hop_log.empty()) return;
      const auto* res = se::payload_of(e.result);
      const bool feasible = res && res->feasible;
      auto dates = [&](const Eigen::VectorXd& w) {
        json d;
        d["w_days"] = {w[0], w[1]};
        d["departure"] = iso_epoch(spec.reference.plus_days(w[0]));
        d["arrival"] = iso_epoch(spec.reference.plus_days(w[1]));
        return d;
      };
      json line;
      line["time_s"] = std::chrono::duration<double>(Clock::now() - pr.start).count();
      line["rank"] = 0;
      line["hop"] = e.hop;
      line["restart"] = e.restart;
      line["time_hopped"] = e.time_hopped;
      line["start"] = dates(e.start.x);
      json r = dates(e.result.x);
      r["iterations"] = e.result.iterations;
      r["seconds"] = e.result.seconds;
      r["constraint_norm"] = std::isfinite(e.result.constraint_norm) ? json(e.result.constraint_norm) : json();
      r["final_mass_kg"] = feasible ? json(res->final_mass_kg) : json();
      r["tof_days"] = feasible ? json(res->tof_days) : json();
      if (!e.result.error.empty()) r["error"] = e.result.error;
      line["result"] = std::move(r);
      line["feasible"] = feasible;
      line["accepted"] = e.accepted;
      line["archive_id"] = ticket && ticket->id > 0 ? json(ticket->id) : json();
      {
        std::lock_guard lk(pr.m);
        const bool better = feasible && (!pr.have_best || res->final_mass_kg > pr.best_mass);
        line["best_kg"] = better ? json(res->final_mass_kg) : pr.have_best ? json(pr.best_mass) : json();
      }
      hop_log.write(line);
    };
    const auto ticket = sink.accept(e, std::chrono::duration<double>(Clock::now() - pr.start).count());
    if (!ticket) return log_hop(nullptr);
    const auto* out = se::payload_of(e.result);
    flush();
    log_hop(ticket);
    bool improved = false;
    {
      std::lock_guard lk(pr.m);
      ++pr.feasible;
      if (!pr.have_best || out->final_mass_kg > pr.best_mass) {
        improved = true;
        pr.have_best = true;
        pr.best_mass = out->final_mass_kg;
        pr.best_ticket = ticket;
        pr.best_dep = ar::jd_to_iso_date(out->t0_jd);
        pr.best_arr = ar::jd_to_iso_date(out->tf_jd);
        pr.best_tof = out->tof_days;
        pr.last_improvement = Clock::now();
      }
    }
    if (improved && !args.quiet)
      console.line(fmt::format("  new best: hop {} {:.3f} kg, {} -> {} ({:.2f} d), {}", e.hop, out->final_mass_kg,
                               ar::jd_to_iso_date(out->t0_jd), ar::jd_to_iso_date(out->tf_jd), out->tof_days,
                               ticket_text(ticket)));
  };

  // Status printer: at least every status_seconds, independent of solve times.
  std::mutex sm;
  std::condition_variable scv;
  bool done = false;
  std::thread status;
  if (!args.quiet) {
    status = std::thread([&] {
      std::unique_lock lk(sm);
      // In whole milliseconds: a duration<double> of many seconds would overflow
      // the clock's nanoseconds inside wait_for (status_seconds is at most a day).
      const auto period = std::chrono::milliseconds(
          std::max<std::int64_t>(1, std::llround(std::min(cfg.search.status_seconds, 86400.0) * 1000.0)));
      while (!scv.wait_for(lk, period, [&] { return done; })) console.line(status_line(pr));
    });
  }
  auto stop_status = [&] {
    {
      std::lock_guard lk(sm);
      done = true;
    }
    scv.notify_all();
    if (status.joinable()) status.join();
  };

  const mbh::LocalSolve solve = [&ctx](const mbh::Candidate& c) { return ctx(c); };
  mbh::Result result;
  try {
    result = mbh::run(solve, initial, mo);
  } catch (...) {
    stop_status();
    try {
      queue.drain([&] { return false; });
      archive.end_run(run_id, ar::RunStatus::failed);
    } catch (...) {
    }
    throw;
  }

  // Every verified result into the archive: after a stop signal for at most
  // kSignalDrainLimit (a scheduler's SIGKILL follows its SIGTERM), else until
  // the queue gives up.
  const int sig = g_signal.load();
  const auto drain_until = Clock::now() + (sig ? std::min(retry_limit, kSignalDrainLimit) : retry_limit);
  queue.drain([&] { return Clock::now() < drain_until; });
  snapshot();
  stop_status();

  ar::RunStatus final_status = ar::RunStatus::finished;
  std::string stop_text;
  int code = pr.have_best ? 0 : 1;
  switch (result.stop_reason) {
    case mbh::StopReason::MaxHops: stop_text = "max hops"; break;
    case mbh::StopReason::MaxSeconds: stop_text = "time limit"; break;
    case mbh::StopReason::MaxHopsWithoutImprovement: stop_text = "max hops without improvement"; break;
    case mbh::StopReason::SolverErrors:
      stop_text = fmt::format("{} solver errors", result.solver_errors);
      final_status = ar::RunStatus::failed;
      code = kExitInternal;
      break;
    default: stop_text = "done"; break;
  }
  const std::size_t unwritten = queue.size() + sink.unqueued();
  if (sig) {
    final_status = ar::RunStatus::interrupted;
    stop_text = fmt::format("interrupted ({})", sig == SIGINT ? "SIGINT" : sig == SIGTERM ? "SIGTERM" : "SIGHUP");
    code = 128 + sig;
  } else if (unwritten > 0) {
    final_status = ar::RunStatus::failed;
    stop_text = "archive unwritable";
    code = kExitArchiveUnwritable;
  }
  const bool ended = persist([&] { archive.end_run(run_id, final_status); },
                             sig || unwritten ? std::min(retry_limit, kSignalDrainLimit) : retry_limit);

  console.line(status_line(pr));
  console.line(fmt::format("search {}: run {} {}, {} solution(s) archived ({} duplicate(s) counted) in {}", stop_text,
                           run_id, ar::to_string(final_status), queue.written(), queue.duplicates(), archive_path));
  if (result.stop_reason == mbh::StopReason::SolverErrors)
    fmt::print(stderr, "spiral: internal error: the search stopped after {} failed solves; the last: {}\n",
               result.solver_errors, result.last_solver_error);
  if (unwritten > 0)
    fmt::print(stderr,
               "spiral: archive {} could not be written for {:.0f} s ({}): {} verified solution(s) were not "
               "archived; last refusal: {}\n",
               archive_path, queue.refused_seconds(), ar::to_string(queue.state()), unwritten, queue.last_refusal());
  if (!ended)
    fmt::print(stderr, "spiral: run {} could not be marked '{}'; the next writer marks it 'interrupted'\n", run_id,
               ar::to_string(final_status));
  return code;
}

}  // namespace spiral::tool
