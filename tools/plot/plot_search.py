#!/usr/bin/env python3
"""Plots the progress of Spiral's basin-hopping searches from a search archive.

    plot_search.py [ARCHIVE] [-o PREFIX] [--run ID ...] [--x time|hop] [--best]
                   [--show] [--dpi D]

ARCHIVE is the SQLite file written by `spiral search` (default spiral.db). It is
opened read-only. Writes:

  PREFIX_progress.png  best final mass so far against wall time (or hop index)
                       for each run (each island of a run of MPI islands), a
                       point at each improvement; improvements found by a
                       synodic-period hop are starred
  PREFIX_porkchop.png  every archived optimum at its departure and arrival dates,
                       coloured by final mass, the best starred (a porkchop plot
                       of what the search found)
  PREFIX_optima.png    every archived locally optimal (verified feasible)
                       solution as a point of final mass against departure date,
                       coloured by time of flight; each run's sequence of
                       incumbents is joined by a line and the overall best is
                       marked (thesis Fig. 3.2)
  with --best also PREFIX_best_trajectory.png and PREFIX_best_thrust.png, the
                       best solution drawn by plot_rendezvous.py (Fig. 3.3)

PREFIX defaults to the archive's path without ".db". Exit status 0 on success,
2 for a missing or unreadable archive, one of another kind or schema version,
or an archive without (matching) solutions.
"""

import os
import sys


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _plot_common import InputError, ensure_matplotlib as _ensure_matplotlib  # noqa: E402


_ensure_matplotlib()

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import sqlite3  # noqa: E402
import urllib.parse  # noqa: E402

import numpy as np  # noqa: E402

SCHEMA_VERSIONS = ("1", "2", "3")  # archive/src/archive.cpp, kSchemaVersion (2 adds solutions.duplicates, 3 solutions.rank)
J2000_JD = 2451545.0
J2000 = datetime.datetime(2000, 1, 1, 12, 0, 0)


def jd_to_datetime(jd):
    """Calendar date of a Julian date (TDB; the ~1 min from UTC does not show)."""
    return J2000 + datetime.timedelta(days=float(jd) - J2000_JD)


def connect_read_only(path):
    if not os.path.isfile(path):
        raise InputError("%s: no such file" % path)
    uri = "file:" + urllib.parse.quote(os.path.abspath(path))
    last = None
    # mode=ro reads a WAL archive that a search may still be writing; immutable=1
    # is the fallback where the -shm file cannot be created (read-only folder).
    for opts in ("?mode=ro", "?mode=ro&immutable=1"):
        try:
            db = sqlite3.connect(uri + opts, uri=True, timeout=10.0)
            check_archive(db, path)
            return db
        except sqlite3.DatabaseError as e:
            last = e
    raise InputError("%s: not a readable SQLite archive: %s" % (path, last))


def check_archive(db, path):
    tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if not {"meta", "runs", "solutions"} <= tables:
        raise InputError("%s: not a Spiral archive (no meta, runs and solutions tables)" % path)
    meta = dict(db.execute("SELECT key, value FROM meta"))
    if meta.get("application") != "spiral":
        raise InputError("%s: not a Spiral archive (meta application is %s)" % (path, json.dumps(meta.get("application"))))
    if meta.get("schema_version") not in SCHEMA_VERSIONS:
        raise InputError("%s: archive schema version %s, this script reads versions %s"
                         % (path, meta.get("schema_version"), ", ".join(SCHEMA_VERSIONS)))


