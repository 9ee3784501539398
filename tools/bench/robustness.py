#!/usr/bin/env python3
"""Robustness benchmark of Spiral's rendezvous solves (issue 10, item 3).

Generates EMB -> Mars/Venus rendezvous cases from a fixed seed, each written as a user
would write it (configs/earth_mars_2007_erfa.toml with the arrival body, the departure
date and the time of flight changed, and no [solver] section, so the library defaults
apply), adds the reference cases and the TOPS cases (configs/tops_p0..4.toml, when
present), and solves each

  * with the defaults (one solve at a time: its seconds are the timing figure),
  * with a grid of settings: penalty 1/10/100/1000 x trust_region_initial 0.01/0.1/1,

verifies every converged solution with `spiral verify` (exit 0 = feasible) and, for a
case no setting solved, runs a minimum-time solve (`[transfer] objective = "time"`): a
minimum time of flight longer than the case's is the evidence that the case is
infeasible; one shorter proves it feasible (the spacecraft can coast with the target
after arriving early). A case without evidence either way is "unknown" and counts
against the convergence rate.

Prints one line per case and a summary (convergence rate of the defaults, their mass
shortfall against the best verified mass of any setting, their median solve time), and
writes results.json and results.csv to --out. Exit status: 0; 1 when a reference case
(known to converge with the defaults) fails to converge or to verify; 2 on bad usage.

  nice -n 15 tools/bench/robustness.sh                 # 40 cases + references + TOPS, grid
  tools/bench/robustness.sh --smoke                    # CI: reference cases, defaults only
Python 3 standard library only.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import csv
import datetime as dt
import json
import math
import os
import random
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TEMPLATE = ROOT / "configs" / "earth_mars_2007_erfa.toml"
TOPS = [f"tops_p{i}" for i in range(5)]

# Ranges of the generated cases. Departures: 2020-01-01 .. 2035-12-31 (TDB).
DEPARTURE_FIRST = dt.date(2020, 1, 1)
DEPARTURE_LAST = dt.date(2035, 12, 31)
# Times of flight, days. A 0.5 N / 1000 kg spacecraft (5e-4 m/s^2) needs longer than a
# Hohmann transfer (Mars 259 d, Venus 146 d): Mars 150-500 d spans the fast opportunities
# to just under two-thirds of the 780-day synodic period (the thesis' best is 491 d);
# Venus 100-400 d spans a fast half-revolution to one and a half revolutions of Venus
# (225-day period) within the 584-day synodic period.
TOF_RANGE_DAYS = {"mars": (150.0, 500.0), "venus": (100.0, 400.0)}

# Cases known to converge and verify with the library defaults (the CI set, --smoke):
# two of the four of seed 1 that converged with the defaults in the first full run
# (CHANGELOG.md), the two that take fewer than 200 iterations. The thesis' 2007
# Earth-Mars case (sec. 3.9) is among the full run's cases but not required: with the
# defaults it ends at the iteration limit (508.0 kg, ||psi|| 3.2e-4).
REFERENCE_CASES = [
    # (name, arrival body, departure epoch (TDB), time of flight in days)
    ("ref_mars_2022-06-01", "mars", "2022-06-01T00:00:00", 493.9),  # c06 of seed 1: 749.50 kg, 167 it
    ("ref_mars_2033-03-13", "mars", "2033-03-13T00:00:00", 306.9),  # c33 of seed 1: 737.50 kg, 115 it
]
THESIS_CASE = ("earth_mars_2007", "mars", "2007-04-10T12:00:00", 348.79)

GRID_PENALTY = [1.0, 10.0, 100.0, 1000.0]
GRID_RADIUS = [0.01, 0.1, 1.0]
# Iteration limit of a grid solve (the defaults keep the library's limit). Grid solves
# that converge mostly take 50-300 iterations (2007 Earth-Mars case: 95-290); 300 keeps
# a full run near an hour on a loaded 2-core machine.
GRID_MAX_ITERATIONS = 300
# Minimum-time solves: latest arrival (days after departure) beyond the case's time of
# flight, more than a Mars synodic period (780 d) so that a late opportunity is inside,
# but short of the time full throttle takes to burn the whole mass (m0 g0 Isp / T: 454 d
# for 1000 kg, 0.5 N, 2000 s); the model has no dry mass, and a minimum-time control,
# full throttle throughout, drives the mass through zero beyond it (measured: solves with
# a 1133-day box ended past 570 days with negative masses). A case whose time of flight
# exceeds that bound gets the box [1 d, its time of flight]: evidence of feasibility only.
MIN_TIME_EXTRA_DAYS = 800.0
MIN_TIME_BURN_FRACTION = 0.9
G0_M_S2 = 9.80665
# The minimum-time problem has several local minima (2007 Earth-Mars case, measured:
# 288.1 d with penalty 10, 312.0 d with the defaults from a coast, 336.0 d from full
# throttle, 423.2 d with penalty 1 and radius 1). The evidence is the shortest verified
# minimum time over these settings x first iterates (full throttle, then a coast) x
# starting times of flight (the case's, then halfway to the box's end); None = the
# library's defaults with the built-in portfolio. Each has the grid's iteration limit.
# It stops at the first one shorter than the case's time of flight (the case is then
# feasible). Why the second start: from a time of flight too short to meet the target,
# the time objective pulled tf down to the box's 1 day and the solve ended locally
# infeasible (EMB-Venus 2025-07-14, 108.2 d; from 258.4 d it converges to 361.5 d).
MIN_TIME_SETTINGS = [None, (10.0, 0.1)]
MIN_TIME_THROTTLES = [1.0, 0.0]
MIN_TIME_STARTS = ["case", "halfway"]


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--cases", type=int, default=40, help="generated cases (default 40)")
    p.add_argument("--seed", type=int, default=1, help="seed of the generated cases (default 1)")
    p.add_argument("--grid", dest="grid", action="store_true", default=True,
                   help="also solve with the penalty x radius grid (default)")
    p.add_argument("--no-grid", dest="grid", action="store_false", help="defaults only")
    p.add_argument("--min-time", dest="min_time", action="store_true", default=True,
                   help="minimum-time solve of each case no setting solved (default)")
    p.add_argument("--no-min-time", dest="min_time", action="store_false")
    p.add_argument("--smoke", action="store_true",
                   help="CI version: the reference cases only, defaults only (implies --cases 0 --no-grid "
                        "--no-min-time, no TOPS)")
    p.add_argument("--jobs", type=int, default=1,
                   help="grid and minimum-time solves run this many at a time (default 1); the defaults' "
                        "solves always run one at a time, as their seconds are the timing figure")
    p.add_argument("--spiral", default=str(ROOT / "build" / "release" / "spiral"), help="spiral executable")
    p.add_argument("--out", default=str(ROOT / "build" / "robustness"), help="output directory")
    p.add_argument("--timeout", type=float, default=600.0, help="seconds per solve (default 600)")
    p.add_argument("--reuse", action="store_true",
                   help="reuse a solution in --out solved from the same config text instead of solving again "
                        "(resumes an interrupted run; wall seconds are then the solver's)")
    p.add_argument("--report-only", action="store_true",
                   help="solve nothing: report the solutions in --out of the same configs (a partial run's "
                        "figures); the others count as not run")
    p.add_argument("--grid-max-iterations", type=int, default=GRID_MAX_ITERATIONS,
                   help=f"[solver] max_iterations of the grid and minimum-time solves (default {GRID_MAX_ITERATIONS})")
    a = p.parse_args(argv)
    if a.cases < 0:
        p.error(f"--cases = {a.cases}: must be non-negative")
    if a.jobs < 1:
        p.error(f"--jobs = {a.jobs}: must be at least 1")
    if a.grid_max_iterations < 1:
        p.error(f"--grid-max-iterations = {a.grid_max_iterations}: must be at least 1")
    if not a.timeout > 0:
        p.error(f"--timeout = {a.timeout}: must be positive")
    if a.smoke:
        a.cases, a.grid, a.min_time = 0, False, False
    if not os.access(a.spiral, os.X_OK):
        p.error(f"--spiral = {a.spiral}: not an executable (build with cmake --build --preset release)")
    return a


# ------------------------------------------------------------------------------------
# Cases and configs


def generate_cases(n, seed):
    """n cases, alternately Mars and Venus; per target, departures and times of flight
    stratified over their ranges (one draw per stratum, strata of the two paired at
    random), so that any n spreads over the whole window."""
    rng = random.Random(seed)
    targets = ["mars" if i % 2 == 0 else "venus" for i in range(n)]
    span_days = (DEPARTURE_LAST - DEPARTURE_FIRST).days
    cases = []
    for target in ("mars", "venus"):
        m = targets.count(target)
        tof_strata = list(range(m))
        rng.shuffle(tof_strata)
        lo, hi = TOF_RANGE_DAYS[target]
        for j in range(m):
            dep = DEPARTURE_FIRST + dt.timedelta(days=math.floor((j + rng.random()) / m * span_days))
            tof = round(lo + (tof_strata[j] + rng.random()) / m * (hi - lo), 1)
            cases.append((target, dep.isoformat() + "T00:00:00", tof))
    cases.sort(key=lambda c: c[1])
    return [{"name": f"c{i:02d}_{t}_{d[:10]}", "arrival": t, "departure": d, "tof_days": tof,
             "kind": "generated"} for i, (t, d, tof) in enumerate(cases)]


def strip_solver(text):
    """The config without its [solver] table (and [solver.*] sub-tables)."""
    out, skip = [], False
    for line in text.splitlines(keepends=True):
        m = re.match(r"\s*\[\s*([A-Za-z0-9_.\"]+)\s*\]", line)
        if m and not line.lstrip().startswith("[["):
            skip = m.group(1).split(".")[0].strip('"') == "solver"
        if not skip:
            out.append(line)
    # Drop the comment block that introduced [solver] in the template.
    return re.sub(r"(\n#[^\n]*)+\n*$", "\n", "".join(out)).rstrip() + "\n"


def rendezvous_config(case, template):
    """The template with the arrival body, departure date and time of flight replaced,
    as a user would edit it."""
    text = strip_solver(template)
    subs = [
        (r'(?m)^name = .*$', f'name = "{case["name"]}"'),
        (r'(?m)^departure_epoch = .*$', f'departure_epoch = "{case["departure"]}"'),
        (r'(?m)^tof_days = .*$', f'tof_days = {case["tof_days"]}'),
        (r'(?ms)^(\[arrival\]\s*\nbody = )"[a-z]+"', rf'\1"{case["arrival"]}"'),
    ]
    for pat, rep in subs:
        text, n = re.subn(pat, rep, text, count=1)
        if n != 1:
            raise SystemExit(f"robustness.py: {TEMPLATE}: no line matches {pat!r}")
    header = (f"# Robustness case {case['name']}: EMB -> {case['arrival']}, departure {case['departure']} TDB, "
              f"{case['tof_days']} days; written from {TEMPLATE.name}, library solver defaults.\n")
    return header + re.sub(r"\A(#[^\n]*\n)+", "", text)


def with_solver(text, penalty, radius, max_iterations):
    """The config with a [solver] table: penalty and radius (None: the library's, with
    its built-in portfolio) and the iteration limit. A grid point is one setting, so it
    has no portfolio."""
    opts = (f"penalty = {penalty}\ntrust_region_initial = {radius}\n" if penalty is not None else "")
    single = "\n[portfolio]\nenabled = false\n" if penalty is not None else ""
    return strip_solver(text) + f"\n[solver]\n{opts}max_iterations = {max_iterations}\n{single}"


def number(text, key):
    """The number `key = <number>` of a config text (first occurrence)."""
    m = re.search(rf"(?m)^{key}\s*=\s*([0-9.eE+-]+)", text)
    if not m:
        raise SystemExit(f"robustness.py: no '{key} = <number>' in a case config")
    return float(m.group(1))


def min_time_config(text, tof_max_days, throttle, start_days=None):
    """The case with [transfer] objective = "time" (t0 fixed, tf free up to tof_max_days),
    started at start_days (None: the case's tof_days)."""
    text = strip_solver(text)
    if start_days is not None:
        text = re.sub(r"(?m)^tof_days = .*$", f"tof_days = {start_days}", text, count=1)
    text = re.sub(r"(?m)^(tof_days = .*)$", rf'\1\nobjective = "time"\ntof_max_days = {tof_max_days}', text,
                  count=1)
    return re.sub(r"(?m)^throttle = .*$", f"throttle = {throttle}", text, count=1)


# ------------------------------------------------------------------------------------
# Solving


def run(cmd, timeout):
    t = time.monotonic()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        return p.returncode, p.stdout + p.stderr, time.monotonic() - t
    except subprocess.TimeoutExpired:
        return None, "timeout", time.monotonic() - t


def reusable(cfg_path, out_path):
    """The solution in out_path, if it was solved from the config now in cfg_path."""
    try:
        j = json.loads(out_path.read_text())
        return j if j.get("config") == cfg_path.read_text() else None
    except (OSError, ValueError):
        return None


NOT_RUN = "not run"


def solve(spiral, cfg_path, out_path, timeout, reuse=False, report_only=False):
    """One `spiral solve` (or, with reuse, the earlier solution of the same config) and,
    when it converged, `spiral verify`. Returns a record. With report_only, a config
    without an earlier solution is not solved (termination "not run")."""
    j = reusable(cfg_path, out_path) if reuse or report_only else None
    if j is None and report_only:
        return {"config": str(cfg_path), "solution": None, "exit": None, "wall_seconds": None, "converged": False,
                "verified": False, "final_mass_kg": None, "iterations": None, "seconds": None,
                "termination": NOT_RUN, "tof_days": None}
    if j is not None:
        converged = j.get("summary", {}).get("termination") == "converged"
        rc, log, wall = (0 if converged else 1), "", j.get("summary", {}).get("total_seconds", 0.0)
    else:
        out_path.unlink(missing_ok=True)
        rc, log, wall = run([spiral, "solve", str(cfg_path), "-o", str(out_path), "--quiet"], timeout)
    r = {"config": str(cfg_path), "solution": str(out_path), "exit": rc, "wall_seconds": round(wall, 3),
         "converged": False, "verified": False, "final_mass_kg": None, "iterations": None, "seconds": None,
         "termination": "timeout" if rc is None else None, "tof_days": None}
    if out_path.exists():
        j = json.loads(out_path.read_text())
        s = j.get("summary", {})
        # With a portfolio the time is its wall time (every attempt, run concurrently).
        pf = j.get("portfolio")
        r.update(final_mass_kg=j.get("final_mass_kg"), iterations=s.get("iterations"),
                 seconds=pf["wall_seconds"] if pf else s.get("total_seconds"), termination=s.get("termination"),
                 tof_days=j.get("tof_days"), kept=pf["kept"] if pf else None)
        r["converged"] = rc == 0 and s.get("termination") == "converged"
    elif rc is not None:
        r["termination"] = "error: " + log.strip().splitlines()[-1][:120] if log.strip() else f"exit {rc}"
    if r["converged"]:
        vrc, vlog, _ = run([spiral, "verify", str(out_path)], timeout)
        r["verified"] = vrc == 0
        m = re.search(r"terminal miss: position ([0-9.eE+-]+) km, velocity ([0-9.eE+-]+) mm/s", vlog)
        if m:
            r["verify_miss_km"], r["verify_miss_mms"] = float(m.group(1)), float(m.group(2))
    return r


def status(r):
    if r is None:
        return "-"
    if r["converged"]:
        kept = r.get("kept")
        ok = "ok" if not kept or kept == "solver" else f"ok ({kept})"
        return ok if r["verified"] else "conv/NOT-VERIFIED"
    t = r["termination"] or "?"
    return {"iteration_limit": "iter-limit", "timeout": "timeout"}.get(t, t[:18])


# ------------------------------------------------------------------------------------


def main(argv):
    a = parse_args(argv)
    out = Path(a.out)
    (out / "configs").mkdir(parents=True, exist_ok=True)
    (out / "solutions").mkdir(parents=True, exist_ok=True)
    template = TEMPLATE.read_text()

    cases = []
    if not a.smoke:
        n, t, d, tof = THESIS_CASE
        cases.append(dict(name=n, arrival=t, departure=d, tof_days=tof, kind="thesis"))
    cases += generate_cases(a.cases, a.seed)
    # Reference cases must converge with the defaults; one that is also a generated case
    # (seed 1) is solved once.
    for (n, t, d, tof) in REFERENCE_CASES:
        same = [c for c in cases if (c["arrival"], c["departure"], c["tof_days"]) == (t, d, tof)]
        if same:
            same[0]["reference"] = True
        else:
            cases.insert(0, dict(name=n, arrival=t, departure=d, tof_days=tof, kind="reference", reference=True))
    skipped = []
    for c in cases:
        c["text"] = rendezvous_config(c, template)
    if not a.smoke:
        for name in TOPS:
            path = ROOT / "configs" / f"{name}.toml"
            if path.exists():
                # The TOPS optima are published (indirect solutions): feasible by evidence.
                cases.append(dict(name=name, arrival="tops", departure="-", tof_days=None, kind="tops",
                                  text=strip_solver(path.read_text())))
            else:
                skipped.append(name)

    def cfg(case, tag, text):
        p = out / "configs" / f"{case['name']}{tag}.toml"
        if not (p.exists() and p.read_text() == text):  # an unchanged config is left alone (--reuse)
            p.write_text(text)
        return p

    def sol(case, tag):
        return out / "solutions" / f"{case['name']}{tag}.json"

    print(f"robustness: {len(cases)} cases (seed {a.seed}, {a.cases} generated), grid "
          f"{'on' if a.grid else 'off'}, spiral {a.spiral}, out {out}", flush=True)
    for name in skipped:
        print(f"  {name}: skipped (config absent)")

    # Defaults, one at a time.
    for c in cases:
        c["defaults"] = solve(a.spiral, cfg(c, "", c["text"]), sol(c, ""), a.timeout, a.reuse, a.report_only)
        r = c["defaults"]
        print(f"  defaults {c['name']:<24} {status(r):<18} "
              f"{(r['final_mass_kg'] or float('nan')):9.3f} kg {r['iterations'] or 0:5d} it "
              f"{(r['seconds'] or r['wall_seconds'] or 0.0):8.2f} s", flush=True)

    # Grid and minimum-time solves. The figures of the defaults need the grid on the cases
    # the defaults solved (the shortfall) and the minimum time of the others (the evidence
    # of infeasibility), so these run first; the rest of the grid (the best mass of the
    # other cases) last.
    def grid_job(c, pen, rad):
        tag = f"_p{pen:g}_r{rad:g}"
        text = with_solver(c["text"], pen, rad, a.grid_max_iterations)
        return c, (pen, rad), solve(a.spiral, cfg(c, tag, text), sol(c, tag), a.timeout, a.reuse, a.report_only)

    done = [0]
    total = len(cases) * len(GRID_PENALTY) * len(GRID_RADIUS) if a.grid else 0

    def run_grid(subset):
        jobs = [(c, p, r) for c in subset for p in GRID_PENALTY for r in GRID_RADIUS]
        with concurrent.futures.ThreadPoolExecutor(a.jobs) as ex:
            for c, key, r in ex.map(lambda j: grid_job(*j), jobs):
                c["grid"][key] = r
                done[0] += 1
                if done[0] % len(GRID_RADIUS) == 0:
                    print(f"  grid {done[0]}/{total} ({c['name']})", flush=True)

    def defaults_ok(c):
        return c["defaults"]["converged"] and c["defaults"]["verified"]

    def verified_masses(c):
        rs = [c["defaults"]] + list(c["grid"].values())
        return [r["final_mass_kg"] for r in rs if r["converged"] and r["verified"]]

    def min_time_job(c):
        burn_days = (number(c["text"], "mass_kg") * G0_M_S2 * number(c["text"], "isp_s") /
                     number(c["text"], "thrust_n") / 86400.0)
        tof_max = round(max(c["tof_days"], min(c["tof_days"] + MIN_TIME_EXTRA_DAYS,
                                               MIN_TIME_BURN_FRACTION * burn_days)), 1)
        best = None
        for start, setting, throttle in ((st, se, th) for st in MIN_TIME_STARTS for se in MIN_TIME_SETTINGS
                                         for th in MIN_TIME_THROTTLES):
            pen, rad = setting or (None, None)
            start_days = None if start == "case" else round(0.5 * (c["tof_days"] + tof_max), 1)
            text = with_solver(min_time_config(c["text"], tof_max, throttle, start_days), pen, rad,
                               a.grid_max_iterations)
            tag = (f"_mintime_u{throttle:g}" + (f"_p{pen:g}_r{rad:g}" if setting else "") +
                   (f"_from{start_days:g}" if start_days is not None else ""))
            r = solve(a.spiral, cfg(c, tag, text), sol(c, tag), a.timeout, a.reuse, a.report_only)
            r["start_throttle"], r["setting"], r["tof_max_days"] = throttle, setting, tof_max
            ok = r["converged"] and r["verified"]
            if best is None or (ok and not (best["converged"] and best["verified"])) or (
                    ok and r["tof_days"] < best["tof_days"]):
                best = r
            if ok and r["tof_days"] <= c["tof_days"]:
                return c, best
        return c, best

    for c in cases:
        c["grid"], c["min_time"] = {}, None
    if a.grid:
        run_grid([c for c in cases if defaults_ok(c)])
    if a.min_time:
        todo = [c for c in cases if c["kind"] in ("generated", "thesis") and not defaults_ok(c)]
        with concurrent.futures.ThreadPoolExecutor(a.jobs) as ex:
            for c, r in ex.map(min_time_job, todo):
                c["min_time"] = r
                print(f"  min-time {c['name']:<24} {status(r):<18} tof {r['tof_days'] or float('nan'):8.2f} d "
                      f"(box {r.get('tof_max_days', 0.0):.1f} d)", flush=True)
    if a.grid:
        run_grid([c for c in cases if not defaults_ok(c)])

    # Classification and table.
    rows = []
    for c in cases:
        d = c["defaults"]
        masses = verified_masses(c)
        best = max(masses) if masses else None
        best_setting = None
        if best is not None:
            if d["converged"] and d["verified"] and d["final_mass_kg"] == best:
                best_setting = "defaults"
            else:
                best_setting = next(f"p{k[0]:g}/r{k[1]:g}" for k, r in c["grid"].items()
                                    if r["converged"] and r["verified"] and r["final_mass_kg"] == best)
        mt = c["min_time"]
        min_tof = mt["tof_days"] if mt and mt["converged"] and mt["verified"] else None
        if best is not None:
            cls, why = "feasible", "solved"
            if min_tof is not None and min_tof > c["tof_days"]:
                why += f" (local minimum time {min_tof:.1f} d)"
        elif c["kind"] == "tops":
            cls, why = "feasible", "published optimum"
        elif min_tof is not None and min_tof > c["tof_days"]:
            cls, why = "infeasible", f"min tof {min_tof:.1f} d"
        elif min_tof is not None:
            cls, why = "feasible", f"min tof {min_tof:.1f} d"
        else:
            cls, why = "unknown", "no evidence"
        ok = d["converged"] and d["verified"]
        shortfall = (best - d["final_mass_kg"]) / best * 100.0 if ok and best else None
        rows.append(dict(case=c["name"], kind=c["kind"], reference=c.get("reference", False),
                         arrival=c["arrival"], departure=c["departure"],
                         tof_days=c["tof_days"], cls=cls, evidence=why, defaults_status=status(d),
                         defaults_converged=d["converged"], defaults_verified=d["verified"],
                         defaults_mass_kg=d["final_mass_kg"], defaults_iterations=d["iterations"],
                         defaults_seconds=d["seconds"], defaults_wall_seconds=d["wall_seconds"],
                         best_mass_kg=best, best_setting=best_setting, shortfall_pct=shortfall,
                         grid_converged=sum(r["converged"] and r["verified"] for r in c["grid"].values()),
                         grid_solves=sum(r["termination"] != NOT_RUN for r in c["grid"].values()),
                         min_tof_days=min_tof,
                         min_time_status=status(mt) if mt else None))

    def f(v, fmt, width):
        return format(v, fmt) if v is not None else "-".rjust(width)

    print()
    print(f"{'case':<24} {'dep':<10} {'tof d':>6} {'class':<10} {'defaults':<18} {'mass kg':>9} {'it':>5} "
          f"{'s':>7} {'best kg':>9} {'by':<10} {'short%':>7} {'grid':>5}  evidence")
    for r in rows:
        print(f"{r['case']:<24} {r['departure'][:10]:<10} {f(r['tof_days'], '6.1f', 6)} {r['cls']:<10} "
              f"{r['defaults_status']:<18} {f(r['defaults_mass_kg'], '9.3f', 9)} "
              f"{f(r['defaults_iterations'], '5d', 5)} {f(r['defaults_seconds'], '7.2f', 7)} "
              f"{f(r['best_mass_kg'], '9.3f', 9)} {(r['best_setting'] or '-'):<10} "
              f"{f(r['shortfall_pct'], '7.3f', 7)} {r['grid_converged']:>2}/{r['grid_solves']:<2}  {r['evidence']}")

    counted = [r for r in rows if r["cls"] != "infeasible"]
    conv = [r for r in counted if r["defaults_converged"] and r["defaults_verified"]]
    shorts = [r["shortfall_pct"] for r in conv if r["shortfall_pct"] is not None]
    times_conv = [r["defaults_seconds"] for r in conv if r["defaults_seconds"] is not None]
    times_all = [r["defaults_seconds"] if r["defaults_seconds"] is not None else r["defaults_wall_seconds"]
                 for r in rows if r["defaults_status"] != NOT_RUN]
    ncls = {k: sum(r["cls"] == k for r in rows) for k in ("feasible", "infeasible", "unknown")}
    summary = {
        "cases": len(rows), "seed": a.seed, "generated": a.cases, "grid": a.grid,
        "feasible": ncls["feasible"], "infeasible": ncls["infeasible"], "unknown": ncls["unknown"],
        "defaults_converged": len(conv), "counted": len(counted),
        "convergence_rate_pct": 100.0 * len(conv) / len(counted) if counted else None,
        "shortfall_median_pct": statistics.median(shorts) if shorts else None,
        "shortfall_max_pct": max(shorts) if shorts else None,
        "median_seconds_converged": statistics.median(times_conv) if times_conv else None,
        "median_seconds_all": statistics.median(times_all) if times_all else None,
        "tops_skipped": skipped,
    }
    print()
    print(f"cases {summary['cases']}: feasible {ncls['feasible']}, infeasible {ncls['infeasible']} "
          f"(minimum time longer than the time of flight), unknown {ncls['unknown']}")
    rate = summary["convergence_rate_pct"]
    print(f"defaults: converged and verified {len(conv)} of {len(counted)} feasible-or-unknown cases "
          f"= {f(rate, '.1f', 1)} % (target >= 95 %)")
    print(f"defaults: mass shortfall against the best verified mass, median {f(summary['shortfall_median_pct'], '.3f', 1)} %, "
          f"max {f(summary['shortfall_max_pct'], '.3f', 1)} % over {len(shorts)} cases (targets <= 0.1 %, <= 1 %)")
    print(f"defaults: median solve time {f(summary['median_seconds_converged'], '.2f', 1)} s over the converged cases, "
          f"{f(summary['median_seconds_all'], '.2f', 1)} s over all")

    def raw(c):
        d = {k: v for k, v in c.items() if k not in ("text", "grid")}
        d["grid"] = {f"penalty={k[0]:g},trust_region_initial={k[1]:g}": r for k, r in c["grid"].items()}
        return d

    (out / "results.json").write_text(json.dumps({"summary": summary, "cases": rows,
                                                   "raw": [raw(c) for c in cases]},
                                                  indent=1, default=str))
    with open(out / "results.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0].keys()) if rows else ["case"])
        w.writeheader()
        w.writerows(rows)
    print(f"results: {out / 'results.json'}, {out / 'results.csv'}")

    failed = [r["case"] for r in rows if r["reference"] and not (r["defaults_converged"] and r["defaults_verified"])]
    if a.smoke and not rows:
        print("FAIL: no reference cases")
        return 1
    if failed:
        print(f"FAIL: reference case(s) known to converge with the defaults did not converge and verify: "
              f"{', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
