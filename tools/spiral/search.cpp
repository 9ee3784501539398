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
// - mpirun -np N: N islands (README, "Searching on a cluster"). Rank 0 opens the archive,
//   prints and writes the hop log; the others (run_worker) wait for its start message,
//   search with their own seeds and send it every verified result and hop. Islands
//   trade incumbents every search.migration_every_hops hops (mbh's emigrate/immigrate).
// - --hop-log FILE appends one JSON object per line for each hop (HopLog below), flushed
//   line by line, so a killed search leaves whole lines. A write that fails (a full
//   disk) is reported once and ends the log, not the search.
#include "search.hpp"
#include "hop_log.hpp"
#include "kinds.hpp"
#include "signals.hpp"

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
#include <spiral/islands/transport.hpp>
#include <spiral/search/hop.hpp>
#include <spiral/search/island_messages.hpp>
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
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>
#include <thread>
#include <utility>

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

// Set on a worker island when rank 0 tells it to stop (kStopTag).
std::atomic<bool> g_island_stop{false};
bool stop_requested() { return stop_signalled() || g_island_stop.load(); }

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
  // A distributed search: the other islands' hops so far, by rank.
  std::map<int, int> island_hops;
  int best_rank = 0;
};

std::string ticket_text(const std::shared_ptr<const ar::Ticket>& t) {
  return t && t->id > 0 ? fmt::format("id {}", t->id) : std::string("queued");
}

