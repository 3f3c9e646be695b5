#!/usr/bin/python3
"""The quality gate: runs `motionsearch eval --fast --json` on the real CMU data
and fails when any figure named in eval_quality_floors.json (beside this file)
is below its floor, so that retrieval quality cannot regress silently. The
floors sit just under the figures measured when they were last set; after a
change that moves them on purpose, re-set them there (docs/evaluation.md).

Before that, and without the data too, it checks that bad input gives a clear
error: an unknown method or a bad flag value (exit 2), a missing data folder
(exit 1).

usage: eval_quality_test.py MOTIONSEARCH_BINARY SOURCE_DIR [--reset-floors]
Skips the quality run (exit 0, saying so) when the CMU data is absent.
--reset-floors runs the fast eval and rewrites every floor of the floors file
as the measured figure minus MARGIN, rounded down to 0.01: what to do, and
commit, when a change moves the figures on purpose."""
import json
import os
import subprocess
import sys
import math
import time

# How far under the measured figure a floor sits: about one excerpt of the
# fast run's 66, so the gate tolerates the last bits of floating point
# differing between machines but not a real drop.
MARGIN = 0.02


def check_bad_input(binary):
    problems = []
    cases = [
        (["--methods", "ours,bogus"], 2, "unknown method 'bogus'"),
        (["--excerpts-per-take", "-1"], 2, "--excerpts-per-take"),
        (["--seed", "x"], 2, "--seed"),
        (["--features", "quaternions"], 2, "--features takes joint_angles or bone_directions"),
        (["--data", "/nonexistent/cmu-data"], 1, "is not a folder"),
    ]
    for args, code, message in cases:
        out = subprocess.run([binary, "eval", *args], capture_output=True, text=True)
        if out.returncode != code or message not in out.stderr:
            problems.append(f"eval {' '.join(args)}: exit {out.returncode} (want {code}), stderr {out.stderr!r} "
                            f"(want it to name {message!r})")
    return problems


def lookup(tree, dotted):
    """tree["a"]["b"] for "a.b"; the keys of excerpt ways contain dots, so the
    longest key that matches comes first."""
    node = tree
    rest = dotted
    while rest:
        keys = sorted((k for k in node if rest == k or rest.startswith(k + ".")), key=len, reverse=True)
        if not keys:
            raise KeyError(dotted)
        node = node[keys[0]]
        rest = rest[len(keys[0]) + 1:]
    return node


def check_floors(report, floors):
    problems, lines = [], []
    for method, figures in floors["methods"].items():
        if method not in report["methods"]:
            problems.append(f"{method}: not in the report")
            continue
        for name, floor in figures.items():
            try:
                value = lookup(report["methods"][method], name)
            except KeyError:
                problems.append(f"{method} {name}: not in the report")
                continue
            ok = value is not None and value >= floor
            lines.append(f"{'ok  ' if ok else 'FAIL'} {method:10s} {name:32s} {value if value is None else round(value, 4)!s:>8s}"
                         f"  floor {floor}")
            if not ok:
                problems.append(f"{method} {name} = {value}, below its floor {floor}")
    # The mirror check: mirrored queries keep TP@N within 0.02 of the
    # same queries as recorded, both with mirror search on (docs/mirror.md).
    mirror = report["methods"].get("ours", {}).get("mirror")
    if mirror:
        gap = abs(mirror["mean"]["mirrored_on"] - mirror["mean"]["plain_on"])
        ok = gap <= 0.02
        lines.append(f"{'ok  ' if ok else 'FAIL'} ours       mirrored vs recorded TP@N, mirror on  {round(gap, 4)!s:>8s}"
                     f"  at most 0.02")
        if not ok:
            problems.append(f"ours mirror: mirrored queries' TP@N differs from the recorded by {gap}, over 0.02")
    return problems, lines


def reset_floors(report, floors):
    for method, figures in floors["methods"].items():
        for name in figures:
            value = lookup(report["methods"][method], name)
            figures[name] = max(0.0, math.floor((value - MARGIN) * 100) / 100)
    return floors


def main():
    binary, source = sys.argv[1], sys.argv[2]
    reset = "--reset-floors" in sys.argv[3:]
    problems = check_bad_input(binary)
    data = os.environ.get("MS_CMU_DATA") or os.path.join(source, "..", "shared", "data", "cmu")
    if not os.path.isfile(os.path.join(data, "manifest.tsv")):
        for p in problems:
            print("FAIL", p)
        if problems:  # ctest would count a "SKIPPED" line as a skip, failures and all
            return 1
        print(f"SKIPPED: CMU data not found at {data} (set MS_CMU_DATA); the quality run is skipped")
        return 0
    floors_path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "eval_quality_floors.json")
    with open(floors_path) as f:
        floors = json.load(f)
    start = time.monotonic()
    out = subprocess.run([binary, "eval", "--fast", "--json", "--data", data,
                          "--rig-map", os.path.join(source, "rigs", "iclone_cc.rigmap")],
                         capture_output=True, text=True)
    seconds = time.monotonic() - start
    if out.returncode != 0:
        problems.append(f"eval --fast exited {out.returncode}: {out.stderr[-3000:]}")
    elif reset:
        with open(floors_path, "w") as f:
            json.dump(reset_floors(json.loads(out.stdout), floors), f, indent=2)
            f.write("\n")
        print(f"floors rewritten in {floors_path}")
    else:
        found, lines = check_floors(json.loads(out.stdout), floors)
        problems += found
        print("\n".join(lines))
    for p in problems:
        print("FAIL", p)
    print(f"eval --fast took {seconds:.0f} s; {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
