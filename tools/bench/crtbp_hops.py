#!/usr/bin/env python3
"""Basin hopping by hand on a converged CRTBP solution: is there a better optimum nearby?

    python3 tools/bench/crtbp_hops.py CONFIG SOLUTION.json [--hops 20] [--scale 0.1]
        [--seed 1] [--spiral build/release/spiral] [--out /tmp/spiral-crtbp-hops]

Each hop perturbs the incumbent's controls on every stage (thesis sec. 3.9.2, Algorithm 1,
with the controls as the decision vector): throttle by a uniform step of +/- scale, clipped
to [0, 1]; with RSW or synodic angles, yaw by +/- 3 scale rad and pitch by +/- 1.5 scale
rad (the thesis' trust-region scaling of eq. 7.7 gives the angles larger steps); with
Cartesian thrust, each component by +/- scale. It keeps the incumbent's multipliers and
time variables and runs `spiral solve CONFIG --initial-guess HOP.json`; a hop whose solve
exits 0 (converged and re-integrated) with more final mass than the incumbent becomes the
incumbent (monotonic). It prints one row per hop and the best mass.

Why: a cold start lands on one of several local optima, and which one says little about
whether a better one is near. The thesis' Table 7.6 reports 1964.87 kg with r_2 >= 20,000
km, above its own unconstrained 1964.25 kg ("DDP reaches an improved local minimum"); this
asks whether Spiral's model has such a minimum near its own solution (CHANGELOG.md).
Solves run one at a time with the environment's OMP_NUM_THREADS; a seed reproduces a run.
"""
import argparse
import copy
import json
import os
import random
import subprocess
import sys
import time


def perturb(solution, scale, rng):
    out = copy.deepcopy(solution)
    for row in out["trajectory"]:
        if "throttle" in row:
            row["throttle"] = min(1.0, max(0.0, row["throttle"] + rng.uniform(-1, 1) * scale))
        if "yaw_rad" in row:
            row["yaw_rad"] += rng.uniform(-1, 1) * 3.0 * scale
            row["pitch_rad"] += rng.uniform(-1, 1) * 1.5 * scale
        for c in ("ux", "uy", "uz"):
            if c in row:
                row[c] += rng.uniform(-1, 1) * scale
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("config")
    p.add_argument("solution")
    p.add_argument("--hops", type=int, default=20)
    p.add_argument("--scale", type=float, default=0.1)
    p.add_argument("--seed", type=int, default=1)
    here = os.path.dirname(os.path.abspath(__file__))
    p.add_argument("--spiral", default=os.path.join(here, "..", "..", "build", "release", "spiral"))
    p.add_argument("--out", default="/tmp/spiral-crtbp-hops")
    a = p.parse_args()
    if a.hops < 1 or not a.scale > 0:
        sys.exit("crtbp_hops.py: --hops must be at least 1 and --scale positive")
    os.makedirs(a.out, exist_ok=True)
    rng = random.Random(a.seed)
    incumbent = json.load(open(a.solution))
    if incumbent.get("format") != "spiral-crtbp-solution":
        sys.exit(f"crtbp_hops.py: {a.solution} is not a spiral-crtbp-solution")
    best = incumbent["final_mass_kg"]
    print(f"start: {best:.4f} kg ({a.solution}); {a.hops} hops, scale {a.scale}, seed {a.seed}")
    print(f"{'hop':>4} {'m_f (kg)':>10} {'exit':>4} {'iter':>6} {'wall s':>7} {'min r2 km':>9}  termination")
    accepted = 0
    t_all = time.time()
    for h in range(1, a.hops + 1):
        guess = os.path.join(a.out, f"hop{h}_guess.json")
        result = os.path.join(a.out, f"hop{h}.json")
        json.dump(perturb(incumbent, a.scale, rng), open(guess, "w"))
        if os.path.exists(result):
            os.remove(result)
        t0 = time.time()
        rc = subprocess.run([a.spiral, "solve", a.config, "--initial-guess", guess, "-o", result, "-q"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        wall = time.time() - t0
        if not os.path.exists(result):
            print(f"{h:>4} {'-':>10} {rc.returncode:>4} {'-':>6} {wall:>7.1f} {'-':>9}  {rc.stderr.strip()[-120:]}")
            continue
        s = json.load(open(result))
        m = s["final_mass_kg"]
        mark = ""
        if rc.returncode == 0 and m > best + 1e-4:
            best, incumbent, mark = m, s, "  <- incumbent"
            accepted += 1
        print(f"{h:>4} {m:>10.4f} {rc.returncode:>4} {s['summary']['iterations']:>6} {wall:>7.1f} "
              f"{s['min_moon_distance_km']:>9.0f}  {s['summary']['termination']}{mark}", flush=True)
    print(f"best: {best:.4f} kg after {a.hops} hops ({accepted} improvements), {time.time() - t_all:.0f} s")


if __name__ == "__main__":
    main()
