// Tests for monotonic basin hopping (thesis sec. 3.9.2, Algorithm 1).
#include <catch2/catch.hpp>

#include "spiral/mbh/distributions.hpp"
#include "spiral/mbh/mbh.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <limits>
#include <memory>
#include <mutex>
#include <numbers>
#include <set>
#include <thread>
#include <new>
#include <stdexcept>
#include <string>
#include <vector>

using namespace spiral::mbh;

namespace {

constexpr double kPi = std::numbers::pi;

// 2-D Rastrigin on [-5.12, 5.12]^2: global minimum 0 at the origin, a local
// minimum near every integer lattice point.
double rastrigin(const Eigen::VectorXd& x) {
  double f = 10.0 * x.size();
  for (Eigen::Index i = 0; i < x.size(); ++i)
    f += x[i] * x[i] - 10.0 * std::cos(2.0 * kPi * x[i]);
  return f;
}

// Local solver: 400 iterations of projected gradient descent with step 1/L,
// L = 2 + 40 pi^2 the maximum curvature; stays in the basin of the start.
LocalResult rastrigin_local(const Candidate& c) {
  const double L = 2.0 + 40.0 * kPi * kPi;
  Eigen::VectorXd x = c.x;
  for (int it = 0; it < 400; ++it) {
    for (Eigen::Index i = 0; i < x.size(); ++i) {
      const double g = 2.0 * x[i] + 20.0 * kPi * std::sin(2.0 * kPi * x[i]);
      x[i] = std::clamp(x[i] - g / L, -5.12, 5.12);
    }
  }
  LocalResult r;
  r.x = x;
  r.objective = rastrigin(x);
  r.constraint_norm = 0.0;
  r.feasible = true;
  r.iterations = 400;
  return r;
}

Options rastrigin_options(std::uint64_t seed) {
  Options o;
  o.lower = Eigen::VectorXd::Constant(2, -5.12);
  o.upper = Eigen::VectorXd::Constant(2, 5.12);
  o.step_scale = Eigen::VectorXd::Constant(2, 1.0);
  o.distribution = StepDistribution::Pareto;
  o.pareto_alpha = 1.5;
  o.max_hops = 1000;
  o.seed = seed;
  return o;
}

Candidate rastrigin_start() {
  Candidate c;
  c.x = Eigen::Vector2d(4.1, -3.9);
  return c;
}

// 5-sigma binomial tolerance for an empirical probability of N draws.
double binom_tol(double p, int N) { return 5.0 * std::sqrt(p * (1.0 - p) / N); }

// A solver that always returns its start with the same objective (nothing is
// ever accepted after the initial solve).
LocalResult constant_solver(const Candidate& c) {
  LocalResult r;
  r.x = c.x;
  r.objective = 1.0;
  r.constraint_norm = 0.0;
  r.feasible = true;
  return r;
}

// A "solver" that stays where it starts: feasible, J = |x|^2.
LocalResult feasible_at_start(const Candidate& c) {
  LocalResult r;
  r.x = c.x;
  r.feasible = true;
  r.objective = c.x.squaredNorm();
  r.constraint_norm = 0.0;
  return r;
}

Options box_options(int n, double lo, double hi) {
  Options o;
  o.lower = Eigen::VectorXd::Constant(n, lo);
  o.upper = Eigen::VectorXd::Constant(n, hi);
  return o;
}

}  // namespace

TEST_CASE("mbh: finds the 2-D Rastrigin global minimum for several seeds", "[mbh]") {
  // Start in the basin near (4, -4) (J ~ 32); budget 200 hops (observed:
  // optimum reached within ~15-55 hops for seeds 1..20); the global minimum
  // J = 0 at the origin must be reached to |J| < 1e-6, |x| < 1e-4.
  const Candidate start = rastrigin_start();
  REQUIRE(rastrigin_local(start).objective > 20.0);
  for (std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    Options o = rastrigin_options(seed);
    o.max_hops = 200;
    Result r = run(rastrigin_local, start, o);
    INFO("seed " << seed);
    REQUIRE(r.found_feasible);
    CHECK(r.best.objective < 1e-6);
    CHECK(r.best.x.norm() < 1e-4);
    // Monotonic: the accepted objectives never increase.
    double last = std::numeric_limits<double>::infinity();
    for (const auto& h : r.history)
      if (h.accepted) {
        CHECK(h.objective < last);
        last = h.objective;
      }
  }
  // Control: with tiny steps (scale 1e-3) the search cannot leave the start
  // basin, so the test above is not satisfied by the local solver alone.
  Options tiny = rastrigin_options(1);
  tiny.max_hops = 200;
  tiny.step_scale = Eigen::VectorXd::Constant(2, 1e-3);
  CHECK(run(rastrigin_local, start, tiny).best.objective > 20.0);
}