def load_archive(path, run_ids=None):
    """Runs and solutions (without their JSON) of an archive."""
    try:
        db = connect_read_only(path)
    except sqlite3.Error as e:
        raise InputError("%s: %s" % (path, e))
    try:
        runs = {r[0]: {"id": r[0], "seed": r[1], "started_at": r[2], "status": r[3], "ended_at": r[4]}
                for r in db.execute("SELECT id, seed, started_at, status, ended_at FROM runs ORDER BY id")}
        # Schema 3 records the island (MPI rank) of each solution; before, every one is 0.
        cols = {r[1] for r in db.execute("PRAGMA table_info(solutions)")}
        rank = "rank" if "rank" in cols else "0"
        sols = [dict(zip(("id", "run_id", "hop", "wall_time_s", "final_mass_kg", "t0_jd", "tf_jd", "tof_days",
                          "synodic_hop", "perturbation", "rank"), r))
                for r in db.execute("SELECT id, run_id, hop, wall_time_s, final_mass_kg, t0_jd, tf_jd, tof_days, "
                                    "synodic_hop, perturbation, %s FROM solutions ORDER BY run_id, %shop, id"
                                    % (rank, "rank, " if rank == "rank" else ""))]
    except sqlite3.Error as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    if run_ids:
        missing = sorted(set(run_ids) - set(runs))
        if missing:
            raise InputError("%s: no run(s) %s (runs: %s)" % (path, ", ".join(map(str, missing)),
                                                              ", ".join(map(str, sorted(runs))) or "none"))
        sols = [s for s in sols if s["run_id"] in run_ids]
        runs = {k: v for k, v in runs.items() if k in run_ids}
    if not sols:
        raise InputError("%s: no archived solutions%s" % (path, " in the selected run(s)" if run_ids else ""))
    return db, runs, sols


def improvements(sols):
    """Per run and island, (run_id, rank), the solutions that raised that island's
    best final mass, in hop order (ties in hop broken by archive id)."""
    out = {}
    for s in sols:  # sorted by run, rank, hop, id
        seq = out.setdefault((s["run_id"], s["rank"]), [])
        if not seq or s["final_mass_kg"] > seq[-1]["final_mass_kg"]:
            seq.append(s)
    return out


def parse_utc(text):
    """The archive's UTC timestamps (2026-01-01T12:00:00.123Z), or None."""
    if not isinstance(text, str):
        return None
    try:
        return datetime.datetime.strptime(text.rstrip("Z")[:26], "%Y-%m-%dT%H:%M:%S.%f")
    except ValueError:
        try:
            return datetime.datetime.strptime(text.rstrip("Z")[:19], "%Y-%m-%dT%H:%M:%S")
        except ValueError:
            return None


def run_seconds(run):
    """Wall time from a run's start to its end, or None while it runs."""
    a, b = parse_utc(run.get("started_at")), parse_utc(run.get("ended_at"))
    return (b - a).total_seconds() if a and b and b >= a else None


def run_label(run):
    return "run %d (seed %s, %s)" % (run["id"], run["seed"], run["status"])


