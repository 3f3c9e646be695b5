#!/usr/bin/python3
"""Checks the Kubernetes manifests in deploy/k8s.

usage: k8s_manifests_test.py SOURCE_DIR [--static | --render]

--static  parses every YAML file in deploy/k8s (rejecting duplicate keys), applies what
          kustomization.yaml changes (replicas, images, generated ConfigMaps) and checks the
          objects: a shard StatefulSet with --shard-from-hostname and --refresh-ms; its headless
          Service; the read-only coordinator Deployment and its Service; the writer Deployment
          (one replica, Recreate, --index DIR --writer) and its Service; the living index on one
          ReadWriteMany claim that the writer mounts read-write and every shard and coordinator
          mounts read-only, the writer's initContainer seeding it; a PodDisruptionBudget for the
          shards and the coordinators; readiness, liveness (and
          startup) probes that run `motionsearch health` over TLS on the port the server listens
          on; TLS on both servers from mounted Secrets (mutual TLS to the shards, which allow only
          the coordinator's identity; bearer tokens on the coordinator; no --insecure, no
          --reflection); a NetworkPolicy that lets only coordinator pods reach the shards; the
          Secrets named by deploy/k8s/create-secrets.sh; resources and grace periods;
          selectors that match the pods' labels; and a topology file that lists every shard
          0..S-1 with exactly the pods k = s + S*r the StatefulSet's replicas create.
          Also: Prometheus scrape annotations on both pod templates naming the container's metrics
          port, which is where --metrics-listen binds; and deploy/k8s/grafana-dashboard.json parses
          and its queries name only metrics the servers define (rpc/metrics.cc).
--render  runs `kubectl kustomize deploy/k8s` and checks the same on what it renders (plus the
          generated ConfigMaps' hashed names being the ones the pods mount). Without kubectl on
          PATH it prints "SKIPPED: kubectl not installed (kustomize render not checked)" and exits 0.
Without either flag, does both."""
import os
import re
import shutil
import subprocess
import sys
import traceback

import yaml

SERVER_CONTAINERS = {"shard": "motionsearch-shard", "coordinator": "motionsearch-coordinator",
                     "writer": "motionsearch-coordinator"}
SOURCE = "."  # the source folder, from the command line


class Failures:
    def __init__(self):
        self.items = []

    def check(self, ok, message):
        if not ok:
            self.items.append(message)
        return ok


class StrictLoader(yaml.SafeLoader):
    """A SafeLoader that refuses a mapping with the same key twice (PyYAML keeps the last)."""


def _construct_mapping(loader, node, deep=False):
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        seen.add(key)
    return loader.construct_mapping(node, deep)


StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_all(text, name):
    return [d for d in yaml.load_all(text, Loader=StrictLoader) if d is not None]


def matches(selector, labels):
    return bool(selector) and all(labels.get(k) == v for k, v in selector.items())


def parse_topology(text):
    """{shard: [address, ...]} from a topology file; raises ValueError on a malformed line."""
    shards = {}
    for number, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split()
        if not re.fullmatch(r"\d+", fields[0]) or len(fields) < 2:
            raise ValueError(f"line {number}: expected 'S ADDR [ADDR ...]', found {line!r}")
        shard = int(fields[0])
        if shard in shards:
            raise ValueError(f"line {number}: shard {shard} listed twice")
        shards[shard] = fields[1:]
    return shards


def flag_value(args, flag):
    """The value of `--flag VALUE` or `--flag=VALUE` in a container's args, or None."""
    for i, a in enumerate(args):
        if a == flag and i + 1 < len(args):
            return args[i + 1]
        if a.startswith(flag + "="):
            return a[len(flag) + 1:]
    return None


def container_args(c):
    return [str(a) for a in (c.get("command") or []) + (c.get("args") or [])]


def grpc_port(container):
    """The containerPort of the container's gRPC port (named grpc, else its only port)."""
    ports = container.get("ports") or []
    named = [p for p in ports if p.get("name") == "grpc"]
    chosen = named or ports
    return chosen[0].get("containerPort") if len(chosen) == 1 else None


def resolve_port(port, container):
    """A probe's or Service's port (number or name) as a number."""
    if isinstance(port, int):
        return port
    for p in container.get("ports") or []:
        if p.get("name") == port:
            return p.get("containerPort")
    return None