TEST_CASE("mbh: Pareto tail matches t^-alpha", "[mbh][dist]") {
  Rng rng(123);
  const double alpha = 1.5;
  const int N = 200000;
  std::vector<double> xs(N);
  for (auto& x : xs) x = sample_pareto(rng, alpha);
  REQUIRE(*std::min_element(xs.begin(), xs.end()) >= 1.0);
  for (double t : {1.5, 2.0, 5.0, 20.0}) {
    const double p = std::pow(t, -alpha);
    const double emp =
        static_cast<double>(std::count_if(xs.begin(), xs.end(), [&](double x) { return x > t; })) / N;
    INFO("t = " << t << " theory " << p << " empirical " << emp);
    CHECK(std::abs(emp - p) < binom_tol(p, N));
  }
  // Step magnitude is X - 1 >= 0 (EMTG style).
  Rng a(9), b(9);
  for (int i = 0; i < 100; ++i) {
    const double m = sample_step_magnitude(a, StepDistribution::Pareto, alpha);
    CHECK(m == sample_pareto(b, alpha) - 1.0);
    CHECK(m >= 0.0);
  }
}

TEST_CASE("mbh: Cauchy median and quartiles", "[mbh][dist]") {
  Rng rng(7);
  const int N = 200000;
  std::vector<double> xs(N);
  for (auto& x : xs) x = sample_cauchy(rng);
  std::sort(xs.begin(), xs.end());
  // Asymptotic s.e. of the q-quantile: sqrt(q(1-q)) / (f(x_q) sqrt(N)); 5 sigma.
  const double se_med = std::sqrt(0.25) * kPi / std::sqrt(N);
  const double se_q = std::sqrt(0.1875) * 2.0 * kPi / std::sqrt(N);
  CHECK(std::abs(xs[N / 2]) < 5 * se_med);
  CHECK(std::abs(xs[N / 4] + 1.0) < 5 * se_q);
  CHECK(std::abs(xs[3 * N / 4] - 1.0) < 5 * se_q);
}

TEST_CASE("mbh: uniform range, sign balance, clipping", "[mbh][dist]") {
  Rng rng(11);
  const int N = 100000;
  double sum = 0.0;
  int plus = 0;
  for (int i = 0; i < N; ++i) {
    const double u = sample_step_magnitude(rng, StepDistribution::Uniform, 1.0);
    REQUIRE(u >= 0.0);
    REQUIRE(u < 1.0);
    sum += u;
    const double s = random_sign(rng);
    REQUIRE((s == 1.0 || s == -1.0));
    plus += s > 0;
  }
  CHECK(std::abs(sum / N - 0.5) < 5.0 * std::sqrt(1.0 / 12.0 / N));
  CHECK(std::abs(static_cast<double>(plus) / N - 0.5) < binom_tol(0.5, N));

  CHECK(clip(3.0, -1.0, 2.0) == 2.0);
  CHECK(clip(-3.0, -1.0, 2.0) == -1.0);
  CHECK(clip(0.5, -1.0, 2.0) == 0.5);

  // Perturbations with huge Cauchy steps stay in the box when clipping is on.
  Options o = box_options(3, -1.0, 1.0);
  o.distribution = StepDistribution::Cauchy;
  o.step_scale = Eigen::VectorXd::Constant(3, 100.0);
  const Eigen::VectorXd x0 = Eigen::VectorXd::Zero(3);
  bool exceeded = false;
  for (int i = 0; i < 1000; ++i) {
    Perturbation p = perturb(x0, o, rng);
    for (int j = 0; j < 3; ++j) {
      REQUIRE(p.x[j] >= -1.0);
      REQUIRE(p.x[j] <= 1.0);
      REQUIRE(p.x[j] == clip(p.unclipped[j], -1.0, 1.0));
      exceeded = exceeded || std::abs(p.unclipped[j]) > 1.0;
    }
  }
  CHECK(exceeded);  // the clip was actually exercised
  o.clip_to_bounds = false;
  bool outside = false;
  for (int i = 0; i < 100; ++i) outside = outside || perturb(x0, o, rng).x.cwiseAbs().maxCoeff() > 1.0;
  CHECK(outside);

  // Mask and scale: masked-out variables are never stepped; no-random-sign => steps >= 0.
  o.perturb_mask = {true, false, true};
  o.random_sign = false;
  for (int i = 0; i < 200; ++i) {
    Perturbation p = perturb(x0, o, rng);
    CHECK(p.step[1] == 0.0);
    CHECK(p.step[0] >= 0.0);
    CHECK(p.step[2] >= 0.0);
  }
}

