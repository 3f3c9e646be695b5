#!/usr/bin/env bash
# Installs the Debian 12 packages motion-search needs to build, test and fuzz.
# Safe to run again; needs root (or sudo).
set -euo pipefail
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends \
  build-essential cmake ninja-build ccache pkg-config git \
  clang libclang-rt-14-dev \
  libabsl-dev libeigen3-dev libflann-dev liblz4-dev \
  libgtest-dev libgmock-dev libbenchmark-dev \
  libgrpc++-dev libprotobuf-dev protobuf-compiler protobuf-compiler-grpc grpc-proto \
  python3-grpcio python3-grpc-tools \
  >/dev/null
