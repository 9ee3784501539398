#!/usr/bin/env bash
# Peak memory of a 2000-revolution, 200,000-stage many-revolution solve
# (100 stages per revolution), Cartesian (configs/case_b_500_true_ijk100.toml)
# and MEE (configs/gto_geo_mee24_two_body.toml), each from its config with
#   [transfer] revolutions = 2000, stages_per_revolution = 100
#   [solver]   max_iterations = 2
# so that everything is allocated and at least one STM/STT sweep, one backward
# sweep and one forward pass run. Runs `spiral solve` under /usr/bin/time -v
# and prints the maximum resident set size (MiB), maxRSS / stages (bytes per
# stage) and the solver's own preallocated per-stage storage, as `spiral solve`
# reports it ("per-stage storage ... KiB"; the run is without --quiet for that
# line, which changes nothing but the printing). `spiral solve` exits 1 when
# the solve does not converge, as expected after 2 iterations.
#   tools/bench/manyrev_memory.sh [REVOLUTIONS [STAGES_PER_REV]]
set -euo pipefail
cd "$(dirname "$0")/../.."
REVS=${1:-2000}
SPR=${2:-100}
STAGES=$((REVS * SPR))
SPIRAL=build/release/spiral
[ -x "$SPIRAL" ] || cmake --build --preset release --target spiral
if [ ! -x /usr/bin/time ]; then
  echo "installing GNU time (/usr/bin/time)" >&2
  apt-get install -y time >/dev/null
fi
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT

# A copy of config $1 with the revolutions, stages per revolution and iteration limit replaced.
make_config() {
  local src=$1 dst=$2
  awk -v revs="$REVS" -v spr="$SPR" '
    /^[[:space:]]*\[/ { section = $0 }
    /^[[:space:]]*revolutions[[:space:]]*=/ && section ~ /\[transfer\]/ { print "revolutions = " revs; n1++; next }
    /^[[:space:]]*stages_per_revolution[[:space:]]*=/ && section ~ /\[transfer\]/ { print "stages_per_revolution = " spr; n2++; next }
    /^[[:space:]]*max_iterations[[:space:]]*=/ && section ~ /\[solver\]/ { print "max_iterations = 2"; n3++; next }
    { print }
    END { if (n1 != 1 || n2 != 1 || n3 != 1) exit 3 }' "$src" >"$dst" || {
    echo "manyrev_memory.sh: $src lacks [transfer] revolutions / stages_per_revolution or [solver] max_iterations" >&2
    exit 1
  }
}

measure() {
  local label=$1 src=$2
  local cfg="$TMP/$(basename "$src" .toml)_${REVS}rev.toml"
  make_config "$src" "$cfg"
  local rc=0
  /usr/bin/time -v -o "$TMP/time.txt" "$SPIRAL" solve "$cfg" -o "$TMP/x.json" >"$TMP/out.txt" 2>"$TMP/err.txt" || rc=$?
  if [ ! -s "$TMP/time.txt" ] || ! grep -q "Maximum resident set size" "$TMP/time.txt"; then
    echo "manyrev_memory.sh: no /usr/bin/time report for $label (exit $rc)" >&2
    cat "$TMP/err.txt" >&2
    exit 1
  fi
  if [ "$rc" -ne 0 ] && [ "$rc" -ne 1 ]; then
    echo "manyrev_memory.sh: spiral solve failed for $label (exit $rc)" >&2
    cat "$TMP/out.txt" "$TMP/err.txt" >&2
    exit 1
  fi
  local rss_kb wall stages storage json_mb
  rss_kb=$(awk -F: '/Maximum resident set size/ {gsub(/ /, "", $2); print $2}' "$TMP/time.txt")
  wall=$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$TMP/time.txt")
  stages=$(grep -oE '[0-9]+ stages \(' "$TMP/out.txt" | head -1 | grep -oE '^[0-9]+' || echo "$STAGES")
  storage=$(grep -oE 'per-stage storage [0-9.]+ KiB \([0-9.]+ MiB in all\)' "$TMP/out.txt" | head -1 || echo "per-stage storage: not printed")
  json_mb=$(du -m "$TMP/x.json" 2>/dev/null | cut -f1 || echo "?")
  awk -v l="$label" -v kb="$rss_kb" -v n="$stages" -v w="$wall" -v st="$storage" -v js="$json_mb" -v rc="$rc" 'BEGIN {
    mib = kb / 1024.0; gib = kb / 1048576.0
    printf "%s: %d stages, spiral solve exit %d, wall %s, solution JSON %s MB\n", l, n, rc, w, js
    printf "  maximum resident set size  %9.1f MiB (%.2f GiB, %.1f%% of 24 GiB)\n", mib, gib, 100.0 * gib / 24.0
    printf "  maxRSS / stages            %9.0f bytes/stage (%.2f KiB/stage)\n", kb * 1024.0 / n, kb / n
    printf "  solver (storage_bytes)     %s\n", st
    printf "  24 GiB would hold about    %9.2f million stages at this maxRSS/stage\n", 24.0 * 1048576.0 / (kb / n) / 1e6
  }'
  grep -E "^final mass" "$TMP/out.txt" | sed 's/^/  /' || true
  rm -f "$TMP/x.json"
}

echo "== manyrev memory: $REVS revolutions x $SPR stages/revolution = $STAGES stages, max_iterations = 2," \
  "$(nproc) cores, $(free -g | awk '/^Mem:/ {print $2}') GiB RAM"
measure "Cartesian IJK, true anomaly, two-body (case_b_500_true_ijk100)" configs/case_b_500_true_ijk100.toml
measure "MEE, eccentric anomaly, two-body (gto_geo_mee24_two_body)" configs/gto_geo_mee24_two_body.toml