std::string status_line(Progress& pr) {
  std::lock_guard lk(pr.m);
  const auto now = Clock::now();
  const double el = std::chrono::duration<double>(now - pr.start).count();
  int hops = pr.hops;
  for (const auto& [r, h] : pr.island_hops) hops += h;
  std::string s = fmt::format("[{:8.1f} s] hops {} ({:.3f}/s{}), feasible {}", el, hops, el > 0 ? hops / el : 0.0,
                              pr.island_hops.empty() ? "" : fmt::format(", {} islands", pr.island_hops.size() + 1),
                              pr.feasible);
  if (pr.duplicates) s += fmt::format(" ({} duplicate(s))", pr.duplicates);
  if (pr.have_best)
    s += fmt::format(", best {:.3f} kg ({}{}) {} -> {} ({:.1f} d), last improvement {:.1f} s ago", pr.best_mass,
                     ticket_text(pr.best_ticket), pr.island_hops.empty() ? "" : fmt::format(", island {}", pr.best_rank),
                     pr.best_dep, pr.best_arr, pr.best_tof,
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

// One line of the hop log (see HopLog) for a HopResult, Initial or Immigration event
// of island `rank`, `time_s` into its run; archive_id and best_kg are null (set_archive_id
// and set_best fill them on rank 0). An immigration line has "kind": "immigration", the
// hop is the island's hops so far, "start" is absent and "accepted" says whether the
// immigrant became the island's incumbent; a hop's line has "kind": "hop".
json hop_log_line(const mbh::Event& e, const sp::VariableTimeSpec& spec, double time_s, int rank) {
  const auto* res = se::payload_of(e.result);
  const bool feasible = res && res->feasible;
  auto dates = [&](const Eigen::VectorXd& w) {
    json d;
    d["w_days"] = {w[0], w[1]};
    d["departure"] = iso_epoch(spec.reference.plus_days(w[0]));
    d["arrival"] = iso_epoch(spec.reference.plus_days(w[1]));
    return d;
  };
  const bool immigration = e.kind == mbh::EventKind::Immigration;
  json line;
  line["time_s"] = time_s;
  line["rank"] = rank;
  line["kind"] = immigration ? "immigration" : "hop";
  line["hop"] = e.hop;
  if (immigration) {
    const se::Origin o = se::origin_of(res);
    line["from"] = o.rank < 0 ? json() : json{{"rank", o.rank}, {"hop", o.hop}};
  } else {
    line["restart"] = e.restart;
    line["time_hopped"] = e.time_hopped;
    line["start"] = dates(e.start.x);
  }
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
  line["archive_id"] = json();
  line["best_kg"] = json();
  return line;
}

void set_archive_id(json& line, const std::shared_ptr<const ar::Ticket>& ticket) {
  line["archive_id"] = ticket && ticket->id > 0 ? json(ticket->id) : json();
}

// best_kg: the search's best (every island's) including this line's result.
void set_best(json& line, Progress& pr) {
  std::lock_guard lk(pr.m);
  const json& m = line["result"]["final_mass_kg"];
  const bool better = line["feasible"].get<bool>() && m.is_number() && (!pr.have_best || m.get<double>() > pr.best_mass);
  line["best_kg"] = better ? m : pr.have_best ? json(pr.best_mass) : json();
}

// The worker islands of a distributed search (ranks > 0): they wait for rank 0's start,
// search with the same options and their own seed, send every verified result and hop
// to rank 0 (the only process that writes) and trade incumbents; see run_worker below.
int run_worker(islands::Transport& transport, const SearchArgs& args, const sp::VariableTimeSpec& spec,
               const sp::VariableTimeRendezvousProblem& problem, const se::HopSolver& ctx, const mbh::Candidate& initial,
               mbh::Options mo, const std::string& distribution, bool ring, std::vector<islands::Message> early);

// Rank 0's start message for the workers, waited for before a worker reads anything
// it would search from. nullopt when a stop signal came first. Other messages that
// arrive before it (a fast island's migrant) are kept in `early`.
std::optional<json> wait_for_start(islands::Transport& transport, std::vector<islands::Message>& early) {
  while (!stop_signalled()) {
    for (islands::Message& m : transport.wait(std::chrono::milliseconds(100))) {
      if (m.tag == se::kStartTag && m.source == 0) return json::parse(m.bytes);
      early.push_back(std::move(m));
    }
  }
  return std::nullopt;
}

// After a stop signal, how long rank 0 waits for the other islands' last results:
// mpirun sends every rank SIGTERM and SIGKILL odls_base_sigkill_timeout seconds later
// (1 by default; mpirun --mca odls_base_sigkill_timeout T passes it on as
// OMPI_MCA_odls_base_sigkill_timeout), and rank 0 must mark the run interrupted before
// that: half of it, at most kSignalDrainLimit.
Clock::duration island_signal_wait() {
  double t = 1.0;
  if (const char* v = std::getenv("OMPI_MCA_odls_base_sigkill_timeout")) {
    char* end = nullptr;
    const double x = std::strtod(v, &end);
    if (end != v && x > 0 && std::isfinite(x)) t = x;
  }
  return std::min<Clock::duration>(std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(0.5 * t)),
                                   kSignalDrainLimit);
}

// An island's incumbent to the next rank (ring) or to every other (broadcast-best),
// never back to the island that found it.
void send_migrant(islands::Transport& transport, const mbh::LocalResult& r, const se::HopPayload& p, bool ring) {
  const int rank = transport.rank(), ranks = transport.size();
  const se::Origin o = se::origin_of(&p);
  const std::string bytes = se::encode_migrant(r, p, o);
  for (int to = 0; to < ranks; ++to) {
    if (to == rank || to == o.rank) continue;
    if (ring && to != (rank + 1) % ranks) continue;
    transport.send(to, se::kMigrantTag, bytes);
  }
}

// mbh's migration hooks for an island: emigrate sends a feasible incumbent
// (send_migrant); immigrate polls the transport (`pump` files the migrants in `inbox`)
// and hands over what has arrived.
void wire_migration(mbh::Options& mo, islands::Transport& transport, std::vector<mbh::LocalResult>& inbox,
                    std::function<void()> pump, bool ring) {
  mo.immigrate = [&inbox, pump = std::move(pump)] {
    pump();
    return std::exchange(inbox, {});
  };
  mo.emigrate = [&transport, ring](const mbh::LocalResult& r) {
    const auto* p = se::payload_of(r);
    if (p && p->feasible) send_migrant(transport, r, *p, ring);
  };
}

// The ranks of this node (for the default concurrency of a distributed search).
int local_ranks(int ranks) {
  if (const char* v = std::getenv("OMPI_COMM_WORLD_LOCAL_SIZE")) {
    const int n = std::atoi(v);
    if (n >= 1) return n;
  }
  return ranks;
}

}  // namespace

void check_search_args(const SearchArgs& args) {
  if (args.minutes && !(*args.minutes > 0 && std::isfinite(*args.minutes)))
    throw ToolBadInput(fmt::format("--minutes = {}: must be positive", *args.minutes));
  if (args.hops && *args.hops < 0) throw ToolBadInput(fmt::format("--hops = {}: must be non-negative", *args.hops));
  if (args.seed && *args.seed < 0) throw ToolBadInput(fmt::format("--seed = {}: must be non-negative", *args.seed));
}

