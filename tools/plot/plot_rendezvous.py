#!/usr/bin/env python3
"""Plots a heliocentric rendezvous solution of Spiral (thesis sec. 3.9).

    plot_rendezvous.py SOLUTION.json [-o PREFIX] [--show] [--thrust-threshold U]
                       [--arrows N] [--no-orbits] [--dpi D]

Reads a "spiral-solution" JSON file (written by `spiral solve`, or stored in a
search archive) and writes two PNG files:

  PREFIX_trajectory.png  ecliptic x-y projection in AU: thrust arcs orange with
                         the thrust direction of each thrusting stage as an
                         arrow (length proportional to the throttle), coast
                         arcs blue, departure and arrival marked, the Sun at the
                         origin, and the two-body orbits of the departure and
                         arrival bodies dashed (thesis Fig. 3.1a, 3.3a)
  PREFIX_thrust.png      thrust magnitude (N) against days from departure, a
                         step plot of the stage controls (thesis Fig. 3.1b, 3.3b)

PREFIX defaults to the solution's path without ".json". Exit status 0 on
success, 2 for a missing, malformed or foreign file or a bad argument.
"""

import os
import sys


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _plot_common import InputError, hermite_points, read_json, ensure_matplotlib as _ensure_matplotlib  # noqa: E402


if __name__ == "__main__":
    _ensure_matplotlib()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402

import numpy as np  # noqa: E402

AU_KM = 149597870.7
MU_SUN_KM3S2 = 1.32712440018e11
DAY_S = 86400.0
THRUST_COLOR = "tab:orange"
COAST_COLOR = "tab:blue"
FORMAT = "spiral-solution"
SUBSTEPS = 16  # cubic Hermite points per stage for a smooth curve


def parse_solution(j, src):
    """Numpy arrays and metadata of a spiral-solution object; raises InputError."""
    if not isinstance(j, dict) or j.get("format") != FORMAT:
        found = j.get("format") if isinstance(j, dict) else None
        raise InputError("%s: not a rendezvous solution (field 'format' is %s, expected \"%s\")"
                         % (src, json.dumps(found), FORMAT))
    tr = j.get("trajectory")
    if not isinstance(tr, list) or len(tr) < 2:
        raise InputError("%s: 'trajectory' must be an array of at least 2 stage rows" % src)
    try:
        t = np.array([float(row["t_days"]) for row in tr])
        r = np.array([[float(x) for x in row["r_km"]] for row in tr])
        v = np.array([[float(x) for x in row["v_kms"]] for row in tr])
        m = np.array([float(row.get("mass_kg", "nan")) for row in tr])
        u = np.array([float(row["throttle"]) for row in tr[:-1]])
        yaw = np.array([float(row.get("yaw_rad", 0.0)) for row in tr[:-1]])
        pitch = np.array([float(row.get("pitch_rad", 0.0)) for row in tr[:-1]])
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise InputError("%s: bad trajectory row (%s: %s)" % (src, type(e).__name__, e))
    if r.shape != (t.size, 3) or v.shape != (t.size, 3):
        raise InputError("%s: r_km and v_kms must have 3 components" % src)
    for name, a in (("t_days", t), ("r_km", r), ("v_kms", v), ("throttle", u), ("yaw_rad", yaw),
                    ("pitch_rad", pitch)):
        if not np.all(np.isfinite(a)):
            raise InputError("%s: non-finite %s in 'trajectory'" % (src, name))
    sc = j.get("spacecraft") if isinstance(j.get("spacecraft"), dict) else {}
    consts = j.get("constants") if isinstance(j.get("constants"), dict) else {}
    prob = j.get("problem") if isinstance(j.get("problem"), dict) else {}

    def num(d, key, default):
        x = d.get(key, default)
        return float(x) if isinstance(x, (int, float)) else default

    thrust_n = num(sc, "thrust_n", None)
    if thrust_n is None:
        raise InputError("%s: missing spacecraft.thrust_n" % src)
    s = {"src": src, "json": j, "t_days": t, "r": r, "v": v, "mass": m, "throttle": u, "yaw": yaw,
         "pitch": pitch, "thrust_n": thrust_n, "au_km": num(consts, "au_km", AU_KM),
         "mu": num(consts, "mu_sun_km3s2", MU_SUN_KM3S2),
         "departure_body": str(prob.get("departure_body", "") or "departure"),
         "arrival_body": str(prob.get("arrival_body", "") or "arrival")}
    dep, arr = j.get("departure", {}), j.get("arrival", {})
    s["departure_epoch"] = dep.get("epoch") if isinstance(dep, dict) else None
    s["arrival_epoch"] = arr.get("epoch") if isinstance(arr, dict) else None
    s["departure_state"] = state6(dep.get("state_km") if isinstance(dep, dict) else None)
    s["arrival_state"] = state6(arr.get("target_state_km") if isinstance(arr, dict) else None)
    return s


