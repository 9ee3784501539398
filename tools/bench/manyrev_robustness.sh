#!/usr/bin/env bash
# Robustness benchmark of the many-revolution cold starts: generated Earth-centred
# transfers (circular raising and lowering, GTO-like to circular, low circular to
# elliptic; plane changes, J2 on or off, the true or the eccentric anomaly), each written
# without [solver], [continuation] or [initial_guess], solved with the library defaults
# and checked by `spiral verify`.
#   nice -n 15 tools/bench/manyrev_robustness.sh [--cases 24] [--seed 1] [--revolutions 10 120] [--out DIR]
# See tools/bench/manyrev_robustness.py --help.
set -euo pipefail
cd "$(dirname "$0")/../.."
[ -x build/release/spiral ] || tools/setup.sh
exec python3 tools/bench/manyrev_robustness.py "$@"
