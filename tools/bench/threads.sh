#!/usr/bin/env bash
# More threads must never make a solve slower. Wall time of the Earth-Mars 2007
# solve (configs/earth_mars_2007.toml with the library's default options) at 40
# and 400 stages with threads = 0 (the solver's choice), 1 and 2: median of R runs, on the machine
# as it is and beside one busy core (a shell spin loop).
#   tools/bench/threads.sh [R]        (default R = 5; about 5 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/../.."
R=${1:-5}
SPIRAL=build/release/spiral
[ -x "$SPIRAL" ] || { echo "threads.sh: build first (tools/setup.sh)" >&2; exit 2; }
tmp=$(mktemp -d)
trap 'kill ${BUSY:-} 2>/dev/null || true; rm -rf "$tmp"' EXIT
median() { sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}'; }
run_set() {
  local label=$1
  for stages in 40 400; do
    for th in 0 1 2; do
      # The library defaults (no [solver] table) but for the thread count.
      sed '/^\[solver\]/,$d' configs/earth_mars_2007.toml > "$tmp/c.toml"
      printf '[solver]\nthreads = %s\n' "$th" >> "$tmp/c.toml"
      for r in $(seq "$R"); do
        s=$( { /usr/bin/time -f "%e" "$SPIRAL" solve "$tmp/c.toml" --stages "$stages" -o "$tmp/s.json" -q >/dev/null; } 2>&1 | tail -1 || true)
        echo "$s"
      done | median | xargs printf "%-6s stages %4d  threads %s  median %s s over $R runs\n" "$label" "$stages" \
        "$([ "$th" = 0 ] && echo "0 (auto)" || echo "$th       ")"
    done
  done
}
run_set idle
( while :; do :; done ) &
BUSY=$!
run_set busy
