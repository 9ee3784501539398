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

# The thesis' first iterate on one step per stage, without the mesh updates.
printf 'extends = "%s"\n[problem]\nname = "leo_geo_248_fuel_x1"\n[eclipse]\nmesh_updates = 0\n' \
  "$c/leo_geo_mee60_248_eclipse.toml" > "$out/fuel_x1.toml"
[ -f "$out/fuel_x1.json" ] || run fuel_x1 "$out/fuel_x1.toml"
[ -f "$out/fuel.json" ] || run fuel "$c/leo_geo_mee60x4_248_eclipse_fixed.toml" "$out/fuel_x1.json"

source "$here/tools/bench/_time_sweep.sh"
time_sweep "$c/leo_geo_mee60x4_248_eclipse_fixed.toml" "point (fixed MEE60 mesh)" leo_geo_tradeoff_fixed.png
