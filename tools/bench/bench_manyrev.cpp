// Benchmark of the many-revolution GTO-GEO transfers (thesis ch. 4) on the
// two cases of the thesis' timing table (Table 4.8):
//   (a) Cartesian (IJK), true anomaly, two-body   (configs/case_b_500_true_ijk100.toml)
//   (b) MEE, eccentric anomaly, J2 + Moon          (configs/gto_geo_mee24_j2_moon.toml)
// with one RK8 step per stage, as in the thesis' table. For each it prints
//   1. STM+STT throughput of ManyRevProblem::transition_derivatives, serial
//      (no OpenMP region), in us per stage per core, median of repetitions,
//      and the same sweep with T OpenMP threads;
//   2. the forward pass (ManyRevProblem::transition through ddp::forward_simulate) per stage;
//   3. linearity in the number of stages N: one parallel STM/STT sweep
//      (the solver's loop: omp parallel + omp for schedule(static) over stages,
//      writing into preallocated per-stage STM/STT storage) and one serial
//      forward pass, for 1 and T threads, per stage and relative to the
//      smallest N;
//   4. a cross-check: Summary::stm_seconds of a ddp::Solver with
//      max_iterations = 1 and its storage_bytes() per stage.
// Every trajectory is ballistic for the first half of its stages and thrusts
// at full throttle for the second half, prograde (alpha = 0) and retrograde
// (alpha = pi) on alternate revolutions with an out-of-plane swing of
// beta = 0.2 sin(anomaly), so that the orbit stays bounded however many
// revolutions are run (the cost of a stage does not depend on the throttle).
//
//   bench_manyrev [--quick] [--threads T]
#include <omp.h>

#include <spiral/ddp/solver.hpp>
#include <spiral/kinds/manyrev/manyrev.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace {

namespace sp = spiral::problems;
namespace dd = spiral::ddp;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

template <class F>
double median_seconds(int repeats, F&& f) {
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = Clock::now();
    f();
    t.push_back(seconds_since(t0));
  }
  std::sort(t.begin(), t.end());
  const std::size_t n = t.size();
  return n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]);
}

struct Case {
  const char* label;
  const char* config;
  double thesis_ms;   // thesis Table 4.8, serial, per stage
  double target_us;   // goal of this implementation, per stage per core
  int scaling_spr;    // stages per revolution for the scaling runs (N / spr whole for every N)
};

// The problem of `base` with `revs` revolutions of `spr` stages each.
sp::ManyRevSpec with_stages(sp::ManyRevSpec s, int revs, int spr) {
  s.revolutions = revs;
  s.stages_per_revolution = spr;
  return s;
}

// Ballistic first half, thrusting second half (see the header comment).
dd::Trajectory make_guess(const sp::ManyRevProblem& p) {
  const int n = p.stages(), spr = p.spec().stages_per_revolution;
  dd::Trajectory t = dd::make_trajectory(p, {dd::VectorXd::Zero(3)}, {dd::VectorXd::Zero(0)});
  auto& a = t[0];
  for (int k = 0; k < n; ++k) {
    if (k < n / 2) {
      a.u.col(k) << 0.0, 0.0, 0.0;
    } else {
      const int rev = k / spr;
      const double anomaly = 2.0 * M_PI * (k % spr + 0.5) / spr;
      a.u.col(k) << 1.0, (rev % 2 == 0) ? 0.0 : M_PI, 0.2 * std::sin(anomaly);
    }
  }
  dd::forward_simulate(p, t);
  return t;
}

// Per-stage STM/STT storage laid out as the solver's (ddp/src/solver.cpp,
// Solver::Impl::stm_sweep): stm nx x (nz N), stt nz x (nx nz N), zeroed
// (touched) when allocated, as the solver's are.
struct Storage {
  static constexpr int nx = sp::ManyRevProblem::nx, nz = sp::ManyRevProblem::nx + sp::ManyRevProblem::nu;
  dd::MatrixXd stm, stt;
  explicit Storage(int n) {
    stm.setZero(nx, static_cast<Eigen::Index>(nz) * n);
    stt.setZero(nz, static_cast<Eigen::Index>(nx) * nz * n);
  }
  [[nodiscard]] double bytes_per_stage() const {
    return static_cast<double>(sizeof(double)) * (stm.size() + stt.size()) / (stm.cols() / nz);
  }
  [[nodiscard]] double checksum() const {
    return stm(0, 0) + stm(nx - 1, stm.cols() - 1) + stt(0, 0) + stt(nz - 1, stt.cols() - 1);
  }
};