def check_metrics_scraping(name, template, container, args, grpc, where, f):
    """Scrape annotations on the pod template that point at the port --metrics-listen binds."""
    annotations = template.get("metadata", {}).get("annotations") or {}
    f.check(annotations.get("prometheus.io/scrape") == "true",
            f"{where}: {name}: pod template has no prometheus.io/scrape: \"true\" annotation")
    f.check(annotations.get("prometheus.io/path") == "/metrics",
            f"{where}: {name}: prometheus.io/path is {annotations.get('prometheus.io/path')!r}, the servers serve /metrics")
    listen = flag_value(args, "--metrics-listen")
    if not f.check(listen is not None, f"{where}: {name}: the server has no --metrics-listen"):
        return
    f.check(not listen.startswith("127.") and not listen.startswith("localhost"),
            f"{where}: {name}: --metrics-listen {listen!r} is loopback only; Prometheus could not reach it")
    metrics_port = resolve_port("metrics", container)
    f.check(isinstance(metrics_port, int) and listen.rsplit(":", 1)[-1] == str(metrics_port),
            f"{where}: {name}: --metrics-listen {listen!r} is not on the container port named metrics ({metrics_port})")
    f.check(metrics_port != grpc, f"{where}: {name}: the metrics port is the gRPC port {grpc}")
    f.check(str(annotations.get("prometheus.io/port")) == str(metrics_port),
            f"{where}: {name}: prometheus.io/port {annotations.get('prometheus.io/port')!r} is not the metrics port "
            f"{metrics_port}")


def defined_metrics(source):
    """The series names rpc/metrics.cc defines: each family, plus _bucket/_sum/_count for histograms."""
    with open(os.path.join(source, "rpc", "metrics.cc")) as fh:
        text = fh.read()
    names = set()
    for kind, name in re.findall(r"Build(Counter|Gauge|Histogram)\(\)\s*\.Name\(\"(\w+)\"\)", text):
        names.add(name)
        if kind == "Histogram":
            names.update(name + suffix for suffix in ("_bucket", "_sum", "_count"))
    return names


def check_dashboard(source, f):
    """deploy/k8s/grafana-dashboard.json parses, has panels with queries, and queries only defined metrics."""
    import json
    path = os.path.join(source, "deploy", "k8s", "grafana-dashboard.json")
    try:
        with open(path) as fh:
            dashboard = json.load(fh)
    except (OSError, ValueError) as e:
        f.check(False, f"grafana-dashboard.json: cannot read it as JSON: {e}")
        return
    known = defined_metrics(source)
    if not f.check(len(known) >= 8, f"rpc/metrics.cc: found only {sorted(known)} metric names; did its shape change?"):
        return
    panels = dashboard.get("panels") or []
    f.check(len(panels) >= 7, f"grafana-dashboard.json: {len(panels)} panels, expected at least 7")
    queried = set()
    for panel in panels:
        exprs = [t.get("expr") for t in panel.get("targets") or []]
        if not f.check(exprs and all(isinstance(e, str) and e for e in exprs),
                       f"grafana-dashboard.json: panel {panel.get('title')!r} has a target without a query"):
            continue
        for e in exprs:
            f.check(e.count("(") == e.count(")") and e.count("{") == e.count("}") and e.count("[") == e.count("]"),
                    f"grafana-dashboard.json: panel {panel.get('title')!r}: unbalanced brackets in {e!r}")
            # Metric names: identifiers outside quotes that look like ours or the process's.
            for m in re.findall(r"\b((?:motionsearch|process)_[a-z_]+)\b", re.sub(r'"[^"]*"', '""', e)):
                queried.add(m)
                f.check(m in known, f"grafana-dashboard.json: panel {panel.get('title')!r} queries {m}, which "
                                    f"rpc/metrics.cc does not define")
    wanted = {"motionsearch_requests_total", "motionsearch_request_duration_seconds_bucket",
              "motionsearch_shard_answer_duration_seconds_bucket", "motionsearch_partial_answers_total",
              "motionsearch_refused_requests_total", "motionsearch_inflight_bytes", "motionsearch_replica_serving"}
    f.check(wanted <= queried, f"grafana-dashboard.json: no panel shows {sorted(wanted - queried)}")
    print(f"grafana-dashboard.json: {len(panels)} panels querying {len(queried)} of the {len(known)} defined series")
