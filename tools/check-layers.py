#!/usr/bin/env python3
"""Fails when a folder of the project includes from a layer above it.

The layers, lowest first, are written down once, in LAYERS below (docs/layout.md
explains them). A file may include from its own folder, from any lower layer,
and from nothing else: not from a higher layer, and not from another folder of
its own layer (folders of one layer are peers that know nothing of each other).
Tests (`*_test.cc`, and everything under tests/) sit above every layer, so they
may include anything. Only `#include "..."` lines naming one of the project's
folders are checked; third-party and generated headers are ignored.

Usage: check-layers.py [SOURCE_DIR]   (default: the folder above this script)
       check-layers.py --self-test     (the check catches an include that reaches up)
Exit status 0 when every include points down, 1 with one line per violation.
"""

import os
import re
import sys

# Lowest first. Each entry is one layer: the folders in it are peers.
LAYERS = [
    ["common/util"],
    ["common/motion"],
    ["common/body", "common/stats", "common/segment", "common/import"],
    ["common/storage"],
    ["common/library"],
    ["common/index"],
    ["common/search"],
    ["common/eval"],
    ["proto"],
    ["rpc"],
    ["shard", "coordinator"],
    ["cli", "tools", "web"],
    ["bench", "tests"],
]

# Violations known when the check was written, each to be removed by the change
# that fixes it. Entries are "file -> included header".
KNOWN = set()

INCLUDE = re.compile(r'^\s*#\s*include\s+"([^"]+)"')
SOURCE_SUFFIXES = (".cc", ".h")


def folder_of(path):
    """The layer folder a path belongs to: common/X, or the top-level folder."""
    parts = path.split("/")
    if parts[0] == "common" and len(parts) > 2:
        return "/".join(parts[:2])
    return parts[0]


def self_test():
    """Runs the check on a small tree with one include that reaches up and one that points down."""
    import subprocess
    import tempfile
    with tempfile.TemporaryDirectory() as root:
        files = {
            "common/util/low.h": '#include "common/motion/high.h"\n',
            "common/motion/high.h": '#include "common/util/ok.h"\n',
            "common/util/ok.h": "",
        }
        for path, text in files.items():
            os.makedirs(os.path.join(root, os.path.dirname(path)), exist_ok=True)
            with open(os.path.join(root, path), "w", encoding="utf-8") as f:
                f.write(text)
        run = subprocess.run([sys.executable, os.path.abspath(__file__), root],
                             capture_output=True, text=True)
    expected = 'common/util/low.h:1: common/util may not include "common/motion/high.h"'
    if run.returncode != 1 or expected not in run.stdout or "high.h:1:" in run.stdout:
        print(f"self-test failed: exit {run.returncode}, expected one violation:\n  {expected}\n"
              f"got:\n{run.stdout}{run.stderr}")
        return 1
    print("check-layers self-test: the upward include is caught, the downward one passes")
    return 0


def main():
    if sys.argv[1:] == ["--self-test"]:
        return self_test()
    root = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(
        os.path.dirname(os.path.abspath(__file__)))
    rank = {}
    for level, folders in enumerate(LAYERS):
        for folder in folders:
            rank[folder] = level
    tops = {folder.split("/")[0] for folder in rank}
    test_rank = rank["tests"]

    violations = []
    unknown = set()
    for top in sorted(tops):
        for dirpath, dirnames, filenames in os.walk(os.path.join(root, top)):
            dirnames.sort()
            for name in sorted(filenames):
                if not name.endswith(SOURCE_SUFFIXES):
                    continue
                path = os.path.relpath(os.path.join(dirpath, name), root).replace(os.sep, "/")
                source = folder_of(path)
                if source not in rank:
                    unknown.add(f"{path} (folder {source})")
                    continue
                is_test = name.endswith("_test.cc") or source == "tests"
                with open(os.path.join(root, path), encoding="utf-8", errors="replace") as f:
                    for line_number, line in enumerate(f, 1):
                        match = INCLUDE.match(line)
                        if not match:
                            continue
                        header = match.group(1)
                        if header.split("/")[0] not in tops:
                            continue  # third-party or generated
                        target = folder_of(header)
                        if target not in rank:
                            unknown.add(f"{path}:{line_number} includes {header} (folder {target})")
                            continue
                        if target == source or is_test and rank[target] <= test_rank:
                            continue
                        if rank[target] < rank[source]:
                            continue
                        if f"{path} -> {header}" in KNOWN:
                            continue
                        relation = "a peer" if rank[target] == rank[source] else "a higher"
                        violations.append(
                            f"{path}:{line_number}: {source} may not include \"{header}\": "
                            f"{target} is {relation} layer")

    for entry in sorted(unknown):
        violations.append(f"{entry}: folder not in LAYERS of tools/check-layers.py; add it there")
    if violations:
        print("Includes that reach up or sideways (layer order: tools/check-layers.py, docs/layout.md):")
        for violation in violations:
            print("  " + violation)
        return 1
    print(f"check-layers: every include points down ({len(LAYERS)} layers)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