// One STM/STT sweep over every stage of `t`: serially (threads = 0, no OpenMP
// region) or in an OpenMP region of `threads` threads, the solver's loop.
void stm_sweep(const sp::ManyRevProblem& p, const dd::Trajectory& t, Storage& s, int threads, bool& finite) {
  constexpr int nx = Storage::nx, nz = Storage::nz;
  const int n = p.stages();
  const auto& a = t[0];
  bool ok = true;
  const auto stage = [&](int k, dd::VectorXd& xk, dd::VectorXd& uk, dd::VectorXd& xn) {
    xk = a.x.col(k);
    uk = a.u.col(k);
    xn.resize(nx);
    dd::TransitionOut out{Eigen::Map<dd::VectorXd>(xn.data(), nx),
                          Eigen::Map<dd::MatrixXd>(s.stm.data() + static_cast<std::ptrdiff_t>(k) * nx * nz, nx, nz),
                          Eigen::Map<dd::MatrixXd>(s.stt.data() + static_cast<std::ptrdiff_t>(k) * nz * nx * nz, nz,
                                                   nx * nz)};
    p.transition_derivatives(0, k, xk, uk, a.w, out);
    return out.stm.allFinite() && out.stt.allFinite();
  };
  if (threads <= 0) {
    dd::VectorXd xk, uk, xn;
    for (int k = 0; k < n; ++k) ok = stage(k, xk, uk, xn) && ok;
  } else {
#pragma omp parallel num_threads(threads) reduction(&& : ok)
    {
      dd::VectorXd xk, uk, xn;
#pragma omp for schedule(static)
      for (int k = 0; k < n; ++k) ok = stage(k, xk, uk, xn) && ok;
    }
  }
  finite = finite && ok;
}

struct Args {
  bool quick = false;
  int threads = 2;
};

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--quick")) {
      a.quick = true;
    } else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc) {
      a.threads = std::atoi(argv[++i]);
    } else {
      std::fprintf(stderr, "usage: bench_manyrev [--quick] [--threads T]\n");
      std::exit(2);
    }
  }
  if (a.threads < 1) {
    std::fprintf(stderr, "bench_manyrev: --threads must be at least 1\n");
    std::exit(2);
  }
  return a;
}

