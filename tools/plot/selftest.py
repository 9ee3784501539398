#!/usr/bin/env python3
"""Self-test of the plotting scripts on synthetic inputs.

    selftest.py [--keep DIR] [--stages N]

Writes a synthetic many-revolution solution (format spiral-manyrev-solution),
a synthetic rendezvous solution (spiral-solution) and a synthetic search archive
(SQLite, schema version 1) into a temporary directory (or DIR with --keep),
runs plot_manyrev.py, plot_rendezvous.py, plot_crtbp.py (on a synthetic CRTBP
solution) and plot_search.py on them with the Agg
backend, and checks that every PNG exists, is non-empty and is a PNG. Also
checks exit status 2 for a missing file, malformed JSON, a file of the other
format and a file that is not an archive. Prints one line per check; exit
status 0 if all pass, 1 otherwise.

Uses only the standard library itself (the scripts need numpy and matplotlib).
"""

import argparse
import json
import math
import os
import sqlite3
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
MU_EARTH = 398600.4418
MU_SUN = 1.32712440018e11
AU_KM = 149597870.7
DAY_S = 86400.0
G0 = 9.80665


def rotate(x, raan, inc, argp):
    """Perifocal to inertial (3-1-3 rotation)."""
    cO, sO, ci, si, cw, sw = (math.cos(raan), math.sin(raan), math.cos(inc), math.sin(inc), math.cos(argp),
                              math.sin(argp))
    m = ((cO * cw - sO * sw * ci, -cO * sw - sO * cw * ci, sO * si),
         (sO * cw + cO * sw * ci, -sO * sw + cO * cw * ci, -cO * si),
         (sw * si, cw * si, ci))
    return [m[i][0] * x[0] + m[i][1] * x[1] + m[i][2] * x[2] for i in range(3)]


def manyrev_solution(revolutions=100.5, spr=24, stages=None):
    """A GTO-to-GEO-like spiral: elements change smoothly, thrust near the apses
    early and ever shorter arcs later. Not a solution of any dynamics."""
    n = stages if stages else int(round(revolutions * spr))
    revolutions = n / spr
    thrust_n, isp, m0 = 0.35, 1800.0, 1200.0
    mdot = thrust_n / (isp * G0) * min(1.0, 10812.0 / n)  # keeps the mass positive for long ones
    tau, t_days, mass, r_km, v_kms, throttle, alpha, beta = [], [], [], [], [], [], [], []
    t, m = 0.0, m0

    def state(k):
        f = k / n
        nu = 2 * math.pi * k / spr
        rp = 6563.0 + (42165.0 - 6563.0) * f ** 0.8
        ra = 42165.0 + 30000.0 * math.sin(math.pi * f) ** 2 * (1 - f) + (42165.0 - 42165.0) * f
        a, e = 0.5 * (rp + ra), (ra - rp) / (ra + rp)
        p = a * (1 - e * e)
        inc = math.radians(28.5) * (1 - f) ** 1.5
        argp = math.radians(180.0) + 0.3 * f
        rr = p / (1 + e * math.cos(nu))
        vs = math.sqrt(MU_EARTH / p)
        r = rotate([rr * math.cos(nu), rr * math.sin(nu), 0.0], 0.0, inc, argp)
        v = rotate([-vs * math.sin(nu), vs * (e + math.cos(nu)), 0.0], 0.0, inc, argp)
        return nu, r, v, p, e

    prev = state(0)
    for k in range(n + 1):
        nu, r, v, p, e = prev
        tau.append(nu)
        t_days.append(t / DAY_S)
        mass.append(m)
        r_km.append(r)
        v_kms.append(v)
        if k == n:
            break
        nxt = state(k + 1)
        numid = 0.5 * (nu + nxt[0])
        pm, em = 0.5 * (p + nxt[3]), 0.5 * (e + nxt[4])
        rmid = pm / (1 + em * math.cos(numid))
        dt = (nxt[0] - nu) * rmid * rmid / math.sqrt(MU_EARTH * pm)
        c = math.cos(numid)
        width = 0.3 + 0.6 * (k / n)
        u = 1.0 if abs(c) > width else (0.3 if abs(c) > width - 0.05 else 0.0)
        throttle.append(u)
        alpha.append(0.0)
        beta.append(-0.4 * c)
        t += dt
        m -= mdot * u * dt
        prev = nxt
    return {
        "format": "spiral-manyrev-solution", "version": 1,
        "problem": {"name": "selftest_gto_geo", "state": "mee", "anomaly": "true", "revolutions": revolutions,
                    "stages_per_revolution": spr, "stages": n, "mass_kg": m0, "thrust_n": thrust_n, "isp_s": isp,
                    "mu_earth_km3s2": MU_EARTH, "extra_field": [1, 2, 3]},
        "trajectory": {"tau": tau, "t_days": t_days, "mass_kg": mass, "r_km": r_km, "v_kms": v_kms,
                       "throttle": throttle, "alpha_rad": alpha, "beta_rad": beta},
        "final_mass_kg": mass[-1], "propellant_kg": m0 - mass[-1], "tof_days": t_days[-1], "constraint_norm": 1e-9,
        "summary": {"termination": "converged", "iterations": 1},
    }


