#!/usr/bin/env python3
"""The MPI islands of `spiral search` (README, "Searching on a cluster"), through mpirun.

Runs `mpirun -np 2 --oversubscribe` on loopback (with --allow-run-as-root when root)
on a quick Earth-Mars search (20 stages, K = 1 per island) and checks:

1. both ranks' solutions end up in rank 0's one archive, each row with its rank, and
   every hop of both islands in the one hop log, with the archive ids of the other
   island's solutions;
2. migration happens: islands log immigrants from the other, and one is taken;
   with three islands and broadcast-best, every island's verified results are the
   archive's rows plus the duplicates counted in them;
3. --resume restarts every island from the archive's best;
4. a SIGKILL of the worker ends the job and leaves an archive that passes
   PRAGMA integrity_check and holds every solution it held before the kill;
5. Ctrl-C (SIGINT to mpirun) stops every rank and marks the run interrupted.

Usage: islands_test.py --spiral BIN --mpirun MPIRUN --source DIR --out DIR
Exit 0 when every check passes, 1 otherwise (each failure printed).
"""
import argparse
import json
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import time

FAILURES = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        FAILURES.append(what)
    return cond


def quick_config(src, hops, extra=""):
    with open(os.path.join(src, "configs", "earth_mars_search.toml")) as f:
        s = f.read()
    for a, b in (("stages = 40", "stages = 20"), ("steps_per_stage = 1", "steps_per_stage = 2"),
                 ("max_hops = 1000", "max_hops = %d" % hops), ("minutes = 60.0\n", ""),
                 ("# concurrency = 2", "concurrency = 1")):
        if a not in s:
            sys.exit("islands_test: %r not in the shipped search config" % a)
        s = s.replace(a, b, 1)
    return s.replace("[search]\n", "[search]\n" + extra, 1)


def mpirun_cmd(args, np=2, extra=()):
    cmd = [args.mpirun, "-np", str(np), "--oversubscribe"]
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return cmd + list(extra) + [args.spiral]


def rows(db):
    con = sqlite3.connect("file:%s?mode=ro" % db, uri=True)
    try:
        return con.execute("SELECT id, run_id, rank, hop, final_mass_kg, parent_id FROM solutions ORDER BY id").fetchall()
    finally:
        con.close()


def integrity(db):
    if not os.path.exists(db):
        return "no archive"
    con = sqlite3.connect("file:%s?mode=ro" % db, uri=True)
    try:
        return con.execute("PRAGMA integrity_check").fetchone()[0]
    finally:
        con.close()


def runs(db):
    con = sqlite3.connect("file:%s?mode=ro" % db, uri=True)
    try:
        return con.execute("SELECT id, status, notes FROM runs ORDER BY id").fetchall()
    finally:
        con.close()