TEST_CASE("mbh: synodic period", "[mbh]") {
  // Earth-Mars: ~780 days.
  CHECK(synodic_period(365.25, 686.98) == Approx(779.9).margin(0.5));
  CHECK(synodic_period(2.0, 3.0) == Approx(6.0).epsilon(1e-14));
  CHECK(synodic_period(3.0, 2.0) == Approx(6.0).epsilon(1e-14));
  CHECK(std::isinf(synodic_period(5.0, 5.0)));
  CHECK_THROWS(synodic_period(-1.0, 2.0));
}

TEST_CASE("mbh: time hop shifts by exactly +/- one period", "[mbh][timehop]") {
  Options o = box_options(3, -1e6, 1e6);
  o.time_indices = {1, 2};
  o.time_hop_period = 780.0;
  o.perturb_mask = {true, false, false};  // time variables only time-hop here
  const Eigen::Vector3d x0(0.25, 100.0, 400.0);
  Rng rng(5);

  SECTION("rho = 1: always") {
    o.rho_time_hop = 1.0;
    int plus = 0;
    const int N = 2000;
    for (int i = 0; i < N; ++i) {
      Perturbation p = perturb(x0, o, rng);
      REQUIRE(p.time_hopped);
      for (int t : {1, 2}) {
        REQUIRE(std::abs(p.time_shift[t]) == 780.0);
        REQUIRE(std::abs(p.unclipped[t] - x0[t] - p.time_shift[t]) < 1e-9);
        plus += p.time_shift[t] > 0;
      }
      REQUIRE(p.time_shift[0] == 0.0);
    }
    CHECK(std::abs(plus / (2.0 * N) - 0.5) < binom_tol(0.5, 2 * N));
  }
  SECTION("rho = 0: never") {
    o.rho_time_hop = 0.0;
    for (int i = 0; i < 2000; ++i) {
      Perturbation p = perturb(x0, o, rng);
      REQUIRE_FALSE(p.time_hopped);
      REQUIRE(p.time_shift.cwiseAbs().maxCoeff() == 0.0);
      REQUIRE(p.x[1] == x0[1]);
      REQUIRE(p.x[2] == x0[2]);
    }
  }
  SECTION("frequency ~ rho, per variable") {
    o.rho_time_hop = 0.3;
    const int N = 20000;
    int n1 = 0, n2 = 0;
    for (int i = 0; i < N; ++i) {
      Perturbation p = perturb(x0, o, rng);
      n1 += p.time_shift[1] != 0.0;
      n2 += p.time_shift[2] != 0.0;
    }
    CHECK(std::abs(n1 / double(N) - 0.3) < binom_tol(0.3, N));
    CHECK(std::abs(n2 / double(N) - 0.3) < binom_tol(0.3, N));
  }
  SECTION("together: one decision, same shift") {
    o.rho_time_hop = 0.5;
    o.time_hop_together = true;
    int hops = 0;
    const int N = 4000;
    for (int i = 0; i < N; ++i) {
      Perturbation p = perturb(x0, o, rng);
      REQUIRE(p.time_shift[1] == p.time_shift[2]);
      hops += p.time_hopped;
    }
    CHECK(std::abs(hops / double(N) - 0.5) < binom_tol(0.5, N));
  }
  SECTION("clipping after the shift") {
    o.rho_time_hop = 1.0;
    o.upper[1] = 500.0;
    o.lower[1] = 0.0;
    for (int i = 0; i < 200; ++i) {
      Perturbation p = perturb(x0, o, rng);
      REQUIRE(p.x[1] == (p.time_shift[1] > 0 ? 500.0 : 0.0));
    }
  }
  SECTION("inside run(): every hop start is incumbent +/- period") {
    o.rho_time_hop = 1.0;
    o.perturb_mask = {false, false, false};
    o.max_hops = 50;
    Candidate c;
    c.x = x0;
    Result r = run(constant_solver, c, o);  // never accepts: incumbent stays x0
    REQUIRE(r.hops == 50);
    for (std::size_t k = 1; k < r.history.size(); ++k) {
      const auto& h = r.history[k];
      CHECK(h.time_hopped);
      CHECK(h.start[0] == x0[0]);
      CHECK(std::abs(std::abs(h.start[1] - x0[1]) - 780.0) < 1e-9);
      CHECK(std::abs(std::abs(h.start[2] - x0[2]) - 780.0) < 1e-9);
    }
  }
}

