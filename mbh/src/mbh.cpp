// Monotonic basin hopping, thesis sec. 3.9.2, Algorithm 1.
#include "spiral/mbh/mbh.hpp"

#include <tbb/global_control.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <utility>

namespace spiral::mbh {

namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Calls the user solver; never throws: a throwing solve is an infeasible hop
// whose result carries the error (counted by run()).
LocalResult solve_safe(const LocalSolve& solve, const Candidate& c) {
  const auto t0 = Clock::now();
  LocalResult r;
  std::string error;
  try {
    r = solve(c);
  } catch (const std::exception& e) {
    error = e.what();
    if (error.empty()) error = "exception without a message";
  } catch (...) {
    error = "exception of unknown type";
  }
  if (!error.empty() || r.x.size() != c.x.size()) {
    if (error.empty())
      error = "the solver returned x of size " + std::to_string(r.x.size()) + ", expected " +
              std::to_string(c.x.size());
    r = LocalResult{};
    r.x = c.x;
    r.feasible = false;
    r.error = std::move(error);
  }
  if (r.seconds <= 0.0) r.seconds = since(t0);
  return sanitize(std::move(r));
}

HopRecord make_record(int hop, bool restart, bool time_hopped, const Candidate& start,
                      const LocalResult& r) {
  HopRecord h;
  h.hop = hop;
  h.restart = restart;
  h.time_hopped = time_hopped;
  h.start = start.x;
  h.x = r.x;
  h.objective = r.objective;
  h.constraint_norm = r.constraint_norm;
  h.feasible = r.feasible;
  h.iterations = r.iterations;
  h.seconds = r.seconds;
  return h;
}

Event make_event(EventKind kind, int hop, const Candidate& start, const LocalResult& r,
                 bool accepted, bool time_hopped, bool restart) {
  Event e;
  e.kind = kind;
  e.hop = hop;
  e.start = start;
  e.result = r;
  e.accepted = accepted;
  e.time_hopped = time_hopped;
  e.restart = restart;
  return e;
}

struct Job {
  Candidate start;
  bool time_hopped = false;
  bool restart = false;
};

// The steady-state schedule of K > 1 solves. K solves are in flight in a task
// arena; whenever one finishes, its hop is processed on the calling thread and
// the next one starts at once from the incumbent of that moment. (Batches of
// K drawn together waited for their slowest solve, and DDP solve times vary
// tenfold: K = 2 made 1.23x the hops/s of K = 1 on 2 cores.)
// next_job() and process() run on the calling thread only; stop() is asked
// before each start, and once it names a reason no solve starts again: the
// ones in flight are finished and processed.
template <class Next, class Process, class Stop>
StopReason run_steady(int K, const LocalSolve& solve, Next& next_job, Process& process, Stop& stop) {
  // This thread waits for completions instead of joining the arena, so the
  // arena reserves no slot for it and TBB's pool (by default one worker less
  // than the hardware threads) is asked for K workers. A lower limit the
  // application set with its own global_control still wins.
  const auto want = static_cast<std::size_t>(K) + 1;
  std::optional<tbb::global_control> workers;
  if (tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism) < want)
    workers.emplace(tbb::global_control::max_allowed_parallelism, want);
  tbb::task_arena arena(K, 0);

  struct Done {
    Job job;
    LocalResult result;
  };
  std::mutex m;
  std::condition_variable cv;
  std::deque<Done> done;  // finished, not yet processed (guarded by m)
  int running = 0;        // started and not yet in `done` (guarded by m)
  int in_flight = 0;      // started and not yet processed (this thread only)
  auto start = [&](Job j) {
    {
      std::lock_guard lk(m);
      ++running;
    }
    try {
      arena.enqueue([&, j = std::move(j)] {  // TBB calls it as const: j is copied out below
        LocalResult r = solve_safe(solve, j.start);  // never throws
        std::lock_guard lk(m);  // notified under the lock: this frame may end once it is released
        done.push_back({j, std::move(r)});
        --running;
        cv.notify_one();
      });
    } catch (...) {  // not started (std::bad_alloc): nothing to wait for
      std::lock_guard lk(m);
      --running;
      throw;
    }
    ++in_flight;
  };

