#!/usr/bin/env python3
"""Robustness benchmark of Spiral's many-revolution cold starts.

Generates Earth-centred many-revolution transfers from a seed, each written as a user
would write it after reading the README's "Configs" section: `kind = "manyrev"`, MEE
state, the true or the eccentric anomaly, classical elements for the initial orbit and
the target (final longitude free), J2 on or off, no [solver], no [continuation] and no
[initial_guess] (the first iterate coasts). The families:

  raise     circular to a higher circular orbit, with or without a plane change
  lower     circular to a lower circular orbit
  gto       an elliptic, GTO-like orbit to a circular one at or below its apogee
  elliptic  a low circular orbit to an elliptic one (argument of periapsis drawn)

The spacecraft (mass, Isp) is drawn, the revolutions too; the thrust is then set from
an estimate of the acceleration those revolutions need (required_acceleration_kms2: a
circle-to-circle spiral, N a_T = |v0^4 - vf^4| / (8 pi mu), plus Edelbaum's plane
change and the eccentricities), times a margin drawn in [1.3, 2.5]: the cases are meant
to be feasible, with the free time of flight of the mass objective (thesis sec. 4.4).

Each is solved once with the library defaults, one solve at a time (threads chosen by
the solver, as `spiral solve` runs), and every converged solution is checked by `spiral
verify` (exit 0 = feasible). Every case that did not converge and verify then gets a
minimum-time solve at the same revolutions (`objective = "time"`, sec. 5.3.3; off with
`--no-min-time`): one that converges and verifies is a feasible point of the mass
problem, whose time of flight is free, so the case is feasible and its failure is the
cold start's; otherwise the case is "unknown". `--settings gto` solves instead with the
shipped GTO configs' [solver] and [continuation] (configs/gto_geo_mee24_two_body.toml),
for comparison.

Prints one line per case and a summary; writes results.json to --out. Exit status 0 (with
--smoke, 1 when one of its cases does not converge and verify); 2 on bad usage.

  nice -n 15 tools/bench/manyrev_robustness.sh             # 24 cases of seed 1
  tools/bench/manyrev_robustness.sh --cases 40 --seed 2 --settings gto
  tools/bench/manyrev_robustness.sh --cases 8 --revolutions 150 500   # SEP-like accelerations
  tools/bench/manyrev_robustness.sh --smoke                           # CI: 4 cases
Python 3 standard library only.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import statistics
import sys
from pathlib import Path

from _cold_start import check_common_args, outcome, require_cases, solve_and_verify

ROOT = Path(__file__).resolve().parents[2]
MU_KM3S2 = 398600.4418
R_EARTH_KM = 6378.136
G0_M_S2 = 9.80665
FAMILIES = ("raise", "lower", "gto", "elliptic")
REVOLUTIONS = (10, 120)        # drawn uniformly (whole revolutions)
MARGIN = (1.3, 2.5)            # thrust over the estimate's
STAGES_PER_REV = (16, 20, 24)  # the shipped configs use 24 (MEE24) to 100
SMOKE = ("m13_lower", "m20_raise", "m02_gto", "m21_lower")  # seed 1's, 1-7 s each; m21 at Sigma 2.9

# configs/gto_geo_mee24_two_body.toml's settings (the thesis' Sigma of eq. 4.26b).
GTO_SETTINGS = [
    "[solver]", "penalty = [10.0, 10.0, 10.0, 10.0, 10.0]", "control_scaling = [1.0, 0.1, 0.1]",
    "feasibility_tolerance = 1e-8", "optimality_tolerance = 1e-9", "max_iterations = 3000",
    "trust_region_initial = 1.0", "[continuation]", "energy_to_fuel = [1.0, 0.3, 0.1, 0.0]",
]


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", type=int, default=24, help="generated cases (default 24)")
    p.add_argument("--seed", type=int, default=1, help="seed of the generated cases (default 1)")
    p.add_argument("--settings", choices=("defaults", "gto"), default="defaults",
                   help="the library defaults (default), or the shipped GTO configs' [solver] and [continuation]")
    p.add_argument("--spiral", default=str(ROOT / "build" / "release" / "spiral"), help="spiral executable")
    p.add_argument("--out", default=str(ROOT / "build" / "manyrev_robustness"), help="output directory")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds per solve (default 900)")
    p.add_argument("--revolutions", type=int, nargs=2, default=list(REVOLUTIONS), metavar=("LO", "HI"),
                   help=f"range of the revolutions drawn (default {REVOLUTIONS[0]} {REVOLUTIONS[1]})")
    p.add_argument("--only", default="", help="solve only the cases whose names contain this")
    p.add_argument("--smoke", action="store_true",
                   help=f"CI: seed 1's cases {', '.join(SMOKE)} only, no minimum-time solves; exit 1 if one "
                        "does not converge and verify")
    p.add_argument("--no-min-time", dest="min_time", action="store_false",
                   help="no minimum-time solves of the failed cases (no feasibility evidence)")
    a = p.parse_args(argv)
    check_common_args(p, a)
    if not 1 <= a.revolutions[0] <= a.revolutions[1]:
        p.error(f"--revolutions = {a.revolutions[0]} {a.revolutions[1]}: need 1 <= LO <= HI")
    if a.smoke:
        a.seed, a.cases, a.revolutions, a.min_time = 1, 24, list(REVOLUTIONS), False
    return a


def circular_speed(a_km):
    return math.sqrt(MU_KM3S2 / a_km)


def required_acceleration_kms2(a0, e0, af, ef, di_deg, revs):
    """The thrust acceleration a transfer from (a0, e0) to (af, ef) with a plane change
    di needs to take `revs` revolutions, estimated as the sum of three parts' revolutions:
    a circle-to-circle spiral between the radii a0 and af (v falling linearly in time at
    a_T, dN/dt = v^3 / (2 pi mu): N a_T = |v0^4 - vf^4| / (8 pi mu)); the plane change's
    extra delta-v, Edelbaum's over the coplanar one; and the eccentricities', v e / 1.54
    each (|de/dt| averaged over a near-circular orbit with the optimal in-plane steering,
    a_T / v times the mean of sqrt(4 cos^2 + sin^2) = 1.54). The last two are counted at
    the shorter period, which asks the most acceleration of them."""
    v0, vf = circular_speed(a0), circular_speed(af)
    spiral = abs(v0 ** 4 - vf ** 4) / (8.0 * math.pi * MU_KM3S2)
    edelbaum = math.sqrt(v0 * v0 + vf * vf - 2.0 * v0 * vf * math.cos(math.pi / 2.0 * math.radians(di_deg)))
    extra = (edelbaum - abs(v0 - vf)) + (v0 * e0 + vf * ef) / 1.54
    period = 2.0 * math.pi * math.sqrt(min(a0, af) ** 3 / MU_KM3S2)
    return (spiral + extra / period) / revs


def generate_cases(n, seed, revolutions=REVOLUTIONS):
    rng = random.Random(seed)
    cases = []
    for i in range(n):
        fam = FAMILIES[i % len(FAMILIES)]
        i0 = round(rng.uniform(0.0, 50.0), 2)
        raan = round(rng.uniform(0.0, 360.0), 2)
        di = round(rng.uniform(0.0, min(i0, 15.0)), 2) if rng.random() < 0.7 else 0.0
        e0, ef, argp0, argpf = 0.0, 0.0, 0.0, 0.0
        if fam == "raise":
            a0 = round(rng.uniform(7000.0, 26000.0), 1)
            af = round(min(a0 * rng.uniform(1.3, 3.0), 45000.0), 1)
        elif fam == "lower":
            a0 = round(rng.uniform(15000.0, 42164.0), 1)
            af = round(max(a0 / rng.uniform(1.3, 2.5), 8000.0), 1)
        elif fam == "gto":
            rp, ra = rng.uniform(6700.0, 7500.0), rng.uniform(20000.0, 42164.0)
            a0, e0 = round((rp + ra) / 2.0, 1), round((ra - rp) / (ra + rp), 4)
            af = round(rng.uniform(0.7, 1.0) * ra, 1)
            argp0 = round(rng.uniform(0.0, 360.0), 2)
        else:
            a0 = round(rng.uniform(7000.0, 12000.0), 1)
            ef = round(rng.uniform(0.2, 0.7), 3)
            af = round(max(rng.uniform(15000.0, 27000.0), 1.2 * (R_EARTH_KM + 400.0) / (1.0 - ef)), 1)
            argpf = round(rng.uniform(0.0, 360.0), 2)
        revs = rng.randint(*revolutions)
        mass = round(rng.uniform(500.0, 3000.0), 1)
        isp = round(rng.uniform(1500.0, 3500.0), 0)
        margin = rng.uniform(*MARGIN)
        thrust = round(margin * required_acceleration_kms2(a0, e0, af, ef, di, revs) * 1e3 * mass, 4)
        cases.append({
            "name": f"m{i:02d}_{fam}", "family": fam, "a0_km": a0, "e0": e0, "i0_deg": i0, "raan_deg": raan,
            "argp0_deg": argp0, "af_km": af, "ef": ef, "if_deg": round(i0 - di, 2), "argpf_deg": argpf,
            "revolutions": revs, "mass_kg": mass, "isp_s": isp, "thrust_n": thrust, "margin": round(margin, 3),
            "anomaly": rng.choice(("true", "eccentric")), "stages_per_revolution": rng.choice(STAGES_PER_REV),
            "j2": rng.random() < 0.5,
        })
    return cases


def case_config(case, settings, min_time=False):
    """The config a user would write for the case (README, "Configs")."""
    return "\n".join([
        f"# manyrev_robustness.py case {case['name']}",
        "[problem]", 'kind = "manyrev"', f'name = "{case["name"]}"',
        "[spacecraft]", f"mass_kg = {case['mass_kg']}", f"thrust_n = {case['thrust_n']}",
        f"isp_s = {case['isp_s']}",
        "[transfer]", 'state = "mee"', f'anomaly = "{case["anomaly"]}"', f"revolutions = {case['revolutions']}",
        f"stages_per_revolution = {case['stages_per_revolution']}", "steps_per_stage = 2",
        'epoch = "2000-01-01T12:00:00"', *(['objective = "time"'] if min_time else []),
        "[perturbations]", f"j2 = {'true' if case['j2'] else 'false'}",
        "[initial_orbit]", f"a_km = {case['a0_km']}", f"e = {case['e0']}", f"i_deg = {case['i0_deg']}",
        f"raan_deg = {case['raan_deg']}", f"argp_deg = {case['argp0_deg']}",
        "[target]", f"a_km = {case['af_km']}", f"e = {case['ef']}", f"i_deg = {case['if_deg']}",
        f"raan_deg = {case['raan_deg']}", f"argp_deg = {case['argpf_deg']}",
        *(GTO_SETTINGS if settings == "gto" and not min_time else []), ""])


def solve_case(case, a, out, min_time=False):
    name = case["name"] + ("_mintime" if min_time else "")
    cfg, sol = out / f"{name}.toml", out / f"{name}.json"
    cfg.write_text(case_config(case, a.settings, min_time))
    r, d = solve_and_verify(a.spiral, cfg, sol, a.timeout)
    res = dict(case, **r)
    if d is not None:
        full = case["thrust_n"] * abs(d["tof_days"]) * 86400.0 / (G0_M_S2 * case["isp_s"])
        res.update(final_mass_kg=d["final_mass_kg"], solved_tof_days=d["tof_days"],
                   burn=(case["mass_kg"] - d["final_mass_kg"]) / full if full > 0 else 0.0)
    return res


def line(r):
    mass = f"{r['final_mass_kg']:9.3f}" if "final_mass_kg" in r else f"{'-':>9}"
    tof = f"{r['solved_tof_days']:8.2f}" if "solved_tof_days" in r else f"{'-':>8}"
    it = f"{r['iterations']:5d}" if "iterations" in r else f"{'-':>5}"
    psi = f"{r['psi']:9.2e}" if "psi" in r else f"{'-':>9}"
    burn = f"{r['burn']:5.2f}" if "burn" in r else f"{'-':>5}"
    orbit = f"{r['a0_km']:7.0f}/{r['e0']:.2f}/{r['i0_deg']:5.1f} -> {r['af_km']:7.0f}/{r['ef']:.2f}/{r['if_deg']:5.1f}"
    return (f"{r['name']:12} {orbit} {r['revolutions']:4d} {r['stages_per_revolution']:3d} {r['anomaly'][:3]:>3} "
            f"{'J2' if r['j2'] else '--':>2} {r['thrust_n']:7.3f} {r['mass_kg']:6.0f} {mass} {tof} {burn} {it} "
            f"{r['wall_s']:7.2f} {psi}  {outcome(r)}")


def main(argv):
    a = parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cases = [c for c in generate_cases(a.cases, a.seed, a.revolutions)
             if a.only in c["name"] and (not a.smoke or c["name"] in SMOKE)]
    require_cases(cases, a.only)
    print(f"{len(cases)} cases (seed {a.seed}, {a.revolutions[0]}-{a.revolutions[1]} revolutions), settings: "
          f"{a.settings}, from a coast, one solve at a time")
    print(f"{'case':12} {'a/e/i -> a/e/i (km, deg)':>47} {'rev':>4} {'spr':>3} {'ano':>3} {'':2} {'T N':>7} "
          f"{'m0 kg':>6} {'m_f kg':>9} {'tof d':>8} {'burn':>5} {'iter':>5} {'wall s':>7} {'||psi||':>9}  end")
    print("(burn: propellant over full thrust's for the time of flight found; 1.00 = full thrust throughout)")
    results = []
    for c in cases:
        r = solve_case(c, a, out)
        results.append(r)
        print(line(r), flush=True)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    ends = {}
    for r in results:
        ends[outcome(r)] = ends.get(outcome(r), 0) + 1
    for fam in FAMILIES:
        rs = [r for r in results if r["family"] == fam]
        if rs:
            print(f"  {fam}: {sum(1 for r in rs if outcome(r) == 'converged')}/{len(rs)} converged and verified")
    walls = [r["wall_s"] for r in results]
    ok = ends.get("converged", 0)
    others = ", ".join(f"{k} {v}" for k, v in sorted(ends.items()) if k != "converged")
    print(f"summary: {ok}/{len(results)} converged and verified; " + (others + "; " if others else "")
          + f"median solve {statistics.median(walls):.2f} s, total {sum(walls):.1f} s")
    if a.min_time:
        classify(results, a, out)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    return 1 if a.smoke and ok < len(results) else 0


def classify(results, a, out):
    """Feasibility evidence for every case that did not converge and verify: its
    minimum-time solve at the same revolutions (see the module's doc)."""
    failed = [r for r in results if outcome(r) != "converged"]
    for r in results:
        r["class"] = "feasible" if outcome(r) == "converged" else "unknown"
    print(f"minimum-time solves of the {len(failed)} cases that did not converge and verify:")
    for r in failed:
        m = solve_case(r, a, out, min_time=True)
        r["min_time"] = {k: m.get(k) for k in ("termination", "verified", "solved_tof_days", "final_mass_kg", "iterations",
                                                "wall_s")}
        if outcome(m) == "converged":
            r["class"] = "feasible"
            what = f"min tof {m['solved_tof_days']:8.2f} d, {m['final_mass_kg']:.3f} kg: feasible, the cold start failed"
        else:
            what = f"{outcome(m)}: no evidence, unknown"
        print(f"  {r['name']:12} {what} ({m.get('iterations', '-')} iterations, {m['wall_s']:.1f} s)", flush=True)
    n = {c: sum(1 for r in results if r["class"] == c) for c in ("feasible", "unknown")}
    ok = sum(1 for r in results if outcome(r) == "converged")
    print(f"classes: feasible {n['feasible']} (converged, or a verified minimum-time solution), unknown {n['unknown']}")
    print(f"{a.settings}: converged and verified {ok} of {n['feasible']} cases shown feasible"
          + (f" = {100.0 * ok / n['feasible']:.1f} %" if n["feasible"] else "")
          + f"; {ok} of {len(results)} in all")


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