namespace {
bool same_history(const Result& a, const Result& b) {
  if (a.history.size() != b.history.size()) return false;
  for (std::size_t k = 0; k < a.history.size(); ++k) {
    const auto& x = a.history[k];
    const auto& y = b.history[k];
    if (x.hop != y.hop || x.start != y.start || x.x != y.x || x.objective != y.objective ||
        x.accepted != y.accepted)
      return false;
  }
  return true;
}
}  // namespace

TEST_CASE("mbh: K = 1 runs are reproducible for a seed", "[mbh][repro]") {
  Options o = rastrigin_options(42);
  o.max_hops = 60;
  o.rho_time_hop = 0.5;
  o.time_indices = {0};
  o.time_hop_period = 2.0;
  const Result a = run(rastrigin_local, rastrigin_start(), o);
  const Result b = run(rastrigin_local, rastrigin_start(), o);
  REQUIRE(a.history.size() == 61);
  CHECK(same_history(a, b));
  o.seed = 43;
  const Result c = run(rastrigin_local, rastrigin_start(), o);
  CHECK_FALSE(same_history(a, c));
}

TEST_CASE("mbh: K = 2 concurrency, events on coordinating thread, no lost hop", "[mbh][tbb]") {
  Options o = rastrigin_options(3);
  o.max_hops = 41;  // odd: the last hop has no partner
  o.concurrency = 2;
  const auto me = std::this_thread::get_id();
  std::vector<int> hop_events;
  int wrong_thread = 0;
  o.on_event = [&](const Event& e) {
    if (std::this_thread::get_id() != me) ++wrong_thread;
    if (e.kind == EventKind::HopResult) hop_events.push_back(e.hop);  // not thread-safe on purpose
  };
  std::atomic<int> calls{0}, active{0}, max_active{0};
  LocalSolve solve = [&](const Candidate& c) {
    ++calls;
    const int a = ++active;
    int m = max_active.load();
    while (a > m && !max_active.compare_exchange_weak(m, a)) {}
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    LocalResult r = rastrigin_local(c);
    --active;
    return r;
  };
  const Result r = run(solve, rastrigin_start(), o);
  CHECK(wrong_thread == 0);
  CHECK(r.hops == 41);
  CHECK(r.stop_reason == StopReason::MaxHops);
  CHECK(calls.load() == 42);  // max_hops is exact: no solve beyond it starts
  REQUIRE(hop_events.size() == 41);
  for (int k = 0; k < 41; ++k) CHECK(hop_events[k] == k + 1);  // each once, in order
  CHECK(max_active.load() <= 2);
  INFO("max concurrent solves observed: " << max_active.load());
}

