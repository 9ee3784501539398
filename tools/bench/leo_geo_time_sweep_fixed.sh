#!/usr/bin/env bash
# Fuel against time of flight at 248 revolutions, LEO-GEO with the smoothed eclipses
# (thesis sec. 5.3.3, Fig. 5.7), on the thesis' fixed MEE60 mesh, every point verified:
#   tools/bench/leo_geo_time_sweep_fixed.sh [BUILD_DIR] [OUT_DIR]
# 1. The fuel-optimal transfer from the thesis' first iterate on one RK8 step per stage
#    (configs/leo_geo_mee60_248_eclipse.toml without its mesh updates), re-solved with
#    four steps per stage (configs/leo_geo_mee60x4_248_eclipse_fixed.toml): on the fixed
#    mesh the eclipse ramp lies inside stages, and four steps re-integrate within
#    spiral verify's limit where two do not.
# 2. From it, the minimum-time transfer (objective = "time").
# 3. t_target at 1/4, 1/2 and 3/4 of the way from the minimum time to the fuel-optimal
#    time of flight (target_time_days), the first from the minimum-time solution, each
#    later one from the one before, as the thesis swept.
# Every solution is checked by spiral verify. It prints a row per point beside the thesis'
# ends and plots them (tools/plot/plot_tradeoff.py, OUT_DIR/leo_geo_tradeoff_fixed.png).
# A point already solved in OUT_DIR is kept. The penumbra-refined sweep is
# leo_geo_time_sweep.sh (hours). About an hour on 2 cores (the target times are most of it).
set -u
here="$(cd "$(dirname "$0")/../.." && pwd)"
source "$here/tools/bench/_reproduce.sh"
reproduce_dirs /tmp/spiral-leo-sweep-fixed "$@"
c="$here/configs"

# A config for each point: NAME BASE-CONFIG EXTRA-TOML
point() {
  printf 'extends = "%s"\n[problem]\nname = "leo_geo_248_%s"\n%s\n' "$2" "$1" "$3" > "$out/$1.toml"
}
point fuel_x1 "$c/leo_geo_mee60_248_eclipse.toml" $'[eclipse]\nmesh_updates = 0'
[ -f "$out/fuel_x1.json" ] || run fuel_x1 "$out/fuel_x1.toml"
[ -f "$out/fuel.json" ] || run fuel "$c/leo_geo_mee60x4_248_eclipse_fixed.toml" "$out/fuel_x1.json"
point min_time "$c/leo_geo_mee60x4_248_eclipse_fixed.toml" $'[transfer]\nobjective = "time"'
[ -f "$out/min_time.json" ] || run min_time "$out/min_time.toml" "$out/fuel.json"
read -r t_min t_fuel < <(python3 -c '
import json, sys
print(json.load(open(sys.argv[1]))["tof_days"], json.load(open(sys.argv[2]))["tof_days"])' "$out/min_time.json" "$out/fuel.json")
from="$out/min_time.json"
for q in 1 2 3; do
  t=$(python3 -c "print('%.4f' % ($t_min + $q * ($t_fuel - $t_min) / 4))")
  point "target_$q" "$c/leo_geo_mee60x4_248_eclipse_fixed.toml" "[transfer]
target_time_days = $t"
  [ -f "$out/target_$q.json" ] || run "target_$q" "$out/target_$q.toml" "$from"
  from="$out/target_$q.json"
done

python3 - "$out" "$here" <<'PY'
import sys
sys.path.insert(0, sys.argv[2] + "/tools/bench")
from _reproduce import Runs
runs = Runs(sys.argv[1])
print("%-26s %10s %12s %11s %7s %9s  %s" % ("point (fixed MEE60 mesh)", "t_f (d)", "m_f (kg)", "prop. (kg)", "iter",
                                            "wall (s)", "spiral verify"))
for n, label in [("min_time", "minimum time"), ("target_1", "t_target 1/4"), ("target_2", "t_target 1/2"),
                 ("target_3", "t_target 3/4"), ("fuel", "fuel-optimal")]:
    j = runs.sol(n)
    print("%-26s %10.3f %12.3f %11.3f %7d %9.1f  %s" % (label, j["tof_days"], j["final_mass_kg"], j["propellant_kg"],
          j["summary"]["iterations"], runs.wall(n), runs.verdict(n, "anomaly-domain ||psi||")))
print("thesis (sec. 5.3.3, fixed mesh): minimum time 717.76 kg at 43.14 d; fuel-optimal 723.29 kg at 44.72 d")
PY
python3 "$here/tools/plot/plot_tradeoff.py" -o "$out/leo_geo_tradeoff_fixed.png" --label name \
  "$out/min_time.json" "$out/target_1.json" "$out/target_2.json" "$out/target_3.json" "$out/fuel.json"
