#!/usr/bin/env bash
# Hops per minute of the CRTBP search over the controls (`spiral search` on a CRTBP
# config) with K = 1 and then K = 2 solves at once ([search] concurrency), MINUTES each,
# one seed, fresh archives; prints both rates and their ratio. Each solve chooses its
# OpenMP threads up to its share of the cores (K = 1: all of them). Run it on an idle
# machine: the two runs must not share the cores with anything else.
#   tools/bench/crtbp_hop_rate.sh [CONFIG=configs/crtbp_halo_l2_l1.toml] [MINUTES=2] [SEED=1] [BUILD_DIR=build/release]
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
config=$(realpath "${1:-$here/configs/crtbp_halo_l2_l1.toml}"); minutes=${2:-2}; seed=${3:-1}
build=${4:-$here/build/release}
out=$(mktemp -d)
echo "== $(nproc) cores; ${minutes} min per run; seed ${seed}; $config"
declare -A rate
for k in 1 2; do
  printf 'extends = "%s"\n[search]\nseed = %s\nminutes = %s\nconcurrency = %s\narchive = "%s"\n' \
    "$config" "$seed" "$minutes" "$k" "$out/k$k.db" > "$out/k$k.toml"
  "$build/spiral" search "$out/k$k.toml" > "$out/k$k.log" 2>&1 || true
  line=$(grep '^CRTBP search' "$out/k$k.log" | tail -1)
  hops=$(echo "$line" | sed -n 's/.*, \([0-9]*\) hops, \([0-9]*\) feasible.*/\1/p')
  feas=$(echo "$line" | sed -n 's/.*, \([0-9]*\) hops, \([0-9]*\) feasible.*/\2/p')
  best=$(echo "$line" | sed -n 's/.*best \([0-9.]*\) kg.*/\1/p')
  rate[$k]=$(python3 -c "print($hops / $minutes)")
  echo "K = $k: $hops hops ($feas feasible) in $minutes min = ${rate[$k]} hops/min; best $best kg"
done
python3 -c "print('K = 2 / K = 1: %.2fx' % (${rate[2]} / ${rate[1]}))"
echo "(logs and archives in $out)"