def secret_path(path, container, pod):
    """The Secret name if `path` is a file on a Secret volume mounted whole in `container`, else None."""
    if not path:
        return None
    volumes = {v["name"]: v for v in pod.get("volumes") or []}
    for m in container.get("volumeMounts") or []:
        if path.startswith(m["mountPath"].rstrip("/") + "/") and not m.get("subPath"):
            secret = volumes.get(m["name"], {}).get("secret")
            if secret:
                return secret.get("secretName")
    return None


def create_secrets_text():
    with open(os.path.join(SOURCE, "deploy", "k8s", "create-secrets.sh")) as fh:
        return fh.read()


def check_security(role, name, args, c, pod, where, f):
    """TLS from mounted Secrets; mutual TLS and the coordinator's identity on shards; tokens on the coordinator."""
    f.check("--insecure" not in args and "--shard-insecure" not in args and "--reflection" not in args,
            f"{where}: {name}: runs with --insecure, --shard-insecure or --reflection: {args}")
    script = create_secrets_text()
    flags = ["--tls-cert", "--tls-key"]
    if role == "shard":
        flags.append("--tls-client-ca")
        identity = flag_value(args, "--allowed-client-identity")
        with open(os.path.join(SOURCE, "deploy", "gen-certs.sh")) as fh:
            gen = fh.read()
        f.check(identity is not None and f"issue coordinator-client {identity} " in gen,
                f"{where}: {name}: --allowed-client-identity {identity!r} is not the name deploy/gen-certs.sh gives "
                f"the coordinator's client certificate")
    else:
        flags += ["--auth-token-file", "--shard-tls-ca", "--shard-tls-cert", "--shard-tls-key"]
    for flag in flags:
        path = flag_value(args, flag)
        secret = secret_path(path, c, pod)
        if f.check(secret is not None, f"{where}: {name}: {flag} {path!r} is not a file on a mounted Secret"):
            f.check(f"apply {secret} " in script and os.path.basename(path) in script,
                    f"{where}: {name}: deploy/k8s/create-secrets.sh does not create Secret {secret} with "
                    f"{os.path.basename(path)}")


def check_network_policy(objects, shard, coord, writer, where, f):
    """One NetworkPolicy selects the shard pods and admits only coordinator pods (the readers and
    the writer) to the shard port (rules for other ports, such as a metrics port, may admit others)."""
    policies = [o for o in objects if o.get("kind") == "NetworkPolicy"
                and matches(o.get("spec", {}).get("podSelector", {}).get("matchLabels"), shard["labels"])]
    if not f.check(len(policies) == 1, f"{where}: expected one NetworkPolicy selecting the shard pods, found {len(policies)}"):
        return
    spec = policies[0]["spec"]
    f.check("Ingress" in (spec.get("policyTypes") or []), f"{where}: the shard NetworkPolicy does not restrict Ingress")
    rules = spec.get("ingress") or []
    grpc_rules = 0
    for rule in rules:
        sources = rule.get("from") or []
        ports = [resolve_port(p.get("port"), shard["container"]) for p in rule.get("ports") or []]
        # A rule without ports opens every port, the gRPC one included.
        if ports and shard["port"] not in ports:
            continue
        grpc_rules += 1
        f.check(bool(sources) and all(set(src) == {"podSelector"}
                                      and (matches(src["podSelector"].get("matchLabels"), coord["labels"])
                                           or matches(src["podSelector"].get("matchLabels"), writer["labels"]))
                                      and not matches(src["podSelector"].get("matchLabels"), shard["labels"])
                                      for src in sources),
                f"{where}: a shard NetworkPolicy rule admits more than the coordinator pods to port "
                f"{shard['port']}: {sources}")
    f.check(grpc_rules >= 1, f"{where}: the shard NetworkPolicy does not admit the coordinators to port {shard['port']}")
    admitted = [src["podSelector"].get("matchLabels") for rule in rules for src in rule.get("from") or []
                if "podSelector" in src]
    f.check(any(matches(a, writer["labels"]) for a in admitted),
            f"{where}: the shard NetworkPolicy does not admit the writer, which searches and reads takes too")


