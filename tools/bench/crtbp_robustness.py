#!/usr/bin/env python3
"""Robustness benchmark of Spiral's CRTBP cold starts (issue 13).

Generates Earth-Moon CRTBP transfers from a seed, each written as a user would write
it: one of the shipped single-phase configs (the DRO pair of Table 7.1, the halo pair of
Table 7.5, the planar Lyapunov pair of Table 7.4) with the time of flight, thrust,
stage count and the departure and arrival points along their periodic orbits
(`[departure] phase_days`, `[arrival] phase_days`) changed, half of them in the reverse
direction, and no [solver] section. Each is solved once from a coast with the library
defaults, one solve at a time on one thread, and every converged solution is checked
by `spiral verify` (exit 0 = feasible).

Prints one line per case and a summary: how many converged and verified, how many
ended locally infeasible or at the iteration limit, and the median and total solve
time. Every case that did not converge and verify then gets a minimum-time solve (the
same config with `objective = "time"` and t_f free in [tof / 4, 2 tof], from the same
coast; `--no-min-time` skips it): a verified minimum time longer than the case's time
of flight counts the case infeasible (evidence, not proof: the minimum time is a local
one); otherwise it stays "unknown". A minimum time no longer than the time of flight
does not make the case feasible: with the arrival point fixed on its orbit, a longer
transfer is not always possible (case c09 of seed 1 is reached in 22.29 d, and by
fixed-time steps from there in 25.0 d, but not in 25.6 d or beyond, its 27.58 d). The
last line gives the converged count over the cases not shown infeasible. Writes
results.json to --out. Exit status 0; 2 on bad usage.

  nice -n 15 tools/bench/crtbp_robustness.sh            # 30 cases of seed 1
  tools/bench/crtbp_robustness.sh --cases 60 --seed 2
Python 3 standard library only.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import json
import os
import random
import statistics
import sys
from pathlib import Path

from _cold_start import check_common_args, outcome, require_cases, solve_and_verify

ROOT = Path(__file__).resolve().parents[2]
G0_M_S2 = 9.80665
MASS_KG = 2000.0  # the thesis' spacecraft of ch. 7: m_0 2000 kg, Isp 1950 s
ISP_S = 1950.0

# The families. Orbits: the shipped configs' initial conditions (thesis Tables 7.1, 7.4,
# 7.5); "periods" bound the phases drawn along each orbit (any phase is a point on the
# orbit, so a period only spreads the draws). Times of flight span from under the faster
# orbit's period to twice the thesis' transfer; thrusts (log-uniform) from under half the
# thesis' spacecraft to about twice it (DRO 0.25 N, halo and Lyapunov 1.5 N), so that
# some cases are short of thrust and end locally infeasible: a correct outcome, not a
# failure of the cold start, when the solve used (nearly) full thrust throughout (the
# "burn" column). Stages keep the thesis' density per day (DRO 80 in 17.5 d, halo 120 in
# 12.7 d, Lyapunov 160 in 41.5 d).
FAMILIES = {
    "dro": {
        "config": "crtbp_dro_dro.toml",
        "periods_days": (13.4, 21.6),
        "tof_days": (10.0, 35.0),
        "thrust_n": (0.1, 1.0),
        "stages_per_day": 80 / 17.5,
    },
    "halo": {
        "config": "crtbp_halo_l2_l1.toml",
        "periods_days": (14.2, 11.2),
        "tof_days": (8.0, 25.0),
        "thrust_n": (0.5, 3.0),
        "stages_per_day": 120 / 12.7,
    },
    "lyapunov": {
        "config": "crtbp_lyapunov_l1_l2.toml",
        "periods_days": (12.0, 14.0),
        "tof_days": (15.0, 45.0),
        "thrust_n": (0.3, 3.0),
        "stages_per_day": 160 / 41.5,
    },
}


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", type=int, default=30, help="generated cases (default 30)")
    p.add_argument("--seed", type=int, default=1, help="seed of the generated cases (default 1)")
    p.add_argument("--jobs", type=int, default=1,
                   help="solves at once, each on one thread (default 1; the times are then the figure)")
    p.add_argument("--spiral", default=str(ROOT / "build" / "release" / "spiral"), help="spiral executable")
    p.add_argument("--out", default=str(ROOT / "build" / "crtbp_robustness"), help="output directory")
    p.add_argument("--timeout", type=float, default=600.0, help="seconds per solve (default 600)")
    p.add_argument("--control", default="",
                   help='write [transfer] control = "..." into every case (default: none, the library\'s)')
    p.add_argument("--only", default="", help="solve only the cases whose names contain this")
    p.add_argument("--no-min-time", dest="min_time", action="store_false",
                   help="no minimum-time solves of the failed cases (no feasibility evidence)")
    a = p.parse_args(argv)
    check_common_args(p, a)
    if a.jobs < 1:
        p.error(f"--jobs = {a.jobs}: must be at least 1")
    return a


def read_boundaries(config):
    """The departure and arrival states of a shipped config (the lines `state = [...]`
    of its [departure] and [arrival] tables)."""
    states, table = {}, None
    for line in (ROOT / "configs" / config).read_text().splitlines():
        s = line.split("#")[0].strip()
        if s.startswith("["):
            table = s.strip("[]")
        elif s.startswith("state") and table in ("departure", "arrival"):
            states[table] = [float(v) for v in s.split("=", 1)[1].strip(" []").split(",")]
    return states["departure"], states["arrival"]


def generate_cases(n, seed):
    """n cases over the families in turn; within a family, times of flight stratified
    over their range, the direction alternating."""
    rng = random.Random(seed)
    names = list(FAMILIES)
    per = {f: [i for i in range(n) if names[i % len(names)] == f] for f in names}
    cases = []
    for fam, idx in per.items():
        spec = FAMILIES[fam]
        m = len(idx)
        strata = list(range(m))
        rng.shuffle(strata)
        for j, i in enumerate(idx):
            lo, hi = spec["tof_days"]
            tof = round(lo + (strata[j] + rng.random()) / m * (hi - lo), 2)
            tlo, thi = spec["thrust_n"]
            thrust = round(tlo * (thi / tlo) ** rng.random(), 3)  # log-uniform
            reverse = j % 2 == 1
            p_dep, p_arr = spec["periods_days"][::-1] if reverse else spec["periods_days"]
            cases.append({
                "name": f"c{i:02d}_{fam}{'_rev' if reverse else ''}",
                "family": fam, "reverse": reverse, "tof_days": tof, "thrust_n": thrust,
                "stages": max(20, round(tof * spec["stages_per_day"])),
                "departure_phase_days": round(rng.random() * p_dep, 3),
                "arrival_phase_days": round(rng.random() * p_arr, 3),
            })
    cases.sort(key=lambda c: c["name"])
    return cases


def full_throttle_propellant_kg(case):
    """The propellant of full thrust over the whole transfer, m0 - m_f <= T t / (g0 Isp):
    a locally infeasible end that used (nearly) all of it was short of thrust."""
    return case["thrust_n"] * case["tof_days"] * 86400.0 / (G0_M_S2 * ISP_S)


def fmt_state(v):
    return "[" + ", ".join(repr(x) for x in v) + "]"


def case_config(case, control="", min_time=False):
    """The config a user would write for the case: the family's spacecraft and orbits,
    the case's numbers, no [solver]. With min_time, its minimum-time problem: t_f free
    in [tof / 4, 2 tof] (at most 2 tof: the heaviest thrust would burn 1.2 of 2 t)."""
    spec = FAMILIES[case["family"]]
    dep, arr = read_boundaries(spec["config"])
    if case["reverse"]:
        dep, arr = arr, dep
    return "\n".join([
        f"# crtbp_robustness.py case {case['name']}: configs/{spec['config']}'s orbits"
        + (", reversed" if case["reverse"] else ""),
        "[problem]", 'kind = "crtbp"', f'name = "{case["name"]}"',
        "[spacecraft]", f"mass_kg = {MASS_KG}", f"thrust_n = {case['thrust_n']}", f"isp_s = {ISP_S}",
        "[transfer]", f"tof_days = {case['tof_days']}", f"stages = {case['stages']}",
        *([f'control = "{control}"'] if control else []),
        *(['objective = "time"', "free_tof = true", f"tof_min_days = {case['tof_days'] / 4}",
           f"tof_max_days = {2 * case['tof_days']}"] if min_time else []),
        "[departure]", f"state = {fmt_state(dep)}", f"phase_days = {case['departure_phase_days']}",
        "[arrival]", f"state = {fmt_state(arr)}", f"phase_days = {case['arrival_phase_days']}",
        "[initial_guess]", "throttle = 0.0", ""])


def solve_case(case, a, out, min_time=False):
    name = case["name"] + ("_mintime" if min_time else "")
    cfg = out / f"{name}.toml"
    cfg.write_text(case_config(case, a.control, min_time))
    r, d = solve_and_verify(a.spiral, cfg, out / f"{name}.json", a.timeout, env=dict(os.environ, OMP_NUM_THREADS="1"))
    res = dict(case, **r)
    if d is not None:
        res.update(mass_kg=d["final_mass_kg"], solved_tof_days=d["tof_days"],
                   min_moon_km=d.get("min_moon_distance_km"),
                   full_throttle_fraction=(MASS_KG - d["final_mass_kg"]) / full_throttle_propellant_kg(case))
    return res


def main(argv):
    a = parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cases = [c for c in generate_cases(a.cases, a.seed) if a.only in c["name"]]
    require_cases(cases, a.only)
    print(f"{len(cases)} cases (seed {a.seed}), defaults{', control = ' + a.control if a.control else ''}, from a coast, one thread per solve, {a.jobs} at a time")
    print(f"{'case':18} {'tof d':>6} {'T N':>6} {'stg':>4} {'dep ph':>6} {'arr ph':>6} "
          f"{'m_f kg':>10} {'burn':>5} {'iter':>5} {'wall s':>7} {'||psi||':>9}  end")
    print("(burn: propellant used over full thrust's; 1.00 = full thrust throughout)")
    results = []
    with concurrent.futures.ThreadPoolExecutor(max_workers=a.jobs) as ex:
        for r in ex.map(lambda c: solve_case(c, a, out), cases):
            results.append(r)
            mass = f"{r['mass_kg']:10.4f}" if "mass_kg" in r else f"{'-':>10}"
            it = f"{r['iterations']:5d}" if "iterations" in r else f"{'-':>5}"
            psi = f"{r['psi']:9.2e}" if "psi" in r else f"{'-':>9}"
            burn = f"{r['full_throttle_fraction']:5.2f}" if "full_throttle_fraction" in r else f"{'-':>5}"
            print(f"{r['name']:18} {r['tof_days']:6.2f} {r['thrust_n']:6.3f} {r['stages']:4d} "
                  f"{r['departure_phase_days']:6.2f} {r['arrival_phase_days']:6.2f} {mass} {burn} {it} "
                  f"{r['wall_s']:7.2f} {psi}  {outcome(r)}", flush=True)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    ends = {}
    for r in results:
        ends[outcome(r)] = ends.get(outcome(r), 0) + 1
    for fam in FAMILIES:
        rs = [r for r in results if r["family"] == fam]
        if rs:
            short = sum(1 for r in rs if outcome(r) == "locally_infeasible" and r.get("full_throttle_fraction", 0) >= 0.98)
            print(f"  {fam}: {sum(1 for r in rs if outcome(r) == 'converged')}/{len(rs)} converged and verified, "
                  f"{short} locally infeasible at full thrust throughout (burn >= 0.98), "
                  f"{sum(1 for r in rs if outcome(r) not in ('converged', 'locally_infeasible'))} stalled or other")
    walls = [r["wall_s"] for r in results]
    ok = ends.get("converged", 0)
    print(f"summary: {ok}/{len(results)} converged and verified; "
          + ", ".join(f"{k} {v}" for k, v in sorted(ends.items()) if k != "converged")
          + f"; median solve {statistics.median(walls):.2f} s, total {sum(walls):.1f} s")
    if a.min_time:
        classify(results, a, out)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    return 0


def classify(results, a, out):
    """Infeasibility evidence for every case that did not converge and verify: its
    minimum-time solve (see the module's doc). Sets r["class"] (feasible: converged and
    verified; infeasible: a verified minimum time longer than the time of flight;
    unknown: the others); prints a line per failed case and the converged count over the
    cases not shown infeasible."""
    failed = [r for r in results if outcome(r) != "converged"]
    for r in results:
        r["class"] = "feasible" if outcome(r) == "converged" else "unknown"
    print(f"minimum-time solves of the {len(failed)} cases that did not converge and verify "
          "(t_f free in [tof/4, 2 tof]):")
    with concurrent.futures.ThreadPoolExecutor(max_workers=a.jobs) as ex:
        for r, m in zip(failed, ex.map(lambda c: solve_case(c, a, out, min_time=True), failed)):
            r["min_time"] = {k: m.get(k) for k in ("termination", "verified", "solved_tof_days", "iterations", "wall_s")}
            if outcome(m) == "converged":
                r["class"] = "infeasible" if m["solved_tof_days"] > r["tof_days"] else "unknown"
                what = (f"min tof {m['solved_tof_days']:7.2f} d against {r['tof_days']:6.2f} d: "
                        + ("infeasible" if r["class"] == "infeasible" else "not excluded, unknown"))
            else:
                what = f"{outcome(m)}: no evidence, unknown"
            print(f"  {r['name']:18} {what} ({m.get('iterations', '-')} iterations, {m['wall_s']:.1f} s)", flush=True)
    n = {c: sum(1 for r in results if r["class"] == c) for c in ("feasible", "infeasible", "unknown")}
    ok = sum(1 for r in results if outcome(r) == "converged")
    fu = n["feasible"] + n["unknown"]
    print(f"classes: feasible (converged) {n['feasible']}, infeasible {n['infeasible']} (minimum time longer than "
          f"the time of flight), unknown {n['unknown']}")
    for fam in FAMILIES:
        rs = [r for r in results if r["family"] == fam and r["class"] != "infeasible"]
        if rs:
            print(f"  {fam}: {sum(1 for r in rs if outcome(r) == 'converged')}/{len(rs)} not shown infeasible converged")
    print(f"defaults: converged and verified {ok} of {fu} cases not shown infeasible"
          + (f" = {100.0 * ok / fu:.1f} %" if fu else ""))


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
