// A bounded queue of solutions on their way into an Archive, for a writer
// that must keep working while the archive is busy (another connection
// holds the write lock longer than the busy timeout) or full (disk full, or
// the size limit reached).
//
// Guarantees:
// - Records are written in the order they were pushed, each exactly once
//   (or counted once as a duplicate, see Archive::insert_or_count). A busy
//   or full archive leaves the record at the head of the queue: nothing is
//   dropped, and the next flush() after the backoff tries it again.
// - A record may name its parent by the Ticket of an earlier push; the
//   parent's archive id is filled in when the record is written (FIFO order
//   writes the parent first).
// - Bounded: at most Options::capacity records are held; push() on a full
//   queue is refused (the caller waits or stops). Memory is the records'.
// - The queue gives up (gave_up()) only after the archive has refused every
//   write for Options::give_up_after without interruption; the records still
//   queued are then reported, never silently discarded.
// - Any other error (a malformed record, I/O error) is thrown by flush():
//   those are faults, not conditions to wait out.
//
// Deterministic given the archive's answers; the clock is std::chrono::steady_clock.
// Owned and used by one thread, like the Archive it writes to.
#pragma once

#include "spiral/archive/archive.hpp"

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>

namespace spiral::archive {

// The archive id of a pushed record, 0 until it is written; for a duplicate,
// the id of the row it was counted in.
struct Ticket {
  std::int64_t id = 0;
};

enum class QueueState {
  writing,  // the last attempt wrote (or nothing was ever refused)
  busy,     // the last attempt found the archive locked
  full,     // the last attempt found no space
};
[[nodiscard]] std::string_view to_string(QueueState state);

class SolutionQueue {
 public:
  struct Options {
    std::size_t capacity = 1000;
    // Backoff between attempts after a refusal: first_retry, doubled up to max_retry.
    std::chrono::milliseconds first_retry{100};
    std::chrono::milliseconds max_retry{10'000};
    // Refused without a single successful write for this long: give up.
    std::chrono::milliseconds give_up_after{std::chrono::minutes(30)};
    DuplicateTolerance duplicates;
  };
  using Clock = std::chrono::steady_clock;

  SolutionQueue(Archive& archive, Options options);

  // Enqueues `record` (its parent_id is taken from `parent` when given and
  // written). Returns the record's ticket, or nullptr when the queue holds
  // `capacity` records. Writes nothing: call flush().
  std::shared_ptr<const Ticket> push(SolutionRecord record, std::shared_ptr<const Ticket> parent = nullptr);

  // Writes queued records in order until the queue is empty or the archive
  // refuses one (busy or full). Does nothing before the retry time of the
  // last refusal unless `ignore_backoff`.
  // Returns the number of records written or counted.
  std::size_t flush(bool ignore_backoff = false);
  // flush() repeatedly, sleeping until each retry time, until the queue is
  // empty or gave_up(); `keep_going` (checked between attempts) may stop it
  // early. Returns true when the queue is empty.
  template <class KeepGoing>
  bool drain(KeepGoing&& keep_going);

  [[nodiscard]] std::size_t size() const { return pending_.size(); }
  [[nodiscard]] bool empty() const { return pending_.empty(); }
  [[nodiscard]] std::size_t capacity() const { return options_.capacity; }
  [[nodiscard]] QueueState state() const { return state_; }
  // Seconds since the first refusal of the current unbroken run of refusals (0 when writing).
  [[nodiscard]] double refused_seconds() const;
  [[nodiscard]] bool gave_up() const;
  [[nodiscard]] std::size_t written() const { return written_; }
  [[nodiscard]] std::size_t duplicates() const { return duplicates_; }
  [[nodiscard]] std::size_t refusals() const { return refusals_; }
  [[nodiscard]] const std::string& last_refusal() const { return last_refusal_; }
  [[nodiscard]] Clock::time_point next_retry() const { return next_retry_; }

 private:
  struct Pending {
    SolutionRecord record;
    std::shared_ptr<Ticket> ticket;
    std::shared_ptr<const Ticket> parent;
  };
  Archive& archive_;
  Options options_;
  std::deque<Pending> pending_;
  QueueState state_ = QueueState::writing;
  Clock::time_point refused_since_{}, next_retry_{};
  std::chrono::milliseconds backoff_{0};
  std::size_t written_ = 0, duplicates_ = 0, refusals_ = 0;
  std::string last_refusal_;
};

}  // namespace spiral::archive

#include <algorithm>
#include <thread>

template <class KeepGoing>
bool spiral::archive::SolutionQueue::drain(KeepGoing&& keep_going) {
  while (true) {
    flush();
    if (empty()) return true;
    if (gave_up() || !keep_going()) return false;
    // Short sleeps so that keep_going is consulted while waiting out a long backoff.
    const auto wait = std::min<Clock::duration>(next_retry_ - Clock::now(), std::chrono::milliseconds(100));
    if (wait > Clock::duration::zero()) std::this_thread::sleep_for(wait);
  }
}
