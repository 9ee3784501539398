# Sourced by leo_geo_time_sweep.sh and leo_geo_time_sweep_fixed.sh after _reproduce.sh
# (with $here, $build and $out set), once $out/fuel.json is solved:
#   time_sweep CONFIG TITLE PLOT
# solves the minimum time (objective = "time") with CONFIG from $out/fuel.json, then
# t_target (target_time_days) at 1/4, 1/2 and 3/4 of the way from the minimum time to the
# fuel-optimal time of flight, the first from the minimum-time solution and each later one
# from the one before, as the thesis swept (sec. 5.3.3). A point already solved in $out is
# kept. It prints a row per point (TITLE heads the first column) beside the thesis' ends
# and plots them into $out/PLOT (tools/plot/plot_tradeoff.py).
time_sweep() {
  local cfg="$1" title="$2" plot="$3" t_min t_fuel from q t
  sweep_config() {  # NAME [transfer]-LINE
    printf 'extends = "%s"\n[problem]\nname = "leo_geo_248_%s"\n[transfer]\n%s\n' "$cfg" "$1" "$2" > "$out/$1.toml"
  }
  sweep_config min_time 'objective = "time"'
  [ -f "$out/min_time.json" ] || run min_time "$out/min_time.toml" "$out/fuel.json"
  read -r t_min t_fuel < <(python3 -c '
import json, sys
print(json.load(open(sys.argv[1]))["tof_days"], json.load(open(sys.argv[2]))["tof_days"])' "$out/min_time.json" "$out/fuel.json")
  from="$out/min_time.json"
  for q in 1 2 3; do
    t=$(python3 -c "print('%.4f' % ($t_min + $q * ($t_fuel - $t_min) / 4))")
    sweep_config "target_$q" "target_time_days = $t"
    [ -f "$out/target_$q.json" ] || run "target_$q" "$out/target_$q.toml" "$from"
    from="$out/target_$q.json"
  done
  python3 - "$out" "$here" "$title" <<'PY'
import sys
sys.path.insert(0, sys.argv[2] + "/tools/bench")
from _reproduce import Runs
runs = Runs(sys.argv[1])
print("%-26s %10s %12s %11s %7s %9s  %s" % (sys.argv[3], "t_f (d)", "m_f (kg)", "prop. (kg)", "iter", "wall (s)",
                                            "spiral verify"))
for n, label in [("min_time", "minimum time"), ("target_1", "t_target 1/4"), ("target_2", "t_target 1/2"),
                 ("target_3", "t_target 3/4"), ("fuel", "fuel-optimal")]:
    j = runs.sol(n)
    print("%-26s %10.3f %12.3f %11.3f %7d %9.1f  %s" % (label, j["tof_days"], j["final_mass_kg"], j["propellant_kg"],
          j["summary"]["iterations"], runs.wall(n), runs.verdict(n, "anomaly-domain ||psi||")))
print("thesis (sec. 5.3.3, fixed mesh): minimum time 717.76 kg at 43.14 d; fuel-optimal 723.29 kg at 44.72 d")
PY
  python3 "$here/tools/plot/plot_tradeoff.py" -o "$out/$plot" --label name \
    "$out/min_time.json" "$out/target_1.json" "$out/target_2.json" "$out/target_3.json" "$out/fuel.json"
}