def check_living_index(objects, found, where, f):
    """The living index (docs/repository.md): every server's --index is on the one ReadWriteMany
    claim, mounted read-write by the writer (and its seeding initContainer) only."""
    claims = {o["metadata"]["name"]: o for o in objects if o.get("kind") == "PersistentVolumeClaim"}
    claim_names = set()
    for role, w in found.items():
        index = flag_value(w["args"], "--index")
        if not f.check(index is not None, f"{where}: {w['name']}: no --index DIR (the living index)"):
            continue
        mount = next((m for m in w["container"].get("volumeMounts") or []
                      if (index + "/").startswith(m["mountPath"].rstrip("/") + "/")), None)
        if not f.check(mount is not None, f"{where}: {w['name']}: --index {index} is not on a volume of the server"):
            continue
        vol = next((v for v in w["pod"].get("volumes") or [] if v["name"] == mount["name"]), None)
        pvc = (vol or {}).get("persistentVolumeClaim")
        if not f.check(pvc is not None, f"{where}: {w['name']}: the index volume {mount['name']!r} is not a claim"):
            continue
        claim_names.add(pvc.get("claimName"))
        writes = role == "writer"
        read_only = (bool(mount.get("readOnly")), bool(pvc.get("readOnly")))
        f.check(read_only == (not writes, not writes),
                f"{where}: {w['name']}: the index is mounted with readOnly {read_only} (volumeMount, claim), expected "
                f"{'read-write (the one writer)' if writes else 'read-only in both (only the writer writes it)'}")
        for k in w["pod"].get("initContainers") or []:
            for m in k.get("volumeMounts") or []:
                if m["name"] == mount["name"]:
                    f.check(bool(m.get("readOnly")) != writes,
                            f"{where}: {w['name']}: initContainer {k.get('name')} mounts the index "
                            f"{'read-only' if not writes else 'read-write'}")
    if not f.check(len(claim_names) == 1, f"{where}: the servers' index volumes are claims {sorted(map(str, claim_names))}, "
                                          f"expected one shared claim"):
        return
    name = claim_names.pop()
    claim = claims.get(name)
    if f.check(claim is not None, f"{where}: no PersistentVolumeClaim {name!r}"):
        f.check("ReadWriteMany" in (claim["spec"].get("accessModes") or []),
                f"{where}: claim {name} is not ReadWriteMany: the writer and every replica share it")
        f.check(bool(claim["spec"].get("resources", {}).get("requests", {}).get("storage")),
                f"{where}: claim {name} requests no storage")
    seeders = [k for k in found["writer"]["pod"].get("initContainers") or []
               if any(e.get("name") == "MS_INDEX_ROLE" and e.get("value") == "writer" for e in k.get("env") or [])]
    f.check(len(seeders) == 1, f"{where}: the writer has no initContainer seeding the index (MS_INDEX_ROLE=writer)")


def check_objects(objects, config_maps, where, f):
    """Checks the objects of one rendering. config_maps: ConfigMap name -> {key: text}."""
    try:
        _check_objects(objects, config_maps, where, f)
    except (KeyError, TypeError, AttributeError, IndexError) as e:
        # A field of the wrong shape (a list where a mapping belongs, a missing name, ...).
        line = traceback.extract_tb(e.__traceback__)[-1].lineno
        f.check(False, f"{where}: an object is not shaped as Kubernetes expects ({type(e).__name__}: {e}, "
                       f"at the test's line {line})")


