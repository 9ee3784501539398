#!/usr/bin/env python3
"""Propellant against time of flight for a set of many-revolution solutions (a sweep of
revolutions or of a target time; thesis Fig. 5.7, 6.2).

    plot_tradeoff.py SOLUTION.json [SOLUTION.json ...] -o OUT.png [--label revolutions|name]

Converged solutions are drawn as filled markers, the others as open ones, each labelled
with its revolutions (or its problem name); the line joins the feasible ones (||psi|| at
most 1e-6), and an infeasible one (a locally infeasible end) is a cross off the line. Exit status 0 on success, 2 for a missing,
malformed or foreign file.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _plot_common import InputError, ensure_matplotlib as _ensure_matplotlib  # noqa: E402

_ensure_matplotlib()

import argparse  # noqa: E402
import json  # noqa: E402


FEASIBLE_PSI = 1e-6  # ||psi|| of a point on the trade-off line


def load(path):
    try:
        with open(path, "r", encoding="utf-8") as f:
            j = json.load(f)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    if not isinstance(j, dict) or j.get("format") != "spiral-manyrev-solution":
        raise InputError("%s: not a many-revolution solution" % path)
    try:
        return {"tof": float(j["tof_days"]), "prop": float(j["propellant_kg"]),
                "revs": float(j["problem"]["revolutions"]), "name": str(j["problem"].get("name", "")),
                "ok": j.get("summary", {}).get("termination") == "converged",
                "feasible": float(j.get("constraint_norm", 0.0)) <= FEASIBLE_PSI}
    except (KeyError, TypeError, ValueError) as e:
        raise InputError("%s: missing field: %s" % (path, e))


def main(argv=None):
    ap = argparse.ArgumentParser(description="Propellant against time of flight of many-revolution solutions.")
    ap.add_argument("solutions", nargs="+")
    ap.add_argument("-o", "--output", required=True)
    ap.add_argument("--label", choices=("revolutions", "name"), default="revolutions")
    args = ap.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    try:
        pts = sorted((load(p) for p in args.solutions), key=lambda s: s["tof"])
    except InputError as e:
        sys.stderr.write("plot_tradeoff: %s\n" % e)
        return 2
    fig, ax = plt.subplots(figsize=(7.5, 5.0))
    line = [p for p in pts if p["feasible"]]
    ax.plot([p["tof"] for p in line], [p["prop"] for p in line], color="0.6", lw=0.8, zorder=1)
    for p in pts:
        if p["feasible"]:
            ax.scatter([p["tof"]], [p["prop"]], s=28, zorder=2, facecolors="tab:blue" if p["ok"] else "none",
                       edgecolors="tab:blue")
        else:
            ax.scatter([p["tof"]], [p["prop"]], s=28, zorder=2, marker="x", color="tab:red")
        lab = "%g" % p["revs"] if args.label == "revolutions" else p["name"]
        ax.annotate(lab, (p["tof"], p["prop"]), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xlabel("time of flight (days)")
    ax.set_ylabel("propellant (kg)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title("propellant against time of flight (open: not converged; x: infeasible)", fontsize=10)
    fig.tight_layout()
    try:
        fig.savefig(args.output, dpi=150)
    except OSError as e:
        sys.stderr.write("plot_tradeoff: cannot write %s: %s\n" % (args.output, e))
        return 2
    print(args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