def rendezvous_solution(stages=40, tof=350.0):
    """An Earth-to-Mars-like spiral with thrust, coast, thrust arcs."""
    r0, r1 = AU_KM, 1.52 * AU_KM
    th0, w = 3.5, 1.3 * math.pi / (tof * DAY_S)
    rows = []
    for k in range(stages + 1):
        t = k * tof / stages * DAY_S
        f = t / (tof * DAY_S)
        rr = r0 + (r1 - r0) * f
        th = th0 + w * t
        rdot = (r1 - r0) / (tof * DAY_S)
        row = {"k": k, "t_days": t / DAY_S, "epoch_jd_tdb": 2454201.0 + t / DAY_S,
               "r_km": [rr * math.cos(th), rr * math.sin(th), 1e5 * f],
               "v_kms": [rdot * math.cos(th) - rr * w * math.sin(th), rdot * math.sin(th) + rr * w * math.cos(th), 0.0],
               "mass_kg": 1000.0 - 400.0 * f}
        if k < stages:
            row.update({"throttle": 1.0 if (f < 0.35 or f > 0.75) else (0.4 if f < 0.4 else 0.0),
                        "yaw_rad": 0.3 if f < 0.5 else -2.5, "pitch_rad": 0.05})
        rows.append(row)

    def circ(rr, th):
        vc = math.sqrt(MU_SUN / rr)
        return [rr * math.cos(th), rr * math.sin(th), 0.0, -vc * math.sin(th), vc * math.cos(th), 0.0]

    return {
        "format": "spiral-solution", "format_version": 1,
        "problem": {"kind": "rendezvous", "departure_body": "earth", "arrival_body": "mars"},
        "constants": {"mu_sun_km3s2": MU_SUN, "g0_m_s2": G0, "au_km": AU_KM, "day_s": DAY_S},
        "spacecraft": {"mass_kg": 1000.0, "thrust_n": 0.5, "isp_s": 2000.0},
        "departure": {"epoch_jd_tdb": 2454201.0, "epoch": "2007-04-10T12:00:00.000", "state_km": circ(r0, th0)},
        "arrival": {"epoch_jd_tdb": 2454201.0 + tof, "epoch": "2008-03-25T12:00:00.000",
                    "target_state_km": circ(r1, th0 + w * tof * DAY_S)},
        "tof_days": tof, "stages": stages, "steps_per_stage": 1, "trajectory": rows,
        "final_mass_kg": rows[-1]["mass_kg"], "constraint_norm": 1e-9,
        "summary": {"termination": "converged", "iterations": 1},
    }


# archive/src/archive.cpp, kSchemaSql (schema version 1), constraints omitted.
ARCHIVE_SCHEMA = """
CREATE TABLE meta (key TEXT PRIMARY KEY NOT NULL, value TEXT NOT NULL);
CREATE TABLE runs (id INTEGER PRIMARY KEY AUTOINCREMENT, config_text TEXT NOT NULL, seed INTEGER NOT NULL,
  program_version TEXT NOT NULL, started_at TEXT NOT NULL, ended_at TEXT, status TEXT NOT NULL,
  hostname TEXT NOT NULL, pid INTEGER NOT NULL, notes TEXT NOT NULL DEFAULT '');
CREATE TABLE solutions (id INTEGER PRIMARY KEY AUTOINCREMENT, run_id INTEGER NOT NULL REFERENCES runs(id),
  hop INTEGER NOT NULL, wall_time_s REAL NOT NULL, objective REAL NOT NULL, final_mass_kg REAL NOT NULL,
  t0_jd REAL NOT NULL, tf_jd REAL NOT NULL, tof_days REAL NOT NULL, constraint_norm REAL NOT NULL,
  ddp_iterations INTEGER NOT NULL, solve_time_s REAL NOT NULL, perturbation TEXT NOT NULL,
  synodic_hop INTEGER NOT NULL, parent_id INTEGER REFERENCES solutions(id), created_at TEXT NOT NULL,
  solution_json TEXT NOT NULL);
"""