int run_search(const SearchArgs& args) {
  // A problem kind with a search of its own (kinds.cpp: the number of revolutions of a
  // many-revolution transfer); the date search otherwise.
  const sp::ConfigDocument doc = sp::load_config_document(args.config);
  {
    const std::string kind = sp::config_kind(doc);
    for (const auto& k : problem_kinds())
      if (k.name == kind && k.search) return k.search(doc, args);
  }
  // Before any output: a closed stdout must not kill the search, and a signal
  // during setup stops it as cleanly as one during the hops.
  const SignalScope signals;
  Console console;
  g_island_stop.store(false);
  // mpirun -np N: N islands; rank 0 writes the archive and prints, the others search.
  islands::Transport transport;
  const int rank = transport.rank();
  const int ranks = transport.size();
  const bool worker = rank > 0;
  sp::SearchConfig cfg = sp::parse_search_config(doc);
  check_search_args(args);
  if (args.minutes) cfg.search.minutes = *args.minutes;
  if (args.hops) cfg.search.max_hops = *args.hops;
  if (args.seed) cfg.search.seed = static_cast<std::uint64_t>(*args.seed);
  if (!args.hop_log.empty() && !worker) HopLog::check_path(args.hop_log);
  if (ranks > 1 && !cfg.search.concurrency_given) {
    // The cores of this node shared by its islands.
    const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
    cfg.search.concurrency = std::max(1, cores / cfg.search.threads_per_solve / local_ranks(ranks));
  }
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
  std::vector<islands::Message> early;
  std::optional<json> start_msg;
  if (worker) {
    start_msg = wait_for_start(transport, early);
    if (!start_msg) return 128 + stop_signal();
  }
  std::string resume_json;
  if (worker && start_msg->at("resume").is_string()) {
    // rank 0 resumed from its archive's best: every island starts from it.
    json j = json::parse(start_msg->at("resume").get<std::string>());
    const sp::RendezvousSpec fs = sp::spec_from_json(j, "rank 0's archive");
    clip_dates(fs.departure.days_since(spec.reference), fs.tof_days);
    traj0 = trajectory_from_json(problem, j, "rank 0's archive", w_of_days(problem, x0));
  } else if (args.resume) {
    open_archive();
    const auto best = archive_holder->best();
    if (!best) throw ToolBadInput(fmt::format("--resume: archive {} holds no solution to resume from", archive_path));
    resume_json = best->solution_json;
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
  if (!archive_holder && !worker) open_archive();
  auto init_payload = std::make_shared<se::HopPayload>();
  init_payload->traj = std::move(traj0);
  if (resumed_from > 0) init_payload->ticket = std::make_shared<const ar::Ticket>(ar::Ticket{resumed_from});
  mbh::Candidate initial{x0, init_payload};

  mbh::Options mo;
  mo.lower = Eigen::Vector2d(0.0, ctx.tof_min);
  mo.upper = Eigen::Vector2d(span, span + ctx.tof_max);
  mo.step_scale = Eigen::Vector2d(cfg.search.step_days[0], cfg.search.step_days[1]);
  mo.distribution = mbh::step_distribution(cfg.search.distribution);
  mo.pareto_alpha = cfg.search.pareto_alpha;
  mo.time_indices = {0, 1};
  mo.rho_time_hop = cfg.search.rho_time_hop;
  mo.time_hop_period = cfg.search.synodic_period_days;
  mo.time_hop_together = cfg.search.time_hop_together;
  mo.max_hops = cfg.search.max_hops;
  mo.max_seconds = cfg.search.minutes > 0 ? cfg.search.minutes * 60.0 : std::numeric_limits<double>::infinity();
  mo.max_hops_without_improvement = cfg.search.max_hops_without_improvement;
  mo.restart_after_failures = cfg.search.restart_after_failures;
  // Island r's own stream (rank 0: the run seed itself).
  mo.seed = islands::island_seed(cfg.search.seed, rank);
  mo.concurrency = cfg.search.concurrency;
  mo.history_limit = 0;  // nothing reads it: the archive is the record
  mo.max_solver_errors = kMaxSolverErrors;
  if (ranks > 1) mo.migrate_every_hops = cfg.search.migration_every_hops;
  ctx.stop = [] { return stop_requested(); };

  if (worker)
    return run_worker(transport, args, spec, problem, ctx, initial, mo, cfg.search.distribution,
                      cfg.search.migration == "ring", std::move(early));
  ar::Archive& archive = *archive_holder;

  ar::RunInfo info;
  info.config_text = cfg.text;
  info.seed = cfg.search.seed;
  info.program_version = kProgramVersion;
  info.notes = shard_note.empty() ? notes : notes.empty() ? shard_note : notes + "; " + shard_note;
  if (ranks > 1) {
    const std::string isl = fmt::format("{} islands (MPI ranks), {} migration every {} hops", ranks,
                                        cfg.search.migration, cfg.search.migration_every_hops);
    info.notes = info.notes.empty() ? isl : info.notes + "; " + isl;
  }
  std::int64_t run_id = 0;
  if (!persist([&] { run_id = archive.begin_run(info); }, retry_limit))
    throw ToolArchiveUnwritable(fmt::format("archive {}: still busy or full after {} minute(s) (search.archive_retry_minutes)",
                                        archive_path, cfg.search.archive_retry_minutes));
  // The workers start now, from the same point (on --resume, the archive's best).
  for (int r = 1; r < ranks; ++r)
    transport.send(r, se::kStartTag,
                   json{{"run_id", run_id}, {"resume", resume_json.empty() ? json() : json(resume_json)}}.dump());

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
    if (ranks > 1)
      console.line(fmt::format("  {} islands (MPI ranks; rank 0 writes the archive), {} migration every {} hops, "
                               "island seeds from seed {}",
                               ranks, cfg.search.migration, cfg.search.migration_every_hops, cfg.search.seed));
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

  // A new best (any island's): the progress and its line.
  auto note_feasible = [&](const se::HopPayload& out, const std::shared_ptr<const ar::Ticket>& ticket, int from,
                           long long hop) {
    bool improved = false;
    {
      std::lock_guard lk(pr.m);
      ++pr.feasible;
      if (!pr.have_best || out.final_mass_kg > pr.best_mass) {
        improved = true;
        pr.have_best = true;
        pr.best_mass = out.final_mass_kg;
        pr.best_ticket = ticket;
        pr.best_rank = from;
        pr.best_dep = ar::jd_to_iso_date(out.t0_jd);
        pr.best_arr = ar::jd_to_iso_date(out.tf_jd);
        pr.best_tof = out.tof_days;
        pr.last_improvement = Clock::now();
      }
    }
    if (improved && !args.quiet)
      console.line(fmt::format("  new best: {}hop {} {:.3f} kg, {} -> {} ({:.2f} d), {}",
                               ranks > 1 ? fmt::format("island {} ", from) : std::string(), hop, out.final_mass_kg,
                               ar::jd_to_iso_date(out.t0_jd), ar::jd_to_iso_date(out.tf_jd), out.tof_days,
                               ticket_text(ticket)));
  };

  // Islands: every solution's ticket by the (rank, hop) that found it, for the parent
  // links; the immigrants waiting for mbh; the workers' messages.
  std::map<se::Origin, std::shared_ptr<const ar::Ticket>> tickets;
  std::vector<mbh::LocalResult> inbox;
  auto ticket_of = [&](se::Origin o) -> std::shared_ptr<const ar::Ticket> {
    const auto it = tickets.find(o);
    return it == tickets.end() ? nullptr : it->second;
  };
  auto dispatch = [&](islands::Message&& m) {
    try {
      if (m.tag == se::kRecordTag) {
        se::RecordMessage rm = se::decode_record(m.bytes);
        rm.record.run_id = run_id;
        rm.record.rank = m.source;
        auto ticket = sink.push(rm.record, ticket_of(rm.parent));
        if (!ticket) return;
        tickets[rm.origin] = ticket;
        se::HopPayload out;
        out.final_mass_kg = rm.record.final_mass_kg;
        out.t0_jd = rm.record.t0_jd;
        out.tf_jd = rm.record.tf_jd;
        out.tof_days = rm.record.tof_days;
        note_feasible(out, ticket, m.source, rm.record.hop);
      } else if (m.tag == se::kHopTag) {
        const json j = json::parse(m.bytes);
        if (j.at("hop").is_number()) {
          std::lock_guard lk(pr.m);
          pr.island_hops[m.source] = j.at("hop").get<int>();
        }
        if (j.at("log").is_object()) {
          json line = j.at("log");
          if (line.value("kind", "") == "hop") {
            flush();  // the record just before it: its id if it could be written
            set_archive_id(line, ticket_of({m.source, line.at("hop").get<long long>()}));
          }
          set_best(line, pr);
          hop_log.write(line);
        }
      } else if (m.tag == se::kMigrantTag) {
        mbh::LocalResult in = se::decode_migrant(m.bytes, problem);
        const auto* p = se::payload_of(in);
        p->ticket = ticket_of(se::origin_of(p));
        inbox.push_back(std::move(in));
      }
    } catch (const std::exception& ex) {
      fmt::print(stderr, "spiral: a message of island {} (tag {}) was not understood: {}\n", m.source, m.tag,
                 ex.what());
    }
  };
  auto pump = [&] {
    if (ranks == 1) return;
    for (islands::Message& m : transport.poll()) dispatch(std::move(m));
  };
  if (ranks > 1) wire_migration(mo, transport, inbox, pump, cfg.search.migration == "ring");

  mo.stop_requested = [&] { return stop_signalled() || queue.gave_up(); };
  mo.on_event = [&](const mbh::Event& e) {
    if (e.kind == mbh::EventKind::Immigration) {
      if (!args.hop_log.empty()) {
        json line = hop_log_line(e, spec, std::chrono::duration<double>(Clock::now() - pr.start).count(), 0);
        const auto* p = se::payload_of(e.result);
        set_archive_id(line, p ? p->ticket : nullptr);
        set_best(line, pr);
        hop_log.write(line);
      }
      return;
    }
    if (e.kind != mbh::EventKind::Initial && e.kind != mbh::EventKind::HopResult) return;
    pump();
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
      json line = hop_log_line(e, spec, std::chrono::duration<double>(Clock::now() - pr.start).count(), 0);
      set_archive_id(line, ticket);
      set_best(line, pr);
      hop_log.write(line);
    };
    const auto ticket = sink.accept(e, std::chrono::duration<double>(Clock::now() - pr.start).count());
    if (!ticket) return log_hop(nullptr);
    const auto* out = se::payload_of(e.result);
    out->origin_rank = 0;
    out->origin_hop = e.hop;
    tickets[{0, e.hop}] = ticket;
    flush();
    log_hop(ticket);
    note_feasible(*out, ticket, 0, e.hop);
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

  // The other islands: told to stop when this one was stopped early; their results
  // are taken until every one has finished (after a stop signal, for at most
  // kSignalDrainLimit).
  bool islands_finished = true;
  if (ranks > 1) {
    if (result.stop_reason == mbh::StopReason::Requested || result.stop_reason == mbh::StopReason::SolverErrors)
      for (int r = 1; r < ranks; ++r) transport.send(r, se::kStopTag, std::string());
    std::optional<Clock::time_point> signalled_at;
    const auto limit = island_signal_wait();
    islands_finished = transport.finish(dispatch, [&] {
      flush();
      if (!stop_signalled()) return true;
      if (!signalled_at) signalled_at = Clock::now();
      return Clock::now() - *signalled_at < limit;
    });
  }

  // Every verified result into the archive: after a stop signal for at most
  // kSignalDrainLimit (a scheduler's SIGKILL follows its SIGTERM), else until
  // the queue gives up.
  const int sig = stop_signal();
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
    stop_text = fmt::format("interrupted ({})", signal_name(sig));
    code = 128 + sig;
  } else if (unwritten > 0) {
    final_status = ar::RunStatus::failed;
    stop_text = "archive unwritable";
    code = kExitArchiveUnwritable;
  }
  const bool ended = persist([&] { archive.end_run(run_id, final_status); },
                             sig || unwritten ? std::min(retry_limit, kSignalDrainLimit) : retry_limit);

  console.line(status_line(pr));
  console.line(fmt::format("search {}: run {} {}, {} solution(s) archived ({} duplicate(s) counted) in {}{}", stop_text,
                           run_id, ar::to_string(final_status), queue.written(), queue.duplicates(), archive_path,
                           ranks > 1 ? fmt::format(" from {} islands", ranks) : std::string()));
  if (!islands_finished)
    fmt::print(stderr, "spiral: not every island had finished when rank 0 stopped waiting for them\n");
  if (!sig) transport.finalize();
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

namespace {

// A worker island (rank > 0): searches like rank 0 with its own seed, but writes
// nothing. Every verified feasible result goes to rank 0 as its archive record (with
// the (rank, hop) of its parent), every hop as a count and its hop-log line; its
// incumbent goes to the other islands every migration_every_hops hops, and theirs come
// in through mbh's immigrate. It stops on a signal (mpirun forwards SIGINT as SIGTERM),
// on rank 0's kStopTag, or at its own limits; then it tells every rank it is done and
// keeps receiving until they are too (islands::Transport::finish). Exit 0 unless a stop
// signal or too many solver errors ended it: mpirun ends the whole job when a rank exits
// with another code.
int run_worker(islands::Transport& transport, const SearchArgs& args, const sp::VariableTimeSpec& spec,
               const sp::VariableTimeRendezvousProblem& problem, const se::HopSolver& ctx, const mbh::Candidate& initial,
               mbh::Options mo, const std::string& distribution, bool ring, std::vector<islands::Message> early) {
  const int rank = transport.rank();
  const auto start = Clock::now();
  const bool log = !args.hop_log.empty();
  std::vector<mbh::LocalResult> inbox;
  auto dispatch = [&](islands::Message&& m) {
    try {
      if (m.tag == se::kMigrantTag) inbox.push_back(se::decode_migrant(m.bytes, problem));
      else if (m.tag == se::kStopTag) g_island_stop.store(true);
    } catch (const std::exception& ex) {
      fmt::print(stderr, "spiral: island {}: a message of island {} (tag {}) was not understood: {}\n", rank,
                 m.source, m.tag, ex.what());
    }
  };
  for (islands::Message& m : early) dispatch(std::move(m));
  auto pump = [&] {
    for (islands::Message& m : transport.poll()) dispatch(std::move(m));
  };
  auto seconds = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  wire_migration(mo, transport, inbox, pump, ring);
  mo.stop_requested = [] { return stop_requested(); };
  mo.on_event = [&](const mbh::Event& e) {
    pump();
    if (e.kind == mbh::EventKind::Immigration) {
      if (log)
        transport.send(0, se::kHopTag, json{{"hop", nullptr}, {"log", hop_log_line(e, spec, seconds(), rank)}}.dump());
      return;
    }
    if (e.kind != mbh::EventKind::Initial && e.kind != mbh::EventKind::HopResult) return;
    if (e.result.iterations == -1) return;  // abandoned for a stop signal: not a result
    if (!e.result.error.empty())
      fmt::print(stderr, "spiral: island {} hop {}: the solve failed: {}\n", rank, e.hop, e.result.error);
    const auto* out = se::payload_of(e.result);
    if (e.result.feasible && out && out->feasible) {
      out->origin_rank = rank;
      out->origin_hop = e.hop;
      ar::SolutionRecord rec = se::solution_record(e, *out, 0, seconds(), distribution);
      rec.rank = rank;
      transport.send(0, se::kRecordTag, se::encode_record(rec, {rank, e.hop}, se::origin_of(se::payload_of(e.start))));
    }
    transport.send(0, se::kHopTag,
                   json{{"hop", e.hop}, {"log", log ? hop_log_line(e, spec, seconds(), rank) : json()}}.dump());
  };

  const mbh::LocalSolve solve = [&ctx](const mbh::Candidate& c) { return ctx(c); };
  const mbh::Result result = mbh::run(solve, initial, mo);
  // Until every island is done: rank 0 takes what this one sent; migrants are dropped.
  transport.finish([](islands::Message&&) {}, [] { return true; });
  if (const int sig = stop_signal()) return 128 + sig;  // mpirun is ending the job: no MPI_Finalize
  transport.finalize();
  if (result.stop_reason == mbh::StopReason::SolverErrors) {
    fmt::print(stderr, "spiral: internal error: island {} stopped after {} failed solves; the last: {}\n", rank,
               result.solver_errors, result.last_solver_error);
    return kExitInternal;
  }
  return 0;
}

}  // namespace

}  // namespace spiral::tool
