#!/usr/bin/env bash
# Installs the Debian 12 packages listed in debian-packages.txt.
# Safe to run again; needs root (or sudo).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
export DEBIAN_FRONTEND=noninteractive
mapfile -t packages < <(grep -Ev '^\s*(#|$)' "$here/debian-packages.txt")
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${packages[@]}" >/dev/null
# The page's build needs npm (web/page/CMakeLists.txt): Debian's, unless the machine has its own.
if ! command -v npm >/dev/null; then
  $SUDO apt-get install -y -qq --no-install-recommends nodejs npm >/dev/null
fi
