#!/usr/bin/python3
"""Runs `motionsearch inspect --json` over every take of the CMU data and checks
that its frames and fps equal manifest.tsv, and that every take maps onto the
body hierarchy (the iClone ones through rigs/iclone_cc.rigmap).

usage: inspect_manifest_test.py MOTIONSEARCH_BINARY SOURCE_DIR
Skips (exit 0, saying so) when the CMU data is absent."""
import csv
import json
import os
import subprocess
import sys


def main():
    binary, source = sys.argv[1], sys.argv[2]
    data = os.environ.get("MS_CMU_DATA") or os.path.join(source, "..", "shared", "data", "cmu")
    manifest = os.path.join(data, "manifest.tsv")
    if not os.path.isfile(manifest):
        print(f"SKIPPED: CMU data not found at {data} (set MS_CMU_DATA); skipping")
        return 0
    with open(manifest, newline="") as f:
        rows = list(csv.DictReader(f, delimiter="\t"))
    paths = []
    for row in rows:
        top = os.path.join(data, row["file"])
        paths.append(top if os.path.exists(top) else os.path.join(data, "iclone_cc", row["file"]))
    out = subprocess.run([binary, "inspect", "--json", "--rig-map", os.path.join(source, "rigs", "iclone_cc.rigmap"),
                          *paths], capture_output=True, text=True)
    results = [json.loads(line) for line in out.stdout.splitlines()]
    problems = []
    if len(results) != len(rows):
        problems.append(f"expected {len(rows)} results, got {len(results)}; stderr: {out.stderr[:2000]}")
    for row, got in zip(rows, results):
        name = row["file"]
        if "error" in got:
            problems.append(f"{name}: {got['error']}")
            continue
        if got["frames"] != int(row["frames"]):
            problems.append(f"{name}: frames {got['frames']} != manifest {row['frames']}")
        if round(got["fps"]) != int(row["fps"]):
            problems.append(f"{name}: fps {got['fps']} != manifest {row['fps']}")
        if "error" in got["rig_map"]:
            problems.append(f"{name}: no body part map: {got['rig_map']['error']}")
    if out.returncode != 0 and not problems:
        problems.append(f"inspect exited {out.returncode}: {out.stderr[:2000]}")
    for p in problems:
        print("FAIL", p)
    maps = sorted({r.get("rig_map", {}).get("name", "?") for r in results})
    print(f"{len(results)} takes inspected, rig maps used: {', '.join(maps)}; {len(problems)} problems")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
