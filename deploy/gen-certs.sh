#!/usr/bin/env bash
# Generates a private test CA and the certificates a motion-search cluster uses (docs/security.md):
#
#   ca.crt, ca.key                      the CA every side trusts (--tls-client-ca, --shard-tls-ca, --tls-ca)
#   coordinator.crt, coordinator.key    the coordinator's server identity (--tls-cert, --tls-key)
#   shard.crt, shard.key                every shard's server identity (--tls-cert, --tls-key)
#   coordinator-client.crt, .key        the coordinator's client identity towards the shards
#                                       (--shard-tls-cert, --shard-tls-key); its name is
#                                       "motionsearch-coordinator", the one shards allow
#   client.crt, client.key              a public client's identity, for a coordinator that asks
#                                       for client certificates (--tls-cert on the CLI and Python)
#
#   deploy/gen-certs.sh --out DIR [--namespace NS] [--days N] [--shard-pods N] [--force]
#
#   --out DIR        where the files go (created; existing certificates are kept unless --force)
#   --namespace NS   the Kubernetes namespace, for the service DNS names (default "default")
#   --days N         validity of every certificate (default 365)
#   --shard-pods N   the shard certificate names the pods motionsearch-shard-0 to -(N-1) one by one
#                    (default 64; the StatefulSet's replicas must not exceed it)
#   --force          overwrite the files that exist
#
# Server certificates name 127.0.0.1, ::1 and localhost (the local cluster, exec probes) and the
# Kubernetes names: motionsearch-coordinator[.NS[.svc[.cluster.local]]] for the coordinator;
# motionsearch-shard, *.motionsearch-shard[.NS[.svc[.cluster.local]]] (the StatefulSet pods under
# the headless Service) for the shards, and each pod's short name motionsearch-shard-K.motionsearch-shard
# as topology.txt lists them: gRPC refuses the wildcard *.motionsearch-shard for those ("Invalid
# toplevel subdomain": a wildcard over a single-label domain), so they are named one by one.
# Keys are EC P-256. For tests and for a start: a real
# deployment gets its certificates from its own CA (cert-manager, ...), with the same names.
set -euo pipefail

usage() { sed -n '14,21p' "$0" | sed 's/^# \{0,1\}//'; }
die() {
  echo "gen-certs: $*" >&2
  exit 1
}

out=""
namespace="default"
days=365
shard_pods=64
force=0
while [ $# -gt 0 ]; do
  case "$1" in
    --out) [ $# -ge 2 ] || die "--out needs a folder"; out="$2"; shift 2 ;;
    --namespace) [ $# -ge 2 ] || die "--namespace needs a name"; namespace="$2"; shift 2 ;;
    --days) [ $# -ge 2 ] || die "--days needs a number"; days="$2"; shift 2 ;;
    --shard-pods) [ $# -ge 2 ] || die "--shard-pods needs a number"; shard_pods="$2"; shift 2 ;;
    --force) force=1; shift ;;
    -h | --help) usage; exit 0 ;;
    *) usage >&2; die "unknown argument '$1'" ;;
  esac
done
[ -n "$out" ] || { usage >&2; die "--out DIR is required"; }
[[ "$days" =~ ^[1-9][0-9]*$ ]] || die "--days takes a whole number of days, found '$days'"
[[ "$shard_pods" =~ ^[1-9][0-9]*$ ]] && [ "$shard_pods" -le 1000 ] || die "--shard-pods takes a whole number from 1 to 1000, found '$shard_pods'"
[[ "$namespace" =~ ^[a-z0-9]([-a-z0-9]*[a-z0-9])?$ ]] || die "--namespace must be a DNS label, found '$namespace'"
command -v openssl >/dev/null || die "openssl is not installed (Debian package openssl)"

mkdir -p "$out"
cd "$out"
umask 077  # the keys are readable by their owner only

if [ -e ca.crt ] && [ "$force" = 0 ]; then
  echo "gen-certs: $out/ca.crt exists; keeping every file (--force to make new ones)" >&2
  exit 0
fi

key() { openssl genpkey -algorithm EC -pkeyopt ec_paramgen_curve:P-256 -out "$1" 2>/dev/null; }

# The CA.
key ca.key
openssl req -x509 -new -key ca.key -sha256 -days "$days" -subj "/CN=motionsearch test CA" \
  -addext "basicConstraints=critical,CA:TRUE" -addext "keyUsage=critical,keyCertSign,cRLSign" \
  -out ca.crt 2>/dev/null

# issue NAME CN SAN EKU: NAME.key and NAME.crt signed by the CA.
issue() {
  local name="$1" cn="$2" san="$3" eku="$4"
  key "$name.key"
  openssl req -new -key "$name.key" -subj "/CN=$cn" -out "$name.csr" 2>/dev/null
  printf '%s\n' "basicConstraints=critical,CA:FALSE" "keyUsage=critical,digitalSignature,keyEncipherment" \
    "extendedKeyUsage=$eku" "subjectAltName=$san" >"$name.ext"
  openssl x509 -req -in "$name.csr" -CA ca.crt -CAkey ca.key -CAcreateserial -sha256 -days "$days" \
    -extfile "$name.ext" -out "$name.crt" 2>/dev/null
  rm -f "$name.csr" "$name.ext"
}

loopback="IP:127.0.0.1,IP:::1,DNS:localhost"
svc() {  # svc NAME: NAME and its namespace-qualified forms
  echo "DNS:$1,DNS:$1.$namespace,DNS:$1.$namespace.svc,DNS:$1.$namespace.svc.cluster.local"
}
# Server certificates also allow client use: a pod's exec probe presents its own certificate
# (docs/security.md, "Probes"); the shards' identity check still lets only the coordinator past
# the health service.
issue coordinator motionsearch-coordinator "$loopback,$(svc motionsearch-coordinator)" "serverAuth,clientAuth"
shard_pod_names=""
for ((k = 0; k < shard_pods; ++k)); do shard_pod_names+=",DNS:motionsearch-shard-$k.motionsearch-shard"; done
issue shard motionsearch-shard \
  "$loopback,$(svc motionsearch-shard)$shard_pod_names,DNS:*.motionsearch-shard,DNS:*.motionsearch-shard.$namespace,DNS:*.motionsearch-shard.$namespace.svc,DNS:*.motionsearch-shard.$namespace.svc.cluster.local" \
  "serverAuth,clientAuth"
issue coordinator-client motionsearch-coordinator "DNS:motionsearch-coordinator" "clientAuth"
issue client motionsearch-client "DNS:motionsearch-client" "clientAuth"
rm -f ca.srl
chmod 644 ./*.crt
echo "gen-certs: wrote ca, coordinator, shard, coordinator-client and client certificates to $out"
