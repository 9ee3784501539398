#!/usr/bin/env bash
# Runs Spiral's benchmarks (not tests) on the Release build and prints the figures:
#   1. Earth-Mars 2007 solve wall time on one core (median of 5).
#   2. STM+STT sweep throughput (us per stage per core) and 1 -> 2 thread scaling.
set -euo pipefail
cd "$(dirname "$0")/../.."
[ -x build/release/bench_solve ] || tools/setup.sh
echo "== machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
echo "== Earth-Mars solve (configs/earth_mars_2007.toml), 1 OpenMP thread"
build/release/bench_solve configs/earth_mars_2007.toml 5 1
echo "== STM/STT sweep"
build/release/bench_stm
# 2b. The DDP core on 18 path-penalty problems (eq. 6.2; about 3 s): iterations per case
#    and over the converged ones.
[ -x build/release/bench_path_penalty ] || cmake --build --preset release --target bench_path_penalty
echo "== path penalties: double-integrator speed limits, 30-200 stages, c 1e2-1e6"
build/release/bench_path_penalty
# 3. Many-revolution GTO-GEO transfers (thesis ch. 4): STM+STT and forward-pass
#    cost per stage, Cartesian two-body and MEE J2+Moon, and linearity in the
#    number of stages (1,000 to 100,000; about 2 minutes on 2 cores); then the
#    peak memory of 200,000-stage solves (about 1 minute; skipped when
#    SPIRAL_BENCH_NO_MEMORY=1).
[ -x build/release/bench_manyrev ] || cmake --build --preset release --target bench_manyrev
echo "== many-revolution transfers: STM/STT, forward pass, scaling in N"
build/release/bench_manyrev
if [ "${SPIRAL_BENCH_NO_MEMORY:-0}" != 1 ]; then
  echo "== many-revolution transfers: memory of a 200,000-stage solve"
  tools/bench/manyrev_memory.sh
fi
