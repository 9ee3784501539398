#!/usr/bin/env bash
# Robustness benchmark of the CRTBP cold starts (issue 13): generated DRO, halo and
# Lyapunov transfers between the thesis' orbits (other times of flight, thrusts, stage
# counts, departure and arrival points, both directions), each solved from a coast with
# the library defaults and checked by `spiral verify`.
#   nice -n 15 tools/bench/crtbp_robustness.sh [--cases 30] [--seed 1] [--jobs 1] [--out DIR]
# See tools/bench/crtbp_robustness.py --help.
set -euo pipefail
cd "$(dirname "$0")/../.."
[ -x build/release/spiral ] || tools/setup.sh
exec python3 tools/bench/crtbp_robustness.py "$@"
