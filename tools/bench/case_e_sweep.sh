#!/usr/bin/env bash
# Case E (thesis sec. 6.1, Fig. 6.2, 6.4, 6.5): the revolutions swept with r_apo,max = 60,000 km.
#   tools/bench/case_e_sweep.sh [BUILD_DIR] [OUT_DIR] [REVOLUTIONS...]
# Defaults: build/release, /tmp/spiral-case-e, 70 80 ... 160. For each count it writes a
# config extending configs/case_e_mee60.toml, solves it (one thread per core), verifies the
# solution and prints propellant, time of flight, iterations, wall time and the verdict;
# then plots propellant against time of flight (tools/plot/plot_tradeoff.py).
# The thesis reports no numbers, only figures; 70 and 80 revolutions were infeasible there.
set -u
here="$(cd "$(dirname "$0")/../.." && pwd)"
build="${1:-$here/build/release}"
out="${2:-/tmp/spiral-case-e}"
shift $(( $# > 2 ? 2 : $# ))
revs=("$@")
[ ${#revs[@]} -eq 0 ] && revs=(70 80 90 100 110 120 130 140 150 160)
mkdir -p "$out"
printf '%5s %12s %10s %6s %9s  %-14s %s\n' "N_rev" "propellant" "t_f (d)" "iter" "wall (s)" "solve" "verify"
for n in "${revs[@]}"; do
  cfg="$out/case_e_$n.toml"
  printf 'extends = "%s"\n[problem]\nname = "case_e_mee60_%s"\n[transfer]\nrevolutions = %s\n' \
    "$here/configs/case_e_mee60.toml" "$n" "$n" > "$cfg"
  start=$(date +%s.%N)
  "$build/spiral" solve "$cfg" -o "$out/case_e_$n.json" --quiet > "$out/case_e_$n.log" 2>&1
  rc=$?
  wall=$(echo "$(date +%s.%N) - $start" | bc)
  if [ ! -f "$out/case_e_$n.json" ]; then
    printf '%5s %12s %10s %6s %9.1f  %-14s %s\n' "$n" "-" "-" "-" "$wall" "failed ($rc)" "-"
    continue
  fi
  verdict=$("$build/spiral" verify "$out/case_e_$n.json" 2>&1 | tail -1 | sed 's/^ *//; s/ (limit.*//')
  python3 - "$out/case_e_$n.json" "$wall" "$n" "$verdict" <<'PY'
import json, sys
j = json.load(open(sys.argv[1])); s = j["summary"]
print("%5s %9.3f kg %10.3f %6d %9.1f  %-14s %s" % (sys.argv[3], j["propellant_kg"], j["tof_days"], s["iterations"],
      float(sys.argv[2]), s["termination"], sys.argv[4]))
PY
done
python3 "$here/tools/plot/plot_tradeoff.py" -o "$out/case_e_tradeoff.png" --label revolutions "$out"/case_e_*.json
