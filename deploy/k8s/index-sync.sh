#!/bin/sh
# Readies the shared index volume (a living index, docs/repository.md) before a server starts; the
# initContainers of the writer, the coordinators and the shards run it.
#
#   MS_INDEX_ROOT    the index folder on the shared volume (the claim motionsearch-index)
#   MS_INDEX_ROLE    "writer": seed MS_INDEX_ROOT from MS_INDEX_SOURCE when it holds no generation
#                    yet (the first start); "reader": wait until it holds one (at most
#                    MS_INDEX_WAIT_S seconds, default 600), since the writer seeds it
#   MS_INDEX_SOURCE  (writer) a folder made by `motionsearch index --out DIR --shards N`: the demo
#                    index baked into the image, or a volume your pipeline fills (docs/deploy.md)
#   MS_TOPOLOGY      the coordinators' topology file (topology.txt)
#   MS_POD_NAME      (shard pods) the pod's name: checks that topology.txt lists this pod under
#                    the shard it will serve, ordinal mod S
#
# After the first start the volume is the index: adds and removes reach it through the writer's
# AddMotions/RemoveMotions, each a new generation, which the shards pick up without a restart.
# The seed copies every other file before the generation files, so a seed cut short is never taken
# for an index (a generation is the commit point) and is copied again at the next start.
set -eu
fail() {
  echo "index-sync: $*" >&2
  exit 1
}
root="${MS_INDEX_ROOT:?MS_INDEX_ROOT is not set}"
role="${MS_INDEX_ROLE:?MS_INDEX_ROLE is not set (writer or reader)}"
topology="${MS_TOPOLOGY:?MS_TOPOLOGY is not set}"
[ -f "$topology" ] || fail "no topology file $topology (MS_TOPOLOGY): is the topology ConfigMap mounted?"
shards="$(grep -Evc '^[[:space:]]*(#|$)' "$topology" || true)"
[ "$shards" -gt 0 ] || fail "$topology lists no shards"
if [ -n "${MS_POD_NAME:-}" ]; then
  ordinal="${MS_POD_NAME##*-}"
  case "$ordinal" in
    '' | *[!0-9]*) fail "MS_POD_NAME '$MS_POD_NAME' does not end in a StatefulSet ordinal" ;;
  esac
  shard=$((ordinal % shards))
  grep -Eq "^[[:space:]]*${shard}[[:space:]](.*[[:space:]])?${MS_POD_NAME}[.:]" "$topology" ||
    fail "pod $MS_POD_NAME will serve shard $shard (ordinal $ordinal mod $shards shards), but $topology does not list it under shard $shard; the StatefulSet's replicas must be the shards x replicas laid out in topology.txt (docs/deploy.md, Scaling)"
fi
has_generation() {
  for g in "$1"/generation-*.msg; do
    [ -e "$g" ] && return 0
  done
  return 1
}
case "$role" in
  writer)
    if has_generation "$root"; then
      echo "index-sync: $root holds an index; the writer opens it as it is"
      exit 0
    fi
    src="${MS_INDEX_SOURCE:?MS_INDEX_SOURCE is not set}"
    [ -d "$src" ] || fail "the index source $src (MS_INDEX_SOURCE) is not a folder: is its volume mounted?"
    has_generation "$src" || fail "no generation file in $src: expected a folder made by 'motionsearch index --out DIR'"
    mkdir -p "$root"
    for f in "$src"/* "$src"/.[!.]*; do
      [ -e "$f" ] || continue
      case "$(basename "$f")" in
        generation-*.msg | write.lock) ;;
        *) cp -R "$f" "$root/" ;;
      esac
    done
    sync
    cp "$src"/generation-*.msg "$root/"
    sync
    echo "index-sync: seeded $root from $src (topology: $shards shards)"
    ;;
  reader)
    wait_s="${MS_INDEX_WAIT_S:-600}"
    waited=0
    until has_generation "$root"; do
      [ "$waited" -lt "$wait_s" ] || fail "$root holds no index after ${wait_s} s: is the writer (motionsearch-writer) running?"
      sleep 2
      waited=$((waited + 2))
    done
    echo "index-sync: $root holds an index${MS_POD_NAME:+; $MS_POD_NAME serves shard $shard}"
    ;;
  *) fail "MS_INDEX_ROLE must be writer or reader, found '$role'" ;;
esac