// The steady-state schedule: while one solve is slow, the other slot goes on
// starting hops from the incumbent. A batch schedule (K start points drawn
// together, the next batch after the slowest) would hold the fast slot, and
// the slow solve below would wait for its 8 partners until the timeout.
TEST_CASE("mbh: K = 2 is steady-state: a slow solve does not hold the other slot", "[mbh][tbb]") {
  Options o = rastrigin_options(5);
  o.max_hops = 12;
  o.concurrency = 2;
  std::mutex m;
  std::condition_variable cv;
  int calls = 0, fast_done = 0;
  bool timed_out = false;
  Eigen::VectorXd slow_start;
  LocalSolve solve = [&](const Candidate& c) {
    bool slow = false;
    {
      std::lock_guard lk(m);
      slow = ++calls == 2;  // call 1 is the initial solve, call 2 the first hop
      if (slow) slow_start = c.x;
    }
    if (slow) {
      std::unique_lock lk(m);
      timed_out = !cv.wait_for(lk, std::chrono::seconds(30), [&] { return fast_done >= 8; });
    }
    LocalResult r = rastrigin_local(c);
    if (!slow && calls > 1) {
      std::lock_guard lk(m);
      ++fast_done;
      cv.notify_all();
    }
    return r;
  };
  std::vector<Event> hops;
  o.on_event = [&](const Event& e) {
    if (e.kind == EventKind::HopResult) hops.push_back(e);
  };
  const Result r = run(solve, rastrigin_start(), o);
  CHECK_FALSE(timed_out);
  CHECK(r.hops == 12);
  REQUIRE(hops.size() == 12);
  // The slow hop started first and was processed after at least 7 others (it
  // is released when the 8th fast solve counts itself, before that one returns).
  int slow_at = -1;
  for (int k = 0; k < 12; ++k) {
    CHECK(hops[k].hop == k + 1);
    if (hops[k].start.x == slow_start) slow_at = k;
  }
  INFO("slow hop processed at position " << slow_at);
  CHECK(slow_at >= 7);
}

TEST_CASE("mbh: K = 2: an event handler that throws waits for the solve in flight", "[mbh][tbb]") {
  Options o = rastrigin_options(7);
  o.max_hops = 20;
  o.concurrency = 2;
  std::atomic<int> started{0}, finished{0};
  LocalSolve solve = [&](const Candidate& c) {
    ++started;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    LocalResult r = rastrigin_local(c);
    ++finished;
    return r;
  };
  o.on_event = [&](const Event& e) {
    if (e.kind == EventKind::HopResult && e.hop == 3) throw std::runtime_error("handler failed");
  };
  CHECK_THROWS_WITH(run(solve, rastrigin_start(), o), "handler failed");
  // run() returned only after every solve it started had returned (they use its frame).
  CHECK(started.load() == finished.load());
  CHECK(started.load() >= 4);
}

TEST_CASE("mbh: infeasible acceptance rule and payload carry-through", "[mbh][accept]") {
  struct Step {
    bool feasible;
    double J;
    double psi;
  };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<Step> script = {
      {false, -100.0, 5.0},  // 0 initial: infeasible, becomes current
      {false, -200.0, 7.0},  // 1 psi increased: reject
      {false, -300.0, 2.0},  // 2 psi decreased, no feasible yet: accept
      {true, 10.0, 1.0},     // 3 feasible beats infeasible incumbent: accept
                             //   (psi = 1 is "feasible" by the user's own tolerance)
      {false, -1.0, 0.5},    // 4 infeasible, smaller psi, but feasible known: reject
      {true, 12.0, 0.0},     // 5 worse J: reject
      {true, 8.0, 0.0},      // 6 better J: accept
      {true, nan, 0.0},      // 7 NaN objective: infeasible, reject
      {true, 1.0, inf},      // 8 infinite psi: infeasible, reject
  };
  const std::vector<bool> expect_accept = {true, false, true, true, false, false, true, false, false};
  // Payload (= call index) of the incumbent each hop must start from.
  const std::vector<int> expect_payload = {-1, 0, 0, 2, 3, 3, 3, 6, 6};
  int call = 0;
  std::vector<int> seen;
  LocalSolve solve = [&](const Candidate& c) {
    seen.push_back(c.payload ? *std::static_pointer_cast<const int>(c.payload) : -1);
    const Step& s = script.at(call);
    LocalResult r;
    r.x = c.x;
    r.feasible = s.feasible;
    r.objective = s.J;
    r.constraint_norm = s.psi;
    r.payload = std::make_shared<const int>(call);
    ++call;
    return r;
  };
  Options o = box_options(1, -10.0, 10.0);
  o.max_hops = 8;
  int improvements = 0;
  o.on_event = [&](const Event& e) { improvements += e.kind == EventKind::Improvement; };
  Candidate c;
  c.x = Eigen::VectorXd::Zero(1);
  const Result r = run(solve, c, o);
  REQUIRE(r.history.size() == 9);
  for (int k = 0; k < 9; ++k) {
    INFO("hop " << k);
    CHECK(r.history[k].accepted == expect_accept[k]);
    CHECK(seen[k] == expect_payload[k]);
  }
  CHECK_FALSE(r.history[7].feasible);
  CHECK_FALSE(r.history[8].feasible);
  REQUIRE(r.found_feasible);
  CHECK(r.best.objective == 8.0);
  CHECK(*std::static_pointer_cast<const int>(r.best.payload) == 6);
  CHECK(improvements == 2);  // hops 3 and 6
}

