#!/usr/bin/python3
"""The cluster in podman containers, for real (docs/containers.md).

usage: containers_test.py --build-dir DIR --source DIR

Runs deploy/containers/setup.sh (idempotent), builds the image from the host's programs
(deploy/containers/build-image.sh, a tag of its own), indexes synthetic takes into 4 shards on
the host, and brings up deploy/containers/cluster.sh's cluster on that index (mounted read-only):
5 shard containers (shard 0 with two replicas, pods 0 and 4), a coordinator published on
127.0.0.1 and the page. Then, from the host:
  - the CLI (`motionsearch query --server --json`) and the Python client (clients/python) return
    exactly what the embedded engine (`motionsearch query --index --json`) returns for the same
    queries: ids in order, scores, frame ranges, shards, sources and all 18 node scores; with every
    shard answering; the page's API lists every take;
  - queries keep running while shard 0's second replica (motionsearch-shard-4) is stopped: none
    fails, none is partial, every answer is the embedded one;
  - with the whole shard 1 stopped, answers are partial and say so (3 of 4 shards, a shard error)
    and hold the embedded ranking without shard 1's takes;
  - once shard 1 and the replica are started again, answers are whole and equal again.
Every container, the network and the image tag it made are removed at the end, also when a check
fails or the run is interrupted. Prints "SKIPPED: ..." and exits 0 when not root or podman cannot
be set up here (ctest's SKIP_REGULAR_EXPRESSION); CI runs as root with setup.sh done (.ci/run)."""
import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

NODES = ["whole_body", "upper_body", "lower_body", "head_torso", "left_arm_hand", "right_arm_hand", "left_leg_foot",
         "right_leg_foot", "head", "torso", "left_arm", "left_hand", "right_arm", "right_hand", "left_leg", "left_foot",
         "right_leg", "right_foot"]
SHARDS = 4


class Failures:
    def __init__(self):
        self.items = []

    def check(self, ok, message):
        if not ok:
            self.items.append(message)
            print("FAIL", message, flush=True)
        return ok


def run(cmd, timeout, **kw):
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, **kw)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({out.returncode}):\n{out.stdout[-3000:]}{out.stderr[-3000:]}")
    return out.stdout


def same_float(a, b):
    return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-7)


def same_hits(got, want):
    """got, want: lists of dicts as `motionsearch query --json` prints them; None when equal,
    else what differs."""
    got_ids, want_ids = [h["motion_id"] for h in got], [h["motion_id"] for h in want]
    if got_ids != want_ids:
        return f"ranking {got_ids}, expected {want_ids}"
    for g, w in zip(got, want):
        for key in ("frames", "query_frames", "shard", "source"):
            if g[key] != w[key]:
                return f"{g['motion_id']}: {key} {g[key]}, expected {w[key]}"
        if not same_float(g["score"], w["score"]):
            return f"{g['motion_id']}: score {g['score']!r}, expected {w['score']!r}"
        bad = [n for n in NODES if not same_float(g["node_scores"].get(n, math.nan), w["node_scores"][n])]
        if bad:
            return f"{g['motion_id']}: node scores differ at {bad}"
    return None


def client_hits(result):
    """A Python client SearchResult's hits, as the CLI's JSON has them."""
    return [{"motion_id": h.motion_id, "frames": list(h.frames), "query_frames": list(h.query_frames),
             "shard": h.shard, "source": h.source_path, "score": h.score, "node_scores": dict(h.node_scores)}
            for h in result.hits]


def queries(takes):
    """(what, CLI arguments, the Python client's search() arguments, the stored take it names or None)."""
    squat = os.path.join(takes, "squat_02.bvh")
    return [
        ("--motion walk_01", ["--motion", "walk_01", "--top", "8"], dict(motion_id="walk_01", top=8), "walk_01"),
        ("--motion wave_01 --preset upper-body", ["--motion", "wave_01", "--preset", "upper-body", "--top", "6"],
         dict(motion_id="wave_01", preset="upper-body", top=6), "wave_01"),
        ("--motion kick_02 --match whole --min-con-num 2",
         ["--motion", "kick_02", "--match", "whole", "--min-con-num", "2", "--top", "6"],
         dict(motion_id="kick_02", mode="whole", min_con_num=2, top=6), "kick_02"),
        ("--motion run_03 (every take)", ["--motion", "run_03", "--top", "1000"], dict(motion_id="run_03", top=1000),
         "run_03"),
        ("--bvh squat_02.bvh --frames 0:240 (an uploaded file)", ["--bvh", squat, "--frames", "0:240", "--top", "8"],
         dict(file=squat, frames=(0, 240), top=8), None),
    ]