def plot_progress(runs, sols, plt, xkind):
    imp = improvements(sols)
    fig, ax = plt.subplots(figsize=(8.0, 4.8))
    key = "wall_time_s" if xkind == "time" else "hop"
    # Each run's line goes on to its end (wall time) or its last archived hop.
    end_of = {}
    for s in sols:
        k = (s["run_id"], s["rank"])
        end_of[k] = max(end_of.get(k, 0.0), s[key])
    if key == "wall_time_s":
        for k in end_of:
            dur = run_seconds(runs[k[0]])
            if dur is not None:
                end_of[k] = max(end_of[k], dur)
    islands = {}
    for rid, rank in end_of:
        islands[rid] = islands.get(rid, 0) + 1
    tmax = max(end_of.values())
    scale, unit = (60.0, "min") if key == "wall_time_s" and tmax > 600 else (1.0, "s")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, ((rid, rank), seq) in enumerate(sorted(imp.items())):
        c = colors[i % len(colors)]
        x = np.array([s[key] for s in seq] + [end_of[(rid, rank)]], dtype=float)
        y = np.array([s["final_mass_kg"] for s in seq] + [seq[-1]["final_mass_kg"]])
        if key == "wall_time_s":
            x = x / scale
        label = run_label(runs[rid]) + (", island %d" % rank if islands[rid] > 1 else "")
        ax.plot(x, y, drawstyle="steps-post", color=c, lw=1.2, label=label)
        syn = np.array([bool(s["synodic_hop"]) for s in seq] + [False])
        ax.plot(x[:-1][~syn[:-1]], y[:-1][~syn[:-1]], "o", color=c, ms=4)
        if syn.any():
            ax.plot(x[syn], y[syn], "*", color=c, mec="black", mew=0.5, ms=10)
    ax.plot([], [], "*", color="0.6", mec="black", mew=0.5, ms=10, label="improvement by a synodic hop")
    ax.set_xlabel("wall time (%s)" % unit if key == "wall_time_s" else "hop")
    ax.set_ylabel("best final mass (kg)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=8, loc="lower right")
    best = max(sols, key=lambda s: s["final_mass_kg"])
    ax.set_title("MBH progress: best %.2f kg (solution %d, run %d), %d archived optima"
                 % (best["final_mass_kg"], best["id"], best["run_id"], len(sols)), fontsize=10)
    fig.tight_layout()
    return fig


def plot_optima(runs, sols, plt):
    import matplotlib.dates as mdates
    dates = [jd_to_datetime(s["t0_jd"]) for s in sols]
    x = mdates.date2num(dates)
    y = np.array([s["final_mass_kg"] for s in sols])
    tof = np.array([s["tof_days"] for s in sols])
    fig, ax = plt.subplots(figsize=(9.0, 5.2))
    sc = ax.scatter(x, y, c=tof, cmap="viridis", s=18, edgecolors="none", zorder=3)
    cb = fig.colorbar(sc, ax=ax)
    cb.set_label("time of flight (days)")
    # Each run's incumbents in order: the path of the monotonic basin hopping.
    imp = improvements(sols)
    for rid, seq in sorted(imp.items()):
        xs = mdates.date2num([jd_to_datetime(s["t0_jd"]) for s in seq])
        ys = [s["final_mass_kg"] for s in seq]
        ax.plot(xs, ys, "-", color="0.35", lw=0.7, zorder=2)
        syn = [i for i, s in enumerate(seq) if s["synodic_hop"]]
        if syn:
            ax.plot(xs[syn], np.array(ys)[syn], "o", mfc="none", mec="tab:red", ms=9, mew=1.0, zorder=4)
    ax.plot([], [], "-", color="0.35", lw=0.7, label="incumbents of a run")
    ax.plot([], [], "o", mfc="none", mec="tab:red", ms=9, label="improvement by a synodic hop")
    best = max(sols, key=lambda s: s["final_mass_kg"])
    bx = mdates.date2num(jd_to_datetime(best["t0_jd"]))
    ax.plot(bx, best["final_mass_kg"], "*", ms=16, color="gold", mec="black", zorder=5,
            label="best %.2f kg: %s to %s" % (best["final_mass_kg"], jd_to_datetime(best["t0_jd"]).date(),
                                             jd_to_datetime(best["tf_jd"]).date()))
    ax.xaxis.set_major_locator(mdates.AutoDateLocator())
    ax.xaxis.set_major_formatter(mdates.ConciseDateFormatter(ax.xaxis.get_major_locator()))
    ax.set_xlabel("departure date (TDB)")
    ax.set_ylabel("final mass (kg)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=8, loc="best", framealpha=0.85)
    ax.set_title("Archived optima: %d from %d run(s)" % (len(sols), len(runs)), fontsize=10)
    fig.tight_layout()
    return fig


def plot_porkchop(runs, sols, plt):
    import matplotlib.dates as mdates
    x = mdates.date2num([jd_to_datetime(s["t0_jd"]) for s in sols])
    y = mdates.date2num([jd_to_datetime(s["tf_jd"]) for s in sols])
    m = np.array([s["final_mass_kg"] for s in sols])
    order = np.argsort(m)  # the heaviest drawn last, on top
    fig, ax = plt.subplots(figsize=(7.6, 6.4))
    sc = ax.scatter(x[order], y[order], c=m[order], cmap="viridis", s=22, edgecolors="none", zorder=3)
    cb = fig.colorbar(sc, ax=ax)
    cb.set_label("final mass (kg)")
    # Lines of constant time of flight, every 100 days, as a porkchop plot has them.
    lo, hi = min(x.min(), y.min()), max(x.max(), y.max())
    tofs = [s["tof_days"] for s in sols]
    x0, x1, y0, y1 = x.min() - 10, x.max() + 10, y.min() - 10, y.max() + 10
    for tof in range(int(min(tofs) // 100 * 100), int(max(tofs)) + 101, 100):
        ax.plot([lo - 20, hi + 20], [lo - 20 + tof, hi + 20 + tof], "-", color="0.8", lw=0.6, zorder=1)
        # Labelled where the line leaves the plot at the top, or else at the right.
        if x0 <= y1 - tof <= x1:
            ax.annotate("%d d" % tof, (y1 - tof, y1), xytext=(2, -9), textcoords="offset points", fontsize=7,
                        color="0.5")
        elif y0 <= x1 + tof <= y1:
            ax.annotate("%d d" % tof, (x1, x1 + tof), xytext=(-22, 2), textcoords="offset points", fontsize=7,
                        color="0.5")
    best = max(sols, key=lambda s: s["final_mass_kg"])
    ax.plot(mdates.date2num(jd_to_datetime(best["t0_jd"])), mdates.date2num(jd_to_datetime(best["tf_jd"])), "*",
            ms=16, color="gold", mec="black", zorder=5, label="best %.2f kg" % best["final_mass_kg"])
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(mdates.AutoDateLocator())
        axis.set_major_formatter(mdates.ConciseDateFormatter(axis.get_major_locator()))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_xlabel("departure (TDB)")
    ax.set_ylabel("arrival (TDB)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=8, loc="upper left", framealpha=0.85)
    ax.set_title("Archived optima by departure and arrival: %d from %d run(s)" % (len(sols), len(runs)), fontsize=10)
    fig.tight_layout()
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description="Plots Spiral search progress from an archive (thesis Fig. 3.2).")
    ap.add_argument("archive", nargs="?", default="spiral.db", help="SQLite archive (default spiral.db)")
    ap.add_argument("-o", "--output", metavar="PREFIX",
                    help="output prefix (default: the archive path without .db)")
    ap.add_argument("--run", type=int, action="append", metavar="ID", help="only this run (repeatable)")
    ap.add_argument("--x", choices=("time", "hop"), default="time",
                    help="abscissa of the progress plot: wall time or hop index (default time)")
    ap.add_argument("--best", action="store_true",
                    help="also plot the best solution's trajectory and thrust (PREFIX_best_*.png)")
    ap.add_argument("--show", action="store_true", help="also show the figures interactively")
    ap.add_argument("--dpi", type=int, default=150, help="PNG resolution (default 150)")
    args = ap.parse_args(argv)

    import matplotlib
    if not args.show:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    try:
        db, runs, sols = load_archive(args.archive, args.run)
    except InputError as e:
        sys.stderr.write("plot_search: %s\n" % e)
        return 2
    prefix = args.output
    if not prefix:
        prefix = args.archive[:-3] if args.archive.endswith(".db") else args.archive
    outs = []
    try:
        for kind, make in (("progress", lambda: plot_progress(runs, sols, plt, args.x)),
                           ("optima", lambda: plot_optima(runs, sols, plt)),
                           ("porkchop", lambda: plot_porkchop(runs, sols, plt))):
            fig = make()
            out = "%s_%s.png" % (prefix, kind)
            fig.savefig(out, dpi=args.dpi)
            outs.append(out)
            if not args.show:
                plt.close(fig)
        if args.best:
            sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
            import plot_rendezvous as pr
            best = max(sols, key=lambda s: s["final_mass_kg"])
            (text,) = db.execute("SELECT solution_json FROM solutions WHERE id = ?", (best["id"],)).fetchone()
            src = "%s: solution %d" % (args.archive, best["id"])
            try:
                j = json.loads(text)
            except json.JSONDecodeError as e:
                raise pr.InputError("%s: malformed JSON: %s" % (src, e))
            outs += pr.write_plots(pr.parse_solution(j, src), prefix + "_best", plt, dpi=args.dpi,
                                   close=not args.show)
    except OSError as e:
        sys.stderr.write("plot_search: cannot write %s_*.png: %s\n" % (prefix, e))
        return 2
    except Exception as e:  # plot_rendezvous.InputError for a bad stored solution
        if type(e).__name__ != "InputError":
            raise
        sys.stderr.write("plot_search: %s\n" % e)
        return 2
    for out in outs:
        print(out)
    if args.show:
        plt.show()
    return 0


if __name__ == "__main__":
    sys.exit(main())
