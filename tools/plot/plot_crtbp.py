#!/usr/bin/env python3
"""Plots an Earth-Moon CRTBP transfer of Spiral (thesis ch. 7).

    plot_crtbp.py SOLUTION.json [-o PREFIX] [--show] [--thrust-threshold U] [--dpi D]

Reads a "spiral-crtbp-solution" JSON file (written by `spiral solve` for a config
of kind "crtbp", RSW or Cartesian controls, one phase or several) and writes three
PNG files:

  PREFIX_trajectory.png  x-y and x-z projections in the synodic frame centred on
                         the Moon (1000 km): thrust arcs orange with the thrust
                         direction of each thrusting stage as an arrow (length
                         proportional to the throttle), coast arcs blue, the
                         departure and target marked, the Moon at the origin
                         (thesis Fig. 7.1, 7.6)
  PREFIX_moon.png        distance to the Moon (km) against days, with the minimum
                         distance of the [path] constraint when one is set
                         (thesis Fig. 7.7a)
  PREFIX_thrust.png      thrust (N) against days, a step plot of the stage
                         controls (thesis Fig. 7.2d)

PREFIX defaults to the solution's path without ".json". Exit status 0 on
success, 2 for a missing, malformed or foreign file or a bad argument.
"""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _plot_common import InputError, read_json, ensure_matplotlib as _ensure_matplotlib  # noqa: E402

if __name__ == "__main__":
    _ensure_matplotlib()

import argparse  # noqa: E402
import json  # noqa: E402

import numpy as np  # noqa: E402

FORMAT = "spiral-crtbp-solution"
THRUST_COLOR = "tab:orange"
COAST_COLOR = "tab:blue"


def read_solution(path):
    j = read_json(path)
    if not isinstance(j, dict) or j.get("format") != FORMAT:
        found = j.get("format") if isinstance(j, dict) else None
        raise InputError("%s: not a CRTBP solution (field 'format' is %s, expected \"%s\")"
                         % (path, json.dumps(found), FORMAT))
    try:
        c = j["constants"]
        mu, L = float(c["mu"]), float(c["length_km"])
        tr = j["trajectory"]
        t = np.array([float(r["t_days"]) for r in tr])
        x = np.array([[float(v) for v in r["x"]] for r in tr])
        u = np.array([float(r["throttle"]) for r in tr[:-1]])
        cartesian = j.get("control", "rsw") == "cartesian"
        if cartesian:  # thrust components in the synodic frame; 'throttle' is their norm
            uvec = np.array([[float(r[k]) for k in ("ux", "uy", "uz")] for r in tr[:-1]])
            yaw = pitch = None
        else:
            uvec = None
            yaw = np.array([float(r["yaw_rad"]) for r in tr[:-1]])
            pitch = np.array([float(r["pitch_rad"]) for r in tr[:-1]])
        tmax = float(j["spacecraft"]["thrust_n"])
        rmin = float(j.get("path", {}).get("moon_distance_min_km", 0.0))
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise InputError("%s: bad solution (%s: %s)" % (path, type(e).__name__, e))
    if x.ndim != 2 or x.shape[1] != 6 or len(tr) < 2:
        raise InputError("%s: 'trajectory' rows need 6 state entries" % path)
    synodic = j.get("control", "rsw") == "synodic"
    return dict(j=j, mu=mu, L=L, t=t, x=x, u=u, yaw=yaw, pitch=pitch, uvec=uvec, tmax=tmax, rmin=rmin,
                synodic=synodic)


def thrust_directions(s):
    """Unit thrust directions of each stage: Cartesian components normalized, the angles
    in the synodic frame (control "synodic"), or the RSW angles about the Moon (eq. 2.10)."""
    if s["uvec"] is not None:
        n = np.linalg.norm(s["uvec"], axis=1)[:, None]
        return np.where(n > 0, s["uvec"] / np.where(n > 0, n, 1.0), 0.0)
    if s.get("synodic"):
        a, b = s["yaw"], s["pitch"]
        return np.stack([np.cos(b) * np.cos(a), np.cos(b) * np.sin(a), np.sin(b)], axis=1)
    r = s["x"][:-1, :3] - np.array([1.0 - s["mu"], 0.0, 0.0])
    v = s["x"][:-1, 3:]
    R = r / np.linalg.norm(r, axis=1)[:, None]
    W = np.cross(r, v)
    W /= np.linalg.norm(W, axis=1)[:, None]
    S = np.cross(W, R)
    a, b = s["yaw"][:, None], s["pitch"][:, None]
    return np.cos(b) * (np.sin(a) * R + np.cos(a) * S) + np.sin(b) * W