def state6(x):
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        return None
    return a if a.shape == (6,) and np.all(np.isfinite(a)) else None


def load_solution(path):
    return parse_solution(read_json(path), path)


def thrust_directions(r, v, yaw, pitch):
    """Unit thrust directions (inertial) of each stage at its initial state:
    [cos b sin a, cos b cos a, sin b] in RSW (thesis eq. 2.10-2.11)."""
    r0, v0 = r[:-1], v[:-1]
    rh = r0 / np.linalg.norm(r0, axis=1)[:, None]
    h = np.cross(r0, v0)
    wh = h / np.linalg.norm(h, axis=1)[:, None]
    sh = np.cross(wh, rh)
    cb = np.cos(pitch)
    return ((cb * np.sin(yaw))[:, None] * rh + (cb * np.cos(yaw))[:, None] * sh
            + np.sin(pitch)[:, None] * wh)


def conic_xy(state, mu, n=721):
    """x-y points of the two-body orbit through a state (km, km/s), or None if
    it is not an ellipse."""
    r, v = state[:3], state[3:]
    h = np.cross(r, v)
    hn = np.linalg.norm(h)
    evec = np.cross(v, h) / mu - r / np.linalg.norm(r)
    e = np.linalg.norm(evec)
    if not (hn > 0 and e < 0.99):
        return None
    p = hn * hn / mu
    P = evec / e if e > 1e-10 else r / np.linalg.norm(r)
    Q = np.cross(h / hn, P)
    nu = np.linspace(0.0, 2 * math.pi, n)
    rr = p / (1.0 + e * np.cos(nu))
    pts = (rr * np.cos(nu))[:, None] * P + (rr * np.sin(nu))[:, None] * Q
    return pts[:, :2]


def stage_runs(kind):
    """(start, end) stage index pairs of maximal runs of equal `kind`."""
    n = kind.size
    change = np.flatnonzero(kind[1:] != kind[:-1]) + 1
    return np.concatenate([[0], change]), np.concatenate([change, [n]])


def title_of(s):
    j = s["json"]
    parts = ["%s to %s" % (s["departure_body"], s["arrival_body"])]
    if s["departure_epoch"] and s["arrival_epoch"]:
        parts.append("%s to %s" % (str(s["departure_epoch"])[:10], str(s["arrival_epoch"])[:10]))
    tof = j.get("tof_days")
    if not isinstance(tof, (int, float)):
        tof = float(s["t_days"][-1] - s["t_days"][0])
    parts.append("TOF %.2f d" % tof)
    mf = j.get("final_mass_kg")
    if not isinstance(mf, (int, float)) and np.isfinite(s["mass"][-1]):
        mf = float(s["mass"][-1])
    if isinstance(mf, (int, float)):
        parts.append("$m_f$ = %.2f kg" % mf)
    return ", ".join(parts)


