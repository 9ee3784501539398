"""One cold-start solve of a generated config, for crtbp_robustness.py and
manyrev_robustness.py: `spiral solve` with a timeout, the solution's summary, and
`spiral verify` of a converged solution; and the checks of the options both take."""
import json
import os
import subprocess
import sys
import time


def check_common_args(parser, a):
    """Refuses (parser.error: the option and its value, exit 2) a --cases below 1, a
    --timeout that is not positive and a --spiral that is not an executable."""
    if a.cases < 1:
        parser.error(f"--cases = {a.cases}: must be at least 1")
    if not a.timeout > 0:
        parser.error(f"--timeout = {a.timeout}: must be positive")
    if not os.access(a.spiral, os.X_OK):
        parser.error(f"--spiral = {a.spiral}: not an executable (build with cmake --build --preset release)")


def require_cases(cases, only):
    """Exits 2, naming --only, when no generated case is left to solve."""
    if not cases:
        print(f"--only = {only!r}: no generated case's name contains it", file=sys.stderr)
        sys.exit(2)


def solve_and_verify(spiral, cfg, sol, timeout, env=None):
    """Solves `cfg` into `sol` (removed first) and returns (result, solution): result
    has wall_s and exit, and termination, message, iterations, psi and verified (exit 0
    of `spiral verify`, run only when the solve exited 0); solution is the solution
    file's JSON, or None (then termination is "error" and message the last line the
    solve printed, or "timeout")."""
    sol.unlink(missing_ok=True)
    t0 = time.monotonic()
    try:
        r = subprocess.run([spiral, "solve", str(cfg), "--output", str(sol), "--quiet"], env=env,
                           capture_output=True, text=True, timeout=timeout)
        rc, err = r.returncode, (r.stdout + r.stderr).strip().splitlines()
    except subprocess.TimeoutExpired:
        rc, err = None, ["timeout"]
    res = {"wall_s": round(time.monotonic() - t0, 3), "exit": rc}
    # `spiral solve` exits 1 when the solve did not converge and still writes the iterate.
    if not (sol.exists() and rc in (0, 1)):
        res.update(termination="error", message=err[-1] if err else "", verified=False)
        return res, None
    d = json.loads(sol.read_text())
    s = d["summary"]
    res.update(termination=s["termination"], message=s["message"], iterations=s["iterations"],
               psi=s["constraint_norm"])
    res["verified"] = rc == 0 and subprocess.run(
        [spiral, "verify", str(sol)], capture_output=True, text=True, timeout=timeout).returncode == 0
    return res, d


def outcome(r):
    """"converged" (and verified), "converged, NOT verified", or the termination."""
    if r["termination"] == "converged" and r["exit"] == 0:
        return "converged" if r["verified"] else "converged, NOT verified"
    return r["termination"]
