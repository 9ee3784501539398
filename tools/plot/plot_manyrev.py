#!/usr/bin/env python3
"""Plots a many-revolution geocentric solution of Spiral (thesis ch. 4).

    plot_manyrev.py SOLUTION.json [-o PREFIX] [--show] [--thrust-threshold U]
                    [--zoom-revs N] [--dpi D]

Reads a "spiral-manyrev-solution" JSON file and writes three PNG files:

  PREFIX_projection.png  equatorial (x-y) projection in km, thrust arcs orange,
                         coast arcs blue, first and final revolutions in black,
                         Earth as a filled circle (thesis Fig. 4.2)
  PREFIX_elements.png    osculating semi-major axis, periapsis and apoapsis
                         radius, eccentricity and inclination against time
                         (thesis Fig. 4.4, 4.12)
  PREFIX_thrust.png      thrust magnitude against time, whole transfer and the
                         last few revolutions (thesis Fig. 4.3)

and, for a solution with the eclipse model (trajectory.sunlight, thesis ch. 5):

  PREFIX_eclipses.png    (a) the sunlight fraction gamma_L and the thrust
                         gamma_L T_max u against time, forced coasts marked;
                         (b) the equatorial projection with the eclipse arcs
                         shaded from black (total eclipse) to light grey
                         (sunlight), thesis Fig. 5.4

and, for a solution with beta angles (trajectory.beta_deg, thesis sec. 6.2):

  PREFIX_eclipse_map.png the eclipse map: contours of the circular-orbit eclipse
                         duration (eq. 6.11, cylindrical shadow) over the beta
                         angle and the orbit radius, with the trajectory's
                         (beta, r) on it and its eclipses marked (Fig. 6.12)

PREFIX defaults to the solution's path without ".json". Exit status 0 on
success, 2 for a missing, malformed or foreign file or a bad argument.
"""

import os
import sys


sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _plot_common import InputError, hermite_points, ensure_matplotlib as _ensure_matplotlib  # noqa: E402


_ensure_matplotlib()

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402

import numpy as np  # noqa: E402

EARTH_RADIUS_KM = 6378.136
THRUST_COLOR = "tab:orange"
COAST_COLOR = "tab:blue"
FORMAT = "spiral-manyrev-solution"
# Total number of points drawn in the projection; stages are subdivided (cubic
# Hermite in time, from the positions and velocities at both ends) while this
# allows, and the drawing is decimated to it beyond.
POINT_BUDGET = 1_000_000
MAX_SUBSTEPS = 8


