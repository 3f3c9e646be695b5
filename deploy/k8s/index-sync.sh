#!/bin/sh
# Places a motion-search index onto a pod's volume; the initContainers of the shard
# StatefulSet and of the coordinator Deployment run it before their server starts.
#
#   MS_INDEX_SOURCE  a folder holding an index made by `motionsearch index --out DIR --shards N`
#                    (manifest.json, library.msl, shard-*-of-NNNN.mss, and query-defaults.json when
#                    `motionsearch tune` wrote one): the demo index baked into
#                    the image, or a read-only volume your pipeline fills (docs/deploy.md)
#   MS_INDEX_ROOT    the pod's volume; the server reads MS_INDEX_ROOT/current
#   MS_TOPOLOGY      the coordinators' topology file (topology.txt): its shard count S must be
#                    the index's, else pod k would serve another shard than the one it is listed
#                    under; an index with another count is refused
#   MS_POD_NAME      (shard pods) the pod's name: checks that topology.txt lists this pod under
#                    the shard it will serve, ordinal mod S
#
# Layout on the volume: versions/<checksum>/ and the link current -> versions/<checksum>. A new
# index is copied beside the old one and `current` switched by an atomic rename, so a pod
# restarted in the middle of a copy never starts on half an index; an unchanged index is not
# copied again.
set -eu
fail() {
  echo "index-sync: $*" >&2
  exit 1
}
src="${MS_INDEX_SOURCE:?MS_INDEX_SOURCE is not set}"
root="${MS_INDEX_ROOT:?MS_INDEX_ROOT is not set}"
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
[ -d "$src" ] || fail "the index source $src (MS_INDEX_SOURCE) is not a folder: is its volume mounted?"
[ -f "$src/manifest.json" ] || fail "no manifest.json in $src: expected a folder made by 'motionsearch index --out DIR'"
[ -f "$src/library.msl" ] || fail "no library.msl in $src"
suffix="of-$(printf '%04d' "$shards").mss"
found=0
for f in "$src"/shard-*.mss; do
  [ -e "$f" ] || continue
  case "$f" in
    *"-$suffix") found=$((found + 1)) ;;
    *) fail "$src has $(basename "$f"), but topology.txt lays out $shards shards; rebuild the index with --shards $shards or change the layout (docs/deploy.md, Scaling)" ;;
  esac
done
[ "$found" -eq "$shards" ] || fail "$src holds $found of the $shards shard files shard-*-$suffix"

# query-defaults.json (written by `motionsearch tune`) travels with the index when it exists.
defaults=""
[ -f "$src/query-defaults.json" ] && defaults="$src/query-defaults.json"
version="$(cat "$src/manifest.json" "$src/library.msl" "$src"/shard-*-"$suffix" $defaults | cksum | cut -d ' ' -f 1)"
dest="$root/versions/$version"
mkdir -p "$root/versions"
if [ -d "$dest" ] && [ "$(readlink "$root/current" 2>/dev/null || true)" = "versions/$version" ]; then
  echo "index-sync: $root/current is up to date (version $version)"
  exit 0
fi
if [ ! -d "$dest" ]; then
  incoming="$root/versions/.incoming"
  rm -rf "$incoming"
  mkdir -p "$incoming"
  cp "$src/manifest.json" "$src/library.msl" "$src"/shard-*-"$suffix" $defaults "$incoming/"
  mv "$incoming" "$dest"
fi
ln -sfn "versions/$version" "$root/current.new"
mv -T "$root/current.new" "$root/current"
for old in "$root"/versions/*; do
  [ "$old" = "$dest" ] || rm -rf "$old"
done
echo "index-sync: $root/current -> versions/$version ($shards shards, from $src)${MS_POD_NAME:+; $MS_POD_NAME serves shard $shard}"
