// Benchmark: wall time of the Earth-Mars 2007 solve (thesis sec. 3.9) from a
// coast guess, one OpenMP thread, median of repeated runs. Prints one line
// per run and the median. Usage: bench_solve [CONFIG] [REPEATS] [THREADS]
#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/rendezvous/config.hpp>
#include <spiral/kinds/rendezvous/rendezvous.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  using namespace spiral;
  const std::string path = argc > 1 ? argv[1] : std::string(SPIRAL_SOURCE_DIR_BENCH) + "/configs/earth_mars_2007.toml";
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 5;
  const int threads = argc > 3 ? std::atoi(argv[3]) : 1;
  const auto cfg = problems::load_rendezvous_config(path);
  const problems::RendezvousProblem p(problems::make_rendezvous_spec(cfg));
  ddp::Options o = cfg.solver;
  o.threads = threads;
  std::vector<double> times;
  for (int r = 0; r < repeats; ++r) {
    std::vector<ddp::VectorXd> u{ddp::VectorXd::Zero(3)}, w{ddp::VectorXd::Zero(0)};
    ddp::Trajectory t = ddp::make_trajectory(p, u, w);
    ddp::Solver s(p, o);
    const auto t0 = std::chrono::steady_clock::now();
    const ddp::Summary sum = s.solve(t);
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    times.push_back(sec);
    std::printf("run %d: %s, %d iterations, final mass %.4f kg, ||psi|| %.2e, %.3f s (STM %.3f s, backward %.3f s, forward %.3f s)\n",
                r + 1, ddp::to_string(sum.termination), sum.iterations, t[0].x(6, p.spec().stages) * p.spec().mass_kg,
                sum.constraint_norm, sec, sum.stm_seconds, sum.backward_seconds, sum.forward_seconds);
  }
  std::sort(times.begin(), times.end());
  std::printf("Earth-Mars solve wall time, %d thread(s): median %.3f s over %d runs\n", threads, times[times.size() / 2], repeats);
  return 0;
}
