"""Pieces shared by Spiral's plot scripts. Imports only the standard library
at module level, so that ensure_matplotlib() can run before numpy is needed."""

import os
import sys


class InputError(Exception):
    """An unusable input file; the message is one line naming the reason."""


def read_json(path):
    """A JSON file, or InputError naming why it cannot be read."""
    import json
    if not os.path.isfile(path):
        raise InputError("%s: no such file" % path)
    try:
        with open(path, "r", encoding="utf-8") as f:
            return json.load(f)
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("%s: cannot read: %s" % (path, e))
    except json.JSONDecodeError as e:
        raise InputError("%s: malformed JSON: %s" % (path, e))


def ensure_matplotlib():
    """`#!/usr/bin/env python3` may find an interpreter without matplotlib (a
    pyenv or venv one). Falls back to the system interpreter, which has the
    Debian package python3-matplotlib (tools/setup.sh installs it)."""
    try:
        import matplotlib  # noqa: F401
        import numpy  # noqa: F401
    except ImportError:
        system = "/usr/bin/python3"
        if (os.environ.get("SPIRAL_PLOT_REEXEC") != "1" and os.path.exists(system)
                and os.path.realpath(sys.executable) != os.path.realpath(system)):
            os.environ["SPIRAL_PLOT_REEXEC"] = "1"
            os.execv(system, [system] + sys.argv)
        sys.stderr.write("%s: matplotlib and numpy are required (Debian: apt-get install "
                         "python3-matplotlib)\n" % os.path.basename(sys.argv[0]))
        sys.exit(2)


def hermite_points(t_s, r, v, sub):
    """Positions at `sub` equal substeps of each stage (cubic Hermite from the
    stage's end positions and velocities), plus the final point. Returns an
    array of N*sub+1 rows; row k*sub is the stage boundary k."""
    import numpy as np
    n = r.shape[0] - 1
    if sub <= 1:
        return r.copy()
    dt = np.diff(t_s)[:, None, None]
    s = (np.arange(sub) / sub)[None, :, None]
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    p = (h00 * r[:-1, None, :] + h10 * dt * v[:-1, None, :] + h01 * r[1:, None, :] + h11 * dt * v[1:, None, :])
    return np.vstack([p.reshape(n * sub, 3), r[-1:]])
