#!/usr/bin/env bash
# Makes this Debian 12 machine able to build deploy/Dockerfile and run the containerized cluster
# (docs/containers.md): installs podman, runc and debootstrap, writes /etc/containers/containers.conf
# (runc and cgroupfs, ulimits at or below the host's), and makes the local base images
# localhost/debian:12 (tagged docker.io/library/debian:12) and localhost/debian:12-slim (tagged
# docker.io/library/debian:12-slim) with debootstrap, since no image registry is reachable. Idempotent: each step runs only when needed.
# Needs root.
set -euo pipefail

if [ "$(id -u)" -ne 0 ]; then
  echo "deploy/containers/setup.sh: needs root (apt-get, /etc/containers, podman images); run it as root or with sudo" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive

# 1. Packages, with apt-get update only when one is missing.
packages=(podman runc debootstrap)
missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null | grep -qx installed; then missing+=("$p"); fi
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}" >&2
  apt-get update -qq
  apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# 2. containers.conf: crun refuses this kind of machine's hybrid cgroups, and podman's default
# ulimits are above the host's hard limits, so both are set once here instead of on every command.
conf=/etc/containers/containers.conf
want='# Written by motion-search deploy/containers/setup.sh (docs/containers.md).
[containers]
default_ulimits = ["nofile=1024:1024", "nproc=4096:4096"]

[engine]
runtime = "runc"
cgroup_manager = "cgroupfs"'
if [ ! -f "$conf" ] || [ "$(cat "$conf")" != "$want" ]; then
  if [ -f "$conf" ] && [ ! -f "$conf.before-motionsearch" ]; then cp "$conf" "$conf.before-motionsearch"; fi
  mkdir -p /etc/containers
  printf '%s\n' "$want" > "$conf"
  echo "setup: wrote $conf" >&2
fi

# 3. Base images, from the Debian mirror apt already uses.
debian_mirror() {
  local uri=""
  if compgen -G "/etc/apt/sources.list.d/*.sources" >/dev/null; then
    uri=$(awk '/^URIs:/ {u=$2} /^Suites:/ && u != "" { for (i = 2; i <= NF; i++) if ($i == "bookworm") { print u; exit } }' \
            /etc/apt/sources.list.d/*.sources)
  fi
  if [ -z "$uri" ]; then
    uri=$(cat /etc/apt/sources.list /etc/apt/sources.list.d/*.list 2>/dev/null \
            | awk '$1 == "deb" { for (i = 2; i <= NF; i++) if ($i ~ /^[a-z]+:\/\//) { if ($(i+1) == "bookworm") { print $i; exit } } }')
  fi
  echo "${uri:-http://deb.debian.org/debian}"
}

# debian:12 is the minbase system without apt's caches; debian:12-slim also without documentation,
# manual pages and translations, and with dpkg told to leave them out of later installs (as
# Debian's own slim images), which keeps the runtime image small.
if ! podman image exists localhost/debian:12 || ! podman image exists localhost/debian:12-slim; then
  mirror=$(debian_mirror)
  root=$(mktemp -d /var/tmp/motionsearch-debootstrap.XXXXXX)
  trap 'rm -rf "$root"' EXIT
  echo "setup: debootstrap --variant=minbase bookworm from $mirror (about a minute)" >&2
  debootstrap --variant=minbase bookworm "$root" "$mirror" >/dev/null
  # apt inside the containers uses the same mirror (debootstrap wrote it to sources.list).
  rm -rf "$root"/var/cache/apt/archives/*.deb "$root"/var/cache/apt/*.bin "$root"/var/lib/apt/lists/*
  tar -C "$root" -c . | podman import --quiet - localhost/debian:12 >/dev/null
  find "$root/usr/share/doc" -mindepth 1 ! -name copyright ! -type d -delete
  rm -rf "$root"/usr/share/man/* "$root"/usr/share/locale/* "$root"/usr/share/info/*
  cat >"$root/etc/dpkg/dpkg.cfg.d/motionsearch-slim" <<'CFG'
# Written by motion-search deploy/containers/setup.sh: no documentation in the slim image.
path-exclude /usr/share/doc/*
path-include /usr/share/doc/*/copyright
path-exclude /usr/share/man/*
path-exclude /usr/share/info/*
path-exclude /usr/share/locale/*
path-include /usr/share/locale/locale.alias
CFG
  tar -C "$root" -c . | podman import --quiet - localhost/debian:12-slim >/dev/null
  rm -rf "$root"
  trap - EXIT
  echo "setup: imported localhost/debian:12 and localhost/debian:12-slim" >&2
fi
for base in 12 12-slim; do
  if [ "$(podman image inspect --format '{{.Id}}' "docker.io/library/debian:$base" 2>/dev/null || true)" != \
       "$(podman image inspect --format '{{.Id}}' "localhost/debian:$base")" ]; then
    podman tag "localhost/debian:$base" "docker.io/library/debian:$base"
  fi
done
echo "setup: podman $(podman --version | awk '{print $3}'), base images ready" >&2
