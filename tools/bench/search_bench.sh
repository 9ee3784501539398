#!/usr/bin/env bash
# Earth-Mars basin-hopping search benchmark (issue: median best >= 750.8 kg after
# 10 minutes; thesis 750.82 kg after one hour). Runs the search for MINUTES per
# seed with each of SEEDS, K = 2 concurrent solves, fresh archive per seed, and
# prints per seed the best final mass, its dates and when it was first reached;
# then hops/s with K = 1 and K = 2 over SPEED_MINUTES each.
#   tools/bench/search_bench.sh [MINUTES=10] [SEEDS="1 2 3 4 5"] [SPEED_MINUTES=2]
set -euo pipefail
cd "$(dirname "$0")/../.."
[ -x build/release/spiral ] || tools/setup.sh
MIN=${1:-10}; SEEDS=${2:-"1 2 3 4 5"}; SPEED=${3:-2}
out=$(mktemp -d)
echo "== machine: $(nproc) cores; ${MIN} min per seed; seeds: ${SEEDS}"
for s in $SEEDS; do
  db="$out/seed$s.db"
  build/release/spiral search configs/earth_mars_search.toml --minutes "$MIN" --seed "$s" --archive "$db" \
    --hops 1000000 > "$out/seed$s.log" 2>&1 || true
  python3 - "$db" "$s" <<'PY'
import sqlite3, sys, datetime
db, seed = sys.argv[1], sys.argv[2]
c = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
row = c.execute("select final_mass_kg, t0_jd, tf_jd, tof_days, wall_time_s from solutions order by final_mass_kg desc limit 1").fetchone()
n, hops = c.execute("select count(*), max(hop) from solutions").fetchone()
if row is None:
    print(f"seed {seed}: no feasible solution"); sys.exit()
m, t0, tf, tof, _ = row
first = c.execute("select min(wall_time_s) from solutions where final_mass_kg >= ? - 0.005", (m,)).fetchone()[0]
iso = lambda jd: (datetime.datetime(2000,1,1,12) + datetime.timedelta(days=jd-2451545.0)).strftime("%Y-%m-%d")
print(f"seed {seed}: best {m:.3f} kg, departure {iso(t0)}, arrival {iso(tf)}, TOF {tof:.1f} d, "
      f"first reached at {first:.0f} s; {n} feasible archived, last hop {hops}")
PY
done
python3 - "$out" $SEEDS <<'PY'
import sqlite3, sys, statistics
out, seeds = sys.argv[1], sys.argv[2:]
best = []
for s in seeds:
    r = sqlite3.connect(f"file:{out}/seed{s}.db?mode=ro", uri=True).execute("select max(final_mass_kg) from solutions").fetchone()[0]
    best.append(r or 0.0)
print(f"median best over seeds: {statistics.median(best):.3f} kg (target >= 750.8 kg)")
PY
for k in 1 2; do
  cfg="$out/k$k.toml"
  sed "s/^# concurrency = 2 .*/concurrency = $k/" configs/earth_mars_search.toml > "$cfg"
  build/release/spiral search "$cfg" --minutes "$SPEED" --seed 11 --archive "$out/k$k.db" --hops 1000000 \
    > "$out/k$k.log" 2>&1 || true
  echo "K = $k: $(grep -o 'hops [0-9]* ([0-9.]*/s)' "$out/k$k.log" | tail -1) over ${SPEED} min"
done
echo "(logs and archives in $out)"