void run_case(const Case& c, const Args& args, double& sink) {
  const std::string path = std::string(SPIRAL_SOURCE_DIR_BENCH) + "/" + c.config;
  sp::ManyRevConfig cfg = sp::load_manyrev_config(path);
  // One fixed RK8 step per stage, as in the thesis' Table 4.8 (the shipped
  // MEE24 configs take two for accuracy; the cost per stage then doubles).
  cfg.spec.steps_per_stage = 1;
  const sp::ManyRevSpec& base = cfg.spec;
  const int T = args.threads;
  std::string pert;
  for (auto [on, nm] : {std::pair{base.j2, "J2"}, {base.j3, "J3"}, {base.j4, "J4"}, {base.moon, "Moon"}})
    if (on) pert += std::string(pert.empty() ? "" : "+") + nm;
  std::printf("\n=== %s: %s state, %s anomaly, %s, %d RK8 step(s)/stage  [%s]\n", c.label, sp::to_string(base.state),
              sp::to_string(base.anomaly), pert.empty() ? "two-body" : pert.c_str(), base.steps_per_stage, c.config);
  bool finite = true;

  // 1-2. Throughput on the config's stages per revolution.
  {
    const int spr = base.stages_per_revolution;
    const int target_n = args.quick ? 1000 : 10000;
    const int revs = std::max(1, target_n / spr);
    const sp::ManyRevProblem p(with_stages(base, revs, spr));
    const int n = p.stages();
    dd::Trajectory t = make_guess(p);
    Storage s(n);
    const int reps = args.quick ? 3 : 5;
    stm_sweep(p, t, s, 0, finite);  // warm-up
    const double ts = median_seconds(reps, [&] { stm_sweep(p, t, s, 0, finite); sink += s.checksum(); });
    const double tT = median_seconds(reps, [&] { stm_sweep(p, t, s, T, finite); sink += s.checksum(); });
    dd::Trajectory tf = t;
    const int fwd_reps = 4 * reps;  // the forward pass is cheap and noisier
    const double tfwd = median_seconds(fwd_reps, [&] { dd::forward_simulate(p, tf); sink += tf[0].x(0, n); });
    const double us = 1e6 * ts / n, usT = 1e6 * tT / n, usf = 1e6 * tfwd / n;
    std::printf("  throughput: %d stages (%d rev x %d stages/rev), median of %d\n", n, revs, spr, reps);
    std::printf("    STM+STT  serial (1 core)   %9.2f us/stage/core   thesis serial %.1f ms/stage (x%.0f faster),"
                " target <= %.0f us: %s\n",
                us, c.thesis_ms, 1e3 * c.thesis_ms / us, c.target_us, us <= c.target_us ? "met" : "NOT met");
    std::printf("    STM+STT  OpenMP %d thr     %9.2f us/stage wall = %.2f us/stage/core, speed-up %.2f\n", T, usT,
                usT * T, ts / tT);
    std::printf("    forward  transition        %9.3f us/stage (serial, ddp::forward_simulate, median of %d)\n", usf,
                fwd_reps);
    std::printf("    final state of the guess: t = %.2f days, mass = %.2f kg\n",
                t[0].x(0, n) * p.units().tu_s / 86400.0, t[0].x(7, n) * p.units().mu_kg);
  }

  // 3. Linearity in N.
  const std::vector<int> Ns = args.quick ? std::vector<int>{1000, 2000, 4000} : std::vector<int>{1000, 10000, 100000};
  const int spr = c.scaling_spr;
  std::printf("  scaling in N (stages_per_revolution = %d, revolutions = N/%d)%s\n", spr, spr,
              spr != base.stages_per_revolution ? "; the config's value does not divide every N" : "");
  std::printf("    %8s %6s %4s | %10s %9s %6s | %10s %9s %6s\n", "N", "revs", "thr", "STM sweep", "us/stage", "ratio",
              "forward", "us/stage", "ratio");
  std::printf("    %8s %6s %4s | %10s %9s %6s | %10s %9s %6s\n", "", "", "", "[s]", "", "", "[s]", "", "");
  std::vector<int> thread_counts{1};
  if (T != 1) thread_counts.push_back(T);
  std::vector<double> ref_sweep(thread_counts.size(), 0.0);
  double ref_fwd = 0.0;
  for (int N : Ns) {
    if (N % spr != 0) {
      std::printf("    N = %d is not a multiple of %d: skipped\n", N, spr);
      continue;
    }
    const sp::ManyRevProblem p(with_stages(base, N / spr, spr));
    dd::Trajectory t = make_guess(p);
    Storage s(N);
    const int reps = args.quick ? 2 : (N >= 100000 ? 3 : 5);
    dd::Trajectory tf = t;
    const int fwd_reps = std::max(reps, std::min(50, 200000 / N));  // cheap and noisier: more repetitions
    const double fwd = median_seconds(fwd_reps, [&] { dd::forward_simulate(p, tf); sink += tf[0].x(0, N); });
    if (ref_fwd == 0.0) ref_fwd = fwd / N;
    for (std::size_t j = 0; j < thread_counts.size(); ++j) {
      const int thr = thread_counts[j];
      const double sw = median_seconds(reps, [&] { stm_sweep(p, t, s, thr, finite); sink += s.checksum(); });
      if (ref_sweep[j] == 0.0) ref_sweep[j] = sw / N;
      if (j == 0)
        std::printf("    %8d %6d %4d | %10.4f %9.2f %6.3f | %10.4f %9.3f %6.3f\n", N, N / spr, thr, sw, 1e6 * sw / N,
                    sw / N / ref_sweep[j], fwd, 1e6 * fwd / N, fwd / N / ref_fwd);
      else
        std::printf("    %8d %6d %4d | %10.4f %9.2f %6.3f |\n", N, N / spr, thr, sw, 1e6 * sw / N,
                    sw / N / ref_sweep[j]);
    }
  }
  std::printf("    (STM sweep: omp parallel for schedule(static) into per-stage storage of %.0f B/stage, median of"
              " %s; forward: serial, median of up to 50; ratio: per-stage time / that of N = %d)\n",
              Storage(1).bytes_per_stage(), args.quick ? "2" : "5 (3 at N = 100,000)", Ns.front());

  // 4. Cross-check with the solver itself.
  {
    const int N = args.quick ? 1000 : 10000;
    const sp::ManyRevProblem p(with_stages(base, N / spr, spr));
    dd::Trajectory t = make_guess(p);
    dd::Options o = cfg.solver;
    o.max_iterations = 1;
    o.threads = T;
    dd::Solver solver(p, o);
    const dd::Summary sum = solver.solve(t);
    std::printf("  solver cross-check, N = %d, %d thread(s), max_iterations = 1: Summary::stm_seconds %.4f s = %.2f"
                " us/stage wall; backward %.2f us/stage, forward pass %.2f us/stage; storage_bytes() %.2f KiB/stage\n",
                N, T, sum.stm_seconds, 1e6 * sum.stm_seconds / N, 1e6 * sum.backward_seconds / N,
                1e6 * sum.forward_seconds / N, solver.storage_bytes() / 1024.0 / N);
  }
  if (!finite) std::printf("  WARNING: non-finite STM or STT in some sweep\n");
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = parse(argc, argv);
  const auto t0 = Clock::now();
  std::printf("bench_manyrev%s: %d OpenMP procs available, T = %d thread(s); compiled with%s AVX2/FMA\n",
              args.quick ? " --quick" : "", omp_get_num_procs(), args.threads,
#if defined(__AVX2__) && defined(__FMA__)
              ""
#else
              "out"
#endif
  );
  const Case cases[] = {
      {"(a) Cartesian IJK100, two-body", "configs/case_b_500_true_ijk100.toml", 2.3, 50.0, 100},
      {"(b) MEE, J2 + Moon", "configs/gto_geo_mee24_j2_moon.toml", 7.7, 100.0, 40},
  };
  double sink = 0.0;
  for (const Case& c : cases) run_case(c, args, sink);
  std::printf("\ntotal %.1f s (checksum %.3e)\n", seconds_since(t0), sink);
  return 0;
}