def _check_objects(objects, config_maps, where, f):
    by_kind = {}
    for o in objects:
        by_kind.setdefault(o.get("kind"), []).append(o)
    sts_list = by_kind.get("StatefulSet", [])
    dep_list = by_kind.get("Deployment", [])
    writers = [d for d in dep_list if "--writer" in container_args(
        (d.get("spec", {}).get("template", {}).get("spec", {}).get("containers") or [{}])[0])]
    readers = [d for d in dep_list if d not in writers]
    if not (f.check(len(sts_list) == 1, f"{where}: expected one StatefulSet (the shards), found {len(sts_list)}")
            & f.check(len(readers) == 1, f"{where}: expected one Deployment of read-only coordinators, found "
                                         f"{len(readers)}")
            & f.check(len(writers) == 1, f"{where}: expected one Deployment of the writer (--writer), found "
                                         f"{len(writers)}")):
        return
    sts, dep, wdep = sts_list[0], readers[0], writers[0]
    services = by_kind.get("Service", [])
    pdbs = by_kind.get("PodDisruptionBudget", [])
    workloads = {"shard": sts, "coordinator": dep, "writer": wdep}
    found = {}

    for role, w in workloads.items():
        name = w["metadata"]["name"]
        spec = w.get("spec", {})
        tmpl = spec.get("template", {})
        labels = tmpl.get("metadata", {}).get("labels", {})
        selector = spec.get("selector", {}).get("matchLabels", {})
        f.check(matches(selector, labels), f"{where}: {name}: selector {selector} does not match its pod labels {labels}")
        pod = tmpl.get("spec", {})
        f.check(isinstance(pod.get("terminationGracePeriodSeconds"), int) and pod["terminationGracePeriodSeconds"] > 0,
                f"{where}: {name}: no terminationGracePeriodSeconds")
        containers = pod.get("containers") or []
        servers = [c for c in containers if container_args(c)[:1] == [SERVER_CONTAINERS[role]]]
        if not f.check(len(servers) == 1, f"{where}: {name}: expected one container running {SERVER_CONTAINERS[role]}"):
            continue
        c = servers[0]
        args = container_args(c)
        port = grpc_port(c)
        f.check(isinstance(port, int), f"{where}: {name}: the server container has no single gRPC containerPort")
        listen = flag_value(args, "--listen") or ""
        f.check(listen.rsplit(":", 1)[-1] == str(port),
                f"{where}: {name}: --listen {listen!r} is not on the container port {port}")
        f.check(not listen.startswith("127.") and not listen.startswith("localhost"),
                f"{where}: {name}: --listen {listen!r} is loopback only; probes and peers could not reach it")
        for probe in ("readinessProbe", "livenessProbe", "startupProbe"):
            p = c.get(probe)
            if probe != "startupProbe" and not f.check(p is not None, f"{where}: {name}: no {probe}"):
                continue
            if p is None:
                continue
            # Native grpc probes speak plaintext only: the servers serve TLS, so the probe is an
            # exec of `motionsearch health` against the pod's own port, with the mounted TLS files.
            if not f.check(set(p) & {"grpc", "httpGet", "tcpSocket", "exec"} == {"exec"},
                           f"{where}: {name}: {probe} is not an exec probe (a native grpc probe cannot do TLS): {p}"):
                continue
            cmd = [str(a) for a in p["exec"].get("command") or []]
            f.check(cmd[:2] == ["motionsearch", "health"] and flag_value(cmd, "--server") == f"127.0.0.1:{port}",
                    f"{where}: {name}: {probe} does not run `motionsearch health --server 127.0.0.1:{port}`: {cmd}")
            f.check("--insecure" not in cmd and secret_path(flag_value(cmd, "--tls-ca"), c, pod) is not None,
                    f"{where}: {name}: {probe} does not check the server's certificate against a mounted CA: {cmd}")
            if role == "shard":
                f.check(flag_value(cmd, "--tls-cert") == flag_value(args, "--tls-cert")
                        and flag_value(cmd, "--tls-key") == flag_value(args, "--tls-key"),
                        f"{where}: {name}: {probe} presents no client certificate, which a mutual-TLS shard requires")
        check_security(role, name, args, c, pod, where, f)
        for k in (pod.get("initContainers") or []) + containers:
            r = k.get("resources") or {}
            f.check(bool(r.get("requests", {}).get("cpu")) and bool(r.get("requests", {}).get("memory")),
                    f"{where}: {name}: container {k.get('name')} has no cpu and memory requests")
            f.check(bool(r.get("limits", {}).get("memory")),
                    f"{where}: {name}: container {k.get('name')} has no memory limit")
        images = {k.get("image") for k in (pod.get("initContainers") or []) + containers}
        f.check(len(images) == 1 and all(i and i.split("/")[-1].split(":")[0] == "motionsearch" for i in images),
                f"{where}: {name}: every container should run the one motionsearch image, found {sorted(map(str, images))}")
        check_metrics_scraping(name, tmpl, c, args, port, where, f)
        found[role] = {"name": name, "labels": labels, "pod": pod, "container": c, "args": args, "port": port,
                       "replicas": spec.get("replicas", 1)}

        # Services that select these pods.
        selecting = [s for s in services if matches(s.get("spec", {}).get("selector"), labels)]
        f.check(len(selecting) == 1, f"{where}: {name}: expected one Service selecting its pods, found "
                                     f"{[s['metadata']['name'] for s in selecting]}")
        for s in selecting:
            for sp in s["spec"].get("ports") or []:
                target = sp.get("targetPort", sp.get("port"))
                f.check(resolve_port(target, c) == port,
                        f"{where}: Service {s['metadata']['name']}: targetPort {target} is not the server's port {port}")
            found[role]["service"] = s
        budgets = [p for p in pdbs if matches(p.get("spec", {}).get("selector", {}).get("matchLabels"), labels)]
        if role == "writer":
            # One pod: a budget would either allow its eviction anyway or block every drain.
            f.check(not budgets, f"{where}: {name}: a PodDisruptionBudget on the one writer would block node drains")
        elif f.check(len(budgets) == 1, f"{where}: {name}: expected one PodDisruptionBudget selecting its pods, "
                                      f"found {len(budgets)}"):
            found[role]["pdb"] = budgets[0]["spec"]
    if set(found) != set(workloads):
        return
    shard, coord, writer = found["shard"], found["coordinator"], found["writer"]
    for a, b in (("shard", "coordinator"), ("coordinator", "shard"), ("shard", "writer"), ("writer", "shard"),
                 ("coordinator", "writer"), ("writer", "coordinator")):
        f.check(not matches(found[a]["service"]["spec"]["selector"], found[b]["labels"]),
                f"{where}: the {a} Service also selects {b} pods")
        f.check(not matches(workloads[a]["spec"]["selector"]["matchLabels"], found[b]["labels"]),
                f"{where}: the {a} selector also selects {b} pods")
    check_network_policy(objects, shard, coord, writer, where, f)
    check_living_index(objects, found, where, f)

    # Shards: a headless Service named as the StatefulSet's serviceName, --shard-from-hostname,
    # the index on a volumeClaimTemplate that an initContainer fills.
    headless = shard["service"]
    f.check(headless["spec"].get("clusterIP") == "None", f"{where}: the shard Service is not headless (clusterIP: None)")
    f.check(sts["spec"].get("serviceName") == headless["metadata"]["name"],
            f"{where}: StatefulSet serviceName {sts['spec'].get('serviceName')!r} is not the headless Service "
            f"{headless['metadata']['name']!r}")
    f.check("--shard-from-hostname" in shard["args"] and "--shard" not in shard["args"],
            f"{where}: the shard container does not take its shard from its hostname: {shard['args']}")
    f.check(flag_value(shard["args"], "--refresh-ms") is not None,
            f"{where}: the shards do not refresh to new generations (--refresh-ms)")
    f.check(coord["replicas"] == 2, f"{where}: the coordinator Deployment has {coord['replicas']} replicas, expected 2")
    f.check(writer["replicas"] == 1, f"{where}: the writer Deployment has {writer['replicas']} replicas, expected 1")
    f.check(wdep["spec"].get("strategy", {}).get("type") == "Recreate",
            f"{where}: the writer Deployment's strategy is not Recreate: a rolling update would start a second "
            f"writer while the first holds the lock")
    f.check("--writer" not in coord["args"], f"{where}: the read-only coordinators are started with --writer")

    # The topology file: the ConfigMap mounted where --topology points.
    topo_path = flag_value(coord["args"], "--topology")
    if not f.check(topo_path is not None, f"{where}: the coordinator has no --topology"):
        return
    cmounts = [m for m in coord["container"].get("volumeMounts") or []
               if topo_path.startswith(m["mountPath"].rstrip("/") + "/")]
    vols = {v["name"]: v for v in coord["pod"].get("volumes") or []}
    vol = vols.get(cmounts[0]["name"]) if cmounts else None
    if not f.check(vol is not None and "configMap" in vol,
                   f"{where}: --topology {topo_path} is not in a ConfigMap volume of the coordinator"):
        return
    cm_name = vol["configMap"]["name"]
    key = topo_path[len(cmounts[0]["mountPath"].rstrip("/")) + 1:]
    text = config_maps.get(cm_name, {}).get(key)
    if not f.check(text is not None, f"{where}: ConfigMap {cm_name!r} has no key {key!r} (the --topology file)"):
        return
    try:
        topology = parse_topology(text)
    except ValueError as e:
        f.check(False, f"{where}: topology {cm_name}/{key}: {e}")
        return
    num_shards = len(topology)
    replicas = shard["replicas"]
    if not (f.check(num_shards > 0 and sorted(topology) == list(range(num_shards)),
                    f"{where}: the topology's shards are {sorted(topology)}, expected 0..{num_shards - 1}")
            and f.check(replicas % num_shards == 0 and replicas // num_shards >= 2,
                        f"{where}: StatefulSet replicas {replicas} is not {num_shards} shards x 2 or more replicas")):
        return
    per_shard = replicas // num_shards
    sts_name, svc_name = sts["metadata"]["name"], headless["metadata"]["name"]
    svc_ports = [p.get("port") for p in headless["spec"].get("ports") or []]
    f.check(svc_ports == [shard["port"]], f"{where}: headless Service ports {svc_ports}, expected [{shard['port']}]")
    listed = []
    for s in range(num_shards):
        want = [f"{sts_name}-{s + num_shards * r}.{svc_name}:{shard['port']}" for r in range(per_shard)]
        f.check(topology[s] == want, f"{where}: topology shard {s} lists {topology[s]}, expected {want} "
                                     f"(pod k serves shard k mod {num_shards})")
        listed += topology[s]
    f.check(len(listed) == replicas and len(set(listed)) == replicas,
            f"{where}: the topology lists {len(set(listed))} distinct pods, the StatefulSet has {replicas}")

    # Budgets: a voluntary disruption never takes every replica of a shard, nor every coordinator.
    def allowed(pdb, total):
        if "maxUnavailable" in pdb:
            return pdb["maxUnavailable"]
        return total - pdb.get("minAvailable", 0)
    if "pdb" in shard and "pdb" in coord:
        sa, ca = allowed(shard["pdb"], replicas), allowed(coord["pdb"], coord["replicas"])
        f.check(isinstance(sa, int) and 1 <= sa <= per_shard - 1,
                f"{where}: the shard budget allows {sa} pods down at once; more than {per_shard - 1} could take a "
                f"shard's every replica")
        f.check(isinstance(ca, int) and 1 <= ca < coord["replicas"],
                f"{where}: the coordinator budget allows {ca} of {coord['replicas']} down at once")

    # The initContainers run the index-sync script from a ConfigMap that holds it.
    for role in ("shard", "coordinator", "writer"):
        pod = found[role]["pod"]
        pvols = {v["name"]: v for v in pod.get("volumes") or []}
        for k in pod.get("initContainers") or []:
            script = next((a for a in container_args(k) if a.endswith(".sh")), None)
            if script is None:
                continue
            m = next((m for m in k.get("volumeMounts") or [] if script.startswith(m["mountPath"].rstrip("/") + "/")), None)
            v = pvols.get(m["name"]) if m else None
            cm = v.get("configMap", {}).get("name") if v else None
            f.check(cm is not None and script[len(m["mountPath"].rstrip("/")) + 1:] in config_maps.get(cm, {}),
                    f"{where}: {found[role]['name']}: initContainer {k.get('name')} runs {script}, which no "
                    f"mounted ConfigMap holds")
    print(f"{where}: {num_shards} shards x {per_shard} replicas = {replicas} shard pods, "
          f"{coord['replicas']} coordinators and a writer on one living index, gRPC port {shard['port']}")


