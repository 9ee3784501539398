#!/usr/bin/env bash
# Fuel against time of flight at 248 revolutions, LEO-GEO with the smoothed eclipses
# (thesis sec. 5.3.3, Fig. 5.7), every point on a penumbra-refined mesh and verified:
#   tools/bench/leo_geo_time_sweep.sh [BUILD_DIR] [OUT_DIR]
# 1. The fuel-optimal transfer: configs/leo_geo_mee60_248_eclipse.toml (four mesh updates),
#    re-solved with two RK8 steps per stage (configs/leo_geo_mee60x2_248_eclipse.toml), the
#    setup that verifies.
# 2. From it, the minimum-time transfer (objective = "time"), with the same mesh updates.
# 3. t_target at 1/4, 1/2 and 3/4 of the way from the minimum time to the fuel-optimal
#    time of flight (target_time_days), each with the mesh updates, as the thesis swept:
#    the first from the minimum-time solution, each later one from the one before.
# Every solution is checked by spiral verify. It prints a row per point beside the thesis'
# ends and plots them (tools/plot/plot_tradeoff.py, OUT_DIR/leo_geo_tradeoff.png). A point
# already solved in OUT_DIR is kept. On 2 cores the two ends took 15 minutes and the
# first target time more than 30 (CHANGELOG.md): expect hours; run it again on the same
# OUT_DIR to go on.
set -u
here="$(cd "$(dirname "$0")/../.." && pwd)"
source "$here/tools/bench/_reproduce.sh"
reproduce_dirs /tmp/spiral-leo-sweep "$@"
c="$here/configs"

[ -f "$out/fuel_x1.json" ] || run fuel_x1 "$c/leo_geo_mee60_248_eclipse.toml"
[ -f "$out/fuel.json" ] || run fuel "$c/leo_geo_mee60x2_248_eclipse.toml" "$out/fuel_x1.json"

source "$here/tools/bench/_time_sweep.sh"
time_sweep "$c/leo_geo_mee60x2_248_eclipse.toml" point leo_geo_tradeoff.png