  StopReason reason = StopReason::None;
  try {
    while (true) {
      while (reason == StopReason::None && in_flight < K) {
        reason = stop();
        if (reason == StopReason::None) start(next_job());
      }
      if (in_flight == 0) break;
      std::deque<Done> finished;
      {
        std::unique_lock lk(m);
        cv.wait(lk, [&] { return !done.empty(); });
        finished.swap(done);
      }
      for (Done& d : finished) {
        --in_flight;
        process(d.job, d.result);
      }
    }
  } catch (...) {
    // An event handler threw: the solves in flight still use this frame.
    std::unique_lock lk(m);
    cv.wait(lk, [&] { return running == 0; });
    throw;
  }
  return reason;
}

}  // namespace

void validate(const Options& opt, Eigen::Index n) {
  auto fail = [](const char* m) { throw std::invalid_argument(std::string("mbh: ") + m); };
  if (n <= 0) fail("empty decision vector");
  if (opt.lower.size() != n || opt.upper.size() != n) fail("bounds must have size n");
  for (Eigen::Index i = 0; i < n; ++i) {
    if (std::isnan(opt.lower[i]) || std::isnan(opt.upper[i]) || opt.lower[i] > opt.upper[i])
      fail("invalid bounds");
    if (opt.restart_after_failures > 0 &&
        (!std::isfinite(opt.lower[i]) || !std::isfinite(opt.upper[i])))
      fail("restarts need finite bounds");
  }
  if (!opt.perturb_mask.empty() && static_cast<Eigen::Index>(opt.perturb_mask.size()) != n)
    fail("perturb_mask must be empty or size n");
  if (opt.step_scale.size() != 0 && opt.step_scale.size() != n)
    fail("step_scale must be empty or size n");
  if (opt.distribution == StepDistribution::Pareto &&
      (!(opt.pareto_alpha > 0.0) || !std::isfinite(opt.pareto_alpha)))
    fail("pareto_alpha must be > 0");
  for (int t : opt.time_indices)
    if (t < 0 || t >= n) fail("time index out of range");
  if (!(opt.rho_time_hop >= 0.0 && opt.rho_time_hop <= 1.0)) fail("rho_time_hop not in [0,1]");
  if (!std::isfinite(opt.time_hop_period)) fail("time_hop_period not finite");
  if (opt.concurrency < 1) fail("concurrency must be >= 1");
  if (opt.migrate_every_hops < 0) fail("migrate_every_hops must be >= 0");
}

LocalResult sanitize(LocalResult r) {
  const bool finite_x = r.x.allFinite();
  if (!std::isfinite(r.constraint_norm)) {
    r.constraint_norm = std::numeric_limits<double>::infinity();
    r.feasible = false;
  }
  if (!std::isfinite(r.objective) || !finite_x) r.feasible = false;
  return r;
}

Perturbation perturb(const Eigen::VectorXd& x, const Options& opt, Rng& rng) {
  const Eigen::Index n = x.size();
  Perturbation p;
  p.step = Eigen::VectorXd::Zero(n);
  p.time_shift = Eigen::VectorXd::Zero(n);
  // "generate x' by randomly perturbing x_current" (Algorithm 1).
  for (Eigen::Index i = 0; i < n; ++i) {
    if (!opt.perturb_mask.empty() && !opt.perturb_mask[i]) continue;
    const double scale = opt.step_scale.size() ? opt.step_scale[i] : 1.0;
    const double m = sample_step_magnitude(rng, opt.distribution, opt.pareto_alpha);
    const double s = opt.random_sign ? random_sign(rng) : 1.0;
    p.step[i] = scale * s * m;
  }
  // "for each time of flight variable t_i: if rand(0,1) < rho_time_hop, shift
  // t_i forward or backward one time period" (Algorithm 1).
  if (opt.time_hop_together) {
    if (!opt.time_indices.empty() && uniform01(rng) < opt.rho_time_hop) {
      const double shift = random_sign(rng) * opt.time_hop_period;
      for (int t : opt.time_indices) p.time_shift[t] = shift;
      p.time_hopped = true;
    }
  } else {
    for (int t : opt.time_indices) {
      if (uniform01(rng) < opt.rho_time_hop) {
        p.time_shift[t] += random_sign(rng) * opt.time_hop_period;
        p.time_hopped = true;
      }
    }
  }
  p.unclipped = x + p.step + p.time_shift;
  p.x = p.unclipped;
  if (opt.clip_to_bounds)
    for (Eigen::Index i = 0; i < n; ++i) p.x[i] = clip(p.x[i], opt.lower[i], opt.upper[i]);
  return p;
}

