#!/usr/bin/env bash
# The fuel against time-of-flight front of GTO-GEO Case B over 150-600 revolutions
# (configs/case_b_revolution_search.toml): a search over the number of revolutions for
# MINUTES, then `spiral archive pareto` on its archive and plot_pareto.py's figure.
# One solve of about 500 revolutions takes about 10 minutes on 2 cores; run it on an
# idle machine for as long as you can afford.
#   tools/bench/nrev_front.sh [MINUTES=60] [OUT_DIR=mktemp] [BUILD_DIR=build/release]
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
minutes=${1:-60}; out=${2:-$(mktemp -d)}; build=${3:-$here/build/release}
mkdir -p "$out"
echo "== $(nproc) cores; ${minutes} min; archive $out/case_b_revolutions.db"
"$build/spiral" search "$here/configs/case_b_revolution_search.toml" --minutes "$minutes" \
  --archive "$out/case_b_revolutions.db" | tee "$out/search.log" || true
"$build/spiral" archive pareto --archive "$out/case_b_revolutions.db" -o "$out/front.json"
python3 "$here/tools/plot/plot_pareto.py" "$out/case_b_revolutions.db" -o "$out/case_b_front.png" || true
echo "(log, archive, front.json and case_b_front.png in $out)"
