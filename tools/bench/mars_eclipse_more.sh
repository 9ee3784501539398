#!/usr/bin/env bash
# The other Mars transfers of thesis sec. 6.2.6, each beside the thesis' value:
#   tools/bench/mars_eclipse_more.sh [BUILD_DIR] [OUT_DIR]
# - 41 revolutions with at most 93 minutes of eclipse (thesis: 53.85 kg over 126.2 d) and
#   42 with at most 92 (53.89 kg over 123.9 d): each solved free, then limited from the
#   free solution, then re-solved from it with 2 and then 4 RK8 steps per stage (one or
#   two steps do not resolve the c_s = 100 shadow ramp well enough to verify).
# - The plane Omega = 10 deg (h0 1.032344, k0 0.182030): free (thesis: 53.915 kg over
#   124.3 d, one eclipse of 150.0 min), re-solved with 4 steps per stage; and at most 90
#   minutes (thesis: 126.4 d, "52.924 kg", which is less than its free transfer: read
#   53.924), limited from the free solution, then with 2 and 4 steps per stage.
# The configs are written into OUT_DIR, extending configs/mars_eclipse_40*.toml. Every
# solve is followed by spiral verify. About 25 minutes on an idle 2-core machine.
set -u
here="$(cd "$(dirname "$0")/../.." && pwd)"
source "$here/tools/bench/_reproduce.sh"
reproduce_dirs /tmp/spiral-mars-more "$@"
cfg() {  # cfg NAME BASE [TOML lines...]: $out/NAME.toml extending BASE
  local name=$1 base=$2
  shift 2
  { printf 'extends = "%s"\n[problem]\nname = "%s"\n' "$base" "$name"; printf '%s\n' "$@"; } > "$out/$name.toml"
}
c="$here/configs"
for n in 41 42; do
  lim=$((134 - n))
  cfg "m$n" "$c/mars_eclipse_40.toml" "[transfer]" "revolutions = $n"
  cfg "m${n}_lim" "$c/mars_eclipse_40_94min.toml" "[transfer]" "revolutions = $n" "[path_constraints]" \
      "eclipse_duration_max_min = $lim.0"
  cfg "m${n}_limx2" "$out/m${n}_lim.toml" "[transfer]" "steps_per_stage = 2"
  cfg "m${n}_limx4" "$out/m${n}_lim.toml" "[transfer]" "steps_per_stage = 4"
  run "m$n" "$out/m$n.toml"
  run "m${n}_lim" "$out/m${n}_lim.toml" "$out/m$n.json"
  run "m${n}_limx2" "$out/m${n}_limx2.toml" "$out/m${n}_lim.json"
  run "m${n}_limx4" "$out/m${n}_limx4.toml" "$out/m${n}_limx2.json"
done
plane=("[initial_orbit]" "h = 1.032344" "k = 0.182030")
cfg om10 "$c/mars_eclipse_40.toml" "${plane[@]}"
cfg om10x4 "$out/om10.toml" "[transfer]" "steps_per_stage = 4"
cfg om10_lim "$c/mars_eclipse_40_94min.toml" "${plane[@]}" "[path_constraints]" "eclipse_duration_max_min = 90.0" \
    "[solver]" "max_iterations = 5000"
cfg om10_limx2 "$out/om10_lim.toml" "[transfer]" "steps_per_stage = 2"
cfg om10_limx4 "$out/om10_lim.toml" "[transfer]" "steps_per_stage = 4"
run om10 "$out/om10.toml"
run om10x4 "$out/om10x4.toml" "$out/om10.json"
run om10_lim "$out/om10_lim.toml" "$out/om10.json"
run om10_limx2 "$out/om10_limx2.toml" "$out/om10_lim.json"
run om10_limx4 "$out/om10_limx4.toml" "$out/om10_limx2.json"
python3 - "$out" "$here" <<'PY'
import sys
sys.path.insert(0, sys.argv[2] + "/tools/bench")
from _reproduce import Runs
runs = Runs(sys.argv[1])
def passages(j):
    ev = j.get("eclipses", [])
    return ", ".join(("%.1f" % e["cylinder_passage_min"]) if e["cylinder"] else "penumbra" for e in ev) or "none"
print("%-30s %10s %9s %14s %6s %8s  %s" % ("case", "propellant", "t_f (d)", "thesis", "iter", "wall (s)", "spiral verify"))
for name, label, thesis in (("m41", "41 rev, free", ""), ("m41_lim", "41 rev, <= 93 min", ""),
                            ("m41_limx2", "  2 steps per stage", ""), ("m41_limx4", "  4 steps per stage", "53.85 kg, 126.2 d"),
                            ("m42", "42 rev, free", ""), ("m42_lim", "42 rev, <= 92 min", ""),
                            ("m42_limx2", "  2 steps per stage", ""), ("m42_limx4", "  4 steps per stage", "53.89 kg, 123.9 d"),
                            ("om10", "Omega 10 deg, free", ""), ("om10x4", "  4 steps per stage", "53.915 kg, 124.3 d"),
                            ("om10_lim", "Omega 10 deg, <= 90 min", ""), ("om10_limx2", "  2 steps per stage", ""),
                            ("om10_limx4", "  4 steps per stage", "53.924 kg, 126.4 d")):
    j = runs.sol(name)
    print("%-30s %7.3f kg %9.2f %14s %6d %8.1f  %s" % (label, j["propellant_kg"], j["tof_days"], thesis,
          j["summary"]["iterations"], runs.wall(name), runs.verdict(name, "||psi||")))
    print("  cylinder passages (min): %s" % passages(j))
PY
