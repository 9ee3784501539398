#include "spiral/islands/transport.hpp"

#include <cstdlib>
#include <deque>
#include <stdexcept>
#include <string>
#include <thread>

#ifdef SPIRAL_HAVE_MPI
#include <mpi.h>
#endif

namespace spiral::islands {

bool launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"})
    if (std::getenv(v)) return true;
  return false;
}

std::uint64_t island_seed(std::uint64_t seed, int rank) {
  if (rank == 0) return seed;
  // SplitMix64 (Steele, Lea, Flood 2014) of seed + rank * golden gamma.
  std::uint64_t z = seed + static_cast<std::uint64_t>(rank) * 0x9E3779B97F4A7C15ULL;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
  return z ^ (z >> 31);
}

#ifdef SPIRAL_HAVE_MPI

struct Transport::Impl {
  bool initialized = false;
  struct Outgoing {
    std::string bytes;
    MPI_Request request = MPI_REQUEST_NULL;
  };
  std::deque<Outgoing> out;  // deque: elements never move, so the buffers stay put
  // Ranks that have said they are done (finish()): counted by every poll(), since one
  // may arrive while this rank is still searching.
  int others_done = 0;

  void complete_finished() {
    while (!out.empty()) {
      int done = 0;
      MPI_Test(&out.front().request, &done, MPI_STATUS_IGNORE);
      if (!done) break;
      out.pop_front();
    }
  }
};

Transport::Transport() : impl_(std::make_unique<Impl>()) {
  if (!launched_by_mpi()) return;
  int provided = 0;
  if (MPI_Init_thread(nullptr, nullptr, MPI_THREAD_FUNNELED, &provided) != MPI_SUCCESS)
    throw std::runtime_error("MPI_Init_thread failed");
  impl_->initialized = true;
  if (provided < MPI_THREAD_FUNNELED)
    throw std::runtime_error("the MPI library does not support MPI_THREAD_FUNNELED");
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

Transport::~Transport() {
  if (!impl_->initialized) return;
  int finalized = 0;
  MPI_Finalized(&finalized);
  // Without finish() (an error end) only a job of one rank finalizes: MPI_Finalize
  // waits for every rank, and mpirun ends a job one of whose ranks exits unfinalized.
  if (!finalized && size_ == 1) MPI_Finalize();
}

void Transport::send(int dest, int tag, std::string bytes) {
  if (dest < 0 || dest >= size_ || dest == rank_)
    throw std::invalid_argument("islands::Transport::send: no rank " + std::to_string(dest));
  if (tag < 0 || tag > kDoneTag) throw std::invalid_argument("islands::Transport::send: bad tag");
  if (bytes.size() > static_cast<std::size_t>(INT32_MAX))
    throw std::length_error("islands::Transport::send: message over 2 GiB");
  impl_->complete_finished();
  auto& o = impl_->out.emplace_back();
  o.bytes = std::move(bytes);
  MPI_Isend(o.bytes.data(), static_cast<int>(o.bytes.size()), MPI_CHAR, dest, tag, MPI_COMM_WORLD, &o.request);
}

std::vector<Message> Transport::poll() {
  std::vector<Message> in;
  if (!impl_->initialized) return in;
  impl_->complete_finished();
  while (true) {
    int flag = 0;
    MPI_Status st;
    MPI_Iprobe(MPI_ANY_SOURCE, MPI_ANY_TAG, MPI_COMM_WORLD, &flag, &st);
    if (!flag) break;
    int count = 0;
    MPI_Get_count(&st, MPI_CHAR, &count);
    Message m;
    m.source = st.MPI_SOURCE;
    m.tag = st.MPI_TAG;
    m.bytes.resize(static_cast<std::size_t>(count));
    MPI_Recv(m.bytes.data(), count, MPI_CHAR, st.MPI_SOURCE, st.MPI_TAG, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
    if (m.tag == kDoneTag)
      ++impl_->others_done;
    else
      in.push_back(std::move(m));
  }
  return in;
}

std::size_t Transport::pending_sends() const { return impl_->out.size(); }

bool Transport::finish(const std::function<void(Message&&)>& on_message, const std::function<bool()>& keep_waiting) {
  if (!impl_->initialized) return true;
  for (int r = 0; r < size_; ++r)
    if (r != rank_) send(r, kDoneTag, std::string());
  while (true) {
    std::vector<Message> in = poll();
    const bool got = !in.empty();
    for (Message& m : in)
      if (on_message) on_message(std::move(m));
    if (impl_->others_done >= size_ - 1) break;
    if (keep_waiting && !keep_waiting()) return false;
    // A large message moves only while its sender is inside MPI (rendezvous): with
    // sends in flight poll again almost at once, else every 2 ms.
    if (!got) std::this_thread::sleep_for(impl_->out.empty() ? std::chrono::microseconds(2000) : std::chrono::microseconds(50));
  }
  // Every other rank has received everything this one sent before its done (the
  // non-overtaking rule), so these complete.
  while (!impl_->out.empty()) {
    MPI_Wait(&impl_->out.front().request, MPI_STATUS_IGNORE);
    impl_->out.pop_front();
  }
  return true;
}

void Transport::finalize() {
  if (!impl_->initialized) return;
  int finalized = 0;
  MPI_Finalized(&finalized);
  if (!finalized) MPI_Finalize();
}

#else  // without MPI: one rank, nothing to send to

struct Transport::Impl {};
Transport::Transport() : impl_(std::make_unique<Impl>()) {
  if (launched_by_mpi())
    throw std::runtime_error(
        "started by mpirun, but this spiral was built without MPI (install libopenmpi-dev and "
        "rebuild: tools/setup.sh)");
}
Transport::~Transport() = default;
void Transport::send(int dest, int, std::string) {
  throw std::invalid_argument("islands::Transport::send: no rank " + std::to_string(dest));
}
std::vector<Message> Transport::poll() { return {}; }
std::size_t Transport::pending_sends() const { return 0; }
bool Transport::finish(const std::function<void(Message&&)>&, const std::function<bool()>&) { return true; }
void Transport::finalize() {}

#endif

std::vector<Message> Transport::wait(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    auto in = poll();
    if (!in.empty() || size_ == 1 || std::chrono::steady_clock::now() >= deadline) return in;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

}  // namespace spiral::islands