def load_solution(path):
    """Returns the parsed solution as a dict of numpy arrays and metadata;
    raises InputError with a one-line reason for anything unusable."""
    if not os.path.isfile(path):
        raise InputError("%s: no such file" % path)
    try:
        with open(path, "r", encoding="utf-8") as f:
            j = json.load(f)
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    except json.JSONDecodeError as e:
        raise InputError("%s: malformed JSON: %s" % (path, e))
    if not isinstance(j, dict) or j.get("format") != FORMAT:
        found = j.get("format") if isinstance(j, dict) else None
        raise InputError("%s: not a many-revolution solution (field 'format' is %s, expected \"%s\")"
                         % (path, json.dumps(found), FORMAT))
    prob = j.get("problem")
    tr = j.get("trajectory")
    if not isinstance(prob, dict) or not isinstance(tr, dict):
        raise InputError("%s: missing object 'problem' or 'trajectory'" % path)

    def arr(name, shape_tail=()):
        if name not in tr:
            raise InputError("%s: missing trajectory.%s" % (path, name))
        try:
            a = np.asarray(tr[name], dtype=float)
        except (TypeError, ValueError):
            raise InputError("%s: trajectory.%s is not a numeric array" % (path, name))
        if a.ndim != 1 + len(shape_tail) or a.shape[1:] != shape_tail:
            raise InputError("%s: trajectory.%s has shape %s" % (path, name, a.shape))
        return a

    s = {"path": path, "json": j, "problem": prob}
    s["t_days"] = arr("t_days")
    s["r"] = arr("r_km", (3,))
    s["v"] = arr("v_kms", (3,))
    s["throttle"] = arr("throttle")
    n = s["throttle"].size
    if n < 1:
        raise InputError("%s: trajectory has no stages" % path)
    for name in ("t_days", "r", "v"):
        if s[name].shape[0] != n + 1:
            raise InputError("%s: trajectory.%s has %d entries, expected stages + 1 = %d"
                             % (path, {"r": "r_km", "v": "v_kms"}.get(name, name), s[name].shape[0], n + 1))
    s["sunlight"] = arr("sunlight") if "sunlight" in tr else None
    s["beta_deg"] = arr("beta_deg") if "beta_deg" in tr else None
    if s["beta_deg"] is not None and s["beta_deg"].size != n + 1:
        raise InputError("%s: trajectory.beta_deg has %d entries, expected stages + 1 = %d"
                         % (path, s["beta_deg"].size, n + 1))
    if s["sunlight"] is not None and s["sunlight"].size != n + 1:
        raise InputError("%s: trajectory.sunlight has %d entries, expected stages + 1 = %d"
                         % (path, s["sunlight"].size, n + 1))
    s["coast"] = arr("forced_coast") if "forced_coast" in tr else None
    if s["coast"] is not None and s["coast"].size != n:
        raise InputError("%s: trajectory.forced_coast has %d entries, expected %d" % (path, s["coast"].size, n))
    s["tau"] = arr("tau") if "tau" in tr else None
    if s["tau"] is not None and s["tau"].size != n + 1:
        s["tau"] = None
    s["mass"] = arr("mass_kg") if "mass_kg" in tr else None
    if s["mass"] is not None and s["mass"].size != n + 1:
        s["mass"] = None
    try:
        s["mu"] = float(prob["mu_earth_km3s2"])
    except (KeyError, TypeError, ValueError):
        s["mu"] = 398600.4418
        sys.stderr.write("%s: problem.mu_earth_km3s2 missing, using %.7g\n" % (path, s["mu"]))
    try:
        s["thrust_n"] = float(prob["thrust_n"])
    except (KeyError, TypeError, ValueError):
        raise InputError("%s: missing problem.thrust_n" % path)
    for name in ("t_days", "r", "v", "throttle"):
        if not np.all(np.isfinite(s[name])):
            raise InputError("%s: non-finite values in trajectory.%s" % (path, name))
    return s


def osculating_elements(r, v, mu):
    """Two-body elements for rows of r (km) and v (km/s): a, e, i (rad), rp, ra."""
    rn = np.linalg.norm(r, axis=1)
    v2 = np.einsum("ij,ij->i", v, v)
    h = np.cross(r, v)
    hn = np.linalg.norm(h, axis=1)
    energy = 0.5 * v2 - mu / rn
    with np.errstate(divide="ignore", invalid="ignore"):
        a = -mu / (2.0 * energy)
        evec = np.cross(v, h) / mu - r / rn[:, None]
        e = np.linalg.norm(evec, axis=1)
        inc = np.arccos(np.clip(h[:, 2] / hn, -1.0, 1.0))
        p = hn * hn / mu
        rp = p / (1.0 + e)
        ra = np.where(e < 1.0, p / (1.0 - e), np.nan)
    return a, e, inc, rp, ra


def swept_revolutions(pts, normal=None):
    """Cumulative revolutions about the Earth along a polyline of positions:
    the summed angle between successive radius vectors over 2 pi."""
    a, b = pts[:-1], pts[1:]
    c = np.cross(a, b)
    cn = np.linalg.norm(c, axis=1)
    if normal is not None:  # signed by the sense of the motion
        cn = np.copysign(cn, c @ normal)
    ang = np.arctan2(cn, np.einsum("ij,ij->i", a, b))
    return np.concatenate([[0.0], np.cumsum(ang)]) / (2.0 * math.pi)


def stage_revolutions(s):
    """Revolutions completed at each stage boundary (N+1 values). With the
    anomaly as independent variable each stage spans 1/stages_per_revolution of
    a revolution, so k / stages_per_revolution when the problem's fields agree
    with the trajectory; otherwise the angle swept by the radius vector."""
    prob, n = s["problem"], s["throttle"].size
    if s.get("tau") is not None and prob.get("mesh") == "refined":
        return (s["tau"] - s["tau"][0]) / (2.0 * math.pi)  # the anomaly of each stage boundary
    spr, revs = prob.get("stages_per_revolution"), prob.get("revolutions")
    if (isinstance(spr, (int, float)) and isinstance(revs, (int, float)) and spr > 0
            and abs(revs * spr - n) < 1.0):
        return np.arange(n + 1) / float(spr)
    r, v = s["r"], s["v"]
    sub = 4
    pts = hermite_points(s["t_days"] * 86400.0, r, v, sub)
    normal = np.cross(r[0], v[0])
    return swept_revolutions(pts, normal / np.linalg.norm(normal))[::sub]


