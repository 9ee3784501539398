// Portfolio of attempts in a TBB task arena (see portfolio.hpp).
#include "spiral/mbh/portfolio.hpp"

#include <tbb/task_arena.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <atomic>
#include <exception>
#include <stdexcept>

namespace spiral::mbh {

const char* to_string(AttemptState s) {
  switch (s) {
    case AttemptState::NotRun: return "not run";
    case AttemptState::Succeeded: return "succeeded";
    case AttemptState::Failed: return "failed";
    case AttemptState::Cancelled: return "cancelled";
    case AttemptState::Threw: return "error";
  }
  return "?";
}

PortfolioResult run_portfolio(int attempts, int concurrency,
                              const std::function<bool(int, const std::function<bool()>&)>& attempt) {
  if (attempts < 0) throw std::invalid_argument("run_portfolio: negative number of attempts");
  if (concurrency < 1) throw std::invalid_argument("run_portfolio: concurrency must be at least 1");
  if (!attempt) throw std::invalid_argument("run_portfolio: empty attempt");
  PortfolioResult res;
  res.states.assign(static_cast<std::size_t>(attempts), AttemptState::NotRun);
  if (attempts == 0) return res;
  const int K = std::min(concurrency, attempts);

  std::atomic<int> next{0};
  std::atomic<int> winner{attempts};  // lowest succeeding index so far; attempts = none
  std::vector<std::exception_ptr> errors(static_cast<std::size_t>(attempts));

  // Each of the K workers takes the next index until none is left or a lower one won.
  auto worker = [&] {
    for (;;) {
      const int i = next.fetch_add(1);
      if (i >= attempts || i > winner.load()) return;
      const std::function<bool()> cancelled = [&winner, i] { return winner.load(std::memory_order_relaxed) < i; };
      auto& state = res.states[static_cast<std::size_t>(i)];
      try {
        const bool ok = attempt(i, cancelled);
        if (cancelled()) {
          state = AttemptState::Cancelled;
        } else if (ok) {
          state = AttemptState::Succeeded;
          int w = winner.load();
          while (i < w && !winner.compare_exchange_weak(w, i)) {
          }
        } else {
          state = AttemptState::Failed;
        }
      } catch (...) {
        errors[static_cast<std::size_t>(i)] = std::current_exception();
        state = AttemptState::Threw;
      }
    }
  };
  if (K == 1) {
    worker();
  } else {
    tbb::task_arena arena(K);
    arena.execute([&] {
      tbb::task_group tg;
      for (int k = 0; k < K; ++k) tg.run(worker);
      tg.wait();
    });
  }
  const int w = winner.load();
  if (w < attempts) {
    res.winner = w;  // attempts above it keep their states (one may have succeeded first)
    return res;
  }
  for (int i = 0; i < attempts; ++i)
    if (errors[static_cast<std::size_t>(i)]) std::rethrow_exception(errors[static_cast<std::size_t>(i)]);
  return res;
}

}  // namespace spiral::mbh
