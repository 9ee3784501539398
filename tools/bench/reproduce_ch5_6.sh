#!/usr/bin/env bash
# Thesis chapters 5 and 6, the figures Spiral reproduces, each beside the thesis' value:
#   tools/bench/reproduce_ch5_6.sh [BUILD_DIR] [OUT_DIR]
# 1. LEO-GEO, 248 revolutions, MEE60, no eclipses (sec. 5.3.3): 744.04 kg, 53.32 d.
# 2. The same with the smoothed eclipse model (723.29 kg, 44.72 d) and four penumbra mesh
#    updates (Table 5.3: 720.93, 720.07, 719.30, 719.12 kg; t_f 44.84 d).
# 3. Case E, 90 revolutions, r_apo,max = 60,000 km (sec. 6.1): 163 iterations, 11 min on
#    24 cores; the sweep over revolutions is tools/bench/case_e_sweep.sh.
# A solution that does not re-integrate is solved again by spiral solve with twice the RK8
# steps per stage (transfer.max_steps_per_stage). Each solve is followed by spiral verify. Run it on an otherwise idle machine: it prints
# wall times. About 12 minutes on 2 cores.
set -u
here="$(cd "$(dirname "$0")/../.." && pwd)"
source "$here/tools/bench/_reproduce.sh"
reproduce_dirs /tmp/spiral-ch5-6 "$@"
run leo_geo "$here/configs/leo_geo_mee60_248.toml"
run leo_geo_eclipse "$here/configs/leo_geo_mee60_248_eclipse.toml"
run case_e_090 "$here/configs/case_e_mee60.toml"
python3 - "$out" "$here" <<'PY'
import re, sys
sys.path.insert(0, sys.argv[2] + "/tools/bench")
from _reproduce import Runs
out = sys.argv[1]
runs = Runs(out)
sol, wall = runs.sol, runs.wall
def verdict(n): return runs.verdict(n, "anomaly-domain ||psi||")
print("%-38s %14s %14s %7s %9s  %s" % ("case", "Spiral", "thesis", "iter", "wall (s)", "spiral verify"))
j = sol("leo_geo")
print("%-38s %9.2f kg %11.2f kg %7d %9.1f  %s" % ("LEO-GEO 248 rev, no eclipses: m_f", j["final_mass_kg"], 744.04,
      j["summary"]["iterations"], wall("leo_geo"), verdict("leo_geo")))
print("%-38s %11.2f d %12.2f d" % ("  t_f", j["tof_days"], 53.32))
# The eclipse run's table of mesh updates (sec. 5.5).
rows = [l.split() for l in open("%s/leo_geo_eclipse.log" % out)
        if re.match(r"^ +\d+ +\d+ +\d+ +\d+ +[0-9.]+ +[0-9.]+ ", l)]
thesis = [(723.29, 44.72), (720.93, None), (720.07, None), (719.30, None), (719.12, 44.84)]
for r, (tm, tt) in zip(rows, thesis):
    name = "LEO-GEO eclipses, first solve" if r[0] == "0" else "  mesh update %s (%s stages, %s coast)" % (r[0], r[2], r[3])
    print("%-38s %9.2f kg %11.2f kg %7s %9s" % (name, float(r[4]), tm, r[7], r[8]))
    if tt is not None:
        print("%-38s %11.2f d %12.2f d" % ("  t_f", float(r[5]), tt))
j = sol("leo_geo_eclipse")
# spiral solve re-solves with more RK8 steps per stage until the solution re-integrates.
final = "  final (all updates, %d RK8 steps/stage)" % j["problem"]["steps_per_stage"]
print("%-38s %9.2f kg %14s %7d %9.1f  %s" % (final, j["final_mass_kg"], "", j["summary"]["iterations"],
      wall("leo_geo_eclipse"), verdict("leo_geo_eclipse")))
j = sol("case_e_090")
print("%-38s %9.2f kg %14s %7d %9.1f  %s" % ("Case E 90 rev, r_apo <= 60,000 km: prop.", j["propellant_kg"], "(figure only)",
      j["summary"]["iterations"], wall("case_e_090"), verdict("case_e_090")))
print("%-38s %11.2f d %14s %7s %9s" % ("  t_f", j["tof_days"], "", "163 it.", "660 s/24c"))
PY
