#!/usr/bin/env bash
# The page's measured figures (docs/web.md, "The page"): builds, once, a
# 10,000-take synthetic index and an index of the CMU data under
# BUILD/web-figures/, serves each with `motionsearch-web --index`, and has
# page_figures.mjs measure in headless Chromium: the first render with the
# 10,000 takes listed, query round trips from the page, playback frame times.
#   web/tests/page-figures.sh [BUILD_DIR] [CMU_DIR]
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
build="$(cd "${1:-$root/build}" && pwd)"
cmu="${2:-${MS_CMU_DATA:-$root/../shared/data/cmu}}"
work="$build/web-figures"
node_modules="$build/web/page/npm/node_modules"
script="$root/web/tests/page_figures.mjs"
mkdir -p "$work"

# ~10,000 short takes (7 classes x 1429 at 10 fps, a few seconds each): cheap to index.
if ! ls "$work"/synth10k-index/generation-*.msg >/dev/null 2>&1; then
  "$build/tools/motionsearch-synth" --out "$work/synth10k" --per-class 1429 --fps 10 --seed 3 >/dev/null
  "$build/cli/motionsearch" index --out "$work/synth10k-index" --shards 4 --quiet "$work/synth10k"
fi
if ! ls "$work"/cmu-index/generation-*.msg >/dev/null 2>&1; then
  "$build/cli/motionsearch" index --out "$work/cmu-index" --shards 4 --quiet "$cmu"
fi

pids=()
cleanup() { for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done; }
trap cleanup EXIT

# Starts motionsearch-web on an index; prints its URL.
serve() {
  local index="$1" name="$2"
  rm -f "$work/$name.port"
  "$build/web/motionsearch-web" --index "$index" --listen 127.0.0.1:0 --port-file "$work/$name.port" >"$work/$name.log" 2>&1 &
  pids+=("$!")
  for _ in $(seq 300); do
    if [ -s "$work/$name.port" ]; then echo "http://127.0.0.1:$(cat "$work/$name.port")/"; return; fi
    sleep 0.1
  done
  echo "motionsearch-web on $index did not start; its log:" >&2
  cat "$work/$name.log" >&2
  exit 1
}

synth_url="$(serve "$work/synth10k-index" synth10k)"
cmu_url="$(serve "$work/cmu-index" cmu)"
echo "== the take list, 10,000 takes ($synth_url)"
node "$script" --node-modules "$node_modules" --what list --url "$synth_url" --runs 5
echo "== query round trips over the CMU data ($cmu_url)"
node "$script" --node-modules "$node_modules" --what query --url "$cmu_url" --take 16_15 --runs 30
node "$script" --node-modules "$node_modules" --what query --url "$cmu_url" --take 16_15 --frames 0:240 --runs 30
echo "== playback of a 120 fps take"
node "$script" --node-modules "$node_modules" --what playback --url "$cmu_url" --take 16_15 --frames 0:240 --seconds 10