Result run(const LocalSolve& solve, const Candidate& initial, const Options& opt) {
  const Eigen::Index n = initial.x.size();
  validate(opt, n);
  if (!solve) throw std::invalid_argument("mbh: empty LocalSolve");

  const auto t0 = Clock::now();
  Rng rng(opt.seed);
  const int K = opt.concurrency;

  Result res;
  auto emit = [&](Event e) {
    if (!opt.on_event) return;
    e.have_feasible = res.found_feasible;
    e.best_objective = res.found_feasible ? res.best.objective
                                          : std::numeric_limits<double>::infinity();
    e.elapsed_seconds = since(t0);
    opt.on_event(e);
  };

  auto keep = [&](HopRecord h) {
    if (opt.history_limit == 0) {
      ++res.history_dropped;
      return;
    }
    if (res.history.size() >= opt.history_limit) {
      res.history.erase(res.history.begin());
      ++res.history_dropped;
    }
    res.history.push_back(std::move(h));
  };
  auto count_error = [&](const LocalResult& r) {
    if (r.error.empty()) return;
    ++res.solver_errors;
    res.last_solver_error = r.error;
  };

  // "run NLP solver from the initial guess; x_current = x*; if feasible save".
  LocalResult current = solve_safe(solve, initial);
  count_error(current);
  {
    HopRecord h = make_record(0, false, false, initial, current);
    h.accepted = true;
    h.improved_best = current.feasible;
    keep(std::move(h));
  }
  if (current.feasible) {
    res.found_feasible = true;
    res.best = current;
  }
  emit(make_event(EventKind::Initial, 0, initial, current, true, false, false));
  if (current.feasible)
    emit(make_event(EventKind::Improvement, 0, initial, current, true, false, false));

  int hop = 0;       // hops processed
  int started = 0;   // hops started (== hop when K = 1)
  int failures = 0;  // consecutive non-accepted hops (for restarts)
  int stall = 0;     // consecutive hops without an Algorithm-1 acceptance

  // Stop criteria, checked before a hop starts. A hop that has started is
  // always finished and processed, so no hop is lost.
  auto stop_reason = [&] {
    if (opt.stop_requested && opt.stop_requested()) return StopReason::Requested;
    if (opt.max_solver_errors >= 0 && res.solver_errors >= opt.max_solver_errors && res.solver_errors > 0)
      return StopReason::SolverErrors;
    if (opt.max_hops >= 0 && started >= opt.max_hops) return StopReason::MaxHops;
    if (since(t0) >= opt.max_seconds) return StopReason::MaxSeconds;
    if (opt.max_hops_without_improvement >= 0 && stall >= opt.max_hops_without_improvement)
      return StopReason::MaxHopsWithoutImprovement;
    return StopReason::None;
  };

  // The next start point, drawn on this thread from the incumbent of now.
  auto next_job = [&] {
    Job j;
    ++started;
    if (opt.restart_after_failures > 0 && failures >= opt.restart_after_failures) {
      // Optional restart: a solve from a uniform random point in the bounds.
      j.restart = true;
      j.start.x.resize(n);
      for (Eigen::Index i = 0; i < n; ++i)
        j.start.x[i] = opt.lower[i] + uniform01(rng) * (opt.upper[i] - opt.lower[i]);
      emit(make_event(EventKind::Restart, started, j.start, LocalResult{}, false, false, true));
      failures = 0;
      ++res.restarts;
      return j;
    }
    // The payload (e.g. controls and multipliers) is carried through the hop (sec. 3.9.2).
    Perturbation p = perturb(current.x, opt, rng);
    j.start.x = std::move(p.x);
    j.start.payload = current.payload;
    j.time_hopped = p.time_hopped;
    return j;
  };

  // Algorithm 1's acceptance for one finished hop, on this thread.
  auto process = [&](const Job& j, const LocalResult& r) {
    ++hop;
    count_error(r);
    bool accepted = false;
    bool improvement = false;  // Algorithm-1 acceptance
    if (j.restart) {
      accepted = true;  // restart point replaces x_current unconditionally
      improvement = r.feasible && (!current.feasible || r.objective < current.objective);
    } else if (r.feasible && (!current.feasible || r.objective < current.objective)) {
      accepted = improvement = true;  // feasible and J decreased
    } else if (!r.feasible && !current.feasible && r.constraint_norm < current.constraint_norm) {
      accepted = improvement = true;  // infeasible, ||psi|| decreased
    }
    const bool improved_best = r.feasible && (!res.found_feasible || r.objective < res.best.objective);

    HopRecord h = make_record(hop, j.restart, j.time_hopped, j.start, r);
    h.accepted = accepted;
    h.improved_best = improved_best;
    keep(std::move(h));

    if (improved_best) {
      res.found_feasible = true;
      res.best = r;
    }
    if (accepted) current = r;
    failures = accepted && !j.restart ? 0 : failures + (accepted ? 0 : 1);
    stall = improvement ? 0 : stall + 1;

    emit(make_event(EventKind::HopResult, hop, j.start, r, accepted, j.time_hopped, j.restart));
    if (accepted && r.feasible)  // Algorithm 1: "save x* to archive"
      emit(make_event(EventKind::Improvement, hop, j.start, r, true, j.time_hopped, j.restart));
    // The island model: give the incumbent away every migrate_every_hops hops, and take
    // another island's when Algorithm 1 would.
    if (opt.emigrate && opt.migrate_every_hops > 0 && hop % opt.migrate_every_hops == 0 && current.feasible) {
      ++res.emigrations;
      opt.emigrate(current);
    }
    if (opt.immigrate) {
      for (LocalResult& in : opt.immigrate()) {
        in = sanitize(std::move(in));
        ++res.immigrants;
        const bool take = in.feasible && (!current.feasible || in.objective < current.objective);
        if (take) {
          ++res.immigrants_accepted;
          if (!res.found_feasible || in.objective < res.best.objective) {
            res.found_feasible = true;
            res.best = in;
          }
          current = in;
          failures = 0;
          stall = 0;
        }
        emit(make_event(EventKind::Immigration, hop, Candidate{in.x, in.payload}, in, take, false, false));
      }
    }
    if (opt.status_every_hops > 0 && hop % opt.status_every_hops == 0) {
      Event s;
      s.kind = EventKind::Status;
      s.hop = hop;
      emit(std::move(s));
    }
  };

  if (K == 1) {
    // One solve at a time, on this thread: the reproducible mode.
    while ((res.stop_reason = stop_reason()) == StopReason::None) {
      const Job j = next_job();
      process(j, solve_safe(solve, j.start));
    }
  } else {
    res.stop_reason = run_steady(K, solve, next_job, process, stop_reason);
  }

  res.hops = hop;
  res.current = std::move(current);
  res.elapsed_seconds = since(t0);
  Event s;
  s.kind = EventKind::Status;
  s.hop = hop;
  s.stop_reason = res.stop_reason;
  s.message = "finished";
  emit(std::move(s));
  return res;
}

}  // namespace spiral::mbh
