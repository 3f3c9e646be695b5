#!/usr/bin/env bash
# The motion-search cluster in podman containers on this machine (docs/containers.md): shards and a
# coordinator from the image deploy/Dockerfile builds, on their own podman network, each started
# with the command line, environment, mounts, limits, user and probes of its Kubernetes manifest
# (deploy/k8s, read by deploy/containers/manifest.py), TLS and tokens as there (deploy/gen-certs.sh).
#
#   deploy/containers/cluster.sh up [options]     start; prints the coordinator's 127.0.0.1 address
#   deploy/containers/cluster.sh status [--name NAME]
#   deploy/containers/cluster.sh stop POD [--name NAME]    stop one pod's container (SIGTERM)
#   deploy/containers/cluster.sh start POD [--name NAME]   start it again and wait for its probe
#   deploy/containers/cluster.sh down [--name NAME]        remove every container and the network
#
#   --name NAME      prefix of the containers, network and labels (default motionsearch): the pods
#                    are NAME-shard-K, NAME-coordinator, NAME-web
#   --image IMAGE    (up) the image (default localhost/motionsearch:latest; deploy/containers/build-image.sh)
#   --index DIR      (up) a host index (motionsearch index --shards S), mounted read-only at /index;
#                    default: a copy of the image's demo index
#   --sources DIR    (up) the takes the index was built from, mounted read-only at the same path
#                    (exports and the page's animations read them)
#   --shards S       (up) the index's shard count (default 4, as deploy/k8s/topology.txt)
#   --pods P         (up) shard pods, P >= S; pod K serves shard K mod S (default 5: shard 0 has
#                    two replicas, pods 0 and 4)
#   --run-dir DIR    (up) certificates, tokens, topology and state (default
#                    /var/tmp/motionsearch-containers/NAME); `down` removes it
#   --no-web         (up) do not start the page (motionsearch-web)
#
# After `up`, RUN_DIR holds coordinator.address (127.0.0.1:PORT), client/ca.crt and client/token
# (the host's client flags: --tls-ca RUN_DIR/client/ca.crt --token-file RUN_DIR/client/token) and,
# with the page, web.url. A failed `up` removes what it made. Run deploy/containers/setup.sh first.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
k8s="$root/deploy/k8s"
usage() { sed -n '7,29p' "$0" | sed 's/^# \{0,1\}//'; }
die() {
  echo "cluster.sh: $*" >&2
  exit 1
}

verb="${1:-}"
[ $# -gt 0 ] && shift
pod_arg=""
case "$verb" in
  up | down | status) ;;
  stop | start) [ $# -ge 1 ] || die "$verb needs a pod (e.g. shard-4, coordinator)"; pod_arg="$1"; shift ;;
  -h | --help) usage; exit 0 ;;
  *) usage >&2; die "expected up, down, status, stop POD or start POD, found '$verb'" ;;
esac
name="motionsearch"
image="localhost/motionsearch:latest"
index=""
sources=""
shards=4
pods=5
run_dir=""
web=1
while [ $# -gt 0 ]; do
  case "$1" in
    --name) [ $# -ge 2 ] || die "--name needs a value"; name="$2"; shift 2 ;;
    --image) [ $# -ge 2 ] || die "--image needs a value"; image="$2"; shift 2 ;;
    --index) [ $# -ge 2 ] || die "--index needs a folder"; index="$(cd "$2" && pwd)"; shift 2 ;;
    --sources) [ $# -ge 2 ] || die "--sources needs a folder"; sources="$(cd "$2" && pwd)"; shift 2 ;;
    --shards) [ $# -ge 2 ] || die "--shards needs a number"; shards="$2"; shift 2 ;;
    --pods) [ $# -ge 2 ] || die "--pods needs a number"; pods="$2"; shift 2 ;;
    --run-dir) [ $# -ge 2 ] || die "--run-dir needs a folder"; run_dir="$2"; shift 2 ;;
    --no-web) web=0; shift ;;
    *) usage >&2; die "unknown argument '$1'" ;;
  esac