def arc_polylines(pts, sub, thrust):
    """Splits the points into runs of stages of the same kind. Returns a list of
    (k x 2) arrays and a matching list of booleans (thrust or not)."""
    n = thrust.size
    change = np.flatnonzero(thrust[1:] != thrust[:-1]) + 1  # first stage of each new run
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [n]])
    segs = [pts[s * sub:e * sub + 1, :2] for s, e in zip(starts, ends)]
    return segs, thrust[starts]


def title_of(s):
    prob, j = s["problem"], s["json"]
    name = prob.get("name", os.path.basename(s["path"]))
    parts = [str(name)]
    revs = prob.get("revolutions")
    if isinstance(revs, (int, float)):
        parts.append("%g rev" % revs)
    mf = j.get("final_mass_kg")
    if not isinstance(mf, (int, float)) and s["mass"] is not None:
        mf = float(s["mass"][-1])
    if isinstance(mf, (int, float)):
        parts.append("$m_f$ = %.2f kg" % mf)
    tof = j.get("tof_days")
    if not isinstance(tof, (int, float)):
        tof = float(s["t_days"][-1] - s["t_days"][0])
    parts.append("TOF = %.2f d" % tof)
    return ", ".join(parts)


def equatorial_frame(ax, s, pts):
    """The Earth as a filled circle and equal x-y axes in km around the points."""
    from matplotlib.patches import Circle

    re = s["problem"].get("r_earth_km")
    re = float(re) if isinstance(re, (int, float)) and re > 0 else EARTH_RADIUS_KM
    ax.add_patch(Circle((0.0, 0.0), re, facecolor="tab:green", edgecolor="darkgreen", lw=0.5, zorder=4))
    ext = float(np.max(np.abs(pts[:, :2]))) * 1.05
    ax.set_xlim(-ext, ext)
    ax.set_ylim(-ext, ext)
    ax.set_aspect("equal")
    ax.set_xlabel("x (km)")
    ax.set_ylabel("y (km)")
    ax.ticklabel_format(style="sci", scilimits=(-3, 4))


