#!/usr/bin/env python3
"""Plans recorded on x86_64 and compared on aarch64 (.ci/aarch64).

  plans.py cases                            the cases, one a line: NAME MAP ARGS...
  plans.py record RECORD.json BRULE_BINARY   run `brule plan --map MAP ARGS --json` for every
                                             case, write the reports
  plans.py check RECORD.json BRULE_BINARY    run every case on this machine and compare it with
                                             RECORD (what .ci/run does on x86_64, so that the
                                             recording cannot go stale unnoticed)
  plans.py compare RECORD.json NAME REPORT.json
                                             REPORT (aarch64) against RECORD[NAME] (NAME is
                                             `<map stem>.<planner>`): same path, node ids,
                                             component counts, expansions; every number
                                             (weights = the expected masses, covariances,
                                             sizes, log masses) within 1e-12 (relative
                                             above 1)

`planning_time_s` (wall time) is not compared. Re-record after a change that moves plans, on
x86_64, from the repository root: cargo build --release &&
python3 .ci/plans.py record .ci/plans-x86_64.json target/release/brule
"""
import glob
import json
import os
import subprocess
import sys

# Every map in maps/ with every planner: exact BRULE, BRULE with spot-xavier's bound K = 128,
# BRULE-E (N = 100, seed 0), the optimistic BRM.
PLANNERS = {
    "brule": ["--planner", "brule"],
    "brule-k128": ["--planner", "brule", "--size", "128"],
    "brule-e": ["--planner", "brule-e"],
    "brm-optimistic": ["--planner", "brm-optimistic"],
}
# Not a case: exact BRULE on paper-grid needs 6291456 mixture components, over the planner's
# limit; it refuses after minutes of search (brule-k128 covers that map).
EXCLUDED = {("paper-grid", "brule")}
TOLERANCE = 1e-12
IGNORED = {"planning_time_s"}


def cases():
    for m in sorted(glob.glob("maps/*.yaml")):
        stem = os.path.basename(m)[: -len(".yaml")]
        for p, args in PLANNERS.items():
            if (stem, p) not in EXCLUDED:
                yield f"{stem}.{p}", m, args


def record(out, binary):
    plans = {}
    for name, m, args in cases():
        if True:
            res = subprocess.run([binary, "plan", "--map", m, *args, "--json"],
                                 capture_output=True, text=True, check=True)
            rep = json.loads(res.stdout)
            for k in IGNORED:
                rep.pop(k, None)
            plans[name] = rep
            print(f"{name}: {rep['roadmap_nodes']} final size {rep['final_size']:.6e}", file=sys.stderr)
    with open(out, "w") as f:
        json.dump({"recorded_on": "x86_64", "tolerance": TOLERANCE, "plans": plans}, f, indent=1, sort_keys=True)
        f.write("\n")


def diffs(a, b, path="$"):
    """Yields the differences between the recorded value a and the measured b."""
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None or isinstance(a, str):
        if a != b:
            yield f"{path}: recorded {a!r}, got {b!r}"
    elif isinstance(a, int) and isinstance(b, int):
        if a != b:
            yield f"{path}: recorded {a}, got {b}"
    elif isinstance(a, (int, float)) and isinstance(b, (int, float)):
        if abs(a - b) > TOLERANCE * max(1.0, abs(a)):
            yield f"{path}: recorded {a!r}, got {b!r} (difference {abs(a - b):.3e})"
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            yield f"{path}: recorded {len(a)} entries, got {len(b)}"
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                yield from diffs(x, y, f"{path}[{i}]")
    elif isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k in IGNORED:
                continue
            if k not in a or k not in b:
                yield f"{path}.{k}: only in the {'recording' if k in a else 'report'}"
            else:
                yield from diffs(a[k], b[k], f"{path}.{k}")
    else:
        yield f"{path}: recorded {type(a).__name__}, got {type(b).__name__}"


def compare(record_file, name, report_file):
    with open(record_file) as f:
        plans = json.load(f)["plans"]
    if name not in plans:
        print(f"{name}: not in {record_file} (re-record it, see its header)", file=sys.stderr)
        return 1
    try:
        with open(report_file) as f:
            rep = json.load(f)
    except (OSError, ValueError) as e:
        print(f"{name}: no report: {e}", file=sys.stderr)
        return 1
    found = list(diffs(plans[name], rep))
    for d in found[:20]:
        print(f"{name}: {d}", file=sys.stderr)
    return 1 if found else 0


def check(record_file, binary):
    """Every case planned now against the recording: exit 1 on any difference or missing case."""
    with open(record_file) as f:
        plans = json.load(f)["plans"]
    failed = []
    names = set()
    for name, m, args in cases():
        names.add(name)
        res = subprocess.run([binary, "plan", "--map", m, *args, "--json"],
                             capture_output=True, text=True)
        if res.returncode != 0:
            print(f"{name}: brule plan failed: {res.stderr.strip()}", file=sys.stderr)
            failed.append(name)
            continue
        if name not in plans:
            print(f"{name}: not in {record_file}", file=sys.stderr)
            failed.append(name)
            continue
        found = list(diffs(plans[name], json.loads(res.stdout)))
        for d in found[:5]:
            print(f"{name}: {d}", file=sys.stderr)
        if found:
            failed.append(name)
    for extra in sorted(set(plans) - names):
        print(f"{extra}: recorded but no longer a case", file=sys.stderr)
        failed.append(extra)
    if failed:
        print(f"plans: {len(failed)} case(s) differ from {record_file}: {', '.join(failed)}; "
              "if the change is meant, re-record (see the header of .ci/plans.py)", file=sys.stderr)
        return 1
    print(f"plans: all {len(names)} cases equal {record_file}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 2 and sys.argv[1] == "cases":
        for name, m, args in cases():
            print(name, m, *args)
    elif len(sys.argv) == 4 and sys.argv[1] == "record":
        record(sys.argv[2], sys.argv[3])
    elif len(sys.argv) == 4 and sys.argv[1] == "check":
        sys.exit(check(sys.argv[2], sys.argv[3]))
    elif len(sys.argv) == 5 and sys.argv[1] == "compare":
        sys.exit(compare(sys.argv[2], sys.argv[3], sys.argv[4]))
    else:
        sys.exit(__doc__)
