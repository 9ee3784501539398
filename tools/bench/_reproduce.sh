# Sourced by the reproduction scripts (reproduce_ch5_6.sh, reproduce_ch7.sh,
# mars_eclipse*.sh, leo_geo_time_sweep*.sh via _time_sweep.sh), with $here the repository's root:
#   reproduce_dirs DEFAULT_OUT "$@"
# sets $build (the script's first argument, by default $here/build/release) and $out (its
# second, by default DEFAULT_OUT) and creates $out; then
#   run NAME CONFIG [GUESS]
# solves CONFIG (from the solution GUESS if given) into $out/NAME.json with its log, its
# wall time in seconds in $out/NAME.wall, and spiral verify's report in $out/NAME.verify.
# _reproduce.py reads them back.
reproduce_dirs() {
  build="${2:-$here/build/release}"
  out="${3:-$1}"
  mkdir -p "$out"
}

run() {
  local start end
  start=$(date +%s.%N)
  if [ -n "${3:-}" ]; then
    "$build/spiral" solve "$2" --initial-guess "$3" -o "$out/$1.json" > "$out/$1.log" 2>&1
  else
    "$build/spiral" solve "$2" -o "$out/$1.json" > "$out/$1.log" 2>&1
  fi
  end=$(date +%s.%N)
  echo "$end - $start" | bc > "$out/$1.wall"
  "$build/spiral" verify "$out/$1.json" > "$out/$1.verify" 2>&1
}
