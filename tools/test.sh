#!/usr/bin/env bash
# Builds everything and runs the whole test suite: each reader's fuzz target
# under ASan/UBSan for a fixed number of runs, then the unit and integration
# tests (ctest, whose summary closes the output). Installs the Debian packages
# first if any is missing.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
bash tools/ensure-deps.sh
build="${MS_BUILD_DIR:-build}"
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build"
bash tools/run-fuzz.sh "${MS_FUZZ_BUILD_DIR:-build-fuzz}"
ctest --test-dir "$build" --output-on-failure -j "$(nproc)"
