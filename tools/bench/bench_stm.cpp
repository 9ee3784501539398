// Benchmark of the hot loop: RK8 stage STM + STT (rk8_propagate_stt) for the
// heliocentric model on Earth-Mars-like states, serial and with OpenMP, and
// the forward pass (rk8_propagate) alone.
//   bench_stm [stages=2000] [repeats=5]
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <spiral/dynamics/heliocentric.hpp>
#include <spiral/dynamics/rk8.hpp>
#include <spiral/astro/units.hpp>

using namespace spiral::problems;

namespace {

using Clock = std::chrono::steady_clock;

template <class F>
double best_seconds(int repeats, F&& f) {
  double best = 1e300;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = Clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return best;
}

template <class M>
struct Sweep {
  M model;
  std::vector<typename ModelTypes<M>::State> x;
  std::vector<typename ModelTypes<M>::Inputs> p;
  std::vector<StageDerivatives<M>> out;
  std::vector<typename ModelTypes<M>::State> x1;
  std::vector<double> tau0, tau1;

  // STM+STT sweep: serial (no OpenMP region at all), or OpenMP with `threads`.
  // Returns a checksum so that nothing is optimized away.
  double stt_serial(int steps, bool variational = false) {
    const int n = static_cast<int>(x.size());
    for (int k = 0; k < n; ++k) {
      if (variational)
        rk8_propagate_stt_variational(model, x[k], p[k], tau0[k], tau1[k], steps, out[k]);
      else
        rk8_propagate_stt(model, x[k], p[k], tau0[k], tau1[k], steps, out[k]);
    }
    return checksum();
  }
  double stt_omp(int steps, int threads) {
    const int n = static_cast<int>(x.size());
#pragma omp parallel for schedule(static) num_threads(threads)
    for (int k = 0; k < n; ++k) rk8_propagate_stt(model, x[k], p[k], tau0[k], tau1[k], steps, out[k]);
    return checksum();
  }
  double checksum() const {
    double s = 0.0;
    for (const auto& o : out) s += o.stt[3](0, M::nx) + o.stm(0, 0);
    return s;
  }
  double forward(int steps) {
    const int n = static_cast<int>(x.size());
    for (int k = 0; k < n; ++k) rk8_propagate(model, x[k], p[k], tau0[k], tau1[k], steps, x1[k]);
    double s = 0.0;
    for (const auto& v : x1) s += v[0];
    return s;
  }
};

template <class M>
void report(const char* name, Sweep<M>& sw, int repeats) {
  const double n = static_cast<double>(sw.x.size());
  volatile double sink = 0.0;
  std::printf("%s (nx=%d, np=%d, nz=%d), %zu stages, best of %d\n", name, M::nx, M::np,
              M::nx + M::np, sw.x.size(), repeats);
  for (int steps : {1, 2}) {
    const double ts = best_seconds(repeats, [&] { sink = sink + sw.stt_serial(steps); });
    const double t1 = best_seconds(repeats, [&] { sink = sink + sw.stt_omp(steps, 1); });
    const double t2 = best_seconds(repeats, [&] { sink = sink + sw.stt_omp(steps, 2); });
    std::printf("  STM+STT, %d RK step(s)/stage: serial %7.2f us/stage | OpenMP 1 thread %7.2f,"
                " 2 threads %7.2f us/stage (wall), speed-up %.2f\n",
                steps, 1e6 * ts / n, 1e6 * t1 / n, 1e6 * t2 / n, t1 / t2);
  }
  {
    const double tv = best_seconds(repeats, [&] { sink = sink + sw.stt_serial(1, true); });
    std::printf("  reference explicit form (rk8_propagate_stt_variational), 1 step: serial %7.2f us/stage\n",
                1e6 * tv / n);
  }
  for (int steps : {1, 2}) {
    const double tf = best_seconds(repeats, [&] { sink = sink + sw.forward(steps); });
    std::printf("  forward pass (rk8_propagate), %d RK step/stage: %8.3f us/stage\n", steps,
                1e6 * tf / n);
  }
}

}  // namespace

int main(int argc, char** argv) {
  const int stages = argc > 1 ? std::atoi(argv[1]) : 2000;
  const int repeats = argc > 2 ? std::atoi(argv[2]) : 5;
  std::printf("bench_stm: %d OpenMP procs available; compiled with%s AVX2/FMA\n", omp_get_num_procs(),
#if defined(__AVX2__) && defined(__FMA__)
              ""
#else
              "out"
#endif
  );

  // Sec. 3.9 spacecraft: 1000 kg, 0.5 N, Isp 2000 s, heliocentric units.
  const double mu_sun = 1.32712440018e11;
  const Units units = Units::heliocentric(mu_sun, 1000.0);
  const HeliocentricThrust helio = HeliocentricThrust::from_si(units, mu_sun, 0.5, 2000.0);
  constexpr int kLeg = 40;  // stages of the Earth-Mars case
  const double dt = units.days_nd(348.79 / kLeg);

  // Stage initial states: a 40-stage throttle-0.7 arc from a 1 AU circular
  // orbit, repeated with different steering angles to fill the sweep.
  Sweep<HeliocentricThrust> sw;
  sw.model = helio;
  typename ModelTypes<HeliocentricThrust>::State x0;
  x0 << 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0;
  for (int k = 0; k < stages; ++k) {
    typename ModelTypes<HeliocentricThrust>::Inputs p;
    const int rep = k / kLeg;
    p << 0.7, 0.3 * std::sin(0.7 * rep + 0.1 * (k % kLeg)), 0.05 * std::cos(1.3 * rep);
    if (k % kLeg == 0) x0 << 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0;
    sw.x.push_back(x0);
    sw.p.push_back(p);
    sw.tau0.push_back(k * dt);
    sw.tau1.push_back((k + 1) * dt);
    rk8_propagate(helio, x0, p, k * dt, (k + 1) * dt, 1, x0);
  }
  sw.out.resize(sw.x.size());
  sw.x1.resize(sw.x.size());
  std::printf("stage length %.6f TU (%.4f days), mass at the 40th stage of the arc %.4f\n", dt,
              units.time_days(dt), sw.x[kLeg - 1][6]);
  report("HeliocentricThrust", sw, repeats);

  // The same stages with variable t0, tf (accordion mesh, s in [k, k+1]).
  using TS = TimeScaledStage<HeliocentricThrust>;
  Sweep<TS> ts;
  ts.model = TS{helio, kLeg};
  for (int k = 0; k < stages; ++k) {
    typename ModelTypes<TS>::Inputs p;
    p << sw.p[k], 0.0, kLeg * dt;
    ts.x.push_back(sw.x[k]);
    ts.p.push_back(p);
    ts.tau0.push_back(k % kLeg);
    ts.tau1.push_back(k % kLeg + 1);
  }
  ts.out.resize(ts.x.size());
  ts.x1.resize(ts.x.size());
  report("TimeScaledStage<HeliocentricThrust>", ts, repeats);
  return 0;
}