def write_archive(path, solution_json):
    db = sqlite3.connect(path)
    db.executescript(ARCHIVE_SCHEMA)
    db.execute("INSERT INTO meta VALUES ('application', 'spiral'), ('schema_version', '1'), "
               "('created_at', '2026-01-01T00:00:00Z')")
    for run, seed in ((1, 1), (2, 7)):
        db.execute("INSERT INTO runs (id, config_text, seed, program_version, started_at, ended_at, status, "
                   "hostname, pid) VALUES (?, '', ?, 'selftest', '2026-01-01T00:00:00Z', NULL, 'finished', "
                   "'host', 1)", (run, seed))
        best = 0.0
        for hop in range(30):
            x = (hop * 7919 + seed * 104729) % 1000 / 1000.0
            mass = 600.0 + 150.0 * x * (1 - math.exp(-hop / 8.0))
            t0 = 2454101.5 + 1400.0 * ((x * 3.7 + 0.13 * hop) % 1.0)
            tof = 150.0 + 450.0 * ((x * 5.3) % 1.0)
            best = max(best, mass)
            db.execute("INSERT INTO solutions (run_id, hop, wall_time_s, objective, final_mass_kg, t0_jd, tf_jd, "
                       "tof_days, constraint_norm, ddp_iterations, solve_time_s, perturbation, synodic_hop, "
                       "parent_id, created_at, solution_json) VALUES (?, ?, ?, ?, ?, ?, ?, ?, 1e-9, 100, 1.0, "
                       "'pareto', ?, NULL, '2026-01-01T00:00:00Z', ?)",
                       (run, hop, 2.0 * hop + x, -mass / 1000.0, mass, t0, t0 + tof, tof, int(hop % 9 == 4),
                        solution_json))
    db.commit()
    db.close()


def write_islands_archive(path, solution_json):
    """A schema-3 archive (with solutions.rank) of one run of three MPI islands."""
    write_archive(path, solution_json)
    db = sqlite3.connect(path)
    db.execute("ALTER TABLE solutions ADD COLUMN duplicates INTEGER NOT NULL DEFAULT 0")
    db.execute("ALTER TABLE solutions ADD COLUMN rank INTEGER NOT NULL DEFAULT 0")
    db.execute("UPDATE solutions SET rank = hop % 3, run_id = 1")
    db.execute("DELETE FROM runs WHERE id = 2")
    db.execute("UPDATE meta SET value = '3' WHERE key = 'schema_version'")
    db.commit()
    db.close()


class Checker:
    def __init__(self, env):
        self.env = env
        self.failures = 0

    def ok(self, cond, what):
        print("%s %s" % ("ok  " if cond else "FAIL", what))
        if not cond:
            self.failures += 1
        return cond

    def run(self, script, args):
        t = time.time()
        p = subprocess.run([sys.executable, os.path.join(HERE, script)] + args, env=self.env,
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, universal_newlines=True)
        return p, time.time() - t

    def expect_pngs(self, script, args, pngs):
        p, dt = self.run(script, args)
        if not self.ok(p.returncode == 0, "%s %s exits 0 (%.1f s)" % (script, " ".join(args), dt)):
            sys.stdout.write(p.stdout + p.stderr)
            return
        for f in pngs:
            good = os.path.isfile(f) and os.path.getsize(f) > 0
            if good:
                with open(f, "rb") as fh:
                    good = fh.read(8) == b"\x89PNG\r\n\x1a\n"
            self.ok(good, "%s is a non-empty PNG" % f)

    def expect_error(self, script, args, what):
        p, _ = self.run(script, args)
        self.ok(p.returncode == 2 and p.stderr.strip() != "" and "Traceback" not in p.stderr,
                "%s %s: exit 2 with a message (got %d: %s)" % (script, what, p.returncode,
                                                                 p.stderr.strip().splitlines()[-1:] or ""))


