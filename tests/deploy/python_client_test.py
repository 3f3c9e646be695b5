#!/usr/bin/python3
"""The example Python client (clients/python/motionsearch_client.py) against a real cluster.

usage: python_client_test.py --motionsearch BIN --shard BIN --coordinator BIN --synth BIN --source DIR

In a temporary folder: synthesizes takes, indexes them into 2 shards, makes test certificates
(deploy/gen-certs.sh) and tokens, starts 2 motionsearch-shard processes (mutual TLS, the coordinator's
identity only) and a motionsearch-coordinator (TLS, bearer tokens) on 127.0.0.1 (port 0, port
files), waits (bounded) until the cluster is healthy, then checks through the client that
  - TLS and tokens work as docs/security.md says: no token or a wrong one is UNAUTHENTICATED, a
    server certificate of another CA is refused (UNAVAILABLE), plaintext to a TLS server fails and
    plaintext to a non-loopback address is refused before connecting, a user token sees no
    source_path and an admin token does;
  - search (by a stored take, by an uploaded BVH file with a frame range, with the upper-body
    preset, with weights, a hybrid of a stored take and a file, and the whole ranking) returns
    exactly what `motionsearch query --index DIR --json` returns for the same query: ids in order,
    scores, frame ranges, shards and all 18 node scores; with every shard answering;
  - status reports both shards serving, the index's motion counts and library id, the 18 nodes;
  - list_motions pages (page size 4) through every take once, by id ascending;
  - errors carry their status codes (NOT_FOUND, INVALID_ARGUMENT, DEADLINE_EXCEEDED);
  - the client's command line prints the same ranking;
  - export_motion returns the bytes `motionsearch export --index` writes (whole, a range, mirrored),
    one joint_nodes entry per joint naming leaves only, the path for an admin token only (in the
    answer and in a missing source's FAILED_PRECONDITION), NOT_FOUND and INVALID_ARGUMENT; the
    client's `export` verb writes the same file;
  - add_motions, remove_motions and reindex through the coordinator, the index's writer (--index DIR
    --writer, docs/repository.md): an added take is found by a search once the shards (refreshing
    every 100 ms) serve its generation, shard_generations and status name generations, a
    removed one is gone, a file that does not import refuses its batch (INVALID_ARGUMENT) and an
    unknown id NOT_FOUND;
then stops every server with SIGTERM (always) and checks that each exited with status 0."""
import argparse
import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time

STARTUP_TIMEOUT = 30  # seconds for a server to listen, and for the cluster to be healthy
STOP_TIMEOUT = 10     # seconds a server has after SIGTERM
NODES = ["whole_body", "upper_body", "lower_body", "head_torso", "left_arm_hand", "right_arm_hand", "left_leg_foot",
         "right_leg_foot", "head", "torso", "left_arm", "left_hand", "right_arm", "right_hand", "left_leg", "left_foot",
         "right_leg", "right_foot"]


class Failures:
    def __init__(self):
        self.items = []

    def check(self, ok, message):
        if not ok:
            self.items.append(message)
            print("FAIL", message, flush=True)
        return ok