done
[[ "$name" =~ ^[a-z0-9][a-z0-9-]*$ ]] || die "--name takes lower-case letters, digits and '-', found '$name'"
[[ "$shards" =~ ^[1-9][0-9]*$ ]] || die "--shards takes a whole number, found '$shards'"
[[ "$pods" =~ ^[1-9][0-9]*$ ]] && [ "$pods" -ge "$shards" ] && [ "$pods" -le 200 ] ||
  die "--pods takes a whole number from --shards ($shards) to 200, found '$pods'"
command -v podman >/dev/null || die "podman is not installed: run deploy/containers/setup.sh (as root)"
[ "$(id -u)" -eq 0 ] || die "needs root (rootful podman, as deploy/containers/setup.sh sets up)"

label="io.motionsearch.cluster=$name"
network="$name-net"
state_dir="/var/tmp/motionsearch-containers"
# The run folder of a running cluster is found through its network's label.
if [ -z "$run_dir" ] && [ "$verb" != up ]; then
  run_dir="$(podman network inspect --format '{{index .Labels "io.motionsearch.run-dir"}}' "$network" 2>/dev/null || true)"
fi
run_dir="${run_dir:-$state_dir/$name}"

mf() { /usr/bin/python3 "$here/manifest.py" "$k8s" "$@"; }

# ---- down ---------------------------------------------------------------------------------
down() {
  local ids
  ids="$(podman ps -a -q --filter "label=$label")"
  # SIGTERM first, as the pods' terminationGracePeriodSeconds; the servers exit 0 on it.
  [ -z "$ids" ] || podman rm -f -t 10 $ids >/dev/null
  ! podman network exists "$network" || podman network rm -f "$network" >/dev/null
  if [ -f "$run_dir/.motionsearch-containers" ]; then rm -rf "$run_dir"; fi
  rmdir "$state_dir" 2>/dev/null || true
}

client_flags() { echo "--tls-ca $run_dir/client/ca.crt --token-file $run_dir/client/token"; }

# ---- status -------------------------------------------------------------------------------
status() {
  podman ps -a --filter "label=$label" --format '{{.Names}}\t{{.Status}}\t{{.Ports}}'
  [ -f "$run_dir/coordinator.address" ] || die "no cluster '$name' is up (no $run_dir/coordinator.address)"
  local address
  address="$(cat "$run_dir/coordinator.address")"
  echo "coordinator $address (client flags: $(client_flags))"
  [ -f "$run_dir/web.url" ] && echo "page $(cat "$run_dir/web.url")"
  # The CLI of the image, on the host's network, as any client on this machine.
  podman run --rm --network host -v "$run_dir/client:/client:ro" "$(cat "$run_dir/image")" \
    motionsearch status --server "$address" --tls-ca /client/ca.crt --token-file /client/token --deadline-ms 5000
}

# ---- the pods -----------------------------------------------------------------------------
# host_folder VOLUME ROLE: the host folder behind a manifest volume of a pod of ROLE.
host_folder() {
  case "$1" in
    index) cat "$run_dir/index-path" ;;
    tls) echo "$run_dir/secrets/$2-tls" ;;
    tokens) echo "$run_dir/secrets/tokens" ;;
    topology) echo "$run_dir/topology" ;;
    index-sync) echo "$run_dir/index-sync" ;;
    *) die "the manifest mounts a volume '$1' that cluster.sh does not know (add it to host_folder)" ;;
  esac
}

# pod_options WORKLOAD CONTAINER ROLE HOSTNAME: the podman run options the manifest asks for.
pod_options() {
  local workload="$1" container="$2" role="$3" host="$4" line vol path cpus mem
  opts=(--label "$label" --user "$(mf "$workload" "$container" user)" --read-only --cap-drop ALL
    --security-opt no-new-privileges --hostname "$host")
  while read -r vol path; do
    [ -n "$vol" ] || continue
    opts+=(-v "$(host_folder "$vol" "$role"):$path:ro")
  done < <(mf "$workload" "$container" mounts)
  while read -r line; do
    [ -n "$line" ] && opts+=(-e "$line")
  done < <(mf "$workload" "$container" env)
  [ -z "$sources" ] || opts+=(-v "$sources:$sources:ro")
  read -r cpus mem < <(mf "$workload" "$container" limits)
  opts+=(--cpus "$cpus" --memory "$mem")
}

