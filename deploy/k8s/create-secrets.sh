#!/usr/bin/env bash
# Creates (or updates) the Secrets the manifests mount (docs/security.md, "Kubernetes"):
#
#   motionsearch-coordinator-tls   coordinator.crt/.key (its server identity), coordinator-client.crt/.key
#                                  (its identity towards the shards), ca.crt
#   motionsearch-shard-tls         shard.crt/.key, ca.crt
#   motionsearch-tokens            tokens: the coordinator's --auth-token-file
#
#   deploy/k8s/create-secrets.sh [--namespace NS] [--certs DIR] [--tokens FILE]
#
#   --namespace NS   where the cluster runs (default: kubectl's current namespace, else "default")
#   --certs DIR      certificates as deploy/gen-certs.sh writes them; without it, a new test CA and
#                    certificates are generated into a temporary folder (for a start; use your own CA)
#   --tokens FILE    the token file ('TOKEN [admin]' per line); without it, one admin and one user
#                    token are generated and printed once
#
# Run again to rotate: `kubectl apply` updates the Secrets in place, the kubelet refreshes the mounted
# files within about a minute, and the servers reread them without a restart.
set -euo pipefail
root="$(cd "$(dirname "$0")/../.." && pwd)"
die() {
  echo "create-secrets: $*" >&2
  exit 1
}
namespace="$(kubectl config view --minify -o jsonpath='{..namespace}' 2>/dev/null || true)"
namespace="${namespace:-default}"
certs=""
tokens=""
while [ $# -gt 0 ]; do
  case "$1" in
    --namespace) [ $# -ge 2 ] || die "--namespace needs a name"; namespace="$2"; shift 2 ;;
    --certs) [ $# -ge 2 ] || die "--certs needs a folder"; certs="$2"; shift 2 ;;
    --tokens) [ $# -ge 2 ] || die "--tokens needs a file"; tokens="$2"; shift 2 ;;
    -h | --help) sed -n '2,19p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) die "unknown argument '$1' (see --help)" ;;
  esac
done
command -v kubectl >/dev/null || die "kubectl is not installed"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
if [ -z "$certs" ]; then
  certs="$work/certs"
  bash "$root/deploy/gen-certs.sh" --out "$certs" --namespace "$namespace"
fi
for f in ca.crt coordinator.crt coordinator.key coordinator-client.crt coordinator-client.key shard.crt shard.key; do
  [ -s "$certs/$f" ] || die "$certs/$f is missing (deploy/gen-certs.sh --out $certs makes it)"
done
if [ -z "$tokens" ]; then
  tokens="$work/tokens"
  admin="$(openssl rand -hex 24)"
  user="$(openssl rand -hex 24)"
  printf '%s admin\n%s\n' "$admin" "$user" >"$tokens"
  echo "create-secrets: generated tokens (shown once; keep them): admin $admin  user $user"
fi
apply() { kubectl --namespace "$namespace" create secret generic "$@" --dry-run=client -o yaml | kubectl --namespace "$namespace" apply -f -; }
apply motionsearch-coordinator-tls --from-file="$certs/ca.crt" --from-file="$certs/coordinator.crt" \
  --from-file="$certs/coordinator.key" --from-file="$certs/coordinator-client.crt" --from-file="$certs/coordinator-client.key"
apply motionsearch-shard-tls --from-file="$certs/ca.crt" --from-file="$certs/shard.crt" --from-file="$certs/shard.key"
apply motionsearch-tokens --from-file=tokens="$tokens"
