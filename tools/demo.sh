#!/usr/bin/env bash
# The main job end to end on data the project makes itself: builds the tools,
# generates labeled synthetic takes on the CMU skeleton, indexes them into a
# pattern library and 2 shards, and runs example queries (a whole take, a
# frame range, upper-body weights, and a hybrid of two takes), printing ranked
# results. Installs Debian packages first if any is missing.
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
"$build/tools/motionsearch-synth" --out "$out/takes" --per-class 8 --seed 7
echo
echo "== motionsearch inspect (first take, first joints)"
first="$(ls "$out/takes"/*.bvh | head -n 1)"
"$bin" inspect "$first" | head -n 14

echo
echo "== motionsearch index"
"$bin" index --out "$out/index" --shards 2 --quiet "$out/takes"

query() {
  echo
  echo "== motionsearch query $*"
  "$bin" query --index "$out/index" --top 5 "$@"
}
query --motion walk_01
query --bvh "$out/takes/squat_02.bvh" --frames 0:240
query --motion wave_01 --preset upper-body
query --part upper_body=motion:punch_01 --part lower_body=motion:walk_02
