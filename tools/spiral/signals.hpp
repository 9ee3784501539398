// The stop signals of `spiral search` (the date search and the revolution search):
// SIGINT, SIGTERM and SIGHUP stop it cleanly (solves abandoned at their next DDP
// iteration, every verified result written, the run marked 'interrupted', exit 128 +
// the signal); a second one ends the process at once. SIGPIPE is ignored, so a closed
// stdout only silences the progress lines.
#pragma once

#include <csignal>

namespace spiral::tool {

// Installs the handlers for its lifetime (and clears an earlier signal).
class SignalScope {
 public:
  SignalScope();
  ~SignalScope();
  SignalScope(const SignalScope&) = delete;
  SignalScope& operator=(const SignalScope&) = delete;

 private:
  struct sigaction old_[3] {}, old_pipe_ {};
};

// The first stop signal since the scope began; 0 while none arrived.
int stop_signal();
inline bool stop_signalled() { return stop_signal() != 0; }
// "SIGINT", "SIGTERM" or "SIGHUP".
const char* signal_name(int sig);

}  // namespace spiral::tool
