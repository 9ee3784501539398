#!/usr/bin/env bash
# Robustness benchmark of the rendezvous solves (issue 10): generated EMB -> Mars/Venus
# cases and the TOPS cases, solved with the library defaults and a penalty x radius
# grid; convergence rate, mass shortfall and median time of the defaults.
#   nice -n 15 tools/bench/robustness.sh [--cases 40] [--seed 1] [--no-grid] [--jobs 1]
#                                        [--out build/robustness] [--smoke] ...
# See tools/bench/robustness.py --help.
set -euo pipefail
cd "$(dirname "$0")/../.."
[ -x build/release/spiral ] || tools/setup.sh
exec python3 tools/bench/robustness.py "$@"