TEST_CASE("mbh: stop criteria and restarts", "[mbh][stop]") {
  Candidate c;
  c.x = Eigen::VectorXd::Constant(2, 0.5);
  Options o = box_options(2, 0.0, 1.0);
  o.step_scale = Eigen::VectorXd::Constant(2, 0.1);

  SECTION("max hops") {
    o.max_hops = 5;
    const Result r = run(constant_solver, c, o);
    CHECK(r.hops == 5);
    CHECK(r.history.size() == 6);
    CHECK(r.stop_reason == StopReason::MaxHops);
  }
  SECTION("max hops without improvement") {
    o.max_hops = 100;
    o.max_hops_without_improvement = 4;
    const Result r = run(constant_solver, c, o);
    CHECK(r.hops == 4);
    CHECK(r.stop_reason == StopReason::MaxHopsWithoutImprovement);
  }
  SECTION("wall time") {
    o.max_hops = -1;
    o.max_seconds = 0.1;
    LocalSolve slow = [](const Candidate& s) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      return constant_solver(s);
    };
    StopReason final_reason = StopReason::None;
    o.on_event = [&](const Event& e) {
      if (e.kind == EventKind::Status) final_reason = e.stop_reason;
    };
    const Result r = run(slow, c, o);
    CHECK(r.stop_reason == StopReason::MaxSeconds);
    CHECK(final_reason == StopReason::MaxSeconds);
    CHECK(r.hops >= 1);
    CHECK(r.hops < 20);            // 10 ms per solve, 0.1 s budget (+ one solve)
    CHECK(r.elapsed_seconds < 1.0);
  }
  SECTION("restart after consecutive failures") {
    o.max_hops = 10;
    o.restart_after_failures = 3;
    std::vector<int> restart_events;
    o.on_event = [&](const Event& e) {
      if (e.kind == EventKind::Restart) restart_events.push_back(e.hop);
    };
    int null_payload_calls = 0;
    LocalSolve solve = [&](const Candidate& s) {
      null_payload_calls += !s.payload;
      LocalResult r = constant_solver(s);
      r.payload = std::make_shared<const int>(1);
      return r;
    };
    const Result r = run(solve, c, o);
    CHECK(r.restarts == 2);
    CHECK(restart_events == std::vector<int>{4, 8});
    for (int k = 1; k <= 10; ++k) {
      INFO("hop " << k);
      CHECK(r.history[k].restart == (k == 4 || k == 8));
      CHECK((r.history[k].start.array() >= 0.0).all());
      CHECK((r.history[k].start.array() <= 1.0).all());
    }
    CHECK(null_payload_calls == 3);  // initial (no payload given) + 2 restarts
  }
}

TEST_CASE("mbh: solver errors are counted, reported and end the run after the limit", "[mbh]") {
  int calls = 0;
  LocalSolve solve = [&](const Candidate& c) {
    if (++calls % 2 == 0) throw std::bad_alloc();
    return feasible_at_start(c);
  };
  Options o = box_options(1, -10.0, 10.0);
  o.max_hops = 100;
  o.max_solver_errors = 3;
  std::vector<std::string> errors;
  o.on_event = [&](const Event& e) {
    if (e.kind == EventKind::HopResult && !e.result.error.empty()) errors.push_back(e.result.error);
  };
  Candidate c;
  c.x = Eigen::VectorXd::Constant(1, 3.0);
  const Result r = run(solve, c, o);
  CHECK(r.stop_reason == StopReason::SolverErrors);
  CHECK(r.solver_errors == 3);
  CHECK(r.hops == 5);  // solves 2, 4 and 6 threw: hops 1, 3 and 5
  CHECK(r.last_solver_error == std::bad_alloc().what());
  CHECK(errors == std::vector<std::string>(3, std::bad_alloc().what()));
  CHECK(r.found_feasible);
}

