#!/usr/bin/env bash
# The main job as a gRPC cluster on this machine: builds the tools and servers, generates
# labeled synthetic takes, indexes them into N shards, starts N motionsearch-shard processes
# and a motionsearch-coordinator on 127.0.0.1 (ports chosen by the system), waits until the
# cluster is healthy, prints its status, runs example queries through the coordinator (a stored
# take, a frame range of an uploaded file, the upper-body preset, a hybrid of two takes), prints
# the ranked results, adds a take through the coordinator (the index's writer, --index DIR
# --writer: docs/repository.md), finds it once the shards have refreshed, removes it, starts the web page (motionsearch-web, docs/web.md) in front of the
# coordinator and prints its URL, and stops every server with SIGTERM. Installs Debian packages first if
# any is missing. By default everything runs over TLS (docs/security.md): deploy/gen-certs.sh
# makes a test CA and certificates in the run folder, the coordinator calls the shards with
# mutual TLS (the shards accept only its identity) and wants a bearer token (generated).
#
#   deploy/local-cluster.sh [--web] [--shards N] [--keep-running] [--no-web] [--no-build] [--run-dir DIR]
#                           [--insecure]
#
#   --web            the page: after the queries, stay up until Ctrl-C with the page's URL printed
#                    (open it in a browser: search, watch query and hit side by side, export)
#   --shards N       shards to index and serve (default 4)
#   --insecure       plaintext on 127.0.0.1 instead: no TLS, no token (the servers warn loudly)
#   --keep-running   after the queries, stay up until Ctrl-C (or SIGTERM), printing the addresses
#   --no-web         do not start the web page
#   --no-build       use the binaries already in the build folder (no apt, no cmake)
#   --run-dir DIR    where the takes, index, port files and server logs go (default: a new
#                    temporary folder, removed after a successful run, kept after a failure)
#
# Environment: MS_BUILD_DIR (build folder, default build), MS_NO_BUILD=1 (as --no-build),
# MS_BUILD_JOBS (parallel build jobs), MS_STARTUP_TIMEOUT (seconds to wait for the servers,
# default 30), MS_STOP_TIMEOUT (seconds a server has to exit after SIGTERM before SIGKILL,
# default 10), MS_WEB_PORT (the page's port on 127.0.0.1; default 0, a free one).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
cd "$root"

usage() { sed -n '14,30p' "$0" | sed 's/^# \{0,1\}//'; }
die() {
  echo "local-cluster: $*" >&2
  exit 1
}

shards=4
keep_running=0
build_step=1
run_dir=""
insecure=0
web=1
[ "${MS_NO_BUILD:-0}" = 1 ] && build_step=0
while [ $# -gt 0 ]; do
  case "$1" in
    --shards)
      [ $# -ge 2 ] || die "--shards needs a number"
      shards="$2"
      shift 2
      ;;
    --shards=*) shards="${1#*=}"; shift ;;
    --keep-running) keep_running=1; shift ;;
    --web) web=1; keep_running=1; shift ;;
    --no-web) web=0; shift ;;
    --no-build) build_step=0; shift ;;
    --insecure) insecure=1; shift ;;
    --run-dir)
      [ $# -ge 2 ] || die "--run-dir needs a folder"
      run_dir="$2"
      shift 2
      ;;
    --run-dir=*) run_dir="${1#*=}"; shift ;;
    -h | --help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument '$1'" ;;
  esac
done
if ! [[ "$shards" =~ ^[1-9][0-9]*$ ]] || [ "$shards" -gt 256 ]; then
  die "--shards takes a whole number from 1 to 256, found '$shards'"
fi
startup_timeout="${MS_STARTUP_TIMEOUT:-30}"
stop_timeout="${MS_STOP_TIMEOUT:-10}"
[[ "$startup_timeout" =~ ^[1-9][0-9]*$ ]] || die "MS_STARTUP_TIMEOUT must be a whole number of seconds"
[[ "$stop_timeout" =~ ^[1-9][0-9]*$ ]] || die "MS_STOP_TIMEOUT must be a whole number of seconds"

build="${MS_BUILD_DIR:-build}"
ms="$build/cli/motionsearch"
synth="$build/tools/motionsearch-synth"
shard_bin="$build/shard/motionsearch-shard"
coord_bin="$build/coordinator/motionsearch-coordinator"
web_bin="$build/web/motionsearch-web"
web_port="${MS_WEB_PORT:-0}"
[[ "$web_port" =~ ^[0-9]+$ ]] && [ "$web_port" -le 65535 ] || die "MS_WEB_PORT must be a port number, found '$web_port'"