def worker_pids(rank, cwd):
    """PIDs of spiral processes started by mpirun as MPI rank `rank` in directory `cwd`."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open("/proc/%s/environ" % d, "rb") as f:
                env = f.read().split(b"\0")
            with open("/proc/%s/cmdline" % d, "rb") as f:
                cmd = f.read().split(b"\0")[0]
            if os.path.realpath(os.readlink("/proc/%s/cwd" % d)) != os.path.realpath(cwd):
                continue
        except OSError:
            continue
        if os.path.basename(cmd) == b"spiral" and ("OMPI_COMM_WORLD_RANK=%d" % rank).encode() in env:
            out.append(int(d))
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spiral", required=True)
    ap.add_argument("--mpirun", required=True)
    ap.add_argument("--source", required=True)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    args.spiral, args.source, args.out = map(os.path.abspath, (args.spiral, args.source, args.out))
    out = args.out
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")
    with open(os.path.join(out, "s.toml"), "w") as f:
        f.write(quick_config(args.source, 8, "migration_every_hops = 2\n"))

    # 1-2. Two islands, one archive, one hop log, migration.
    t0 = time.time()
    r = subprocess.run(mpirun_cmd(args) + ["search", "s.toml", "--archive", "a.db", "--hop-log", "hops.jsonl"],
                       cwd=out, env=env, capture_output=True, text=True, timeout=600)
    print(r.stdout[-2000:], r.stderr[-2000:], "(%.1f s)" % (time.time() - t0), sep="\n")
    check(r.returncode == 0, "two islands: mpirun exits 0 (got %d)" % r.returncode)
    db = os.path.join(out, "a.db")
    check(integrity(db) == "ok", "two islands: the archive passes integrity_check")
    rs = rows(db)
    ranks = {x[2] for x in rs}
    check(ranks == {0, 1}, "two islands: solutions of both ranks in one archive (ranks %s, %d rows)" % (ranks, len(rs)))
    rn = runs(db)
    check(len(rn) == 1 and rn[0][1] == "finished" and "2 islands" in rn[0][2],
          "two islands: one run, finished, its notes name the islands (%s)" % (rn,))
    check(re.search(r"from 2 islands", r.stdout) is not None, "two islands: the last line names the islands")
    lines = [json.loads(x) for x in open(os.path.join(out, "hops.jsonl"))]
    hops = [x for x in lines if x["kind"] == "hop"]
    for k in (0, 1):
        mine = sorted(x["hop"] for x in hops if x["rank"] == k)
        check(mine == list(range(9)), "hop log: island %d's hops 0-8 each once (%s)" % (k, mine))
    ids = {x[0] for x in rs}
    logged = [x for x in hops if x["rank"] == 1 and x["feasible"]]
    check(logged and all(x["archive_id"] in ids for x in logged),
          "hop log: island 1's feasible hops carry their archive ids")
    # An island sends its incumbent every 2 hops when it is feasible, never back to the
    # island that found it (so with two islands only one that found its own best sends).
    imm = [x for x in lines if x["kind"] == "immigration"]
    check(imm and all(x["from"]["rank"] == 1 - x["rank"] for x in imm),
          "migration: %d incumbent(s) received, each from the other island (%s)"
          % (len(imm), sorted({(x["from"]["rank"], x["rank"]) for x in imm})))
    check(any(x["accepted"] for x in imm), "migration: an immigrant became an island's incumbent")
    # A parent link across islands: a row whose parent was found by the other rank.
    by_id = {x[0]: x for x in rs}
    cross = [x for x in rs if x[5] in by_id and by_id[x[5]][2] != x[2]]
    print("rows with a parent on the other island: %d (of %d)" % (len(cross), len(rs)))

    # Three islands, broadcast-best: every rank's rows in the one archive, immigrants on
    # every island that had a worse incumbent.
    with open(os.path.join(out, "b.toml"), "w") as f:
        f.write(quick_config(args.source, 4, "migration_every_hops = 1\nmigration = \"broadcast-best\"\n"))
    r3 = subprocess.run(mpirun_cmd(args, np=3) + ["search", "b.toml", "--archive", "b.db", "--hop-log", "b.jsonl",
                                                  "--quiet"],
                        cwd=out, env=env, capture_output=True, text=True, timeout=600)
    check(r3.returncode == 0, "three islands: mpirun exits 0 (got %d; %s)" % (r3.returncode, r3.stderr[-300:]))
    b_lines = [json.loads(x) for x in open(os.path.join(out, "b.jsonl"))]
    # Every island's verified results are in the archive, as rows or counted in the row
    # of a near-identical optimum (the islands start from the same point, so their
    # first solves coincide).
    con = sqlite3.connect("file:%s?mode=ro" % os.path.join(out, "b.db"), uri=True)
    n_rows, n_dup = con.execute("SELECT count(*), sum(duplicates) FROM solutions").fetchone()
    con.close()
    feasible = [x for x in b_lines if x["kind"] == "hop" and x["feasible"]]
    check({x["rank"] for x in feasible} == {0, 1, 2} and n_rows + n_dup == len(feasible),
          "three islands: the %d verified results of ranks %s are the archive's %d rows + %d duplicates"
          % (len(feasible), sorted({x["rank"] for x in feasible}), n_rows, n_dup))
    check(sorted(x["hop"] for x in b_lines if x["kind"] == "hop") == sorted(list(range(5)) * 3),
          "three islands: hops 0-4 of each island in the hop log")
    b_imm = [x for x in b_lines if x["kind"] == "immigration"]
    check(b_imm and all(x["from"]["rank"] != x["rank"] for x in b_imm),
          "broadcast-best: %d incumbent(s) received, none from the receiving island itself" % len(b_imm))

    # 3. --resume: every island starts from the archive's best.
    best = max(rs, key=lambda x: x[4])
    con = sqlite3.connect(db)
    best_json = json.loads(con.execute("SELECT solution_json FROM solutions WHERE id = ?", (best[0],)).fetchone()[0])
    con.close()
    os.remove(os.path.join(out, "hops.jsonl"))
    r = subprocess.run(mpirun_cmd(args) + ["search", "s.toml", "--archive", "a.db", "--resume", "--hops", "1",
                                           "--hop-log", "hops.jsonl", "--quiet"],
                       cwd=out, env=env, capture_output=True, text=True, timeout=600)
    check(r.returncode == 0, "resume: mpirun exits 0 (got %d; %s)" % (r.returncode, r.stderr[-500:]))
    lines = [json.loads(x) for x in open(os.path.join(out, "hops.jsonl"))]
    starts = {x["rank"]: x["start"]["departure"] for x in lines if x["kind"] == "hop" and x["hop"] == 0}
    dep = best_json.get("departure") or best_json.get("spec", {}).get("departure")
    check(len(starts) == 2 and len(set(starts.values())) == 1,
          "resume: both islands start hop 0 from the same point (%s; best %s)" % (starts, dep))
    check(len(runs(db)) == 2, "resume: a second run")

    # 4. SIGKILL of the worker.
    with open(os.path.join(out, "k.toml"), "w") as f:
        f.write(quick_config(args.source, 10000, "migration_every_hops = 2\n"))
    kdb = os.path.join(out, "k.db")
    p = subprocess.Popen(mpirun_cmd(args) + ["search", "k.toml", "--archive", "k.db", "--quiet"], cwd=out, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    before = []
    deadline = time.time() + 300
    while time.time() < deadline and p.poll() is None:
        time.sleep(0.5)
        try:
            before = rows(kdb)
        except sqlite3.Error:
            continue
        if any(x[2] == 1 for x in before) and len(before) >= 3:
            break
    pids = worker_pids(1, out)
    if check(len(pids) == 1 and any(x[2] == 1 for x in before), "kill: the worker (pid %s) has archived solutions"
             % pids):
        before = rows(kdb)
        os.kill(pids[0], signal.SIGKILL)
    try:
        _, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
        check(False, "kill: mpirun ends the job after a worker's SIGKILL")
    check(p.returncode != 0, "kill: the job ends, mpirun exits non-zero (%s)" % p.returncode)
    check(integrity(kdb) == "ok", "kill: the archive passes integrity_check")
    after = rows(kdb)
    kept = {x[0] for x in before} <= {x[0] for x in after}
    check(kept, "kill: every one of the %d solutions archived before the kill is kept (%d now)"
          % (len(before), len(after)))

    # 5. Ctrl-C on mpirun: every rank stops, the run is marked interrupted.
    idb = os.path.join(out, "i.db")
    # mpirun sends every rank SIGTERM after the SIGINT and SIGKILL odls_base_sigkill_timeout
    # later (1 s by default); rank 0 marks the run within half of it. On a loaded 2-core CI
    # machine 0.5 s was once too short, so this run gives the 5 s that README "Searching on
    # a cluster" tells users to set for the same reason (--mca odls_base_sigkill_timeout).
    p = subprocess.Popen(mpirun_cmd(args, extra=("--mca", "odls_base_sigkill_timeout", "5")) +
                         ["search", "k.toml", "--archive", "i.db", "--quiet"], cwd=out, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 300
    while time.time() < deadline and p.poll() is None:
        time.sleep(0.5)
        try:
            if any(x[2] == 1 for x in rows(idb)):
                break
        except sqlite3.Error:
            continue
    t_int = time.time()
    p.send_signal(signal.SIGINT)
    try:
        _, err = p.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
    print("Ctrl-C: mpirun ended %.1f s after SIGINT, exit %s" % (time.time() - t_int, p.returncode))
    rn = runs(idb)
    check(len(rn) == 1 and rn[0][1] == "interrupted", "Ctrl-C: the run is marked interrupted (%s)" % (rn,))
    check(integrity(idb) == "ok", "Ctrl-C: the archive passes integrity_check")
    check(not worker_pids(0, out) and not worker_pids(1, out), "Ctrl-C: no island is left running")

    if FAILURES:
        print("%d check(s) failed" % len(FAILURES))
        return 1
    print("every check passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
