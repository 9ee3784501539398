#!/usr/bin/env bash
# Hops per second of the Earth-Mars search (configs/earth_mars_search.toml), one thread
# per solve, SECONDS each, one seed, fresh archives, in one run:
#   1. one process, K = 1 (one island of one solve);
#   2. mpirun -np 2: two islands (MPI ranks) of K = 1 each, rank 0 writing the archive;
#   3. one process, K = 2 (two concurrent solves of one island).
# Prints each rate (the final status line: every island's hops over rank 0's wall time,
# which includes waiting for the last island) and the ratios to the first. Targets
# (issue "MPI islands", item 7): 2 ranks >= 1.8 x 1 rank on 2 cores, and K = 2 likewise.
# Run it on an idle machine: the runs must not share the cores with anything else.
#   tools/bench/islands.sh [SECONDS=90] [SEED=11] [BUILD_DIR=build/release]
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
secs=${1:-90}; seed=${2:-11}; build=${3:-$here/build/release}
out=$(mktemp -d)
minutes=$(python3 -c "print($secs / 60.0)")
mpi=(mpirun -np 2)
[ "$(id -u)" -eq 0 ] && mpi+=(--allow-run-as-root)
echo "== $(nproc) cores; ${secs} s per run; seed ${seed}; $("$build/spiral" --version 2>/dev/null || echo spiral)"
for k in 1 2; do
  sed "s/^# concurrency = 2 .*/concurrency = $k/" "$here/configs/earth_mars_search.toml" > "$out/k$k.toml"
  grep -q "^concurrency = $k" "$out/k$k.toml" || { echo "islands.sh: could not set concurrency" >&2; exit 1; }
done
rate() { grep -o '\[ *[0-9.]* s\] hops [0-9]* ([0-9.]*/s' "$1" | tail -1; }
declare -A r
run() {  # name, command...
  local name=$1; shift
  "$@" > "$out/$name.log" 2>&1 || true
  local line; line=$(rate "$out/$name.log")
  r[$name]=$(echo "$line" | sed 's/.*(\([0-9.]*\)\/s/\1/')
  echo "$name: $line) $(grep -o 'best [0-9.]* kg' "$out/$name.log" | tail -1)"
}
common=(--minutes "$minutes" --seed "$seed" --hops 1000000)
run "1 rank x K=1" "$build/spiral" search "$out/k1.toml" "${common[@]}" --archive "$out/r1.db"
run "2 ranks x K=1" "${mpi[@]}" "$build/spiral" search "$out/k1.toml" "${common[@]}" --archive "$out/r2.db"
run "1 rank x K=2" "$build/spiral" search "$out/k2.toml" "${common[@]}" --archive "$out/k2.db"
python3 - "${r[1 rank x K=1]}" "${r[2 ranks x K=1]}" "${r[1 rank x K=2]}" <<'PY'
import sys
a, b, c = map(float, sys.argv[1:])
print("2 ranks / 1 rank: %.2fx (target >= 1.8x)" % (b / a))
print("K = 2 / K = 1 in one process: %.2fx (target >= 1.8x)" % (c / a))
PY
echo "(logs and archives in $out)"