# ---- the servers, and stopping them whatever happens ------------------------------------
pids=()   # live server processes, started by this script
names=()  # their names, same order
failed_stop=0
auto_run_dir=0

# A child that has exited stays a zombie until waited for, so kill -0 would still find it.
alive() {
  local stat
  stat="$(cat "/proc/$1/stat" 2>/dev/null)" || return 1
  stat="${stat##*) }"
  [ "${stat:0:1}" != Z ]
}

# stop NAME-PATTERN: SIGTERM the matching servers, wait up to MS_STOP_TIMEOUT s, then SIGKILL;
# reaps them and reports any exit status other than 0.
stop() {
  local pattern="$1" i code deadline
  local -a sel=()
  for i in "${!pids[@]}"; do
    # shellcheck disable=SC2053
    [[ "${names[$i]}" == $pattern ]] && sel+=("$i")
  done
  [ ${#sel[@]} -gt 0 ] || return 0
  local -A signalled=()
  for i in "${sel[@]}"; do
    if alive "${pids[$i]}"; then
      kill -TERM "${pids[$i]}" 2>/dev/null || true
      signalled[$i]=" after SIGTERM"
    fi
  done
  deadline=$((SECONDS + stop_timeout))
  for i in "${sel[@]}"; do
    while alive "${pids[$i]}" && [ $SECONDS -lt $deadline ]; do sleep 0.1; done
    if alive "${pids[$i]}"; then
      echo "local-cluster: ${names[$i]} (pid ${pids[$i]}) still running ${stop_timeout} s after SIGTERM; sending SIGKILL" >&2
      kill -KILL "${pids[$i]}" 2>/dev/null || true
      failed_stop=1
    fi
    code=0
    wait "${pids[$i]}" 2>/dev/null || code=$?
    if [ "$code" -ne 0 ]; then
      echo "local-cluster: ${names[$i]} exited with status $code${signalled[$i]:-} (expected 0; log: ${logs:-?}/${names[$i]}.log)" >&2
      failed_stop=1
    fi
    unset "pids[$i]" "names[$i]"
  done
}

stop_all() {
  stop 'web'          # the page's server first: it calls the coordinator
  stop 'coordinator'  # then the coordinator, so that it does not see its shards go
  stop '*'
}

print_logs() {
  local f
  [ -n "${logs:-}" ] && [ -d "$logs" ] || return 0
  for f in "$logs"/*.log; do
    [ -e "$f" ] || continue
    echo "---- last lines of $f" >&2
    tail -n 25 "$f" >&2
  done
}

on_exit() {
  local rc=$?
  trap - EXIT
  trap '' INT TERM  # a second Ctrl-C does not cut the stopping short (it is bounded anyway)
  stop_all
  [ "$failed_stop" = 0 ] || [ "$rc" -ne 0 ] || rc=1
  if [ "$rc" -eq 130 ] || [ "$rc" -eq 143 ]; then
    echo "local-cluster: interrupted; every server is stopped${run_dir:+; the run folder is kept: $run_dir}" >&2
  elif [ "$rc" -ne 0 ]; then
    print_logs
    [ -n "$run_dir" ] && echo "local-cluster: failed (status $rc); the run folder is kept: $run_dir" >&2
  elif [ "$auto_run_dir" = 1 ]; then
    rm -rf "$run_dir"
  fi
  exit "$rc"
}
trap on_exit EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

# start NAME COMMAND...: runs a server in the background, its output in logs/NAME.log.
start() {
  local name="$1"
  shift
  "$@" >"$logs/$name.log" 2>&1 &
  pids+=($!)
  names+=("$name")
}

pid_of() {
  local i
  for i in "${!names[@]}"; do
    [ "${names[$i]}" = "$1" ] && { echo "${pids[$i]}"; return 0; }
  done
  return 1
}

# wait_port NAME FILE: the port a server wrote to its --port-file; fails if it exits first or
# after MS_STARTUP_TIMEOUT s.
wait_port() {
  local name="$1" file="$2" pid port deadline=$((SECONDS + startup_timeout))
  pid="$(pid_of "$name")"
  while [ ! -s "$file" ]; do
    alive "$pid" || die "$name exited before it was listening (log: $logs/$name.log)"
    [ $SECONDS -lt $deadline ] || die "$name wrote no port to $file within ${startup_timeout} s (log: $logs/$name.log)"
    sleep 0.1
  done
  port="$(tr -d '[:space:]' <"$file")"
  port="${port##*:}"
  [[ "$port" =~ ^[0-9]+$ ]] || die "$name wrote '$(cat "$file")' to $file, expected a port number"
  echo "$port"
}

# ---- build and data ---------------------------------------------------------------------
if [ "$build_step" = 1 ]; then
  bash tools/ensure-deps.sh
  cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
  cmake --build "$build" ${MS_BUILD_JOBS:+-j "$MS_BUILD_JOBS"} \
    --target motionsearch motionsearch-synth motionsearch-shard motionsearch-coordinator \
    $([ "$web" = 1 ] && echo motionsearch-web)
fi
programs=("$ms" "$synth" "$shard_bin" "$coord_bin")
[ "$web" = 1 ] && programs+=("$web_bin")
for b in "${programs[@]}"; do
  [ -x "$b" ] || die "no program $b$([ "$build_step" = 0 ] && echo "  (build it: run without --no-build, or point MS_BUILD_DIR at a build folder)")"
done

if [ -z "$run_dir" ]; then
  run_dir="$(mktemp -d "${TMPDIR:-/tmp}/motionsearch-cluster.XXXXXX")"
  auto_run_dir=1
else
  mkdir -p "$run_dir"
  run_dir="$(cd "$run_dir" && pwd)"
  rm -rf "$run_dir/takes" "$run_dir/index" "$run_dir/logs" "$run_dir/ports" "$run_dir/topology.txt" \
    "$run_dir/certs" "$run_dir/tokens" "$run_dir/admin.token" "$run_dir/user.token"
fi
logs="$run_dir/logs"
mkdir -p "$logs" "$run_dir/ports"
echo "== run folder $run_dir (logs in $logs)"

echo
echo "== motionsearch-synth"
"$synth" --out "$run_dir/takes" --per-class 8 --seed 7
echo
echo "== motionsearch index --shards $shards"
"$ms" index --out "$run_dir/index" --shards "$shards" --quiet "$run_dir/takes"

# ---- security: certificates and tokens (docs/security.md) -------------------------------
certs="$run_dir/certs"
if [ "$insecure" = 1 ]; then
  shard_security=(--insecure)
  coord_security=(--insecure --shard-insecure)
  client_security=(--insecure)
else
  echo
  echo "== deploy/gen-certs.sh --out $certs"
  bash deploy/gen-certs.sh --out "$certs" --force
  command -v openssl >/dev/null || die "openssl is needed for the tokens (or run with --insecure)"
  # One token that may see server paths (admin), one that may not; the CLI below uses the first.
  (
    umask 077
    openssl rand -hex 24 >"$run_dir/admin.token"
    openssl rand -hex 24 >"$run_dir/user.token"
    { echo "# bearer tokens of this local cluster: TOKEN [admin]"
      echo "$(cat "$run_dir/admin.token") admin"
      cat "$run_dir/user.token"; } >"$run_dir/tokens"
  )
  shard_security=(--tls-cert "$certs/shard.crt" --tls-key "$certs/shard.key" --tls-client-ca "$certs/ca.crt"
    --allowed-client-identity motionsearch-coordinator)
  coord_security=(--tls-cert "$certs/coordinator.crt" --tls-key "$certs/coordinator.key"
    --auth-token-file "$run_dir/tokens" --shard-tls-ca "$certs/ca.crt"
    --shard-tls-cert "$certs/coordinator-client.crt" --shard-tls-key "$certs/coordinator-client.key")
  client_security=(--tls-ca "$certs/ca.crt" --token-file "$run_dir/admin.token")
fi

# ---- start the cluster ------------------------------------------------------------------
echo
if [ "$insecure" = 1 ]; then
  echo "== starting $shards shard(s) and the coordinator on 127.0.0.1, INSECURE (plaintext, no token)"
else
  echo "== starting $shards shard(s) and the coordinator on 127.0.0.1 (TLS; mutual TLS to the shards; token)"
fi
for ((s = 0; s < shards; ++s)); do
  start "shard-$s" "$shard_bin" --index "$run_dir/index" --shard "$s" --refresh-ms 1000 \
    --listen 127.0.0.1:0 --port-file "$run_dir/ports/shard-$s.port" "${shard_security[@]}"
done
topology="$run_dir/topology.txt"
echo "# shard  replica addresses (written by deploy/local-cluster.sh)" >"$topology.tmp"
for ((s = 0; s < shards; ++s)); do
  port="$(wait_port "shard-$s" "$run_dir/ports/shard-$s.port")"
  echo "$s 127.0.0.1:$port" >>"$topology.tmp"
done
mv "$topology.tmp" "$topology"
sed 's/^/  /' "$topology"
# The coordinator is also the index's one writer: adds and removes go through it.
start coordinator "$coord_bin" --index "$run_dir/index" --writer --topology "$topology" \
  --listen 127.0.0.1:0 --port-file "$run_dir/ports/coordinator.port" "${coord_security[@]}"
port="$(wait_port coordinator "$run_dir/ports/coordinator.port")"
server="127.0.0.1:$port"
echo "  coordinator $server"

deadline=$((SECONDS + startup_timeout))
until timeout 10 "$ms" status --server "$server" "${client_security[@]}" --deadline-ms 5000 >"$run_dir/status.out" 2>&1; do
  for i in "${!pids[@]}"; do
    alive "${pids[$i]}" || die "${names[$i]} exited while the cluster was starting (log: $logs/${names[$i]}.log)"
  done
  if [ $SECONDS -ge $deadline ]; then
    cat "$run_dir/status.out" >&2
    die "the cluster was not healthy within ${startup_timeout} s (motionsearch status --server $server)"
  fi
  sleep 0.2
done

echo
echo "== motionsearch status --server $server ${client_security[*]}"
timeout 10 "$ms" status --server "$server" "${client_security[@]}" --deadline-ms 5000

query() {
  echo
  echo "== motionsearch query --server $server ${client_security[*]} $*"
  timeout 60 "$ms" query --server "$server" "${client_security[@]}" --deadline-ms 10000 --top 5 "$@"
}
query --motion walk_01
query --bvh "$run_dir/takes/squat_02.bvh" --frames 0:240
query --motion wave_01 --preset upper-body
query --part upper_body=motion:punch_01 --part lower_body=motion:walk_02

# ---- a living index: add a take, find it, remove it (docs/repository.md) --------------------
echo
echo "== motionsearch add --server $server ${client_security[*]} $run_dir/takes/walk_01.bvh --id shoot2/walk_01"
added="$(timeout 60 "$ms" add --server "$server" "${client_security[@]}" --deadline-ms 30000 \
  "$run_dir/takes/walk_01.bvh" --id shoot2/walk_01)" || die "motionsearch add failed"
echo "$added"
generation="$(echo "$added" | sed -n 's/^committed generation //p')"
# Searchable once every shard serves that generation (they refresh every second).
deadline=$((SECONDS + 15))
until timeout 10 "$ms" query --server "$server" "${client_security[@]}" --deadline-ms 10000 --top 3 \
  --motion walk_01 --include-self 2>/dev/null | grep -q 'shoot2/walk_01'; do
  [ $SECONDS -lt $deadline ] || die "shoot2/walk_01 (generation $generation) was not searchable within 15 s"
  sleep 0.2
done
query --motion walk_01
echo
echo "== motionsearch remove --server $server ${client_security[*]} shoot2/walk_01"
timeout 60 "$ms" remove --server "$server" "${client_security[@]}" --deadline-ms 30000 shoot2/walk_01 ||
  die "motionsearch remove failed"

# ---- the web page (docs/web.md) -----------------------------------------------------------
if [ "$web" = 1 ]; then
  echo
  echo "== motionsearch-web --server $server (the page)"
  start web "$web_bin" --server "$server" "${client_security[@]}" \
    --listen "127.0.0.1:$web_port" --port-file "$run_dir/ports/web.port"
  port="$(wait_port web "$run_dir/ports/web.port")"
  url="http://127.0.0.1:$port/"
  # The page's API answers through the cluster: the takes it lists are the index's.
  listed="$(/usr/bin/python3 - "$url" <<'PY'
import json, sys, urllib.request
with urllib.request.urlopen(sys.argv[1] + "api/motions?limit=1", timeout=10) as r:
    print(json.load(r)["total"])
PY
)" || die "the page's API did not answer at ${url}api/motions (log: $logs/web.log)"
  echo "  the page: $url  ($listed takes listed)"
fi

if [ "$keep_running" = 1 ]; then
  stop_requested=0
  trap 'stop_requested=1' INT TERM
  echo
  echo "== the cluster is up: coordinator $server (motionsearch query --server $server ${client_security[*]} ...)"
  [ "$web" = 1 ] && echo "== open the page: $url"
  echo "== Ctrl-C stops every server"
  while [ "$stop_requested" = 0 ]; do
    for i in "${!pids[@]}"; do
      alive "${pids[$i]}" || die "${names[$i]} exited on its own (log: $logs/${names[$i]}.log)"
    done
    sleep 1 &
    sleeper=$!
    wait "$sleeper" || true
    kill "$sleeper" 2>/dev/null || true
    wait "$sleeper" 2>/dev/null || true
  done
  trap 'exit 130' INT
  trap 'exit 143' TERM
fi

echo
echo "== stopping the servers (SIGTERM)"
stop_all
[ "$failed_stop" = 0 ] || die "a server did not stop cleanly"
echo "all servers exited cleanly"