# probe_once CONTAINER WORKLOAD CONTAINER_NAME KIND: runs the manifest's exec probe in the pod's container once.
probe_once() {
  local ctr="$1" workload="$2" container="$3" kind="$4" period timeout failures
  mapfile -t probe < <(mf "$workload" "$container" probe "$kind")
  read -r period timeout failures <<<"${probe[0]}"
  timeout "$((timeout + 5))" podman exec "$ctr" "${probe[@]:1}" >/dev/null 2>&1
}

# wait_started CONTAINER WORKLOAD NAME: the startup probe's loop (period, failureThreshold).
wait_started() {
  local ctr="$1" workload="$2" container="$3" period timeout failures i
  mapfile -t probe < <(mf "$workload" "$container" probe startup)
  read -r period timeout failures <<<"${probe[0]}"
  for ((i = 0; i < failures; ++i)); do
    [ "$(podman inspect --format '{{.State.Running}}' "$ctr")" = true ] || {
      podman logs --tail 20 "$ctr" >&2 || true
      die "$ctr exited while starting (podman logs $ctr)"
    }
    if timeout "$((timeout + 5))" podman exec "$ctr" "${probe[@]:1}" >/dev/null 2>&1; then return 0; fi
    sleep "$period"
  done
  podman logs --tail 20 "$ctr" >&2 || true
  die "$ctr failed its startup probe $failures times (every $period s): ${probe[*]:1}"
}

# run_pod WORKLOAD CONTAINER ROLE POD_NAME CONTAINER_NAME IP [EXTRA PODMAN OPTIONS...]: the
# initContainer (index-sync) to completion, then the server, detached.
run_pod() {
  local workload="$1" container="$2" role="$3" pod="$4" ctr="$5" ip="$6"
  shift 6
  local -a extra=("$@") hosts=()
  local h
  while read -r h; do hosts+=(--add-host "$h"); done <"$run_dir/hosts"
  pod_options "$workload" index-sync "$role" "$pod"
  mapfile -t cmd < <(mf "$workload" index-sync command)
  [ "$role" = shard ] && opts+=(-e "MS_POD_NAME=$pod")  # the manifest's fieldRef metadata.name
  podman run --rm --name "$ctr-init" --network "$network" "${opts[@]}" "$image" "${cmd[@]}" >/dev/null ||
    die "the initContainer index-sync of $pod failed"
  pod_options "$workload" "$container" "$role" "$pod"
  mapfile -t cmd < <(mf "$workload" "$container" command)
  # The probes are run by this script while it waits (wait_started, probe_once): podman's
  # healthcheck, which would run them periodically, needs systemd's timers, absent here; so
  # liveness is not watched.
  # A fixed MAC address too: a restarted container would otherwise come back with a new one, and
  # its peers' ARP caches would send to the old one for up to half a minute.
  local mac
  mac="$(printf '02:6d:73:%02x:%02x:%02x' $(echo "$ip" | awk -F. '{print $2, $3, $4}'))"
  podman run -d --name "$ctr" --network "$network" --ip "$ip" --mac-address "$mac" "${hosts[@]}" "${opts[@]}" \
    "${extra[@]}" --stop-timeout "$(mf "$workload" "$container" grace)" "$image" "${cmd[@]}" >/dev/null
}

shard_container() { echo "$name-shard-$1"; }

start_one() {
  local pod="$1"
  case "$pod" in
    shard-*)
      podman start "$name-$pod" >/dev/null
      wait_started "$name-$pod" motionsearch-shard shard ;;
    coordinator)
      podman start "$name-coordinator" >/dev/null
      wait_started "$name-coordinator" motionsearch-coordinator coordinator ;;
    *) die "unknown pod '$pod': shard-K or coordinator" ;;
  esac
  echo "$name-$pod started and passed its startup probe"
}

