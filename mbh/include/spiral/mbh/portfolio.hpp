// A portfolio of attempts at one task (e.g. one trajectory solved with several
// solver settings), run concurrently in a TBB task arena. Generic: an attempt is
// a callable; what "success" means is the caller's.
//
// Semantics (deterministic, whatever the timing):
//  - attempts start in index order, at most `concurrency` at a time;
//  - the winner is the lowest index whose attempt succeeds: the result is the one a
//    sequential run (concurrency 1) would give, given deterministic attempts;
//  - once attempt i has succeeded, every attempt j > i is cancelled: those running
//    see cancelled() turn true and should return promptly (their result is
//    ignored), those not started never start. Attempts j < i still run, since one
//    of them may still win.
// An exception thrown by an attempt is kept; run_portfolio rethrows the one of
// the lowest index when no attempt succeeded, and ignores it otherwise.
#pragma once

#include <functional>
#include <vector>

namespace spiral::mbh {

enum class AttemptState { NotRun, Succeeded, Failed, Cancelled, Threw };

struct PortfolioResult {
  int winner = -1;                   // lowest succeeding index, -1 when none
  std::vector<AttemptState> states;  // per attempt
};

// `attempt(i, cancelled)` runs attempt i and returns true on success; `cancelled()`
// is cheap and thread-safe. concurrency >= 1 (clamped to the number of attempts).
PortfolioResult run_portfolio(int attempts, int concurrency,
                              const std::function<bool(int, const std::function<bool()>&)>& attempt);

const char* to_string(AttemptState s);

}  // namespace spiral::mbh
