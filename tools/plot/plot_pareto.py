#!/usr/bin/env python3
"""Propellant against time of flight of a search archive's optima, with the
non-dominated front (thesis sec. 5.3.3, Fig. 5.7).

    plot_pareto.py [ARCHIVE] [-o FILE.png] [--run ID ...] [--show] [--dpi D]

Every archived optimum is a point of time of flight against propellant (the
solution's propellant_kg, else its final mass), coloured by its number of
revolutions when the archive has them (a search over the number of revolutions,
`spiral search` on a many-revolution config); the non-dominated ones (no other
optimum is at least as heavy in at most the time, one of the two strictly better;
the set `spiral archive pareto` prints) are joined and labelled with N_rev.
FILE.png defaults to the archive's path without ".db" plus "_pareto.png". Exit
status 0 on success, 2 for a missing or unreadable archive or one without
(matching) solutions.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _plot_common import InputError, ensure_matplotlib as _ensure_matplotlib  # noqa: E402

_ensure_matplotlib()

import argparse  # noqa: E402
import sqlite3  # noqa: E402

import numpy as np  # noqa: E402

from plot_search import connect_read_only  # noqa: E402


def load(path, run_ids=None):
    db = connect_read_only(path)
    cols = {r[1] for r in db.execute("PRAGMA table_info(solutions)")}
    revs = "revolutions" if "revolutions" in cols else "NULL"
    try:
        rows = db.execute("SELECT id, run_id, final_mass_kg, tof_days, %s, "
                          "json_extract(solution_json, '$.propellant_kg') FROM solutions ORDER BY id" % revs).fetchall()
    except sqlite3.Error as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    sols = [dict(zip(("id", "run_id", "final_mass_kg", "tof_days", "revolutions", "propellant_kg"), r)) for r in rows]
    if run_ids:
        sols = [s for s in sols if s["run_id"] in run_ids]
    if not sols:
        raise InputError("%s: no archived solutions%s" % (path, " in the selected run(s)" if run_ids else ""))
    return sols


def front(sols):
    """The non-dominated solutions (final mass up, time of flight down), shortest first."""
    out = []
    for s in sorted(sols, key=lambda s: (s["tof_days"], -s["final_mass_kg"])):
        if not out or s["final_mass_kg"] > out[-1]["final_mass_kg"]:
            out.append(s)
    return out


def plot(sols, plt, title):
    have_prop = all(s["propellant_kg"] is not None for s in sols)
    y_of = (lambda s: s["propellant_kg"]) if have_prop else (lambda s: s["final_mass_kg"])
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    x = np.array([s["tof_days"] for s in sols], dtype=float)
    y = np.array([y_of(s) for s in sols], dtype=float)
    revs = [s["revolutions"] for s in sols]
    if all(r is not None for r in revs):
        sc = ax.scatter(x, y, c=np.array(revs, dtype=float), cmap="viridis", s=22, zorder=2)
        fig.colorbar(sc, ax=ax, label="revolutions")
    else:
        ax.scatter(x, y, s=22, color="0.5", zorder=2)
    f = front(sols)
    ax.plot([s["tof_days"] for s in f], [y_of(s) for s in f], "-o", color="C3", mfc="none", ms=9, lw=1.2,
            zorder=3, label="non-dominated (%d of %d)" % (len(f), len(sols)))
    for s in f:
        if s["revolutions"] is not None:
            ax.annotate("%g" % s["revolutions"], (s["tof_days"], y_of(s)), textcoords="offset points",
                        xytext=(4, 4), fontsize=7)
    ax.set_xlabel("time of flight (days)")
    ax.set_ylabel("propellant (kg)" if have_prop else "final mass (kg)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description="Propellant against time of flight of an archive's optima.")
    ap.add_argument("archive", nargs="?", default="spiral.db")
    ap.add_argument("-o", "--output", metavar="FILE.png")
    ap.add_argument("--run", type=int, action="append", metavar="ID")
    ap.add_argument("--show", action="store_true")
    ap.add_argument("--dpi", type=int, default=150)
    args = ap.parse_args(argv)
    import matplotlib
    if not args.show:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    try:
        sols = load(args.archive, args.run)
    except InputError as e:
        sys.stderr.write("plot_pareto: %s\n" % e)
        return 2
    out = args.output or ((args.archive[:-3] if args.archive.endswith(".db") else args.archive) + "_pareto.png")
    fig = plot(sols, plt, "%s: fuel against time of flight" % os.path.basename(args.archive))
    fig.savefig(out, dpi=args.dpi)
    print(out)
    if args.show:
        plt.show()
    return 0


if __name__ == "__main__":
    sys.exit(main())
