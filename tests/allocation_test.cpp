// "No allocation in hot loops": the number of heap allocations of a DDP solve
// must not grow with the number of stages. malloc is interposed for this test
// binary (glibc: forward to __libc_malloc) and counted only while enabled, so
// Eigen's allocations (which bypass operator new) are seen too; under AddressSanitizer
// its allocator's hook counts them.
#include <catch2/catch.hpp>

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>

#include <atomic>
#include <cstddef>

#if defined(__SANITIZE_ADDRESS__)
#define SPIRAL_TEST_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define SPIRAL_TEST_ASAN 1
#endif
#endif

namespace {
std::atomic<bool> g_counting{false};
std::atomic<long> g_count{0};
}  // namespace

#ifdef SPIRAL_TEST_ASAN
// Under AddressSanitizer malloc is its runtime's: a malloc of this binary would be
// called by the runtime's own start-up before it is ready (a crash before main) and
// would bypass its checks. Its allocator's hook counts every allocation instead.
// (sanitizer/allocator_interface.h; declared here, as GCC does not install the header)
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));
namespace {
void count_allocation(const volatile void*, std::size_t) {
  if (g_counting.load(std::memory_order_relaxed)) g_count.fetch_add(1, std::memory_order_relaxed);
}
void ignore_free(const volatile void*) {}
const int g_hooks_installed = __sanitizer_install_malloc_and_free_hooks(count_allocation, ignore_free);
}  // namespace
#else
extern "C" void* __libc_malloc(std::size_t);
extern "C" void* malloc(std::size_t n) {
  if (g_counting.load(std::memory_order_relaxed)) g_count.fetch_add(1, std::memory_order_relaxed);
  return __libc_malloc(n);
}
#endif

namespace {
long allocations_of_solve(int stages, int iterations, bool bound_convex_gains = true) {
  using namespace spiral;
  problems::RendezvousSpec s;
  s.departure = problems::Epoch{2454201.0, 0.0};
  s.tof_days = 348.79;
  s.stages = stages;
  s.steps_per_stage = 1;
  s.departure_state_km << -140699693, -51614428, 980, 9.774596, -28.07828, 4.337725e-4;
  s.arrival_state_km << -172682023, 176959469, 7948912, -16.427384, -14.860506, 9.21486e-2;
  const problems::RendezvousProblem p(s);
  ddp::Options o;
  o.penalty = {10.0};
  o.max_iterations = iterations;
  o.threads = 1;  // OpenMP team creation allocates per team, not per stage; keep one
  o.bound_convex_gains = bound_convex_gains;
  std::vector<ddp::VectorXd> u{ddp::VectorXd::Zero(3)}, w{ddp::VectorXd::Zero(0)};
  ddp::Trajectory t = ddp::make_trajectory(p, u, w);
  ddp::Solver solver(p, o);
  g_count = 0;
  g_counting = true;
  const ddp::Summary sum = solver.solve(t);
  g_counting = false;
  INFO(sum.brief_report());
  return g_count.load();
}
}  // namespace

TEST_CASE("allocations of a DDP solve do not grow with the number of stages", "[ddp][allocation]") {
  // Same problem and iteration count at 40 and 400 stages: the per-stage
  // loops (STM sweep, backward sweep, forward pass) must allocate nothing,
  // so the counts may differ only by what the iteration path (accepted vs
  // rejected steps) does once per iteration. 10 iterations of each.
  const long a40 = allocations_of_solve(40, 10);
  const long a400 = allocations_of_solve(400, 10);
  INFO("allocations: 40 stages " << a40 << ", 400 stages " << a400);
  CHECK(a40 > 0);  // the counter works (the solve does allocate per iteration)
  // 360 more stages x 10 iterations: one allocation per stage and iteration
  // anywhere would add >= 3600; allow per-iteration path differences.
  CHECK(std::abs(a400 - a40) < 200);
  // The same with the gains bounded only where the model is not convex (the
  // convexity test's workspace is sized once, like the rest).
  const long b40 = allocations_of_solve(40, 10, false);
  const long b400 = allocations_of_solve(400, 10, false);
  INFO("bound_convex_gains = false: 40 stages " << b40 << ", 400 stages " << b400);
  CHECK(std::abs(b400 - b40) < 200);
}
