#!/usr/bin/python3
"""Reads a container of the Kubernetes manifests (deploy/k8s) for deploy/containers/cluster.sh, so
that the containers run with the manifests' own command lines, ports, probes, mounts and limits
rather than a copy of them (docs/containers.md).

usage: manifest.py K8S_DIR WORKLOAD CONTAINER FIELD

  WORKLOAD   motionsearch-shard | motionsearch-coordinator | motionsearch-writer (metadata.name)
  CONTAINER  the container's name (shard, coordinator, writer) or an initContainer's (index-sync)
  FIELD      command      the command and its args, one word a line
             env          NAME=VALUE lines (literal values only; fieldRef ones are left out)
             ports        "NAME PORT" lines
             mounts       "VOLUME MOUNT_PATH" lines
             probe KIND   KIND startup|readiness|liveness: "PERIOD TIMEOUT FAILURES" on the first
                          line, then the exec command, one word a line
             limits       "CPUS MEMORY_BYTES"
             user         "UID:GID" of the pod's securityContext
             grace        the pod's terminationGracePeriodSeconds (default 30)
Fails (exit 1, naming the file and what is missing) when the manifest lacks what is asked."""
import os
import re
import sys

import yaml


def fail(message):
    print(f"manifest.py: {message}", file=sys.stderr)
    sys.exit(1)


def workload(k8s_dir, name):
    for f in sorted(os.listdir(k8s_dir)):
        if not f.endswith(".yaml"):
            continue
        path = os.path.join(k8s_dir, f)
        with open(path) as fh:
            for doc in yaml.safe_load_all(fh):
                if isinstance(doc, dict) and doc.get("metadata", {}).get("name") == name and \
                        doc.get("kind") in ("Deployment", "StatefulSet"):
                    return path, doc
    fail(f"no Deployment or StatefulSet named {name} in {k8s_dir}/*.yaml")


def memory_bytes(text):
    m = re.fullmatch(r"(\d+)(Ki|Mi|Gi)?", str(text))
    if not m:
        fail(f"memory limit {text!r}: expected a number with Ki, Mi or Gi")
    return int(m.group(1)) * {None: 1, "Ki": 1 << 10, "Mi": 1 << 20, "Gi": 1 << 30}[m.group(2)]


def cpus(text):
    text = str(text)
    return str(int(text[:-1]) / 1000) if text.endswith("m") else text


def main(argv):
    if len(argv) < 5:
        fail("usage: manifest.py K8S_DIR WORKLOAD CONTAINER FIELD [KIND]")
    k8s_dir, name, container, field = argv[1:5]
    path, doc = workload(k8s_dir, name)
    spec = doc["spec"]["template"]["spec"]
    found = [c for c in spec.get("containers", []) + spec.get("initContainers", []) if c.get("name") == container]
    if not found:
        fail(f"{path}: {name} has no container or initContainer named {container}")
    c = found[0]
    out = []
    if field == "command":
        out = [str(w) for w in c.get("command", []) + c.get("args", [])]
    elif field == "env":
        out = [f"{e['name']}={e['value']}" for e in c.get("env", []) if "value" in e]
    elif field == "ports":
        out = [f"{p['name']} {p['containerPort']}" for p in c.get("ports", [])]
    elif field == "mounts":
        out = [f"{m['name']} {m['mountPath']}" for m in c.get("volumeMounts", [])]
    elif field == "probe":
        if len(argv) < 6 or argv[5] not in ("startup", "readiness", "liveness"):
            fail("probe needs a KIND: startup, readiness or liveness")
        probe = c.get(argv[5] + "Probe")
        if not probe or "exec" not in probe:
            fail(f"{path}: container {container} has no exec {argv[5]}Probe")
        out = [f"{probe.get('periodSeconds', 10)} {probe.get('timeoutSeconds', 1)} {probe.get('failureThreshold', 3)}"]
        out += [str(w) for w in probe["exec"]["command"]]
    elif field == "limits":
        limits = c.get("resources", {}).get("limits", {})
        if "cpu" not in limits or "memory" not in limits:
            fail(f"{path}: container {container} has no cpu and memory limits")
        out = [f"{cpus(limits['cpu'])} {memory_bytes(limits['memory'])}"]
    elif field == "user":
        sc = spec.get("securityContext", {})
        if "runAsUser" not in sc or "runAsGroup" not in sc:
            fail(f"{path}: {name} has no runAsUser and runAsGroup")
        out = [f"{sc['runAsUser']}:{sc['runAsGroup']}"]
    elif field == "grace":
        out = [str(spec.get("terminationGracePeriodSeconds", 30))]
    else:
        fail(f"unknown FIELD {field!r}")
    print("\n".join(out))


if __name__ == "__main__":
    main(sys.argv)
