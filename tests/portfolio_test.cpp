// mbh::run_portfolio (mbh/include/spiral/mbh/portfolio.hpp): the winner is the lowest
// index that succeeds whatever the timing; a success cancels the later attempts, which
// stop running; exceptions surface only when nothing succeeded.
#include <catch2/catch.hpp>

#include <spiral/mbh/portfolio.hpp>

#include <atomic>
#include <chrono>
#include <stdexcept>
#include <thread>

using spiral::mbh::AttemptState;
using spiral::mbh::run_portfolio;
using namespace std::chrono_literals;

namespace {
// Sleeps `ms` in small steps; true if cancelled meanwhile.
bool sleep_unless_cancelled(int ms, const std::function<bool()>& cancelled) {
  const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
  while (std::chrono::steady_clock::now() < end) {
    if (cancelled()) return true;
    std::this_thread::sleep_for(1ms);
  }
  return false;
}
}  // namespace

TEST_CASE("portfolio: the lowest succeeding index wins, whatever finishes first", "[portfolio]") {
  // Attempt 2 succeeds at once, attempt 1 only after 150 ms: with 3 at a time, 2 is
  // first to finish, yet 1 wins, as it would in a sequential run.
  const auto job = [](int i, const std::function<bool()>& cancelled) {
    if (i == 0) return false;
    if (i == 1) return !sleep_unless_cancelled(150, cancelled);
    return true;
  };
  for (int k : {1, 2, 3, 4}) {
    INFO("concurrency " << k);
    const auto r = run_portfolio(4, k, job);
    CHECK(r.winner == 1);
    CHECK(r.states[0] == AttemptState::Failed);
    CHECK(r.states[1] == AttemptState::Succeeded);
  }
}

TEST_CASE("portfolio: a success cancels the later attempts, and they stop", "[portfolio]") {
  // Two at a time (TBB caps an arena at the machine's threads; this test needs two).
  // Attempt 0 fails at once, so attempt 2, which would run for 20 s, starts beside
  // attempt 1; attempt 1 succeeds after 50 ms, so 2 must see cancelled() and return,
  // and 3 must never start: the portfolio takes far less than 20 s.
  std::atomic<int> started_long{0}, started_last{0};
  const auto job = [&](int i, const std::function<bool()>& cancelled) {
    if (i == 0) return false;
    if (i == 1) {
      std::this_thread::sleep_for(50ms);
      return true;
    }
    if (i == 3) ++started_last;
    ++started_long;
    return !sleep_unless_cancelled(20000, cancelled);
  };
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = run_portfolio(4, 2, job);
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  CHECK(r.winner == 1);
  CHECK(s < 5.0);
  CHECK(r.states[0] == AttemptState::Failed);
  CHECK(r.states[1] == AttemptState::Succeeded);
  if (started_long == 1) CHECK(r.states[2] == AttemptState::Cancelled);  // needs a second thread
  CHECK(r.states[3] == AttemptState::NotRun);
  CHECK(started_last == 0);
}

TEST_CASE("portfolio: errors are kept, and rethrown only when nothing succeeded", "[portfolio]") {
  const auto throws0 = [](int i, const std::function<bool()>&) -> bool {
    if (i == 0) throw std::runtime_error("attempt 0");
    return i == 2;
  };
  const auto r = run_portfolio(3, 2, throws0);
  CHECK(r.winner == 2);
  CHECK(r.states[0] == AttemptState::Threw);
  const auto none = [](int i, const std::function<bool()>&) -> bool {
    if (i == 1) throw std::runtime_error("attempt 1");
    return false;
  };
  CHECK_THROWS_WITH(run_portfolio(3, 2, none), "attempt 1");
  const auto r3 = run_portfolio(3, 1, [](int, const std::function<bool()>&) { return false; });
  CHECK(r3.winner == -1);
  CHECK_THROWS_AS(run_portfolio(3, 0, [](int, const std::function<bool()>&) { return true; }), std::invalid_argument);
}
