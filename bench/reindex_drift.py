#!/usr/bin/env python3
"""Library drift and what a reindex buys, on the CMU takes (docs/repository.md, "Reindex").

Builds an index from the takes of some categories only (default: walk and run), adds every other
CMU take online (encoded against a library that never saw its kind of motion), prints the drift
`motionsearch status` shows, and measures, for the added takes, the precision of their top 10
(the share of hits of the query's own category, the query itself left out; takes of CMU's catch-all
"other" are not measured) before and after
`motionsearch reindex`, with the reindex's time.

    python3 bench/reindex_drift.py [--data ../shared/data/cmu] [--build-categories walk,run]

Needs build/cli/motionsearch. Writes into a temporary folder it deletes.
"""
import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CLI = os.path.join(ROOT, "build", "cli", "motionsearch")


def run(*args):
    out = subprocess.run([CLI, *args], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"motionsearch {args[0]} failed ({out.returncode}):\n{out.stderr}")
    return out.stdout


def precision_at_10(index, ids, category):
    """Mean over `ids` of the share of same-category takes among each one's top 10 (itself excluded)."""
    total = 0.0
    for take in ids:
        hits = json.loads(run("query", "--index", index, "--motion", take, "--top", "10", "--exclude", take,
                              "--json"))["results"]
        total += sum(category.get(h["motion_id"]) == category[take] for h in hits) / 10
    return total / len(ids)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=os.path.join(ROOT, "..", "shared", "data", "cmu"))
    parser.add_argument("--build-categories", default="walk,run")
    args = parser.parse_args()
    built_from = set(args.build_categories.split(","))
    manifest = os.path.join(args.data, "manifest.tsv")
    with open(manifest) as f:
        # The BVH takes of the top folder (the ASF/AMC samples repeat some of them).
        rows = [r for r in csv.DictReader(f, delimiter="\t")
                if "/" not in r["file"] and r["file"].endswith(".bvh")
                and os.path.exists(os.path.join(args.data, r["file"]))]
    category = {os.path.splitext(r["file"])[0]: r["category"] for r in rows}
    first = [os.path.join(args.data, r["file"]) for r in rows if r["category"] in built_from]
    later = [os.path.join(args.data, r["file"]) for r in rows if r["category"] not in built_from]
    # "other" is CMU's catch-all, not a kind of motion: such takes are hits, never measured queries.
    added_ids = [i for i in (os.path.splitext(os.path.basename(f))[0] for f in later) if category[i] != "other"]
    with tempfile.TemporaryDirectory() as tmp:
        index = os.path.join(tmp, "index")
        run("index", "--out", index, "--shards", "2", "--metadata", manifest, "--quiet", *first)
        start = time.monotonic()
        run("add", "--index", index, "--metadata", manifest, *later)
        add_seconds = time.monotonic() - start
        status = json.loads(run("status", "--index", index, "--json"))
        before = precision_at_10(index, added_ids, category)
        reindex = json.loads(run("reindex", "--index", index, "--json"))
        after_status = json.loads(run("status", "--index", index, "--json"))
        after = precision_at_10(index, added_ids, category)
    d = status["drift"]
    print(f"built from {len(first)} takes ({args.build_categories}); added {len(later)} takes of other "
          f"categories online in {add_seconds:.1f} s")
    print(f"drift before: built {d['built']['takes']} takes fit {d['built']['mean']:.3f} "
          f"({100 * d['built']['outliers']:.1f}% beyond the radius); added {d['added']['takes']} takes fit "
          f"{d['added']['mean']:.3f} ({100 * d['added']['outliers']:.1f}%); ratio "
          f"{d['added']['mean'] / d['built']['mean']:.2f}")
    a = after_status["drift"]["built"]
    print(f"reindex: {reindex['takes']} takes in {reindex['seconds']:.1f} s; fit after {a['mean']:.3f} "
          f"({100 * a['outliers']:.1f}% beyond the radius)")
    print(f"precision of the added takes' top 10 (own category): {before:.3f} before, {after:.3f} after the reindex")


if __name__ == "__main__":
    main()