def remove_leftovers(cluster):
    """A run killed outright (ctest's timeout sends SIGKILL) cannot clean up after itself: removes
    what runs of this test whose process is gone left (network mstest-PID-net, its containers,
    the image tag motionsearch-test-PID, the folder /var/tmp/motionsearch-containers-test.PID.*)."""
    nets = subprocess.run(["podman", "network", "ls", "--format", "{{.Name}}"], capture_output=True, text=True,
                          timeout=60).stdout.split()
    for net in nets:
        if not (net.startswith("mstest-") and net.endswith("-net")):
            continue
        pid = net[len("mstest-"):-len("-net")]
        if not pid.isdigit() or os.path.exists(f"/proc/{pid}"):
            continue
        print(f"removing the leftovers of an earlier run (pid {pid})", flush=True)
        subprocess.run(["bash", cluster, "down", "--name", f"mstest-{pid}"], capture_output=True, timeout=180)
        subprocess.run(["podman", "rmi", "-f", f"localhost/motionsearch-test-{pid}:latest"], capture_output=True,
                       timeout=120)
    for d in os.listdir("/var/tmp"):
        parts = d.split(".")
        if len(parts) == 3 and parts[0] == "motionsearch-containers-test" and parts[1].isdigit() and \
                not os.path.exists(f"/proc/{parts[1]}"):
            shutil.rmtree(os.path.join("/var/tmp", d), ignore_errors=True)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build-dir", required=True)
    parser.add_argument("--source", required=True)
    args = parser.parse_args()
    build, source = os.path.abspath(args.build_dir), os.path.abspath(args.source)
    ms = os.path.join(build, "cli", "motionsearch")
    synth = os.path.join(build, "tools", "motionsearch-synth")

    if os.geteuid() != 0:
        print("SKIPPED: needs root (podman, deploy/containers/setup.sh); CI runs it as root", flush=True)
        return 0
    setup = subprocess.run(["bash", os.path.join(source, "deploy", "containers", "setup.sh")], capture_output=True,
                           text=True, timeout=600)
    if setup.returncode != 0:
        if shutil.which("apt-get") is None:
            print(f"SKIPPED: podman cannot be set up here (no apt-get): {setup.stderr[-500:]}", flush=True)
            return 0
        print(f"FAIL deploy/containers/setup.sh: {setup.stderr[-3000:]}", flush=True)
        return 1

    cluster = os.path.join(source, "deploy", "containers", "cluster.sh")
    remove_leftovers(cluster)
    tag = f"localhost/motionsearch-test-{os.getpid()}:latest"
    name = f"mstest-{os.getpid()}"
    # /var/tmp and mode 755: the containers' user (10001) reads the index through the mount.
    work = tempfile.mkdtemp(prefix=f"motionsearch-containers-test.{os.getpid()}.", dir="/var/tmp")
    os.chmod(work, 0o755)
    f = Failures()
    started = time.monotonic()

    def on_signal(signum, _frame):
        raise SystemExit(f"interrupted by signal {signum}")
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    client = None
    try:
        takes, index = os.path.join(work, "takes"), os.path.join(work, "index")
        run([synth, "--out", takes, "--per-class", "3", "--seed", "11"], 120)
        run([ms, "index", "--out", index, "--shards", str(SHARDS), "--quiet", takes], 300)
        take_ids = sorted(n[:-4] for n in os.listdir(takes) if n.endswith(".bvh"))
        QUERIES = queries(takes)

        t = time.monotonic()
        print(run(["bash", os.path.join(source, "deploy", "containers", "build-image.sh"), "--build-dir", build,
                   "--tag", tag], 900).strip(), flush=True)
        print(f"image built in {time.monotonic() - t:.1f} s", flush=True)
        t = time.monotonic()
        up = run(["bash", cluster, "up", "--name", name, "--image", tag, "--index", index, "--sources", takes,
                  "--run-dir", os.path.join(work, "run")], 300)
        print(up, end="", flush=True)
        print(f"cluster up and healthy in {time.monotonic() - t:.1f} s", flush=True)
        run_dir = os.path.join(work, "run")
        with open(os.path.join(run_dir, "coordinator.address")) as fh:
            server = fh.read().strip()
        ca, token_file = os.path.join(run_dir, "client", "ca.crt"), os.path.join(run_dir, "client", "token")
        with open(token_file) as fh:
            token = fh.read().strip()
        remote = ["--server", server, "--tls-ca", ca, "--token-file", token_file, "--deadline-ms", "10000"]

        embedded = {what: json.loads(run([ms, "query", "--index", index, "--json", *cli], 120))
                    for what, cli, _, _ in QUERIES}

        sys.path.insert(0, os.path.join(source, "clients", "python"))
        os.environ["MOTIONSEARCH_CLIENT_CACHE"] = os.path.join(work, "client-cache")
        import motionsearch_client as msc
        client = msc.Client(server, timeout=10, ca_file=ca, token=token)

        def check_whole(stage):
            for what, cli, kwargs, _ in QUERIES:
                want = embedded[what]
                got = json.loads(run([ms, "query", *remote, "--json", *cli], 60))
                f.check(got["shards_answered"] == SHARDS and not got["partial"] and not got["shard_errors"],
                        f"{stage}: CLI {what}: {got['shards_answered']} of {got['shards_total']} shards, "
                        f"partial {got['partial']}, {got['shard_errors']}")
                f.check(got["searched"] == want["searched"], f"{stage}: CLI {what}: searched {got['searched']}, "
                                                             f"the embedded engine {want['searched']}")
                diff = same_hits(got["results"], want["results"])
                f.check(diff is None, f"{stage}: CLI {what}: {diff}")
                res = client.search(**kwargs)
                f.check(res.shards_answered == SHARDS and not res.partial and not res.shard_errors,
                        f"{stage}: Python {what}: {res.shards_answered} shards, partial {res.partial}")
                diff = same_hits(client_hits(res), want["results"])
                f.check(diff is None, f"{stage}: Python {what}: {diff}")
            print(f"ok  {stage}: CLI and Python client equal the embedded engine on {len(QUERIES)} queries, "
                  f"{SHARDS} of {SHARDS} shards", flush=True)

        check_whole("all pods up")
        web_url = os.path.join(run_dir, "web.url")
        if os.path.exists(web_url):
            import urllib.request
            with open(web_url) as fh:
                url = fh.read().strip()
            with urllib.request.urlopen(url + "api/motions?limit=1000", timeout=10) as r:
                listed = json.load(r)
            f.check(sorted(m["id"] for m in listed["motions"]) == take_ids and not listed["partial"],
                    f"the page's /api/motions lists {listed['total']} takes, expected {len(take_ids)}")
            print(f"ok  the page {url} lists the {listed['total']} takes", flush=True)
        else:
            print("note: no page (the build has no web/static); its check is left out", flush=True)

        # Shard 0's second replica goes while queries run: the coordinator uses the other one.
        stop_flag, errors, answered = threading.Event(), [], [0]
        want = embedded[QUERIES[0][0]]

        def query_loop():
            while not stop_flag.is_set():
                try:
                    res = client.search(**QUERIES[0][2])
                    if res.partial or res.shards_answered != SHARDS:
                        errors.append(f"partial answer {res.shards_answered} of {SHARDS}: {res.shard_errors}")
                    diff = same_hits(client_hits(res), want["results"])
                    if diff:
                        errors.append(diff)
                    answered[0] += 1
                except msc.ClientError as e:
                    errors.append(str(e))
        loop = threading.Thread(target=query_loop)
        loop.start()
        try:
            time.sleep(1)
            run(["bash", cluster, "stop", "shard-4", "--name", name], 120)
            time.sleep(3)
        finally:
            stop_flag.set()
            loop.join(timeout=60)
        def exit_status(pod):
            return run(["podman", "inspect", "--format", "{{.State.ExitCode}}", f"{name}-{pod}"], 60).strip()
        f.check(exit_status("shard-4") == "0", f"motionsearch-shard-4 exited with {exit_status('shard-4')} on SIGTERM")
        f.check(not errors, f"replica motionsearch-shard-4 stopped: {len(errors)} of {answered[0]} queries failed: "
                            f"{errors[:3]}")
        f.check(answered[0] > 0, "no query answered while the replica stopped")
        print(f"ok  replica motionsearch-shard-4 stopped (SIGTERM, exit 0) during {answered[0]} queries: none failed or "
              f"was partial",
              flush=True)
        check_whole("one replica of shard 0 down")

        # The whole shard 1 goes: answers are partial and flagged, and hold the other shards' takes.
        run(["bash", cluster, "stop", "shard-1", "--name", name], 120)
        f.check(exit_status("shard-1") == "0", f"motionsearch-shard-1 exited with {exit_status('shard-1')} on SIGTERM")
        every_take = json.loads(run([ms, "query", "--index", index, "--json", "--motion", "run_03", "--include-self",
                                     "--top", "1000"], 120))
        shard_of = {h["motion_id"]: h["shard"] for h in every_take["results"]}
        for what, cli, kwargs, take in QUERIES:
            if take is not None and shard_of[take] == 1:
                # The query's own take is on the missing shard: refused, naming it, not answered wrong.
                out = subprocess.run([ms, "query", *remote, "--json", *cli], capture_output=True, text=True, timeout=60)
                f.check(out.returncode != 0 and "UNAVAILABLE" in out.stderr and "shard 1" in out.stderr,
                        f"shard 1 down: CLI {what} (its take is on shard 1): exit {out.returncode}, {out.stderr}")
                try:
                    client.search(**kwargs)
                    f.check(False, f"shard 1 down: Python {what} (its take is on shard 1) answered")
                except msc.ClientError as e:
                    f.check(e.code.name == "UNAVAILABLE", f"shard 1 down: Python {what}: {e.code.name}, expected UNAVAILABLE")
                print(f"ok  shard 1 down: {what}: its take is on shard 1, so UNAVAILABLE naming shard 1", flush=True)
                continue
            got = json.loads(run([ms, "query", *remote, "--json", *cli], 60))
            top = int(cli[cli.index("--top") + 1])
            every = list(cli)
            every[cli.index("--top") + 1] = "1000"
            full = json.loads(run([ms, "query", "--index", index, "--json", *every], 120))
            expected = [h for h in full["results"] if h["shard"] != 1][:top]
            for rank, h in enumerate(expected, 1):
                h["rank"] = rank
            f.check(got["partial"] and got["shards_answered"] == SHARDS - 1 and got["shard_errors"],
                    f"shard 1 down: CLI {what}: partial {got['partial']}, {got['shards_answered']} of "
                    f"{got['shards_total']} shards, errors {got['shard_errors']}")
            diff = same_hits(got["results"], expected)
            f.check(diff is None, f"shard 1 down: CLI {what}: {diff}")
            res = client.search(**kwargs)
            f.check(res.partial and res.shards_answered == SHARDS - 1 and res.shard_errors,
                    f"shard 1 down: Python {what}: partial {res.partial}, {res.shards_answered} shards")
            diff = same_hits(client_hits(res), expected)
            f.check(diff is None, f"shard 1 down: Python {what}: {diff}")
        print(f"ok  shard 1 down: answers partial ({SHARDS - 1} of {SHARDS} shards, flagged, a shard error), "
              f"the embedded ranking without shard 1's takes", flush=True)

        # Back: both pods start again; answers are whole once the coordinator has reconnected.
        run(["bash", cluster, "start", "shard-1", "--name", name], 180)
        run(["bash", cluster, "start", "shard-4", "--name", name], 180)
        deadline = time.monotonic() + 60
        while True:
            res = client.search(**QUERIES[4][2])  # an uploaded file: answered, partial or not, by any shard
            if not res.partial:
                print(f"shard 1 served again {60 - (deadline - time.monotonic()):.1f} s after its restart", flush=True)
                break
            if time.monotonic() > deadline:
                f.check(False, f"shard 1 restarted: still partial after 60 s: {res.shard_errors}")
                break
            time.sleep(0.5)
        check_whole("shard 1 and the replica restarted")
        # Answers are whole as soon as shard 1 is back; shard 0's restarted
        # replica may still be starting, or the coordinator's channel to it
        # waiting out gRPC's reconnect backoff: every replica serves within 60 s.
        deadline = time.monotonic() + 60
        while True:
            status = run([ms, "status", *remote[:6], "--deadline-ms", "5000"], 60)
            serving = status.count(" serving")
            if serving == 5 or time.monotonic() > deadline:
                break
            time.sleep(0.5)
        f.check(serving == 5, f"status after the restarts: {serving} of 5 replicas serving after 60 s:\n{status}")
        print(status, end="", flush=True)
    except Exception as e:  # noqa: BLE001 - reported as a failure, after which everything is cleaned
        f.check(False, f"{type(e).__name__}: {e}")
    except SystemExit as e:
        f.check(False, str(e))
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if client is not None:
            client.close()
        subprocess.run(["bash", cluster, "down", "--name", name, "--run-dir", os.path.join(work, "run")],
                       capture_output=True, timeout=180)
        subprocess.run(["podman", "rmi", "-f", tag], capture_output=True, timeout=120)
        left = subprocess.run(["podman", "ps", "-a", "-q", "--filter", f"label=io.motionsearch.cluster={name}"],
                              capture_output=True, text=True, timeout=60).stdout.split()
        nets = subprocess.run(["podman", "network", "exists", f"{name}-net"], capture_output=True, timeout=60)
        img = subprocess.run(["podman", "image", "exists", tag], capture_output=True, timeout=60)
        f.check(not left and nets.returncode != 0 and img.returncode != 0,
                f"cleanup left containers {left}, network {nets.returncode == 0}, image {img.returncode == 0}")
        shutil.rmtree(work, ignore_errors=True)
    print(f"containers test: {time.monotonic() - started:.1f} s, "
          f"{'FAILED: ' + str(len(f.items)) + ' checks' if f.items else 'all checks passed'}", flush=True)
    return 1 if f.items else 0


if __name__ == "__main__":
    sys.exit(main())