def static_check(k8s, f):
    """Parses every YAML file and checks the objects with kustomization.yaml's changes applied."""
    files = sorted(n for n in os.listdir(k8s) if n.endswith((".yaml", ".yml")))
    docs = {}
    for name in files:
        with open(os.path.join(k8s, name)) as fh:
            text = fh.read()
        try:
            docs[name] = load_all(text, name)
        except yaml.YAMLError as e:
            f.check(False, f"{name}: not valid YAML: {e}")
    if "kustomization.yaml" not in docs:
        f.check(False, "deploy/k8s has no kustomization.yaml")
        return
    kust = docs["kustomization.yaml"][0]
    resources = kust.get("resources") or []
    for r in resources:
        f.check(r in docs, f"kustomization.yaml lists {r}, which is missing or did not parse")
    for name in files:
        f.check(name == "kustomization.yaml" or name in resources,
                f"{name} is not listed in kustomization.yaml's resources (it would not be deployed)")
    objects = [o for r in resources for o in docs.get(r, [])]
    for o in objects:
        f.check(all(k in o for k in ("apiVersion", "kind", "metadata")), f"an object without apiVersion/kind/metadata: {o}")
    # What kustomize changes: replicas, image tags, generated ConfigMaps.
    for rep in kust.get("replicas") or []:
        targets = [o for o in objects if o["metadata"].get("name") == rep["name"] and "replicas" in o.get("spec", {})]
        if f.check(len(targets) == 1, f"kustomization.yaml replicas: no workload named {rep['name']}"):
            targets[0]["spec"]["replicas"] = rep["count"]
    config_maps = {o["metadata"]["name"]: o.get("data", {}) for o in objects if o["kind"] == "ConfigMap"}
    for gen in kust.get("configMapGenerator") or []:
        data = {}
        for entry in gen.get("files") or []:
            key, _, path = entry.partition("=") if "=" in entry else (os.path.basename(entry), "", entry)
            full = os.path.join(k8s, path)
            if f.check(os.path.isfile(full), f"configMapGenerator {gen['name']}: no file {path}"):
                with open(full) as fh:
                    data[key] = fh.read()
        config_maps[gen["name"]] = data
    f.check(all(i.get("name") == "motionsearch" for i in kust.get("images") or []),
            "kustomization.yaml images: expected only the motionsearch image")
    print(f"parsed {len(files)} YAML files in deploy/k8s: {len(objects)} objects "
          f"({', '.join(sorted(o['kind'] for o in objects))}) and {len(kust.get('configMapGenerator') or [])} "
          f"generated ConfigMaps")
    check_objects(objects, config_maps, "deploy/k8s", f)


