#!/usr/bin/env bash
# The eclipse-constrained Mars orbit transfer of thesis sec. 6.2.6 (Tables 6.3-6.4), each
# figure beside the thesis' value:
#   tools/bench/mars_eclipse.sh [BUILD_DIR] [OUT_DIR]
# 1. configs/mars_eclipse_40.toml: smoothed eclipses (c_s = 100), no duration limit:
#    53.93 kg over 125.6 days, eclipses of 87.8, 104.4, 102.5 and 75.1 minutes.
# 2. configs/mars_eclipse_40_94min.toml from solution 1: at most 94 minutes (c = 1000):
#    54.1 kg over 117.5 days, eclipses of 84.7, 94.0, 94.0 and 84.5 minutes.
#    configs/mars_eclipse_40x2_94min.toml and mars_eclipse_40x4_94min.toml re-solve it
#    with two and four RK8 steps per stage (one and two do not verify).
# 3. configs/mars_eclipse_40_physical.toml: the Sun where it really is before the epoch.
# Each solve is followed by spiral verify. Run it on an otherwise idle machine: it prints
# wall times. A few minutes on 2 cores.
set -u
here="$(cd "$(dirname "$0")/../.." && pwd)"
source "$here/tools/bench/_reproduce.sh"
reproduce_dirs /tmp/spiral-mars "$@"
run free "$here/configs/mars_eclipse_40.toml"
run limit94 "$here/configs/mars_eclipse_40_94min.toml" "$out/free.json"
run limit94x2 "$here/configs/mars_eclipse_40x2_94min.toml" "$out/limit94.json"
run limit94x4 "$here/configs/mars_eclipse_40x4_94min.toml" "$out/limit94.json"
run physical "$here/configs/mars_eclipse_40_physical.toml"
python3 - "$out" "$here" <<'PY'
import re, sys
sys.path.insert(0, sys.argv[2] + "/tools/bench")
from _reproduce import Runs
out = sys.argv[1]
runs = Runs(out)
sol, wall = runs.sol, runs.wall
def verdict(n): return runs.verdict(n, "||psi||")
def eclipses(j):
    ev = j.get("eclipses", [])
    return ", ".join(("%.1f" % e["cylinder_passage_min"]) if e["cylinder"] else "penumbra" for e in ev) or "none"
print("%-34s %12s %12s %6s %8s  %s" % ("case", "Spiral", "thesis", "iter", "wall (s)", "spiral verify"))
for name, label, tm, tt, te in (("free", "no limit", 53.93, 125.6, "87.8, 104.4, 102.5, 75.1"),
                                ("limit94", "<= 94 min, c = 1000", 54.1, 117.5, "84.7, 94.0, 94.0, 84.5"),
                                ("limit94x2", "  the same, 2 RK8 steps per stage", 54.1, 117.5, "84.7, 94.0, 94.0, 84.5"),
                                ("limit94x4", "  the same, 4 RK8 steps per stage", 54.1, 117.5, "84.7, 94.0, 94.0, 84.5"),
                                ("physical", "no limit, Sun before the epoch", None, None, "")):
    j = sol(name)
    print("%-34s %9.3f kg %9s kg %6d %8.1f  %s" % (label + ": propellant", j["propellant_kg"],
          "%.2f" % tm if tm else "-", j["summary"]["iterations"], wall(name), verdict(name)))
    print("%-34s %10.2f d %10s d" % ("  time of flight", j["tof_days"], "%.1f" % tt if tt else "-"))
    tr = j["trajectory"]
    print("  beta angle %.2f deg at the start (thesis -33.48), %.2f deg at the end (thesis 23.59)"
          % (tr["beta_deg"][0], tr["beta_deg"][-1]))
    print("  eclipses (min, cylinder passage of the osculating orbit): %s" % eclipses(j))
    if te:
        print("  thesis: %s" % te)
PY
