#!/usr/bin/env bash
# Reproduces the thesis' chapter-4 tables with the shipped configs: solves each
# transfer from the config's first iterate, re-verifies it in time (`spiral verify`,
# adaptive RK8(7) at rtol 1e-11 and 1e-13, anomaly domain) and prints one line per case beside
# the thesis' figure (Table 4.4, 4.11, 4.12).
#
#   tools/bench/reproduce_ch4.sh            MEE24 450.5 rev (two-body, J2, J2+Moon); ~15 min on 2 cores
#   tools/bench/reproduce_ch4.sh caseb      + Case B, 500 rev Cartesian (~20 min)
#   tools/bench/reproduce_ch4.sh all        + MEE24 1000.5 rev and MEE100 450.5 rev (~1 h more)
#
# Solutions, logs and verification reports go to build/ch4/ (override with
# SPIRAL_CH4_DIR).
set -euo pipefail
cd "$(dirname "$0")/../.."
[ -x build/release/spiral ] || tools/setup.sh
out="${SPIRAL_CH4_DIR:-build/ch4}"
mkdir -p "$out"
what="${1:-mee24}"

# name | config | thesis figure (kg) | thesis time of flight (d) | what the figure is
cases=(
  "mee24_two_body|gto_geo_mee24_two_body|1788.76|330.18|final mass"
  "mee24_j2|gto_geo_mee24_j2|1768.27|351.51|final mass"
  "mee24_j2_moon|gto_geo_mee24_j2_moon|1769.42|350.55|final mass"
)
if [ "$what" = caseb ] || [ "$what" = all ]; then
  cases+=("case_b|case_b_500_true_ijk100|152.77|318.55|propellant")
fi
if [ "$what" = all ]; then
  cases+=(
    "mee24_j2_moon_1000|gto_geo_mee24_j2_moon_1000|1783.80|554.76|final mass"
    "mee100_two_body|gto_geo_mee100_two_body|1788.79|329.73|final mass"
    "mee100_j2|gto_geo_mee100_j2|1768.64|351.59|final mass"
    "mee100_j2_moon|gto_geo_mee100_j2_moon|1769.92|356.25|final mass"
  )
fi

echo "== machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
printf '%-20s %-10s %11s %11s %9s %9s %6s %8s %10s\n' case figure spiral thesis "tof [d]" thesis iters "wall [s]" "true psi"
for c in "${cases[@]}"; do
  IFS='|' read -r name cfg fig tof kind <<<"$c"
  start=$(date +%s.%N)
  build/release/spiral solve "configs/$cfg.toml" -o "$out/$name.json" >"$out/$name.log" 2>&1 || true
  wall=$(awk -v a="$start" -v b="$(date +%s.%N)" 'BEGIN { print b - a }')
  build/release/spiral verify "$out/$name.json" >"$out/$name.verify" 2>&1 || true
  line=$(grep '^final mass' "$out/$name.log" || echo "")
  if [ -z "$line" ]; then
    printf '%-20s solve failed, see %s\n' "$name" "$out/$name.log"
    continue
  fi
  mf=$(sed -E 's/^final mass ([0-9.]+) kg.*/\1/' <<<"$line")
  mp=$(sed -E 's/.*propellant ([0-9.]+) kg.*/\1/' <<<"$line")
  tf=$(sed -E 's/.*time of flight ([0-9.]+) days.*/\1/' <<<"$line")
  it=$(sed -E 's/.* ([0-9]+) iterations.*/\1/' <<<"$line")
  psi=$(grep -m1 '^    rtol 1e-13 (' "$out/$name.verify" | sed -E 's/.*\|\|psi\|\| ([0-9.e+-]+).*/\1/')
  val=$mf
  [ "$kind" = propellant ] && val=$mp
  printf '%-20s %-10s %11s %11s %9s %9s %6s %8.0f %10s\n' "$name" "${kind% *}" "$val" "$fig" "$tf" "$tof" "$it" "$wall" "$psi"
done
