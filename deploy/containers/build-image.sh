#!/usr/bin/env bash
# Builds the motion-search image (deploy/Dockerfile) with podman (docs/containers.md).
#
#   deploy/containers/build-image.sh [--build-dir DIR] [--tag TAG] [--from-source]
#
#   --build-dir DIR  the host build whose programs go into the image (default: build); they must
#                    have been built on Debian 12, as the image is (cmake --build DIR --target
#                    motionsearch motionsearch-shard motionsearch-coordinator motionsearch-synth
#                    motionsearch-web); the page's files (DIR/web/static) go in too when built
#   --tag TAG        the image's name (default: localhost/motionsearch:latest)
#   --from-source    compile inside instead (the Dockerfile's default stage; slow, no host build)
#
# Prints the image's size and the build's time. Run deploy/containers/setup.sh once first.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
die() {
  echo "build-image: $*" >&2
  exit 1
}
build="build"
tag="localhost/motionsearch:latest"
from_source=0
while [ $# -gt 0 ]; do
  case "$1" in
    --build-dir) [ $# -ge 2 ] || die "--build-dir needs a folder"; build="$2"; shift 2 ;;
    --tag) [ $# -ge 2 ] || die "--tag needs a name"; tag="$2"; shift 2 ;;
    --from-source) from_source=1; shift ;;
    -h | --help) sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
command -v podman >/dev/null || die "podman is not installed: run deploy/containers/setup.sh (as root) first"
podman image exists docker.io/library/debian:12-slim ||
  die "no base image docker.io/library/debian:12-slim: run deploy/containers/setup.sh (as root) first"

start=$SECONDS
if [ "$from_source" = 1 ]; then
  cd "$root"
  podman build --quiet -f deploy/Dockerfile --ignorefile deploy/Dockerfile.dockerignore -t "$tag" . >/dev/null
else
  case "$build" in /*) ;; *) build="$root/$build" ;; esac
  programs=(cli/motionsearch shard/motionsearch-shard coordinator/motionsearch-coordinator tools/motionsearch-synth
    web/motionsearch-web)
  for p in "${programs[@]}"; do
    [ -x "$build/$p" ] || die "no program $build/$p: build it first (cmake --build $build --target $(basename "$p"))"
  done
  context="$(mktemp -d "${TMPDIR:-/tmp}/motionsearch-image.XXXXXX")"
  trap 'rm -rf "$context"' EXIT
  mkdir -p "$context/bin" "$context/static"
  for p in "${programs[@]}"; do
    # Without the debug info, as the from-source stage does: a fifth of the size.
    strip --strip-debug -o "$context/bin/$(basename "$p")" "$build/$p"
  done
  if [ -f "$build/web/static/index.html" ]; then
    cp -R "$build/web/static/." "$context/static/"
  else
    echo "build-image: no page in $build/web/static (configured with MOTIONSEARCH_WEB_PAGE=OFF?): the image's motionsearch-web has no page" >&2
  fi
  podman build --quiet -f "$root/deploy/Dockerfile" --target host-binaries -t "$tag" "$context" >/dev/null
fi
size="$(podman image inspect --format '{{.Size}}' "$tag")"
echo "build-image: $tag built in $((SECONDS - start)) s ($([ "$from_source" = 1 ] && echo from source || echo host binaries)), size $size bytes ($((size / 1000000)) MB)"