TEST_CASE("mbh: stop_requested stops the hops from starting, and the history is bounded", "[mbh]") {
  LocalSolve solve = feasible_at_start;
  Options o = box_options(1, -10.0, 10.0);
  o.max_hops = 50;
  o.history_limit = 5;
  int seen = 0;
  o.on_event = [&](const Event& e) { seen += e.kind == EventKind::HopResult; };
  o.stop_requested = [&] { return seen >= 20; };
  Candidate c;
  c.x = Eigen::VectorXd::Constant(1, 3.0);
  const Result r = run(solve, c, o);
  CHECK(r.stop_reason == StopReason::Requested);
  CHECK(r.hops == 20);
  REQUIRE(r.history.size() == 5);
  CHECK(r.history.front().hop == 16);
  CHECK(r.history.back().hop == 20);
  CHECK(r.history_dropped == 16);
}

TEST_CASE("mbh: islands give their incumbent every M hops and take a better immigrant", "[mbh][islands]") {
  // One island of the island model, with the other islands played by the test: a
  // stream of immigrants whose objectives are known. Rastrigin's global minimum 0 is
  // sent after hop 3, from a start (4, 4) whose basin's minimum is about 32.
  Options o = rastrigin_options(5);
  o.max_hops = 12;
  o.step_scale = Eigen::VectorXd::Constant(2, 1e-3);  // stays in its basin: never reaches 0 alone
  o.migrate_every_hops = 4;
  std::vector<double> emigrated;
  std::vector<int> emigrated_at;
  int hops_seen = 0;
  o.emigrate = [&](const LocalResult& r) {
    emigrated.push_back(r.objective);
    emigrated_at.push_back(hops_seen);
  };
  int polls = 0;
  o.immigrate = [&] {
    std::vector<LocalResult> in;
    ++polls;
    if (polls == 3) {
      LocalResult worse;  // worse than the incumbent: refused
      worse.x = Eigen::Vector2d(5.0, 5.0);
      worse.objective = 50.0;
      worse.constraint_norm = 0.0;
      worse.feasible = true;
      in.push_back(worse);
      LocalResult nan = worse;  // non-finite: sanitized to infeasible, refused
      nan.objective = std::numeric_limits<double>::quiet_NaN();
      in.push_back(nan);
      LocalResult best;
      best.x = Eigen::Vector2d::Zero();
      best.objective = 0.0;
      best.constraint_norm = 0.0;
      best.feasible = true;
      in.push_back(best);
    }
    return in;
  };
  std::vector<Event> imm;
  o.on_event = [&](const Event& e) {
    if (e.kind == EventKind::HopResult) hops_seen = e.hop;
    if (e.kind == EventKind::Immigration) imm.push_back(e);
  };
  const Result r = run(rastrigin_local, Candidate{Eigen::Vector2d(4.0, 4.0), nullptr}, o);
  CHECK(polls == 12);  // after every processed hop
  REQUIRE(imm.size() == 3);
  CHECK_FALSE(imm[0].accepted);
  CHECK_FALSE(imm[1].accepted);
  CHECK(imm[2].accepted);
  CHECK(imm[2].hop == 3);
  CHECK(r.immigrants == 3);
  CHECK(r.immigrants_accepted == 1);
  // Every 4 hops: at hop 4 the incumbent is the immigrant (0), as at hops 8 and 12.
  REQUIRE(emigrated.size() == 3);
  CHECK(r.emigrations == 3);
  CHECK(emigrated_at == std::vector<int>{4, 8, 12});
  for (double e : emigrated) CHECK(e < 1e-9);
  CHECK(r.found_feasible);
  CHECK(r.best.objective < 1e-9);
  CHECK(r.current.x.norm() < 1e-6);

  o.migrate_every_hops = -1;
  CHECK_THROWS_AS(run(rastrigin_local, Candidate{Eigen::Vector2d(4.0, 4.0), nullptr}, o), std::invalid_argument);
}
