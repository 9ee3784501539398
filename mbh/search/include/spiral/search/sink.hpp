// Where the date search's verified results go (the archive sink): every feasible hop
// result becomes an archive record (dates, mass, solver figures, how the start was made,
// the fixed-date solution JSON), queued on an archive::SolutionQueue with its parent's
// ticket, so that the archive links each solution to the incumbent it was perturbed
// from. A full queue makes the search wait for the archive rather than drop a result:
// accept() drains the queue until it has room, the queue gives up, or `stop` says so.
// Used on the coordinating thread only (mbh's on_event), like the queue it writes to.
#pragma once

#include <spiral/archive/queue.hpp>
#include <spiral/mbh/mbh.hpp>
#include <spiral/search/hop.hpp>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

namespace spiral::search {

// The archive record of a hop's feasible result `out` (its payload) in run `run_id`,
// `wall_time_s` into the run. The record's perturbation is "initial" for the first solve,
// "restart" for a random restart, else `perturbation` (the step distribution's name).
archive::SolutionRecord solution_record(const mbh::Event& e, const HopPayload& out, std::int64_t run_id,
                                        double wall_time_s, const std::string& perturbation);

class ArchiveSink {
 public:
  struct Options {
    std::int64_t run_id = 0;
    std::string perturbation = "pareto";  // the step distribution's name
    std::function<bool()> stop;           // a stop signal: stop waiting for room
    std::function<void()> on_wait;        // called after each wait for room (status)
  };

  ArchiveSink(archive::SolutionQueue& queue, Options options);

  // An Initial or HopResult event of a feasible, verified result: queued, and its
  // payload's ticket set. Returns the ticket, or nullptr when the event is not such a
  // result or the queue could not take it (after giving up or a stop signal; counted in
  // unqueued()). `wall_time_s`: seconds since the run began.
  std::shared_ptr<const archive::Ticket> accept(const mbh::Event& e, double wall_time_s);

  // Queues `record` (e.g. one another island found) with its parent's ticket, waiting
  // for room as accept() does. nullptr when the queue could not take it (counted).
  std::shared_ptr<const archive::Ticket> push(const archive::SolutionRecord& record,
                                              std::shared_ptr<const archive::Ticket> parent);

  // Verified results that could not be queued.
  [[nodiscard]] std::size_t unqueued() const { return unqueued_; }

 private:
  archive::SolutionQueue& queue_;
  Options options_;
  std::size_t unqueued_ = 0;
};

}  // namespace spiral::search
