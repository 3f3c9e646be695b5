#!/usr/bin/env bash
# The main job end to end on data the project makes itself: builds the tools,
# generates labeled synthetic takes on the CMU skeleton, and runs the pipeline
# on them as far as it exists. Installs Debian packages first if any is missing.
#
#   tools/demo.sh [OUT_DIR]      (default: out/demo)
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
bash tools/ensure-deps.sh
build="${MS_BUILD_DIR:-build}"
out="${1:-out/demo}"
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build" --target motionsearch motionsearch-synth
bin="$build/cli/motionsearch"
rm -rf "$out/takes"
"$build/tools/motionsearch-synth" --out "$out/takes" --per-class 4 --seed 7
echo
echo "== motionsearch inspect (first take)"
first="$(ls "$out/takes"/*.bvh | head -n 1)"
"$bin" inspect "$first" | head -n 16
echo "..."