def plot_projection(s, plt, threshold):
    from matplotlib.collections import LineCollection
    from matplotlib.lines import Line2D

    r, v = s["r"], s["v"]
    n = s["throttle"].size
    sub = int(max(1, min(MAX_SUBSTEPS, POINT_BUDGET // n)))
    pts = hermite_points(s["t_days"] * 86400.0, r, v, sub)
    thrust = s["throttle"] > threshold

    # Revolutions along the curve: the first and final ones are overlaid.
    revs = np.interp(np.arange(pts.shape[0]) / sub, np.arange(n + 1), stage_revolutions(s))
    total = revs[-1]
    i1 = int(np.searchsorted(revs, min(1.0, total) - 1e-9, side="left"))
    i2 = int(np.searchsorted(revs, max(0.0, total - 1.0) + 1e-9, side="right")) - 1
    first = pts[:i1 + 1]
    last = pts[max(0, i2):]

    # Beyond the budget (long transfers at one point per stage), draw every
    # stride-th point of each arc; arcs keep their end points.
    stride = int(max(1, math.ceil(pts.shape[0] / POINT_BUDGET)))
    segs, kinds = arc_polylines(pts, sub, thrust)
    if stride > 1:
        segs = [sg if sg.shape[0] <= 2 * stride else np.vstack([sg[:-1:stride], sg[-1:]]) for sg in segs]

    fig, ax = plt.subplots(figsize=(8.0, 8.0))
    lw = 0.6 if n < 20000 else 0.3
    colors = [THRUST_COLOR if k else COAST_COLOR for k in kinds]
    ax.add_collection(LineCollection(segs, colors=colors, linewidths=lw, zorder=2))
    ax.plot(first[:, 0], first[:, 1], color="black", lw=1.4, zorder=3)
    ax.plot(last[:, 0], last[:, 1], color="black", lw=1.4, zorder=3)
    equatorial_frame(ax, s, pts)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_title(title_of(s), fontsize=10)
    ax.legend(handles=[Line2D([], [], color=THRUST_COLOR, label="thrust (u > %g)" % threshold),
                       Line2D([], [], color=COAST_COLOR, label="coast"),
                       Line2D([], [], color="black", lw=1.4, label="first and final revolutions")],
              loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def plot_elements(s, plt):
    a, e, inc, rp, ra = osculating_elements(s["r"], s["v"], s["mu"])
    t = s["t_days"]
    fig, axs = plt.subplots(3, 1, figsize=(8.0, 8.5), sharex=True)
    ax = axs[0]
    ax.plot(t, ra, color="tab:red", lw=0.8, label="apoapsis radius")
    ax.plot(t, a, color="black", lw=0.8, label="semi-major axis")
    ax.plot(t, rp, color="tab:blue", lw=0.8, label="periapsis radius")
    ax.set_ylabel("km")
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 4))
    ax.legend(fontsize=8, loc="best")
    axs[1].plot(t, e, color="black", lw=0.8)
    axs[1].set_ylabel("eccentricity")
    axs[2].plot(t, np.degrees(inc), color="black", lw=0.8)
    axs[2].set_ylabel("inclination (deg)")
    axs[2].set_xlabel("time (days)")
    for ax, lab in zip(axs, "abc"):
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.text(0.01, 0.95, "(%s)" % lab, transform=ax.transAxes, va="top", fontsize=9,
                bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1.5))
    axs[0].set_title(title_of(s), fontsize=10)
    axs[2].set_xlim(t[0], t[-1])
    fig.tight_layout()
    return fig


def stage_steps(t, y):
    """Vertices of a piecewise-constant y over [t_k, t_k+1] (N stages, N+1 times)."""
    return t, np.concatenate([y, y[-1:]])


def envelope(t, y, bins):
    """Per-bin minimum and maximum of a piecewise-constant y (stage k on
    [t_k, t_k+1]) over `bins` equal time bins: what a step plot of many more
    stages than pixels shows, at a fraction of the drawing cost."""
    edges = np.linspace(t[0], t[-1], bins + 1)
    i0 = np.clip(np.searchsorted(t, edges[:-1], side="right") - 1, 0, y.size - 1)
    hi = np.maximum.reduceat(y, i0)
    lo = np.minimum.reduceat(y, i0)
    # Where a bin holds no stage start, reduceat gives the next stage: use the
    # one covering the bin. The stage covering the next edge overlaps too.
    empty = np.concatenate([i0[1:] == i0[:-1], [False]])
    hi[empty] = y[i0[empty]]
    lo[empty] = y[i0[empty]]
    nxt = np.concatenate([i0[1:], [i0[-1]]])
    hi = np.maximum(hi, y[nxt])
    lo = np.minimum(lo, y[nxt])
    return edges, lo, hi


ENVELOPE_BINS = 2000  # about the panel width in pixels at 150 dpi


def draw_thrust(ax, t, thr):
    n = thr.size
    if n > 4 * ENVELOPE_BINS:
        edges, lo, hi = envelope(t, thr, ENVELOPE_BINS)
        lo2, hi2 = np.concatenate([lo, lo[-1:]]), np.concatenate([hi, hi[-1:]])
        ax.fill_between(edges, 0.0, lo2, step="post", color=THRUST_COLOR, alpha=0.25, lw=0)
        ax.fill_between(edges, lo2, hi2, step="post", color=THRUST_COLOR, alpha=0.9, lw=0)
        ax.plot(edges, hi2, drawstyle="steps-post", color=THRUST_COLOR, lw=0.5)
        return
    tt, yy = stage_steps(t, thr)
    ax.plot(tt, yy, drawstyle="steps-post", color=THRUST_COLOR, lw=0.5 if n > 2000 else 0.9)
    ax.fill_between(tt, yy, step="post", color=THRUST_COLOR, alpha=0.25, lw=0)


def stage_thrust(s):
    """Thrust per stage (N): T_max u, times the stage's mean sunlight fraction
    with the eclipse model (T_a = gamma_L T_max, thesis eq. 5.14)."""
    thr = np.clip(s["throttle"], 0.0, None) * s["thrust_n"]
    if s.get("sunlight") is not None:
        g = s["sunlight"]
        thr = thr * 0.5 * (g[:-1] + g[1:])
    return thr


def plot_thrust(s, plt, zoom_revs):
    t = s["t_days"]
    thr = stage_thrust(s)
    revs = stage_revolutions(s)
    total = revs[-1]
    k0 = int(np.searchsorted(revs, max(0.0, total - zoom_revs), side="right")) - 1
    k0 = max(0, min(k0, t.size - 2))
    top = max(s["thrust_n"], float(thr.max())) * 1.08 or 1.0
    fig, axs = plt.subplots(2, 1, figsize=(9.0, 6.5))
    for ax, k in ((axs[0], 0), (axs[1], k0)):
        draw_thrust(ax, t[k:], thr[k:])
        ax.set_xlim(t[k], t[-1])
        ax.set_ylim(0.0, top)
        ax.set_ylabel("thrust (N)")
        ax.grid(True, lw=0.3, alpha=0.5)
    axs[0].set_title(title_of(s), fontsize=10)
    box = dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1.5)
    axs[0].text(0.01, 0.95, "(a) entire transfer", transform=axs[0].transAxes, va="top", fontsize=9, bbox=box)
    axs[1].text(0.01, 0.95, "(b) last %.3g revolutions" % min(zoom_revs, total), transform=axs[1].transAxes,
                va="top", fontsize=9, bbox=box)
    axs[1].set_xlabel("time (days)")
    fig.tight_layout()
    return fig


