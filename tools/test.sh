#!/usr/bin/env bash
# Builds everything and runs the whole test suite: each reader's fuzz target
# under ASan/UBSan for a fixed number of runs, then the unit and integration
# tests (ctest, whose summary closes the output). Between the two, a clang
# build of the code that carries absl lock annotations (the libraries, the
# shard, coordinator and web servers, the coordinator's tests) with
# -Wthread-safety as errors.
# Installs the Debian packages first if any is missing.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"
bash tools/ensure-deps.sh
build="${MS_BUILD_DIR:-build}"
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build"
bash tools/run-fuzz.sh "${MS_FUZZ_BUILD_DIR:-build-fuzz}"
# Unoptimized: the analysis runs in clang's front end, so -O2 would only cost time.
tsa="${MS_TSA_BUILD_DIR:-build-tsa}"
CC=clang CXX=clang++ cmake -S . -B "$tsa" -G Ninja -DCMAKE_BUILD_TYPE=Debug -DMS_THREAD_SAFETY=ON \
  -DMS_BUILD_BENCH=OFF >/dev/null
cmake --build "$tsa" --target motionsearch-shard motionsearch-coordinator motionsearch-web coordinator_test
ctest --test-dir "$build" --output-on-failure -j "$(nproc)"