class Cluster:
    """The server processes of one test, stopped with SIGTERM by stop() whatever happened."""

    def __init__(self, work):
        self.work, self.procs = work, []  # procs: (name, Popen, log path)

    def start(self, name, cmd):
        log = os.path.join(self.work, f"{name}.log")
        with open(log, "w") as out:
            p = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.procs.append((name, p, log))
        return p

    def wait_port(self, name, port_file):
        p = next(p for n, p, _ in self.procs if n == name)
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while time.monotonic() < deadline:
            if os.path.exists(port_file):
                with open(port_file) as f:
                    text = f.read().strip()
                if text:
                    port = text.rsplit(":", 1)[-1]
                    if not port.isdigit():
                        raise RuntimeError(f"{name} wrote {text!r} to {port_file}, expected a port")
                    return int(port)
            if p.poll() is not None:
                raise RuntimeError(f"{name} exited with status {p.returncode} before listening\n{self.log_tail(name)}")
            time.sleep(0.05)
        raise RuntimeError(f"{name} wrote no port to {port_file} within {STARTUP_TIMEOUT} s\n{self.log_tail(name)}")

    def log_tail(self, name, lines=20):
        log = next(l for n, _, l in self.procs if n == name)
        with open(log, errors="replace") as f:
            return f"---- last lines of {name}'s log:\n" + "".join(f.readlines()[-lines:])

    def stop(self):
        """SIGTERM to every server still running (the coordinator first), SIGKILL after
        STOP_TIMEOUT s; returns the problems: exit statuses other than 0."""
        problems = []
        order = sorted(self.procs, key=lambda t: t[0] != "coordinator")
        for group in ([t for t in order if t[0] == "coordinator"], [t for t in order if t[0] != "coordinator"]):
            for _, p, _ in group:
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)
            deadline = time.monotonic() + STOP_TIMEOUT
            for name, p, _ in group:
                try:
                    p.wait(timeout=max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
                    problems.append(f"{name} still running {STOP_TIMEOUT} s after SIGTERM; killed")
                    continue
                if p.returncode != 0:
                    problems.append(f"{name} exited with status {p.returncode} after SIGTERM (expected 0)\n"
                                    f"{self.log_tail(name)}")
        self.procs = []
        return problems


def cli_query(ms, index, args):
    out = subprocess.run([ms, "query", "--index", index, "--json", *args], capture_output=True, text=True, timeout=120)
    if out.returncode != 0:
        raise RuntimeError(f"motionsearch query {' '.join(args)} failed ({out.returncode}): {out.stderr}")
    return json.loads(out.stdout)


def same_float(a, b):
    return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-7)


def compare(f, what, got, want):
    """got: a SearchResult from the client; want: `motionsearch query --json` output."""
    expected = want["results"]
    f.check(got.shards_total == 2 and got.shards_answered == 2 and not got.partial and not got.shard_errors,
            f"{what}: {got.shards_answered} of {got.shards_total} shards answered (partial {got.partial}, "
            f"{got.shard_errors})")
    f.check(got.motions_searched == want["searched"],
            f"{what}: motions_searched {got.motions_searched}, the embedded index searched {want['searched']}")
    m, wm = got.match, want["match"]
    f.check(m["mode"] == wm["mode"] and m["min_con_num"] == wm["min_con_num"] and m["salience"] == wm["salience"]
            and same_float(m["max_tolerance"], wm["max_tolerance"]) and same_float(m["alpha"], wm["alpha"]),
            f"{what}: the answer used {m}, the embedded index {wm}")
    got_ids, want_ids = [h.motion_id for h in got.hits], [r["motion_id"] for r in expected]
    if not f.check(got_ids == want_ids, f"{what}: ranking {got_ids}, expected {want_ids}"):
        return
    for h, r in zip(got.hits, expected):
        f.check(h.rank == r["rank"], f"{what}: {h.motion_id}: rank {h.rank}, expected {r['rank']}")
        f.check(same_float(h.score, r["score"]), f"{what}: {h.motion_id}: score {h.score!r}, expected {r['score']!r}")
        f.check(list(h.frames) == r["frames"], f"{what}: {h.motion_id}: frames {h.frames}, expected {r['frames']}")
        f.check(list(h.query_frames) == r["query_frames"],
                f"{what}: {h.motion_id}: query frames {h.query_frames}, expected {r['query_frames']}")
        f.check(h.shard == r["shard"], f"{what}: {h.motion_id}: shard {h.shard}, expected {r['shard']}")
        f.check(h.source_path == r["source"],
                f"{what}: {h.motion_id}: source {h.source_path!r}, expected {r['source']!r}")
        f.check(list(h.node_scores) == NODES, f"{what}: {h.motion_id}: node names {list(h.node_scores)}")
        bad = [n for n in NODES if not same_float(h.node_scores.get(n, math.nan), r["node_scores"][n])]
        f.check(not bad, f"{what}: {h.motion_id}: node scores differ at {bad}: "
                         f"{[(h.node_scores.get(n), r['node_scores'][n]) for n in bad]}")
    print(f"ok  {what}: {len(got_ids)} hits equal to the embedded index's ({', '.join(got_ids[:5])}"
          f"{', ...' if len(got_ids) > 5 else ''})", flush=True)