def plot_eclipses(s, plt):
    from matplotlib.collections import LineCollection

    t, g = s["t_days"], s["sunlight"]
    fig = plt.figure(figsize=(9.0, 11.0))
    ax = fig.add_subplot(2, 1, 1)
    ax.plot(t, g, color="black", lw=0.6, label=r"sunlight fraction $\gamma_L$ (eq. 5.12)")
    thr = stage_thrust(s) / s["thrust_n"]
    tt, yy = stage_steps(t, thr)
    ax.fill_between(tt, yy, step="post", color=THRUST_COLOR, alpha=0.35, lw=0,
                    label=r"thrust $\gamma_L T_{max} u$ / $T_{max}$")
    if s.get("coast") is not None and np.any(s["coast"] > 0):
        c = (s["coast"] > 0).astype(float)
        tc, yc = stage_steps(t, c)
        ax.fill_between(tc, -0.08 * yc, 0.0, step="post", color="tab:blue", lw=0, label="forced coast (sec. 5.5)")
    ax.set_xlim(t[0], t[-1])
    ax.set_ylim(-0.1, 1.08)
    ax.set_xlabel("time (days)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3)
    ax.set_title(title_of(s), fontsize=10)
    ax2 = fig.add_subplot(2, 1, 2)
    r, v = s["r"], s["v"]
    n = s["throttle"].size
    sub = int(max(1, min(MAX_SUBSTEPS, POINT_BUDGET // n)))
    pts = hermite_points(t * 86400.0, r, v, sub)
    gp = np.interp(np.arange(pts.shape[0]) / sub, np.arange(n + 1), g)
    seg = np.stack([pts[:-1, :2], pts[1:, :2]], axis=1)
    shade = np.clip(0.5 * (gp[:-1] + gp[1:]), 0.0, 1.0)
    # Sunlit arcs light grey, eclipse arcs from grey to black.
    colors = np.stack([0.85 * shade] * 3 + [np.ones_like(shade)], axis=1)
    ax2.add_collection(LineCollection(seg, colors=colors, linewidths=0.4))
    equatorial_frame(ax2, s, pts)
    ax2.set_title("equatorial projection, eclipse arcs black (total) to light grey (sunlight)", fontsize=9)
    fig.tight_layout()
    return fig


def circular_eclipse_minutes(r, beta_deg, rb, mu):
    """Eq. 6.11-6.12: the eclipse duration (minutes) of a circular orbit of radius r (km)
    at beta angle beta in a cylindrical shadow of radius rb, 0 where there is none."""
    c = np.sqrt(np.clip(1.0 - (rb / r) ** 2, 0.0, None)) / np.cos(np.radians(beta_deg))
    period = 2.0 * np.pi * np.sqrt(r ** 3 / mu)
    return np.where(np.abs(c) < 1.0, np.arccos(np.clip(c, -1.0, 1.0)) * period / np.pi / 60.0, 0.0)


def plot_eclipse_map(s, plt):
    prob = s["problem"]
    # The central body's constants (files before the Mars transfer: the Earth of Table 4.1).
    mu, rb = float(prob.get("mu_earth_km3s2", 398600.44)), float(prob.get("r_earth_km", 6378.136))
    body = str(prob.get("central_body", "earth")).capitalize()
    rad = np.linalg.norm(s["r"], axis=1)
    beta = s["beta_deg"]
    fig, ax = plt.subplots(figsize=(9.0, 6.5))
    rmax = max(1.0e5, 1.05 * rad.max())
    rr = np.linspace(rb + 100.0, rmax, 400)
    bb = np.linspace(-90.0, 90.0, 721)
    B, R = np.meshgrid(bb, rr)
    D = circular_eclipse_minutes(R, B, rb, mu)
    top = np.nanmax(D)
    levels = np.linspace(0.0, top, 15)[1:] if top > 0 else [1.0]
    cs = ax.contourf(B, R, D, levels=levels, cmap="viridis", alpha=0.8)
    fig.colorbar(cs, ax=ax, label="eclipse duration of a circular orbit (min, eq. 6.11)")
    ax.plot(beta, rad, color="tab:red", lw=0.8, label="trajectory (osculating beta, radius)")
    ax.plot(beta[0], rad[0], "o", color="tab:red", ms=5, label="start")
    for e in s["json"].get("eclipses", []):
        k = int(e["first_stage"])
        ax.plot(beta[k], rad[k], "s", color="tab:blue" if e.get("cylinder") else "white", mec="tab:blue", ms=6)
    ax.plot([], [], "s", color="tab:blue", ms=6, label="eclipse (cylinder passage)")
    ax.plot([], [], "s", color="white", mec="tab:blue", ms=6, label="eclipse (penumbra only)")
    lo, hi = min(beta.min(), -10.0), max(beta.max(), 10.0)
    ax.set_xlim(lo - 5.0, hi + 5.0)
    ax.set_ylim(rb, rmax)
    ax.set_xlabel("beta angle (deg, eq. 6.9)")
    ax.set_ylabel("radius (km)")
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("%s eclipse map, cylindrical shadow: %s" % (body, title_of(s)), fontsize=10)
    fig.tight_layout()
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description="Plots a Spiral many-revolution solution (thesis Fig. 4.2-4.4, 4.12).")
    ap.add_argument("solution", help="solution JSON file (format spiral-manyrev-solution)")
    ap.add_argument("-o", "--output", metavar="PREFIX",
                    help="output prefix (default: the solution path without .json)")
    ap.add_argument("--show", action="store_true", help="also show the figures interactively")
    ap.add_argument("--thrust-threshold", type=float, default=0.5, metavar="U",
                    help="stages with throttle > U are drawn as thrust arcs (default 0.5)")
    ap.add_argument("--zoom-revs", type=float, default=5.0, metavar="N",
                    help="revolutions shown in the thrust zoom panel (default 5)")
    ap.add_argument("--dpi", type=int, default=150, help="PNG resolution (default 150)")
    args = ap.parse_args(argv)
    if not args.zoom_revs > 0:
        ap.error("--zoom-revs must be positive")

    import matplotlib
    if not args.show:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    try:
        s = load_solution(args.solution)
    except InputError as e:
        sys.stderr.write("plot_manyrev: %s\n" % e)
        return 2
    prefix = args.output
    if not prefix:
        prefix = args.solution[:-5] if args.solution.endswith(".json") else args.solution
    outs = []
    for kind, make in (("projection", lambda: plot_projection(s, plt, args.thrust_threshold)),
                       ("elements", lambda: plot_elements(s, plt)),
                       ("thrust", lambda: plot_thrust(s, plt, args.zoom_revs))) + (
                           (("eclipses", lambda: plot_eclipses(s, plt)),) if s["sunlight"] is not None else ()) + (
                           (("eclipse_map", lambda: plot_eclipse_map(s, plt)),) if s["beta_deg"] is not None else ()):
        fig = make()
        out = "%s_%s.png" % (prefix, kind)
        try:
            fig.savefig(out, dpi=args.dpi)
        except OSError as e:
            sys.stderr.write("plot_manyrev: cannot write %s: %s\n" % (out, e))
            return 2
        outs.append(out)
        if not args.show:
            plt.close(fig)
    for out in outs:
        print(out)
    if args.show:
        plt.show()
    return 0


if __name__ == "__main__":
    sys.exit(main())