up() {
  podman image exists "$image" || die "no image $image: build it with deploy/containers/build-image.sh"
  ! podman network exists "$network" || die "a cluster '$name' is up already (network $network): cluster.sh down --name $name first"
  mkdir -p "$run_dir"
  run_dir="$(cd "$run_dir" && pwd)"
  touch "$run_dir/.motionsearch-containers"
  local started=$SECONDS
  up_ok=0
  trap '[ "$up_ok" = 1 ] || { echo "cluster.sh: up failed; removing what it made" >&2; down; }' EXIT
  echo "$image" >"$run_dir/image"
  # Every folder a container mounts must be readable by the manifests' user (10001).
  chmod 755 "$run_dir"

  # The index: the host's, or a copy of the image's demo index.
  if [ -n "$index" ]; then
    compgen -G "$index/generation-*.msg" >/dev/null ||
      die "--index $index holds no generation-*.msg: expected a folder made by 'motionsearch index --out DIR --shards $shards'"
    echo "$index" >"$run_dir/index-path"
  else
    mkdir -p "$run_dir/demo-index"
    podman run --rm --user 0 -v "$run_dir/demo-index:/out" "$image" cp -R /opt/motionsearch/demo-index/. /out/
    echo "$run_dir/demo-index" >"$run_dir/index-path"
  fi

  # Certificates and tokens, laid out as the Secrets of deploy/k8s/create-secrets.sh.
  bash "$root/deploy/gen-certs.sh" --out "$run_dir/certs" --force >/dev/null
  local s="$run_dir/secrets"
  mkdir -p "$s/coordinator-tls" "$s/shard-tls" "$s/tokens" "$run_dir/client" "$run_dir/topology" "$run_dir/index-sync"
  cp "$run_dir/certs/"{ca.crt,coordinator.crt,coordinator.key,coordinator-client.crt,coordinator-client.key} "$s/coordinator-tls/"
  cp "$run_dir/certs/"{ca.crt,shard.crt,shard.key} "$s/shard-tls/"
  local admin user
  admin="$(openssl rand -hex 24)"
  user="$(openssl rand -hex 24)"
  printf '%s admin\n%s\n' "$admin" "$user" >"$s/tokens/tokens"
  # The Secrets' defaultMode 0440 and fsGroup 10001.
  chgrp -R 10001 "$s"
  chmod 0750 "$s" "$s"/*
  find "$s" -type f -exec chmod 0440 {} +
  cp "$run_dir/certs/ca.crt" "$run_dir/client/ca.crt"
  echo "$admin" >"$run_dir/client/token"
  chgrp -R 10001 "$run_dir/client"
  chmod 0750 "$run_dir/client"
  chmod 0440 "$run_dir/client/token"
  cp "$k8s/index-sync.sh" "$run_dir/index-sync/"
  chmod 755 "$run_dir/topology" "$run_dir/index-sync"

  # The network and its addresses: the pods' names resolve through /etc/hosts (--add-host), to
  # fixed addresses that a stopped and restarted container keeps.
  podman network create --label "$label" --label "io.motionsearch.run-dir=$run_dir" "$network" >/dev/null
  local subnet prefix
  subnet="$(podman network inspect --format '{{range .Subnets}}{{.Subnet}} {{end}}' "$network" | awk '{print $1}')"
  [[ "$subnet" =~ ^([0-9]+\.[0-9]+\.[0-9]+)\.0/24$ ]] || die "network $network has subnet '$subnet'; expected a /24"
  prefix="${BASH_REMATCH[1]}"
  : >"$run_dir/hosts"
  local k shard_of
  {
    echo "# motion-search topology of the containers (deploy/containers/cluster.sh): $shards shards, $pods pods;"
    echo "# pod K serves shard K mod $shards, as the StatefulSet's (deploy/k8s/topology.txt)."
    for ((shard_of = 0; shard_of < shards; ++shard_of)); do
      line="$shard_of"
      for ((k = shard_of; k < pods; k += shards)); do line+=" motionsearch-shard-$k.motionsearch-shard:50051"; done
      echo "$line"
    done
  } >"$run_dir/topology/topology.txt"
  for ((k = 0; k < pods; ++k)); do
    echo "motionsearch-shard-$k.motionsearch-shard:$prefix.$((10 + k))" >>"$run_dir/hosts"
  done
  chmod 644 "$run_dir/topology/topology.txt"

  echo "== $pods shard pods ($shards shards), $image, network $network ($subnet); set up in $((SECONDS - started)) s"
  # All at once, as the StatefulSet's podManagementPolicy: Parallel.
  local -a starting=()
  for ((k = 0; k < pods; ++k)); do
    run_pod motionsearch-shard shard shard "motionsearch-shard-$k" "$(shard_container "$k")" "$prefix.$((10 + k))" &
    starting+=($!)
  done
  local pid failed=0
  for pid in "${starting[@]}"; do wait "$pid" || failed=1; done
  [ "$failed" = 0 ] || die "a shard pod did not start (see above)"
  for ((k = 0; k < pods; ++k)); do
    wait_started "$(shard_container "$k")" motionsearch-shard shard
    echo "  $(shard_container "$k"): shard $((k % shards)), $prefix.$((10 + k)), started ($((SECONDS - started)) s)"
  done

  # The coordinator, its gRPC port published on 127.0.0.1 (a free port podman picks).
  local grpc_port
  grpc_port="$(mf motionsearch-coordinator coordinator ports | awk '$1 == "grpc" {print $2}')"
  run_pod motionsearch-coordinator coordinator coordinator motionsearch-coordinator-0 "$name-coordinator" "$prefix.100" \
    -p "127.0.0.1::$grpc_port"
  wait_started "$name-coordinator" motionsearch-coordinator coordinator
  local address
  address="$(podman port "$name-coordinator" "$grpc_port/tcp" | head -n 1)"
  address="127.0.0.1:${address##*:}"
  # Ready (the readiness probe, as the podman healthcheck), and healthy from the host too.
  local deadline=$((SECONDS + 60))
  until probe_once "$name-coordinator" motionsearch-coordinator coordinator readiness &&
    podman run --rm --network host -v "$run_dir/client:/client:ro" "$image" motionsearch health --server "$address" \
      --tls-ca /client/ca.crt --service motionsearch.v1.MotionSearch >/dev/null 2>&1; do
    if [ $SECONDS -ge $deadline ]; then
      podman logs --tail 20 "$name-coordinator" >&2 || true
      die "the coordinator was not ready within 60 s (its readiness probe, and motionsearch health --server $address from the host)"
    fi
    sleep 1
  done
  echo "$address" >"$run_dir/coordinator.address"
  echo "  $name-coordinator: ready, published on $address ($((SECONDS - started)) s)"

  if [ "$web" = 1 ]; then
    if podman run --rm "$image" test -f /usr/local/share/motionsearch/static/index.html; then
      # On the host's network: the page is plain HTTP on loopback only (docs/web.md), and it calls
      # the coordinator where the host does.
      podman run -d --name "$name-web" --label "$label" --network host --user 10001:10001 --read-only --cap-drop ALL \
        --security-opt no-new-privileges -v "$run_dir/client:/client:ro" "$image" \
        motionsearch-web --server "$address" --tls-ca /client/ca.crt --token-file /client/token \
        --listen 127.0.0.1:0 --static-dir /usr/local/share/motionsearch/static >/dev/null
      local url=""
      deadline=$((SECONDS + 30))
      until url="$(podman logs "$name-web" 2>/dev/null | sed -n 's/^serving \(http[^ ]*\).*/\1/p' | head -n 1)" && [ -n "$url" ] &&
        /usr/bin/python3 -c 'import sys, urllib.request; urllib.request.urlopen(sys.argv[1] + "api/status", timeout=5)' "$url" 2>/dev/null; do
        [ "$(podman inspect --format '{{.State.Running}}' "$name-web")" = true ] || die "$name-web exited (podman logs $name-web)"
        [ $SECONDS -lt $deadline ] || die "the page did not answer within 30 s (podman logs $name-web)"
        sleep 0.5
      done
      echo "$url" >"$run_dir/web.url"
      echo "  $name-web: the page at $url"
    else
      echo "  (no page: $image has no /usr/local/share/motionsearch/static; build-image.sh from a build with the page has)"
    fi
  fi
  up_ok=1
  echo "== up in $((SECONDS - started)) s: coordinator $address"
  echo "   motionsearch query --server $address $(client_flags) --motion ..."
}

case "$verb" in
  up) up ;;
  down) down; echo "cluster '$name' is down" ;;
  status) status ;;
  stop)
    # SIGTERM, then SIGKILL after the pod's terminationGracePeriodSeconds (set at podman run).
    podman stop "$name-$pod_arg" >/dev/null
    echo "$name-$pod_arg stopped (exit status $(podman inspect --format '{{.State.ExitCode}}' "$name-$pod_arg"))" ;;
  start) start_one "$pod_arg" ;;
esac