def run(args, work, f):
    sys.path.insert(0, os.path.join(args.source, "clients", "python"))
    os.environ["MOTIONSEARCH_CLIENT_CACHE"] = os.path.join(work, "client-cache")
    import motionsearch_client as msc

    takes, index = os.path.join(work, "takes"), os.path.join(work, "index")
    subprocess.run([args.synth, "--out", takes, "--per-class", "3", "--seed", "11"], check=True,
                   stdout=subprocess.DEVNULL, timeout=120)
    # The build's own summary gives the library id and the motions per shard (whatever files the
    # index folder holds: docs/index-format.md).
    built = subprocess.run([args.motionsearch, "index", "--out", index, "--shards", "2", "--quiet", "--json", takes],
                           check=True, stdout=subprocess.PIPE, text=True, timeout=300)
    summary = json.loads(built.stdout)
    manifest = {"library": {"id": summary["library_id"]}, "motions": summary["motions"],
                "shards": [{"motions": n} for n in summary["shards"]]}
    take_ids = sorted(n[:-4] for n in os.listdir(takes) if n.endswith(".bvh"))

    certs, other = os.path.join(work, "certs"), os.path.join(work, "other-ca")
    for d in (certs, other):
        subprocess.run(["bash", os.path.join(args.source, "deploy", "gen-certs.sh"), "--out", d], check=True,
                       stdout=subprocess.DEVNULL, timeout=60)
    ca = os.path.join(certs, "ca.crt")
    admin_token, user_token = "admin-token-" + "a" * 20, "user-token-" + "u" * 20
    tokens = os.path.join(work, "tokens")
    with open(tokens, "w") as fh:
        fh.write(f"{admin_token} admin\n{user_token}\n")
    token_file = os.path.join(work, "admin.token")
    with open(token_file, "w") as fh:
        fh.write(admin_token + "\n")
    shard_tls = ["--tls-cert", os.path.join(certs, "shard.crt"), "--tls-key", os.path.join(certs, "shard.key"),
                 "--tls-client-ca", ca, "--allowed-client-identity", "motionsearch-coordinator"]
    coordinator_tls = ["--tls-cert", os.path.join(certs, "coordinator.crt"), "--tls-key",
                       os.path.join(certs, "coordinator.key"), "--auth-token-file", tokens, "--shard-tls-ca", ca,
                       "--shard-tls-cert", os.path.join(certs, "coordinator-client.crt"),
                       "--shard-tls-key", os.path.join(certs, "coordinator-client.key")]

    cluster = Cluster(work)
    try:
        shard_addrs = []
        for s in range(2):
            cluster.start(f"shard-{s}", [args.shard, "--index", index, "--shard", str(s), "--refresh-ms", "100",
                                         "--listen", "127.0.0.1:0",
                                         "--port-file", os.path.join(work, f"shard-{s}.port"), *shard_tls])
        for s in range(2):
            shard_addrs.append(f"127.0.0.1:{cluster.wait_port(f'shard-{s}', os.path.join(work, f'shard-{s}.port'))}")
        topology = os.path.join(work, "topology.txt")
        with open(topology, "w") as fh:
            fh.write("# test topology\n" + "".join(f"{s} {a}\n" for s, a in enumerate(shard_addrs)))
        cluster.start("coordinator", [args.coordinator, "--index", index, "--writer",
                                      "--topology", topology, "--listen", "127.0.0.1:0",
                                      "--port-file", os.path.join(work, "coordinator.port"), *coordinator_tls])
        server = f"127.0.0.1:{cluster.wait_port('coordinator', os.path.join(work, 'coordinator.port'))}"

        # The admin token: source_path is compared with the embedded index's below.
        client = msc.Client(server, timeout=10, ca_file=ca, token=admin_token)
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while True:
            try:
                st = client.status(timeout=2)
                if st.healthy:
                    break
                last = f"not healthy: {st}"
            except msc.ClientError as e:
                last = str(e)
            if time.monotonic() > deadline:
                raise RuntimeError(f"the cluster was not healthy within {STARTUP_TIMEOUT} s: {last}")
            time.sleep(0.2)
        print(f"cluster up: coordinator {server}, shards {shard_addrs}", flush=True)

        # --- TLS and tokens
        def code_of(call):
            try:
                call()
                return "OK"
            except msc.ClientError as e:
                return e.code.name
        for what, make, code in [
            ("no token", lambda: msc.Client(server, timeout=5, ca_file=ca), "UNAUTHENTICATED"),
            ("a wrong token", lambda: msc.Client(server, timeout=5, ca_file=ca, token="x" * 30), "UNAUTHENTICATED"),
            ("a server certificate of another CA", lambda: msc.Client(server, timeout=5, ca_file=os.path.join(other, "ca.crt"),
                                                                      token=admin_token), "UNAVAILABLE"),
            ("plaintext to a TLS server", lambda: msc.Client(server, timeout=5, insecure=True), "UNAVAILABLE"),
        ]:
            c = make()
            got = code_of(lambda: c.list_motions(page_size=1))
            c.close()
            f.check(got == code, f"{what}: {got}, expected {code}")
        f.check(code_of(lambda: msc.Client("10.0.0.1:50051", insecure=True)) == "INVALID_ARGUMENT",
                "plaintext to a non-loopback address was not refused")
        with msc.Client(server, timeout=10, ca_file=ca, token=user_token) as user:
            hits = user.search(motion_id="walk_01", top=5).hits
            listed = user.list_motions(page_size=5).motions
            f.check(hits and all(h.source_path == "" for h in hits) and all(m.source_path == "" for m in listed),
                    "a user token sees source_path")
        admin_listed = client.list_motions(page_size=5).motions
        f.check(all(m.source_path.endswith(".bvh") for m in admin_listed), "an admin token sees no source_path")
        print("ok  TLS: tokens required, wrong CA and plaintext refused, source_path for admins only", flush=True)

        # --- status
        st = client.status()
        f.check(st.healthy and st.num_shards == 2 and sorted(st.shards) == [0, 1],
                f"status: healthy {st.healthy}, {st.num_shards} shards {sorted(st.shards)}")
        f.check(st.library_id == manifest["library"]["id"],
                f"status: library {st.library_id!r}, the index's is {manifest['library']['id']!r}")
        f.check(st.num_motions == manifest["motions"], f"status: {st.num_motions} motions, the index has {manifest['motions']}")
        f.check(st.nodes == NODES, f"status: nodes {st.nodes}")
        for s in range(2):
            reps = st.shards.get(s, [])
            f.check(len(reps) == 1 and reps[0].serving and reps[0].address == shard_addrs[s]
                    and reps[0].num_motions == manifest["shards"][s]["motions"],
                    f"status: shard {s}: {reps}, expected one serving replica at {shard_addrs[s]} with "
                    f"{manifest['shards'][s]['motions']} motions")
        print(f"ok  status: {st.num_shards} shards, {st.num_motions} motions, library {st.library_id}", flush=True)

        # --- list_motions, paged
        pages, seen, token = 0, [], ""
        while True:
            page = client.list_motions(page_size=4, page_token=token)
            pages += 1
            f.check(len(page.motions) <= 4, f"list_motions: a page of {len(page.motions)} motions, page_size 4")
            f.check(not page.partial, "list_motions: partial page with every shard up")
            seen += page.motions
            token = page.next_page_token
            if not token or pages > 100:
                break
        ids = [m.id for m in seen]
        f.check(ids == take_ids, f"list_motions: ids {ids}, expected every take once by id {take_ids}")
        f.check(pages == math.ceil(len(take_ids) / 4) or pages == math.ceil(len(take_ids) / 4) + 1,
                f"list_motions: {pages} pages for {len(take_ids)} motions of 4 a page")
        f.check(all(m.num_frames > 0 and abs(m.fps - 120) < 1e-6 and m.shard in (0, 1) for m in seen),
                f"list_motions: bad motion info in {seen[:3]}")
        shard_of = {m.id: m.shard for m in seen}
        f.check([sum(1 for m in seen if m.shard == s) for s in range(2)] == [manifest["shards"][s]["motions"] for s in range(2)],
                "list_motions: motions per shard differ from the index manifest")
        f.check([m.id for m in client.iter_motions(page_size=5)] == take_ids, "iter_motions: not every take once")
        print(f"ok  list_motions: {len(ids)} motions in {pages} pages of 4", flush=True)

        # --- search, against the embedded index
        squat = os.path.join(takes, "squat_02.bvh")
        walk = os.path.join(takes, "walk_02.bvh")
        cases = [
            ("search --motion walk_01 --top 5", dict(motion_id="walk_01", top=5), ["--motion", "walk_01", "--top", "5"]),
            ("search --bvh squat_02.bvh --frames 0:240", dict(file=squat, frames=(0, 240), top=5),
             ["--bvh", squat, "--frames", "0:240", "--top", "5"]),
            ("search --motion wave_01 --preset upper-body", dict(motion_id="wave_01", preset="upper-body", top=8),
             ["--motion", "wave_01", "--preset", "upper-body", "--top", "8"]),
            ("search --motion kick_02 --weights left_leg=2,upper_body=0",
             dict(motion_id="kick_02", weights={"left_leg": 2, "upper_body": 0}, top=6),
             ["--motion", "kick_02", "--weights", "left_leg=2,upper_body=0", "--top", "6"]),
            ("search hybrid upper_body=motion:punch_01 lower_body=walk_02.bvh@0:300",
             dict(parts=[("upper_body", {"motion_id": "punch_01"}), ("lower_body", {"file": walk, "frames": (0, 300)})],
                  top=5),
             ["--part", "upper_body=motion:punch_01", "--part", f"lower_body={walk}@0:300", "--top", "5"]),
            ("search --motion run_03 (every take)", dict(motion_id="run_03", top=1000),
             ["--motion", "run_03", "--top", "1000"]),
            ("search --motion walk_01 --frames 0:120 (the rest of its take can be found)",
             dict(motion_id="walk_01", frames=(0, 120), top=20), ["--motion", "walk_01", "--frames", "0:120", "--top", "20"]),
            ("search --motion kick_02 --match whole --min-con-num 2 --alpha 0.3",
             dict(motion_id="kick_02", mode="whole", min_con_num=2, alpha=0.3, top=6),
             ["--motion", "kick_02", "--match", "whole", "--min-con-num", "2", "--alpha", "0.3", "--top", "6"]),
            ("search --motion kick_02 --salience off", dict(motion_id="kick_02", salience=False, top=6),
             ["--motion", "kick_02", "--salience", "off", "--top", "6"]),
            ("search --motion kick_02 --salience on --min-con-num 2", dict(motion_id="kick_02", salience=True,
                                                                           min_con_num=2, top=6),
             ["--motion", "kick_02", "--salience", "on", "--min-con-num", "2", "--top", "6"]),
        ]
        for what, kwargs, cli_args in cases:
            got = client.search(**kwargs)
            compare(f, what, got, cli_query(args.motionsearch, index, cli_args))
            for h in got.hits:
                f.check(shard_of.get(h.motion_id) == h.shard,
                        f"{what}: {h.motion_id} served by shard {h.shard}, list_motions says {shard_of.get(h.motion_id)}")
        whole = client.search(motion_id="run_03", top=1000)
        f.check(len(whole.hits) == len(take_ids) - 1 and "run_03" not in [h.motion_id for h in whole.hits],
                f"search every take: {len(whole.hits)} hits, expected all {len(take_ids) - 1} others")

        # --- errors and deadlines
        for what, call, code in [
            ("unknown take", lambda: client.search(motion_id="no_such_take"), "NOT_FOUND"),
            ("unknown body node", lambda: client.search(motion_id="walk_01", weights={"tail": 1}), "INVALID_ARGUMENT"),
            ("salience in whole mode", lambda: client.search(motion_id="walk_01", mode="whole", salience=True),
             "INVALID_ARGUMENT"),
            ("a deadline that has passed", lambda: client.search(motion_id="walk_01", timeout=1e-6), "DEADLINE_EXCEEDED"),
        ]:
            try:
                call()
                f.check(False, f"{what}: the call succeeded, expected {code}")
            except msc.ClientError as e:
                f.check(e.code.name == code, f"{what}: {e.code.name} ({e.details}), expected {code}")
        print("ok  errors: NOT_FOUND, INVALID_ARGUMENT, DEADLINE_EXCEEDED", flush=True)
        client.close()

        # --- the client's command line
        script = os.path.join(args.source, "clients", "python", "motionsearch_client.py")
        tls = ["--tls-ca", ca, "--token-file", token_file]
        want = cli_query(args.motionsearch, index, ["--motion", "walk_01", "--top", "5"])
        out = subprocess.run([sys.executable, script, "--server", server, *tls, "--json", "search", "--motion", "walk_01",
                              "--top", "5"], capture_output=True, text=True, timeout=60)
        if f.check(out.returncode == 0, f"client CLI search --json: exit {out.returncode}: {out.stderr}"):
            got = json.loads(out.stdout)
            f.check([h["motion_id"] for h in got["hits"]] == [r["motion_id"] for r in want["results"]],
                    f"client CLI search --json: {[h['motion_id'] for h in got['hits']]}")
        out = subprocess.run([sys.executable, script, "--server", server, *tls, "search", "--motion", "walk_01", "--top", "5"],
                             capture_output=True, text=True, timeout=60)
        rows = [m.group(1) for m in (re.match(r"\s*\d+\s+(\S+)\s+-?\d+\.\d+\s+\d+:\d+\s+\d+:\d+\s", l)
                                     for l in out.stdout.splitlines()) if m]
        f.check(out.returncode == 0 and rows == [r["motion_id"] for r in want["results"]],
                f"client CLI search: exit {out.returncode}, printed\n{out.stdout}{out.stderr}")
        print(out.stdout, end="", flush=True)
        out = subprocess.run([sys.executable, script, "--server", server, *tls, "status"], capture_output=True, text=True,
                             timeout=60)
        f.check(out.returncode == 0 and "healthy" in out.stdout, f"client CLI status: exit {out.returncode}: {out.stdout}{out.stderr}")
        out = subprocess.run([sys.executable, script, "--server", server, *tls, "list", "--page-size", "7"],
                             capture_output=True, text=True, timeout=60)
        f.check(out.returncode == 0 and [l.split()[0] for l in out.stdout.splitlines()] == take_ids,
                f"client CLI list: exit {out.returncode}: {out.stdout[:500]}{out.stderr}")
        print("ok  client command line: search, search --json, status, list", flush=True)

        # --- export_motion, against `motionsearch export --index`
        def cli_export(extra):
            path = os.path.join(work, "cli-export.bvh")
            out = subprocess.run([args.motionsearch, "export", "--index", index, *extra, "--out", path],
                                 capture_output=True, text=True, timeout=120)
            if out.returncode != 0:
                raise RuntimeError(f"motionsearch export {' '.join(extra)} failed ({out.returncode}): {out.stderr}")
            with open(path, "rb") as fh:
                return fh.read()

        def error_of(call):
            try:
                call()
                return "OK", ""
            except msc.ClientError as e:
                return e.code.name, e.details

        leaves = set(NODES[8:])
        with msc.Client(server, timeout=10, ca_file=ca, token=admin_token) as admin, \
                msc.Client(server, timeout=10, ca_file=ca, token=user_token) as user:
            for what, kwargs, flags in [("whole", {}, []), ("frames 30:200", dict(frames=(30, 200)), ["--frames", "30:200"]),
                                        ("frames 10:150 mirrored", dict(frames=(10, 150), mirror=True),
                                         ["--frames", "10:150", "--mirror"])]:
                e = admin.export_motion("walk_01", **kwargs)
                want = cli_export(["--motion", "walk_01", *flags])
                f.check(e.bvh == want, f"export_motion walk_01 {what}: {len(e.bvh)} bytes differ from export --index's "
                                       f"{len(want)}")
                f.check(e.mirrored == kwargs.get("mirror", False), f"export_motion walk_01 {what}: mirrored {e.mirrored}")
                f.check(e.frames == kwargs.get("frames", (0, e.info.num_frames)),
                        f"export_motion walk_01 {what}: frames {e.frames}")
                joints = len(re.findall(rb"^\s*(?:ROOT|JOINT) ", e.bvh, re.M))
                named = [n for n in e.joint_nodes if n]
                f.check(len(e.joint_nodes) == joints and named and set(named) <= leaves,
                        f"export_motion walk_01 {what}: joint_nodes {e.joint_nodes} for {joints} joints")
                f.check(e.info.id == "walk_01" and e.info.source_path == os.path.join(takes, "walk_01.bvh"),
                        f"export_motion walk_01 {what}: info {e.info} (an admin sees the path)")
            u = user.export_motion("walk_01", frames=(30, 200))
            f.check(u.info.source_path == "" and u.bvh == cli_export(["--motion", "walk_01", "--frames", "30:200"]),
                    f"export_motion with a user token: source_path {u.info.source_path!r}, or other bytes")
            for what, call, code, says in [
                ("unknown take", lambda: admin.export_motion("no_such_take"), "NOT_FOUND", "no_such_take"),
                ("a range past the take", lambda: admin.export_motion("walk_01", frames=(0, 99999)), "INVALID_ARGUMENT",
                 "frames"),
            ]:
                got, details = error_of(call)
                f.check(got == code and says in details, f"export_motion {what}: {got} ({details}), expected {code}")
            # The client's command line writes the same file.
            path = os.path.join(work, "client-export.bvh")
            out = subprocess.run([sys.executable, script, "--server", server, *tls, "export", "--motion", "walk_01",
                                  "--frames", "30:200", "--out", path], capture_output=True, text=True, timeout=60)
            written = b""
            if os.path.exists(path):
                with open(path, "rb") as fh:
                    written = fh.read()
            f.check(out.returncode == 0 and written == u.bvh,
                    f"client CLI export: exit {out.returncode}, {len(written)} bytes: {out.stdout}{out.stderr}")
            # A source gone: FAILED_PRECONDITION naming the take, and its path only for an admin.
            wave = os.path.join(takes, "wave_01.bvh")
            os.rename(wave, wave + ".away")
            try:
                got, details = error_of(lambda: user.export_motion("wave_01"))
                f.check(got == "FAILED_PRECONDITION" and "wave_01" in details and takes not in details,
                        f"export_motion of a missing source, user token: {got} ({details})")
                got, details = error_of(lambda: admin.export_motion("wave_01"))
                f.check(got == "FAILED_PRECONDITION" and wave in details,
                        f"export_motion of a missing source, admin token: {got} ({details})")
            finally:
                os.rename(wave + ".away", wave)
        print("ok  export_motion: the bytes of export --index (whole, range, mirrored), joint_nodes, errors, "
              "paths for admins only, client CLI export", flush=True)

        # --- adds and removes (last: they change what the embedded comparisons above saw)
        with msc.Client(server, timeout=30, ca_file=ca, token=admin_token) as admin:
            added = admin.add_motions([("shoot2/squat_02", os.path.join(takes, "squat_02.bvh"))])
            f.check(added.generation > 0 and [t.id for t in added.added] == ["shoot2/squat_02"]
                    and not added.added[0].replaced and added.added[0].frames > 0
                    and added.added[0].fit["segments"] > 0,
                    f"add_motions: {added}")

            def served(generation):
                r = admin.search(file=os.path.join(takes, "squat_02.bvh"), top=50, strict=True)
                return r if len(r.shard_generations) == 2 and min(r.shard_generations) >= generation else None
            deadline = time.monotonic() + STARTUP_TIMEOUT
            while (r := served(added.generation)) is None and time.monotonic() < deadline:
                time.sleep(0.05)
            f.check(r is not None and "shoot2/squat_02" in [h.motion_id for h in r.hits],
                    f"the added take is not found once its generation {added.generation} is served: {r}")
            st = admin.status()
            f.check(all(rep.generation >= added.generation for reps in st.shards.values() for rep in reps),
                    f"status after the add: {st}")
            # A reindex with the added take live: a library that also fits it, searches switched to it.
            f.check(st.generation >= added.generation and st.drift["added"]["takes"] == 1
                    and st.drift["built"]["takes"] > 0, f"status drift after the add: {st.generation} {st.drift}")
            reindex = admin.reindex(timeout=120)
            f.check(reindex["generation"] > added.generation and reindex["library_id"] != reindex["old_library_id"]
                    and reindex["takes"] == st.num_motions and reindex["fit"]["takes"] == reindex["takes"],
                    f"reindex: {reindex}")
            deadline = time.monotonic() + STARTUP_TIMEOUT
            while (r := served(reindex["generation"])) is None and time.monotonic() < deadline:
                time.sleep(0.05)
            f.check(r is not None and r.library_id == reindex["library_id"]
                    and "shoot2/squat_02" in [h.motion_id for h in r.hits],
                    f"searches after the reindex: {r}")
            removed = admin.remove_motions(["shoot2/squat_02"])
            f.check(removed.removed == ["shoot2/squat_02"] and removed.generation > reindex["generation"],
                    f"remove_motions: {removed}")
            deadline = time.monotonic() + STARTUP_TIMEOUT
            while (r := served(removed.generation)) is None and time.monotonic() < deadline:
                time.sleep(0.05)
            f.check(r is not None and "shoot2/squat_02" not in [h.motion_id for h in r.hits],
                    f"the removed take is still found at generation {removed.generation}: {r}")
            broken = os.path.join(work, "broken.bvh")
            with open(broken, "w") as fh:
                fh.write("HIERARCHY\nROOT hips\n{ not a BVH file")
            got, details = error_of(lambda: admin.add_motions([("ok_1", os.path.join(takes, "walk_01.bvh")),
                                                               ("broken_1", broken)]))
            f.check(got == "INVALID_ARGUMENT" and "broken_1" in details, f"add of a broken file: {got} ({details})")
            got, details = error_of(lambda: admin.remove_motions(["no_such_take"]))
            f.check(got == "NOT_FOUND" and "no_such_take" in details, f"remove of an unknown id: {got} ({details})")
        print("ok  add_motions/remove_motions: found once served, gone once removed, generations named, "
              "bad batches refused; reindex switches the library", flush=True)
    finally:
        for p in cluster.stop():
            f.check(False, p)


def main():
    ap = argparse.ArgumentParser()
    for name in ("motionsearch", "shard", "coordinator", "synth", "source"):
        ap.add_argument(f"--{name}", required=True)
    args = ap.parse_args()
    work = tempfile.mkdtemp(prefix="ms-python-client-")
    f = Failures()
    try:
        run(args, work, f)
    except Exception as e:  # a setup step failed: report it as a failure, with the logs kept
        f.check(False, f"{type(e).__name__}: {e}")
    print(f"{len(f.items)} problems")
    if f.items:
        print(f"the work folder is kept: {work}")
        return 1
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
