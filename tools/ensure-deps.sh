#!/usr/bin/env bash
# Runs install-deps.sh only when a package of debian-packages.txt is missing,
# so that repeated builds do not touch apt.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
mapfile -t packages < <(grep -Ev '^\s*(#|$)' "$here/debian-packages.txt")
missing=$(dpkg-query -W -f='${db:Status-Status} ${Package}\n' "${packages[@]}" 2>&1 | grep -v '^installed ' || true)
command -v npm >/dev/null || missing="$missing npm"
if [ -n "$missing" ]; then
  echo "installing Debian packages (tools/install-deps.sh)..." >&2
  bash "$here/install-deps.sh"
fi