def crtbp_solution(stages=60):
    """A loop about the Moon in the synodic frame with thrust on the first and last
    quarter. Not a solution of any dynamics."""
    mu = 0.012004715741012
    rows = []
    for k in range(stages + 1):
        a = 2 * math.pi * k / stages
        x = [1.0 - mu + 0.2 * math.cos(a), -0.3 * math.sin(a), 0.01 * math.sin(a),
             -0.2 * math.sin(a), -0.3 * math.cos(a), 0.01 * math.cos(a)]
        row = {"k": k, "t_days": 17.5 * k / stages, "x": x, "mass_kg": 2000.0 - 0.1 * k}
        if k < stages:
            on = k < stages // 4 or k >= 3 * stages // 4
            row.update({"throttle": 1.0 if on else 0.0, "yaw_rad": 0.3, "pitch_rad": 0.1})
        rows.append(row)
    return {"format": "spiral-crtbp-solution", "format_version": 1, "problem": {"kind": "crtbp", "name": "synthetic"},
            "constants": {"mu": mu, "length_km": 384747.962856037, "time_s": 375727.551633535},
            "spacecraft": {"mass_kg": 2000.0, "thrust_n": 0.25, "isp_s": 1950.0},
            "path": {"earth_distance_min_km": 0.0, "moon_distance_min_km": 70000.0, "weight": 1000.0},
            "trajectory": rows, "final_mass_kg": rows[-1]["mass_kg"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--keep", metavar="DIR", help="write the inputs and PNGs to DIR and keep them")
    ap.add_argument("--stages", type=int, default=2412, help="stages of the synthetic many-rev solution")
    args = ap.parse_args()

    tmp = None
    if args.keep:
        d = args.keep
        os.makedirs(d, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="spiral-plot-selftest-")
        d = tmp.name
    env = dict(os.environ, MPLBACKEND="Agg", MPLCONFIGDIR=os.path.join(d, "mplconfig"))
    env.pop("DISPLAY", None)
    c = Checker(env)

    mr = os.path.join(d, "manyrev.json")
    ec = os.path.join(d, "eclipsed.json")
    rz = os.path.join(d, "rendezvous.json")
    db = os.path.join(d, "search.db")
    bad = os.path.join(d, "malformed.json")
    with open(mr, "w") as f:
        json.dump(manyrev_solution(stages=args.stages), f)
    # With the eclipse model (ch. 5): a sunlight fraction per stage boundary and forced
    # coasts on a refined mesh.
    es = manyrev_solution(revolutions=10.0, spr=24)
    nst = len(es["trajectory"]["throttle"])
    es["trajectory"]["sunlight"] = [0.0 if math.cos(tau) < -0.6 else 1.0 for tau in es["trajectory"]["tau"]]
    es["trajectory"]["forced_coast"] = [1 if math.cos(tau) < -0.6 else 0 for tau in es["trajectory"]["tau"][:nst]]
    es["problem"]["mesh"] = "refined"
    # Beta angles and eclipse events (sec. 6.2): the eclipse map.
    ntau = len(es["trajectory"]["tau"])
    es["trajectory"]["beta_deg"] = [-30.0 + 60.0 * k / (ntau - 1) for k in range(ntau)]
    es["eclipses"] = [{"first_stage": ntau // 2, "t_days": 1.0, "radius_km": 20000.0, "beta_deg": 0.0,
                       "cylinder": True, "cylinder_passage_min": 60.0},
                      {"first_stage": ntau // 3, "t_days": 0.5, "radius_km": 15000.0, "beta_deg": -10.0,
                       "cylinder": False, "cylinder_passage_min": 0.0}]
    with open(ec, "w") as f:
        json.dump(es, f)
    rz_sol = rendezvous_solution()
    with open(rz, "w") as f:
        json.dump(rz_sol, f, indent=1)
    with open(bad, "w") as f:
        f.write('{"format": "spiral-manyrev-solution", "trajectory": [1, 2,')
    cr = os.path.join(d, "crtbp.json")
    with open(cr, "w") as f:
        json.dump(crtbp_solution(), f)
    if os.path.exists(db):
        os.remove(db)
    write_archive(db, json.dumps(rz_sol))

    c.expect_pngs("plot_manyrev.py", [mr], [os.path.join(d, "manyrev_%s.png" % k)
                                            for k in ("projection", "elements", "thrust")])
    c.expect_pngs("plot_manyrev.py", [ec], [os.path.join(d, "eclipsed_%s.png" % k)
                                            for k in ("projection", "elements", "thrust", "eclipses", "eclipse_map")])
    # A trade-off plot of two solutions (a sweep of revolutions).
    c.expect_pngs("plot_tradeoff.py", [mr, ec, "-o", os.path.join(d, "tradeoff.png")], [os.path.join(d, "tradeoff.png")])
    c.expect_error("plot_tradeoff.py", [rz, "-o", os.path.join(d, "bad_tradeoff.png")], "on a rendezvous solution")
    pre = os.path.join(d, "mr_threshold")
    c.expect_pngs("plot_manyrev.py", [mr, "-o", pre, "--thrust-threshold", "0.2", "--zoom-revs", "2"],
                  [pre + "_%s.png" % k for k in ("projection", "elements", "thrust")])
    c.expect_pngs("plot_rendezvous.py", [rz], [os.path.join(d, "rendezvous_%s.png" % k)
                                               for k in ("trajectory", "thrust")])
    c.expect_pngs("plot_crtbp.py", [cr], [os.path.join(d, "crtbp_%s.png" % k) for k in ("trajectory", "moon", "thrust")])
    # Angles in the synodic frame ("control": "synodic"): drawn along
    # cos(pitch) [cos(yaw) x + sin(yaw) y] + sin(pitch) z, not in the RSW frame.
    crs = os.path.join(d, "crtbp_synodic.json")
    sol = crtbp_solution()
    sol["control"] = "synodic"
    with open(crs, "w") as f:
        json.dump(sol, f)
    c.expect_pngs("plot_crtbp.py", [crs], [os.path.join(d, "crtbp_synodic_%s.png" % k)
                                           for k in ("trajectory", "moon", "thrust")])
    # The directions themselves, from plot_crtbp in an interpreter with numpy (the
    # system one when this one has none, as the scripts fall back to it).
    py = sys.executable
    if subprocess.run([py, "-c", "import numpy"], stderr=subprocess.DEVNULL).returncode != 0:
        py = "/usr/bin/python3"
    code = ("import sys, json; sys.path.insert(0, %r); import plot_crtbp as p; "
            "print(json.dumps(p.thrust_directions(p.read_solution(%r)).tolist()))" % (HERE, crs))
    q = subprocess.run([py, "-c", code], stdout=subprocess.PIPE, stderr=subprocess.PIPE, universal_newlines=True)
    dirs = json.loads(q.stdout) if q.returncode == 0 else []
    want = [math.cos(0.1) * math.cos(0.3), math.cos(0.1) * math.sin(0.3), math.sin(0.1)]
    c.ok(len(dirs) == 60 and all(max(abs(a - b) for a, b in zip(row, want)) < 1e-12 for row in dirs),
         "plot_crtbp.py draws synodic angles in the synodic frame" + ("" if q.returncode == 0 else ": " + q.stderr))
    pre = os.path.join(d, "search")
    c.expect_pngs("plot_search.py", [db, "--best"], [pre + "_%s.png" % k
                                                     for k in ("progress", "optima", "porkchop",
                                                               "best_trajectory", "best_thrust")])
    pre = os.path.join(d, "search_run2")
    c.expect_pngs("plot_search.py", [db, "-o", pre, "--run", "2", "--x", "hop"],
                  [pre + "_%s.png" % k for k in ("progress", "optima", "porkchop")])

    missing = os.path.join(d, "no_such_file.json")
    for script in ("plot_manyrev.py", "plot_rendezvous.py", "plot_crtbp.py"):
        c.expect_error(script, [missing], "on a missing file")
        c.expect_error(script, [bad], "on malformed JSON")
    c.expect_error("plot_manyrev.py", [rz], "on a rendezvous solution")
    c.expect_error("plot_rendezvous.py", [mr], "on a many-revolution solution")
    c.expect_error("plot_crtbp.py", [rz], "on a rendezvous solution")
    idb = os.path.join(d, "islands.db")
    write_islands_archive(idb, json.dumps(rz_sol))
    c.expect_pngs("plot_search.py", [idb, "-o", os.path.join(d, "islands")],
                  [os.path.join(d, "islands_%s.png" % k) for k in ("progress", "optima", "porkchop")])
    # A search over the number of revolutions: plot_pareto.py's front.
    rdb = os.path.join(d, "revolutions.db")
    write_islands_archive(rdb, json.dumps({"propellant_kg": 1.0}))
    db_ = sqlite3.connect(rdb)
    db_.execute("ALTER TABLE solutions ADD COLUMN revolutions REAL")
    db_.execute("UPDATE solutions SET revolutions = 150 + 10 * hop, tof_days = 100 + 2 * hop, "
                "solution_json = json_object('propellant_kg', 2000 - final_mass_kg)")
    db_.commit()
    db_.close()
    c.expect_pngs("plot_pareto.py", [rdb, "-o", os.path.join(d, "pareto.png")], [os.path.join(d, "pareto.png")])
    c.expect_error("plot_pareto.py", [os.path.join(d, "no_such.db")], "on a missing archive")
    c.expect_error("plot_search.py", [os.path.join(d, "no_such.db")], "on a missing archive")
    c.expect_error("plot_search.py", [rz], "on a JSON file")
    c.expect_error("plot_search.py", [db, "--run", "99"], "on an unknown run")

    print("%d failure(s)" % c.failures if c.failures else "all checks passed")
    if tmp:
        tmp.cleanup()
    return 1 if c.failures else 0


if __name__ == "__main__":
    sys.exit(main())