def render_check(source, k8s, f):
    kubectl = shutil.which("kubectl")
    if kubectl is None:
        print("SKIPPED: kubectl not installed (kustomize render not checked)")
        return
    out = subprocess.run([kubectl, "kustomize", k8s], capture_output=True, text=True, timeout=120)
    if not f.check(out.returncode == 0, f"kubectl kustomize {k8s} failed ({out.returncode}): {out.stderr.strip()}"):
        return
    try:
        objects = load_all(out.stdout, "kubectl kustomize")
    except yaml.YAMLError as e:
        f.check(False, f"kubectl kustomize: output is not valid YAML: {e}")
        return
    kinds = sorted(o["kind"] for o in objects)
    # Two Deployments (the coordinators, the writer), three Services and NetworkPolicies (shards,
    # coordinators, writer), the index's claim.
    want = sorted(["ConfigMap", "ConfigMap", "Deployment", "Deployment", "NetworkPolicy", "NetworkPolicy",
                   "NetworkPolicy", "PersistentVolumeClaim", "PodDisruptionBudget", "PodDisruptionBudget", "Service",
                   "Service", "Service", "StatefulSet"])
    f.check(kinds == want, f"kubectl kustomize rendered {kinds}, expected {want}")
    config_maps = {o["metadata"]["name"]: o.get("data", {}) for o in objects if o["kind"] == "ConfigMap"}
    for name in config_maps:
        f.check(re.fullmatch(r"motionsearch-[a-z-]+-[a-z0-9]{10}", name) is not None,
                f"rendered ConfigMap {name} has no content-hash suffix (a changed topology would not roll the pods)")
    with open(os.path.join(k8s, "topology.txt")) as fh:
        topology_text = fh.read()
    f.check(topology_text in [d.get("topology.txt") for d in config_maps.values()],
            "no rendered ConfigMap holds deploy/k8s/topology.txt as it is")
    print(f"kubectl kustomize rendered: {', '.join(kinds)}")
    check_objects(objects, config_maps, "kubectl kustomize", f)


def main():
    if len(sys.argv) < 2 or sys.argv[2:] not in ([], ["--static"], ["--render"]):
        print(__doc__)
        return 2
    global SOURCE
    source = SOURCE = sys.argv[1]
    k8s = os.path.join(source, "deploy", "k8s")
    f = Failures()
    mode = sys.argv[2] if len(sys.argv) > 2 else None
    if mode in (None, "--static"):
        static_check(k8s, f)
        check_dashboard(source, f)
    if mode in (None, "--render"):
        render_check(source, k8s, f)
    for m in f.items:
        print("FAIL", m)
    print(f"{len(f.items)} problems")
    return 1 if f.items else 0


if __name__ == "__main__":
    sys.exit(main())
