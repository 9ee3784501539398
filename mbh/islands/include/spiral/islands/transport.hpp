// The processes of one distributed search (the island model): a message transport
// over MPI with the few operations the islands need. Knows nothing about what the
// messages mean; the search (tools/spiral/search.cpp) gives them their tags.
//
// - A process started by mpirun (OpenMPI's OMPI_COMM_WORLD_SIZE, or PMI_SIZE /
//   PMIX_RANK of other launchers, in the environment) initializes MPI
//   (MPI_THREAD_FUNNELED: every call of this class must come from the thread that
//   created it) and is rank r of size N. Any other process, or any process of a build
//   without MPI (SPIRAL_HAVE_MPI undefined), is rank 0 of 1 and never touches MPI:
//   everything works as without islands.
// - send() never blocks: the bytes are copied and sent with MPI_Isend; the request is
//   completed by later calls. poll() returns the messages that have arrived, from any
//   rank, each rank's in the order it sent them (MPI's non-overtaking rule: one receive
//   posted for any tag).
// - finish() is the orderly end: it tells every other rank this one is done, keeps
//   receiving (handing the messages to `on_message`) until every other rank has said
//   the same, and completes every send; finalize() then ends MPI. A rank that dies
//   instead is handled by mpirun, which ends the job (README, "Searching on a
//   cluster"). A job that mpirun is ending (it sends SIGTERM to every rank, then
//   SIGKILL after odls_base_sigkill_timeout seconds, 1 by default) must not call
//   finalize(): MPI_Finalize then waits for a fence that never comes.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace spiral::islands {

struct Message {
  int source = 0;
  int tag = 0;
  std::string bytes;
};

// True when this process was started by an MPI launcher.
[[nodiscard]] bool launched_by_mpi();

// The random seed of island `rank` of a run seeded `seed`: `seed` itself for rank 0 (a
// one-rank job searches exactly as without MPI), else a SplitMix64 mix of seed and rank,
// so that no island's mt19937_64 stream is another's, or a --shard's (seed + i - 1).
[[nodiscard]] std::uint64_t island_seed(std::uint64_t seed, int rank);

class Transport {
 public:
  // Tags below this are the caller's; kDoneTag is finish()'s own.
  static constexpr int kDoneTag = 1000;

  // MPI is initialized here when launched_by_mpi() and the build has MPI; else a
  // one-rank transport. Throws std::runtime_error when MPI cannot be initialized.
  Transport();
  ~Transport();  // without finish(), an error end: leaves the job to mpirun (one rank finalizes)
  Transport(const Transport&) = delete;
  Transport& operator=(const Transport&) = delete;

  [[nodiscard]] int rank() const { return rank_; }
  [[nodiscard]] int size() const { return size_; }
  [[nodiscard]] bool distributed() const { return size_ > 1; }

  // Sends `bytes` to rank `dest` (!= rank()) with `tag` (0 <= tag < kDoneTag).
  void send(int dest, int tag, std::string bytes);
  // Every message that has arrived; does not wait. Also completes finished sends.
  // Another rank's "done" (finish()) is counted here, never returned.
  std::vector<Message> poll();
  // Waits up to `timeout` for at least one message (polling every millisecond or so).
  std::vector<Message> wait(std::chrono::milliseconds timeout);
  // Sends still in flight.
  [[nodiscard]] std::size_t pending_sends() const;

  // The orderly end (see above). `keep_waiting` is asked between polls; when it returns
  // false finish() stops waiting for the other ranks and returns false (their sends to
  // this rank may then never complete).
  bool finish(const std::function<void(Message&&)>& on_message, const std::function<bool()>& keep_waiting);
  // MPI_Finalize (after finish(), every rank; not in a job mpirun is ending).
  void finalize();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int rank_ = 0, size_ = 1;
};

}  // namespace spiral::islands
