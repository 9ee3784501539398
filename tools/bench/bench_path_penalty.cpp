// Benchmark: the DDP core on a family of path-penalty problems (thesis eq. 6.2), the
// curvature jump that makes Case E crawl (CHANGELOG.md), in seconds instead of hours. A
// rest-to-rest double-integrator transfer with the speed limit c max(0, v - v_max)^2
// (tests/double_integrator_toys.hpp) on 30, 60 and 200 stages, c = 1e2, 1e4 and 1e6,
// v_max = 1.2 and 1.4 (the unlimited optimum peaks at 1.5), each from zero controls with
// tight tolerances. Prints one line per case (iterations, termination, cost, wall time)
// and the totals: iterations over the converged cases and the number converged.
// Usage: bench_path_penalty [MAX_ITERATIONS]   (default 5000)
#include <spiral/ddp/solver.hpp>

#include "../../tests/double_integrator_toys.hpp"

#include <chrono>
#include <cstdio>
#include <cstdlib>

int main(int argc, char** argv) {
  using namespace spiral::ddp;
  const int max_iterations = argc > 1 ? std::atoi(argv[1]) : 5000;
  std::printf("%7s %8s %6s %7s  %-16s %14s %9s\n", "stages", "c", "v_max", "iter", "termination", "cost", "wall (s)");
  int total = 0, converged = 0, cases = 0;
  for (int n : {30, 60, 200})
    for (double c : {1e2, 1e4, 1e6})
      for (double v_max : {1.2, 1.4}) {
        const toys::SpeedLimitToy p(n, c, v_max);
        Options o = toys::tight_options(max_iterations);
        o.threads = 1;
        Trajectory t;
        const auto t0 = std::chrono::steady_clock::now();
        const Summary sum = toys::solve_from_zero(p, 0, o, t);
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        std::printf("%7d %8.0e %6.1f %7d  %-16s %14.9f %9.3f\n", n, c, v_max, sum.iterations, to_string(sum.termination),
                    sum.cost, wall);
        ++cases;
        if (sum.converged()) {
          ++converged;
          total += sum.iterations;
        }
      }
  std::printf("converged %d of %d; iterations over the converged: %d\n", converged, cases, total);
  return 0;
}
