#!/usr/bin/env bash
# Hops per second of the Earth-Mars search (configs/earth_mars_search.toml) with
# K = 1 and then K = 2 concurrent solves of one thread each, SECONDS each, one
# seed, fresh archives; prints both rates and their ratio. Run it on an idle
# machine: the two runs must not share the cores with anything else.
# Target (issue "MPI islands", item 1): K = 2 >= 1.8 x K = 1 on 2 cores.
#   tools/bench/hop_rate.sh [SECONDS=90] [SEED=11] [BUILD_DIR=build/release]
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
secs=${1:-90}; seed=${2:-11}; build=${3:-$here/build/release}
out=$(mktemp -d)
minutes=$(python3 -c "print($secs / 60.0)")
echo "== $(nproc) cores; ${secs} s per run; seed ${seed}; $("$build/spiral" --version 2>/dev/null || echo spiral)"
declare -A rate
for k in 1 2; do
  cfg="$out/k$k.toml"
  sed "s/^# concurrency = 2 .*/concurrency = $k/" "$here/configs/earth_mars_search.toml" > "$cfg"
  grep -q "^concurrency = $k" "$cfg" || { echo "hop_rate.sh: could not set concurrency in $cfg" >&2; exit 1; }
  "$build/spiral" search "$cfg" --minutes "$minutes" --seed "$seed" --archive "$out/k$k.db" --hops 1000000 \
    > "$out/k$k.log" 2>&1 || true
  line=$(grep -o '\[ *[0-9.]* s\] hops [0-9]* ([0-9.]*/s)' "$out/k$k.log" | tail -1)
  rate[$k]=$(echo "$line" | sed 's/.*(\([0-9.]*\)\/s)/\1/')
  echo "K = $k: $line"
done
python3 -c "print('K = 2 / K = 1: %.2fx (target >= 1.8x)' % (${rate[2]} / ${rate[1]}))"
echo "(logs and archives in $out)"
