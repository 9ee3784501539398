#!/usr/bin/env bash
# SIGKILL soak of one search: KILLS times, the search (the first start fresh,
# then --resume) is killed with SIGKILL at a random moment; after each kill the
# archive must pass PRAGMA integrity_check and foreign_key_check, read through a
# read-only connection that creates no file. A last --resume run must mark
# every killed run 'interrupted'. Prints one line per kill, then N/KILLS and the
# row counts. Exit 0 only when every check passed.
#   tools/bench/soak.sh [KILLS=20] [SEED=1] [MAX_DELAY_S=6]
# The search is the shipped Earth-Mars config made quick (20 stages, K = 1).
set -uo pipefail
cd "$(dirname "$0")/../.."
[ -x build/release/spiral ] || { echo "soak: build/release/spiral missing (tools/setup.sh)" >&2; exit 2; }
command -v sqlite3 >/dev/null || { echo "soak: needs the sqlite3 command (apt-get install sqlite3)" >&2; exit 2; }
KILLS=${1:-20}; RANDOM=${2:-1}; MAX_DELAY=${3:-6}
bin=$PWD/build/release/spiral
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
sed -e 's/^stages = 40/stages = 20/' -e 's/^steps_per_stage = 1/steps_per_stage = 2/' \
    -e 's/^max_hops = 1000/max_hops = 100000/' -e '/^minutes = /d' -e 's/^# concurrency = 2.*/concurrency = 1/' \
    -e 's/^max_hops_without_improvement = .*/max_hops_without_improvement = 100000/' \
    configs/earth_mars_search.toml > "$work/soak.toml"
db=$work/soak.db
# Reads that write nothing, as `spiral archive` reads: immutable when no writer left a -wal.
q() {
  local how=immutable=1
  [ -e "$db-wal" ] && how=mode=ro
  sqlite3 -batch -noheader "file:$db?$how" "$1" 2>&1
}
ok=0
echo "== soak: $KILLS SIGKILLs of one search, delays up to ${MAX_DELAY} s, archive $db"
for i in $(seq 1 "$KILLS"); do
  resume=()
  [ -f "$db" ] && [ "$(q 'SELECT count(*) FROM solutions')" -gt 0 ] 2>/dev/null && resume=(--resume)
  (cd "$work" && exec "$bin" search soak.toml --archive "$db" "${resume[@]}" --quiet >>"$work/search.log" 2>&1) &
  pid=$!
  # A random moment in (0.1, MAX_DELAY] s: during start-up, a solve, a verification or an insert.
  delay=$(awk -v r="$RANDOM" -v m="$MAX_DELAY" 'BEGIN { printf "%.2f", 0.1 + (m - 0.1) * r / 32767 }')
  sleep "$delay"
  kill -KILL "$pid" 2>/dev/null
  wait "$pid" 2>/dev/null
  if [ ! -f "$db" ]; then
    echo "kill $i at ${delay} s: no archive yet"; ok=$((ok + 1)); continue
  fi
  integrity=$(q 'PRAGMA integrity_check')
  fk=$(q 'PRAGMA foreign_key_check')
  rows=$(q 'SELECT count(*) FROM solutions'); runs=$(q 'SELECT count(*) FROM runs')
  if [ "$integrity" = ok ] && [ -z "$fk" ]; then ok=$((ok + 1)); verdict=ok; else verdict="FAILED ($integrity $fk)"; fi
  echo "kill $i at ${delay} s$( [ ${#resume[@]} -gt 0 ] && echo ' (--resume)'): integrity $verdict, $rows solutions, $runs runs"
done
# The next writer marks every killed run 'interrupted'.
(cd "$work" && "$bin" search soak.toml --archive "$db" --resume --hops 1 --quiet >>"$work/search.log" 2>&1)
rc=$?
running=$(q "SELECT count(*) FROM runs WHERE status = 'running'")
interrupted=$(q "SELECT count(*) FROM runs WHERE status = 'interrupted'")
echo "== $ok/$KILLS kills left an intact archive; final --resume exit $rc;" \
     "$(q 'SELECT count(*) FROM solutions') solutions, $(q 'SELECT coalesce(sum(duplicates), 0) FROM solutions') duplicates counted," \
     "$(q 'SELECT count(*) FROM runs') runs ($interrupted interrupted, $running running," \
     "$(q "SELECT count(*) FROM runs WHERE status = 'finished'") finished); final integrity $(q 'PRAGMA integrity_check')"
if [ -e "$db-wal" ] || [ -e "$db-shm" ]; then echo "   a -wal or -shm file is left after the last writer closed"; else echo "   no -wal or -shm left"; fi
[ "$ok" = "$KILLS" ] && [ "$rc" = 0 ] && [ "$running" = 0 ]
