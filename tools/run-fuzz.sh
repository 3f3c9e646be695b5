#!/usr/bin/env bash
# Builds the libFuzzer targets (the readers and the wire decoders,
# tests/fuzz/wire_fuzz.cc) with clang (ASan + UBSan) and runs each for a
# fixed number of inputs over its seed corpus, failing on any crash, hang or
# memory blow-up.
#
#   tools/run-fuzz.sh [build-folder] [runs]
#
# build-folder defaults to build-fuzz; runs to $MS_FUZZ_RUNS or 20000. Target
# NAME_fuzz reads tests/fuzz/corpus/NAME/; the corpus is copied to a temporary
# folder first, so what the fuzzer adds never lands in the repository. Crash
# inputs are kept (their path is printed).
set -euo pipefail

root="$(cd "$(dirname "$0")/.." && pwd)"
build="${1:-build-fuzz}"
runs="${2:-${MS_FUZZ_RUNS:-20000}}"
targets=(bvh_fuzz asf_amc_fuzz assimp_fuzz wire_fuzz)

CC=clang CXX=clang++ cmake -S "$root" -B "$build" -G Ninja -DMS_FUZZ=ON \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build" --target "${targets[@]}"

work="$(mktemp -d "${TMPDIR:-/tmp}/motionsearch-fuzz-XXXXXX")"
failed=()
for target in "${targets[@]}"; do
  name="${target%_fuzz}"
  seeds="$root/tests/fuzz/corpus/$name"
  corpus="$work/$name/corpus"
  artifacts="$work/$name/artifacts"
  mkdir -p "$corpus" "$artifacts"
  if [ -d "$seeds" ]; then
    cp -R "$seeds/." "$corpus/"
  else
    echo "warning: no seed corpus at $seeds; $target starts from nothing" >&2
  fi
  max_len=8192
  target_runs="$runs"
  if [ "$target" = assimp_fuzz ]; then
    # An ASCII FBX of two joints is 15 KB; assimp builds its forty importers
    # for every input (about 25 inputs a second under ASan): a tenth of the runs.
    max_len=32768
    target_runs=$(( (runs + 9) / 10 ))
  fi
  echo "== $target: $target_runs runs over $(find "$corpus" -type f | wc -l) seeds" >&2
  # assimp's own leaks on malformed input are assimp's (tests/fuzz/lsan-assimp.supp).
  if ! LSAN_OPTIONS="suppressions=$root/tests/fuzz/lsan-assimp.supp:print_suppressions=0" \
      "$build/tests/fuzz/$target" -runs="$target_runs" -max_len="$max_len" -seed=1 -timeout=25 -rss_limit_mb=2048 \
      -artifact_prefix="$artifacts/" "$corpus" >"$work/$name/log" 2>&1; then
    tail -n 40 "$work/$name/log" >&2
    echo "FAIL: $target (log and crash inputs in $work/$name)" >&2
    failed+=("$target")
    continue
  fi
  grep -E '^#[0-9]+\s+DONE' "$work/$name/log" >&2 || true
done

if [ "${#failed[@]}" -gt 0 ]; then
  echo "fuzzing failed: ${failed[*]}" >&2
  exit 1
fi
rm -rf "$work"
echo "fuzzing passed: ${targets[*]}" >&2
