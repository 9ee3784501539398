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