def plot(s, prefix, show, threshold, dpi):
    import matplotlib
    if not show:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    name = s["j"].get("problem", {}).get("name", "") or "CRTBP transfer"
    moon = np.array([1.0 - s["mu"], 0.0, 0.0])
    p = (s["x"][:, :3] - moon) * s["L"] / 1000.0  # 1000 km, Moon-centred
    d = thrust_directions(s)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
    span = np.ptp(p[:, :2], axis=0).max()
    for ax, (i, k, lab) in zip(axes, [(0, 1, "y"), (0, 2, "z")]):
        for n in range(len(s["u"])):
            on = s["u"][n] > threshold
            ax.plot(p[n:n + 2, i], p[n:n + 2, k], color=THRUST_COLOR if on else COAST_COLOR, lw=1.4)
            if on:
                q = 0.05 * span * s["u"][n] * d[n]
                ax.arrow(p[n, i], p[n, k], q[i], q[k], color=THRUST_COLOR, width=0.0, head_width=0.008 * span, lw=0.6)
        ax.plot(p[0, i], p[0, k], "o", color="k", ms=5, label="departure")
        ax.plot(p[-1, i], p[-1, k], "s", color="k", ms=5, label="arrival")
        ax.plot(0, 0, "o", color="0.5", ms=8, label="Moon")
        ax.set_xlabel("x from the Moon (1000 km)")
        ax.set_ylabel("%s (1000 km)" % lab)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    fig.suptitle("%s: %.2f kg, synodic frame (thrust orange, coast blue)" % (name, s["j"].get("final_mass_kg", float("nan"))))
    fig.tight_layout()
    fig.savefig(prefix + "_trajectory.png", dpi=dpi)

    fig, ax = plt.subplots(figsize=(8, 4))
    r2 = np.linalg.norm(s["x"][:, :3] - moon, axis=1) * s["L"]
    ax.plot(s["t"], r2, color=COAST_COLOR)
    if s["rmin"] > 0:
        ax.axhline(s["rmin"], color="tab:red", ls="--", label="minimum %.0f km" % s["rmin"])
        ax.legend()
    ax.set_xlabel("days")
    ax.set_ylabel("distance to the Moon (km)")
    ax.set_title("%s: closest %.0f km at the stage points" % (name, r2.min()))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(prefix + "_moon.png", dpi=dpi)

    fig, ax = plt.subplots(figsize=(8, 3.5))
    ax.step(s["t"], np.append(s["u"], s["u"][-1]) * s["tmax"], where="post", color=THRUST_COLOR)
    ax.set_xlabel("days")
    ax.set_ylabel("thrust (N)")
    ax.set_ylim(-0.05 * s["tmax"], 1.05 * s["tmax"])
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(prefix + "_thrust.png", dpi=dpi)
    if show:
        plt.show()


def main(argv=None):
    ap = argparse.ArgumentParser(description="Plot a Spiral CRTBP solution.")
    ap.add_argument("solution")
    ap.add_argument("-o", "--output", help="output prefix")
    ap.add_argument("--show", action="store_true")
    ap.add_argument("--thrust-threshold", type=float, default=1e-3)
    ap.add_argument("--dpi", type=int, default=120)
    try:
        a = ap.parse_args(argv)
    except SystemExit as e:
        return 2 if e.code else 0
    if not (0.0 <= a.thrust_threshold < 1.0) or a.dpi < 10:
        sys.stderr.write("plot_crtbp.py: --thrust-threshold must be in [0, 1) and --dpi at least 10\n")
        return 2
    try:
        s = read_solution(a.solution)
    except InputError as e:
        sys.stderr.write("plot_crtbp.py: %s\n" % e)
        return 2
    prefix = a.output or (a.solution[:-5] if a.solution.endswith(".json") else a.solution)
    plot(s, prefix, a.show, a.thrust_threshold, a.dpi)
    print("wrote %s_trajectory.png, %s_moon.png, %s_thrust.png" % (prefix, prefix, prefix))
    return 0


if __name__ == "__main__":
    sys.exit(main())
