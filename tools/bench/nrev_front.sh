#!/usr/bin/env bash
# The fuel against time-of-flight front of GTO-GEO Case B over 150-600 revolutions
# (configs/case_b_revolution_search.toml): a search over the number of revolutions for
# MINUTES, then `spiral archive pareto` on its archive and plot_pareto.py's figure.
# A hop (a solve of about 500 revolutions warm-started from the incumbent) takes 3-15
# minutes on 2 cores, the first solve about 28; run it on an idle machine for as long as
# you can afford. Run it again with the same OUT_DIR to extend the front: it resumes from
# the archive's heaviest solution (not solved again) with the next seed (1 + the runs so
# far), so it draws other hops than the runs before.
#   tools/bench/nrev_front.sh [MINUTES=60] [OUT_DIR=mktemp] [BUILD_DIR=build/release]
set -euo pipefail
here="$(cd "$(dirname "$0")/../.." && pwd)"
minutes=${1:-60}; out=${2:-$(mktemp -d)}; build=${3:-$here/build/release}
mkdir -p "$out"
db="$out/case_b_revolutions.db"
extra=()
if [[ -f "$db" ]]; then
  runs=$(python3 -c 'import sqlite3, sys; print(sqlite3.connect(sys.argv[1]).execute("select count(*) from runs").fetchone()[0])' "$db")
  extra=(--resume --seed $((runs + 1)))
fi
echo "== $(nproc) cores; ${minutes} min; archive $db ${extra[*]}"
"$build/spiral" search "$here/configs/case_b_revolution_search.toml" --minutes "$minutes" \
  --archive "$db" --hop-log "$out/hops.jsonl" "${extra[@]}" | tee -a "$out/search.log" || true
"$build/spiral" archive pareto --archive "$db" -o "$out/front.json"
python3 "$here/tools/plot/plot_pareto.py" "$db" -o "$out/case_b_front.png" || true
echo "(log, hop log, archive, front.json and case_b_front.png in $out)"
