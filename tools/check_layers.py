#!/usr/bin/env python3
"""The layers of problems/ (README, "Layout"): no layer includes one above it.

    astro     units, epochs, ephemerides, orbital elements
    dynamics  AD jets, RK8 integrators, models and forces        (astro)
    io        strict TOML reader, shared schema readers, JSON     (astro)
    phase     integrated phases, control sets, stage terms        (astro, dynamics)
    kinds/K   one problem kind                                    (all of the above, and K itself)

ddp/ is below all of them. Scans every #include "spiral/<layer>/..." in
problems/include/spiral/<layer>/ and problems/src/<layer>/; prints each violation and
exits 1 if there is one. `--root DIR` checks another tree (the test's synthetic one).
"""
import argparse
import pathlib
import re
import sys

ALLOWED = {
    "astro": {"ddp", "astro"},
    "dynamics": {"ddp", "astro", "dynamics"},
    "io": {"ddp", "astro", "io"},
    "phase": {"ddp", "astro", "dynamics", "phase"},
    "kinds": {"ddp", "astro", "dynamics", "io", "phase"},  # plus its own kind
}
INCLUDE = re.compile(r'^\s*#\s*include\s*[<"]spiral/([a-z_]+)/(?:([a-z_]+)/)?')


def layer_of(path, base):
    parts = path.relative_to(base).parts
    if parts[0] == "kinds":
        return "kinds", parts[1]
    return parts[0], None


def check(root):
    problems = root / "problems"
    violations = []
    files = 0
    for base in (problems / "include" / "spiral", problems / "src"):
        for f in sorted(base.rglob("*.[ch]pp")):
            layer, kind = layer_of(f, base)
            if layer not in ALLOWED:
                violations.append(f"{f}: not in a layer ({', '.join(ALLOWED)})")
                continue
            files += 1
            for n, line in enumerate(f.read_text().splitlines(), 1):
                m = INCLUDE.match(line)
                if not m:
                    continue
                target, sub = m.group(1), m.group(2)
                ok = target in ALLOWED[layer] or (layer == "kinds" and target == "kinds" and sub == kind)
                if not ok:
                    violations.append(f"{f}:{n}: layer '{layer if not kind else 'kinds/' + kind}' "
                                      f"includes {line.strip()}")
    return files, violations


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", default=str(pathlib.Path(__file__).resolve().parents[1]))
    ap.add_argument("--self-test", action="store_true",
                    help="check that a synthetic tree with one upward include and one include of another kind fails")
    args = ap.parse_args()
    if args.self_test:
        return self_test()
    files, violations = check(pathlib.Path(args.root))
    for v in violations:
        print(v)
    if files == 0:
        print(f"no sources under {args.root}/problems")
        return 1
    print(f"{files} files, {len(violations)} layering violation(s)")
    return 1 if violations else 0


def self_test():
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        root = pathlib.Path(d)
        inc = root / "problems" / "include" / "spiral"
        for rel, text in {
            "astro/units.hpp": '#include <spiral/ddp/problem.hpp>\n',
            "dynamics/model.hpp": '#include <spiral/astro/units.hpp>\n#include "spiral/phase/x.hpp"\n',
            "kinds/a/a.hpp": '#include <spiral/kinds/a/b.hpp>\n#include <spiral/kinds/b/b.hpp>\n',
        }.items():
            (inc / rel).parent.mkdir(parents=True, exist_ok=True)
            (inc / rel).write_text(text)
        (root / "problems" / "src").mkdir()
        files, violations = check(root)
        expected = ['dynamics/model.hpp:2', 'kinds/a/a.hpp:2']
        found = [next((v for v in violations if e in v), None) for e in expected]
        ok = files == 3 and len(violations) == 2 and all(found)
        print("self-test:", "passed" if ok else f"FAILED ({violations})")
        return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
