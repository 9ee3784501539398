#!/usr/bin/env python3
"""DADDy's CRTBP solutions checked in Spiral's model (issue 13's side-by-side).

    tools/bench/daddy_crosscheck.py DADDY_DIR [--build BUILD_DIR] [--out OUT_DIR]

DADDY_DIR is a build of ThomasClb/DADDy (outside this tree) that has written its three
Earth-Moon datasets, with the save flag (the 8th argument) set:

    ./build/test_cases 5 ./data/spacecraft_parameters/cr3bp_EARTH_MOON_5e-4.dat 3 110 20 1 1 1 3
    ./build/test_cases 8 ./data/spacecraft_parameters/cr3bp_EARTH_MOON_5e-4.dat 3 80 17.5 1 1 1 3
    ./build/test_cases 7 ./data/spacecraft_parameters/cr3bp_EARTH_MOON_5e-4.dat 3 600 12 1 1 1 3

For each case (configs/crtbp_daddy_{halo,dro,lyapunov}.toml, whose Isp gives DADDy's
exhaust velocity) it
1. turns DADDy's Cartesian thrust per segment into Spiral's controls with the angles in
   the synodic frame (throttle |u| / T_max, alpha = atan2(u_y, u_x), beta = asin(u_z / |u|));
2. re-integrates them with `spiral verify` (adaptive RK8(7), rtol 1e-12): the terminal
   miss and the final mass of DADDy's controls in Spiral's model;
3. solves the case from them (`spiral solve --initial-guess`, one thread) and prints the
   mass, iterations and seconds Spiral ends at.
DADDy's files carry no multipliers: the solve starts with zero multipliers and, as the
first iterate meets the constraints, at `[solver] warm_start_penalty = 1e4` (at the
configured penalty of 1 the first steps trade the constraints for mass: the Lyapunov
solution then ends 5.8 g lighter than DADDy's instead of 0.4 g heavier).
"""
import argparse
import json
import math
import os
import pathlib
import re
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parents[2]
CASES = [  # (config, DADDy's dataset)
    ("halo", "cr3bp_EARTH_MOON_lt_haloL2_to_haloL1_5e-4_20_3.dat"),
    ("dro", "cr3bp_EARTH_MOON_lt_dro_to_dro_5e-4_17_3.dat"),
    ("lyapunov", "cr3bp_EARTH_MOON_lt_lyapunovL1_to_lyapunovL2_5e-4_12_3.dat"),
]


def read_dataset(path):
    """DADDy's print_transfer_dataset file: the spacecraft block, then 'State' and
    'Control' tables (a 'rows, columns' line, a header, the rows)."""
    lines = pathlib.Path(path).read_text().splitlines()

    def table(name):
        i = lines.index(name)
        n = int(lines[i + 1].split(",")[0])
        return [[float(v) for v in lines[i + 3 + k].split(",") if v.strip()] for k in range(n)]

    sc = lines.index(next(l for l in lines if l.startswith("SPACECRAFT PARAMETERS")))
    thrust = float(lines[sc + 3])  # [THRUSTU]
    mass_unit = float(lines[sc - 1])  # MASSU [kg], the constants block's last line
    return table("State"), table("Control"), thrust, mass_unit


def run(args, **kw):
    return subprocess.run(args, capture_output=True, text=True, **kw)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("daddy_dir")
    ap.add_argument("--build", default=str(HERE / "build/release"))
    ap.add_argument("--out", default="/tmp/spiral-daddy-crosscheck")
    a = ap.parse_args()
    spiral = str(pathlib.Path(a.build) / "spiral")
    out = pathlib.Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    rows = []
    for name, dat in CASES:
        path = pathlib.Path(a.daddy_dir) / "data/datasets" / dat
        if not path.exists():
            print(f"{name}: {path} not found (run DADDy's test case with the save flag)", file=sys.stderr)
            return 2
        states, controls, tmax, massu = read_dataset(path)
        cfg = out / f"{name}_synodic.toml"
        cfg.write_text(f'extends = "{HERE}/configs/crtbp_daddy_{name}.toml"\n[transfer]\ncontrol = "synodic"\n'
                       f'[solver]\nwarm_start_penalty = 1e4\n')
        # A file of the problem's shape (one iteration, no fallbacks), its controls replaced.
        tmpl_cfg = out / f"{name}_template.toml"
        tmpl_cfg.write_text(f'extends = "{HERE}/configs/crtbp_daddy_{name}.toml"\n[solver]\nmax_iterations = 1\n'
                            f'[portfolio]\nenabled = false\n[transfer]\ncontrol = "synodic"\ncoarse_mesh_factor = 1\n')
        run([spiral, "solve", "-q", str(tmpl_cfg), "-o", str(out / f"{name}_template.json")], env=env)
        g = json.loads((out / f"{name}_template.json").read_text())
        if len(g["trajectory"]) != len(controls) + 1:
            print(f"{name}: {len(controls)} segments in {dat}, {len(g['trajectory']) - 1} stages in the config",
                  file=sys.stderr)
            return 2
        for row, u in zip(g["trajectory"], controls):
            norm = math.sqrt(sum(c * c for c in u))
            row["throttle"] = norm / tmax
            row["yaw_rad"] = math.atan2(u[1], u[0])
            row["pitch_rad"] = math.asin(max(-1.0, min(1.0, u[2] / norm))) if norm > 0 else 0.0
        g["multipliers"] = [0.0] * len(g["multipliers"])
        guess = out / f"{name}_daddy.json"
        guess.write_text(json.dumps(g))
        v = run([spiral, "verify", str(guess)])
        psi = re.search(r"\|\|psi\|\| ([0-9.e+-]+)", v.stdout)
        miss = re.search(r"position ([0-9.]+) km, velocity ([0-9.]+) mm/s", v.stdout)
        vmass = re.search(r"final mass ([0-9.]+) kg", v.stdout)
        s = run([spiral, "solve", "-q", str(cfg), "--initial-guess", str(guess), "-o", str(out / f"{name}_polished.json")],
                env=env)
        last = s.stdout.strip().splitlines()[-1] if s.stdout.strip() else ""
        smass = re.search(r"final mass ([0-9.]+) kg", last)
        it = re.search(r"(\d+) iterations, ([0-9.]+) s", last)
        pv = run([spiral, "verify", str(out / f"{name}_polished.json")]) if s.returncode == 0 else None
        rows.append((name, states[-1][6] * massu, vmass.group(1) if vmass else "?", psi.group(1) if psi else "?",
                     f"{miss.group(1)} km, {miss.group(2)} mm/s" if miss else "?",
                     "FEASIBLE" if v.returncode == 0 else "NOT FEASIBLE", smass.group(1) if smass else "failed",
                     f"{it.group(1)}, {it.group(2)} s" if it else "",
                     "FEASIBLE" if pv is not None and pv.returncode == 0 else "NOT FEASIBLE"))
    print(f"DADDy's solutions in Spiral's model ({a.daddy_dir}; one thread)")
    print(f"{'case':<9} {'DADDy m_f':>11} {'re-integrated':>13} {'||psi||':>9} {'miss':>24} {'verify':>13}"
          f" {'Spiral from it':>14} {'iter, s':>14} {'verify':>13}")
    for r in rows:
        print(f"{r[0]:<9} {r[1]:>11.4f} {r[2]:>13} {r[3]:>9} {r[4]:>24} {r[5]:>13} {r[6]:>14} {r[7]:>14} {r[8]:>13}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
