#include "spiral/archive/queue.hpp"

#include <algorithm>

#include <fmt/format.h>

namespace spiral::archive {

std::string_view to_string(QueueState state) {
  switch (state) {
    case QueueState::writing: return "writing";
    case QueueState::busy: return "busy";
    case QueueState::full: return "full";
  }
  return "writing";
}

SolutionQueue::SolutionQueue(Archive& archive, Options options) : archive_(archive), options_(options) {
  if (options_.capacity == 0) throw ArchiveError(ArchiveError::Kind::usage, "SolutionQueue: capacity must be >= 1");
  if (options_.first_retry.count() < 1 || options_.max_retry < options_.first_retry)
    throw ArchiveError(ArchiveError::Kind::usage, "SolutionQueue: need 1 ms <= first_retry <= max_retry");
}

std::shared_ptr<const Ticket> SolutionQueue::push(SolutionRecord record, std::shared_ptr<const Ticket> parent) {
  if (pending_.size() >= options_.capacity) return nullptr;
  auto ticket = std::make_shared<Ticket>();
  pending_.push_back({std::move(record), ticket, std::move(parent)});
  return ticket;
}

double SolutionQueue::refused_seconds() const {
  if (state_ == QueueState::writing) return 0.0;
  return std::chrono::duration<double>(Clock::now() - refused_since_).count();
}

bool SolutionQueue::gave_up() const {
  return state_ != QueueState::writing && Clock::now() - refused_since_ >= options_.give_up_after;
}

std::size_t SolutionQueue::flush(bool ignore_backoff) {
  std::size_t done = 0;
  if (pending_.empty()) return done;
  if (state_ != QueueState::writing && !ignore_backoff && Clock::now() < next_retry_) return done;
  while (!pending_.empty()) {
    Pending& p = pending_.front();
    if (p.parent && p.parent->id > 0) p.record.parent_id = p.parent->id;
    Archive::Insert ins;
    try {
      ins = archive_.insert_or_count(p.record, options_.duplicates);
    } catch (const ArchiveError& e) {
      const bool busy = e.kind() == ArchiveError::Kind::busy;
      if (!busy && e.kind() != ArchiveError::Kind::disk_full) throw;
      const auto now = Clock::now();
      if (state_ == QueueState::writing) {
        refused_since_ = now;
        backoff_ = options_.first_retry;
      } else {
        backoff_ = std::min(backoff_ * 2, options_.max_retry);
      }
      state_ = busy ? QueueState::busy : QueueState::full;
      next_retry_ = now + backoff_;
      ++refusals_;
      last_refusal_ = e.what();
      return done;
    }
    p.ticket->id = ins.id;
    if (ins.duplicate) ++duplicates_;
    else ++written_;
    ++done;
    pending_.pop_front();
    state_ = QueueState::writing;
  }
  return done;
}

}  // namespace spiral::archive