def plot_trajectory(s, plt, threshold, orbits=True, arrows=40):
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    au = s["au_km"]
    r, v, u = s["r"], s["v"], s["throttle"]
    n = u.size
    sub = SUBSTEPS if n <= 20000 else 1
    pts = hermite_points(s["t_days"] * DAY_S, r, v, sub)[:, :2] / au
    thrust = u > threshold
    starts, ends = stage_runs(thrust)
    segs = [pts[a * sub:b * sub + 1] for a, b in zip(starts, ends)]
    colors = [THRUST_COLOR if thrust[a] else COAST_COLOR for a in starts]

    fig, ax = plt.subplots(figsize=(7.5, 7.5))
    handles = []
    if orbits:
        for state, name, style in ((s["departure_state"], s["departure_body"], "--"),
                                   (s["arrival_state"], s["arrival_body"], ":")):
            if state is None:
                continue
            c = conic_xy(state, s["mu"])
            if c is not None:
                ax.plot(c[:, 0] / au, c[:, 1] / au, style, color="0.55", lw=0.8, zorder=1)
                handles.append(Line2D([], [], ls=style, color="0.55", label="%s orbit" % name))
    ax.add_collection(LineCollection(segs, colors=colors, linewidths=1.6, zorder=2))

    # Thrust arrows (ecliptic components of the stage's thrust direction, length
    # proportional to the throttle) at the middle of thrusting stages; on fine
    # grids only every stride-th stage, at most `arrows` in all.
    k = np.flatnonzero(u > 1e-3)
    if arrows > 0 and k.size > arrows:
        k = k[::int(math.ceil(k.size / arrows))]
    elif arrows <= 0:
        k = k[:0]
    if k.size:
        d = thrust_directions(r, v, s["yaw"], s["pitch"])[k]
        base = pts[k * sub + sub // 2]
        span = float(np.max(np.abs(pts))) if pts.size else 1.0
        scale = 0.12 * span * np.clip(u[k], 0.0, 1.0)
        ax.quiver(base[:, 0], base[:, 1], d[:, 0] * scale, d[:, 1] * scale, angles="xy",
                  scale_units="xy", scale=1.0, color="tab:red", width=0.0035, headwidth=3.5,
                  headlength=4.0, zorder=3)
        handles.append(Line2D([], [], color="tab:red", marker=r"$\rightarrow$", ls="none", ms=10,
                              label="thrust direction"))
    ax.plot(0.0, 0.0, marker="o", ms=11, color="gold", mec="darkorange", zorder=4, ls="none")
    ax.plot(pts[0, 0], pts[0, 1], marker="o", ms=7, color="tab:green", mec="black", zorder=5, ls="none")
    ax.plot(pts[-1, 0], pts[-1, 1], marker="s", ms=7, color="tab:red", mec="black", zorder=5, ls="none")
    handles = [Line2D([], [], color=THRUST_COLOR, lw=1.6, label="thrust (u > %g)" % threshold),
               Line2D([], [], color=COAST_COLOR, lw=1.6, label="coast"),
               Line2D([], [], marker="o", ms=7, color="tab:green", mec="black", ls="none",
                      label="departure (%s)" % s["departure_body"]),
               Line2D([], [], marker="s", ms=7, color="tab:red", mec="black", ls="none",
                      label="arrival (%s)" % s["arrival_body"]),
               Line2D([], [], marker="o", ms=9, color="gold", mec="darkorange", ls="none", label="Sun")] + handles
    lim = max(float(np.max(np.abs(pts))), 0.1) * 1.12
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x (AU)")
    ax.set_ylabel("y (AU)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(handles=handles, loc="upper right", fontsize=7.5, framealpha=0.85)
    ax.set_title(title_of(s), fontsize=10)
    fig.tight_layout()
    return fig


def plot_thrust(s, plt):
    t = s["t_days"] - s["t_days"][0]
    thr = np.clip(s["throttle"], 0.0, None) * s["thrust_n"]
    y = np.concatenate([thr, thr[-1:]])
    fig, ax = plt.subplots(figsize=(8.0, 4.0))
    ax.plot(t, y, drawstyle="steps-post", color=THRUST_COLOR, lw=1.2)
    ax.fill_between(t, y, step="post", color=THRUST_COLOR, alpha=0.25, lw=0)
    ax.set_xlim(t[0], t[-1])
    ax.set_ylim(0.0, max(s["thrust_n"], float(thr.max())) * 1.1)
    ax.set_xlabel("time from departure (days)")
    ax.set_ylabel("thrust (N)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(title_of(s), fontsize=10)
    fig.tight_layout()
    return fig


def write_plots(s, prefix, plt, threshold=0.5, orbits=True, dpi=150, close=True, arrows=40):
    """Writes PREFIX_trajectory.png and PREFIX_thrust.png; returns the paths."""
    outs = []
    for kind, make in (("trajectory", lambda: plot_trajectory(s, plt, threshold, orbits, arrows)),
                       ("thrust", lambda: plot_thrust(s, plt))):
        fig = make()
        out = "%s_%s.png" % (prefix, kind)
        fig.savefig(out, dpi=dpi)
        outs.append(out)
        if close:
            plt.close(fig)
    return outs


def main(argv=None):
    ap = argparse.ArgumentParser(description="Plots a Spiral rendezvous solution (thesis Fig. 3.1, 3.3).")
    ap.add_argument("solution", help="solution JSON file (format spiral-solution)")
    ap.add_argument("-o", "--output", metavar="PREFIX",
                    help="output prefix (default: the solution path without .json)")
    ap.add_argument("--show", action="store_true", help="also show the figures interactively")
    ap.add_argument("--thrust-threshold", type=float, default=0.5, metavar="U",
                    help="stages with throttle > U are drawn as thrust arcs (default 0.5)")
    ap.add_argument("--arrows", type=int, default=40, metavar="N",
                    help="at most N thrust arrows, spread over the thrusting stages (default 40, 0 = none)")
    ap.add_argument("--no-orbits", action="store_true", help="do not draw the bodies' orbits")
    ap.add_argument("--dpi", type=int, default=150, help="PNG resolution (default 150)")
    args = ap.parse_args(argv)

    import matplotlib
    if not args.show:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    try:
        s = load_solution(args.solution)
    except InputError as e:
        sys.stderr.write("plot_rendezvous: %s\n" % e)
        return 2
    prefix = args.output
    if not prefix:
        prefix = args.solution[:-5] if args.solution.endswith(".json") else args.solution
    try:
        outs = write_plots(s, prefix, plt, args.thrust_threshold, not args.no_orbits, args.dpi,
                           close=not args.show, arrows=args.arrows)
    except OSError as e:
        sys.stderr.write("plot_rendezvous: cannot write %s_*.png: %s\n" % (prefix, e))
        return 2
    for out in outs:
        print(out)
    if args.show:
        plt.show()
    return 0


if __name__ == "__main__":
    sys.exit(main())
