#!/usr/bin/env python3
"""Times motionsearch-web's JSON API (docs/web.md, "Figures"): starts the web
server embedded over an index (--index DIR), then measures the round trip of
POST /api/search (a stored take's range as the query) and GET /api/motions
pages, as the page makes them, over loopback HTTP. Prints the figures; no
assertion (the tests make none on time).

  web/server/bench_web.py --web build/web/motionsearch-web --index DIR [--queries 50]
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request


def call(base, path, body=None):
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(base + path, data=data, method="POST" if body is not None else "GET",
                                     headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=60) as response:
        return json.loads(response.read())


def timed(fn, repeats):
    times = []
    for i in range(repeats):
        start = time.perf_counter()
        fn(i)
        times.append((time.perf_counter() - start) * 1000)
    return times


def report(name, times):
    times = sorted(times)
    p95 = times[min(len(times) - 1, int(round(0.95 * (len(times) - 1))))]
    print(f"{name:44s} n={len(times):4d}  median {statistics.median(times):7.2f} ms  p95 {p95:7.2f} ms  "
          f"max {times[-1]:7.2f} ms")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--web", required=True, help="the motionsearch-web binary")
    parser.add_argument("--index", required=True, help="an index folder (motionsearch index --out)")
    parser.add_argument("--queries", type=int, default=50, help="searches to time (default 50)")
    parser.add_argument("--seconds", type=float, default=2.0, help="each query's length in seconds (default 2)")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        static = os.path.join(tmp, "static")
        os.makedirs(static)
        with open(os.path.join(static, "index.html"), "w") as f:
            f.write("<!doctype html>\n")
        port_file = os.path.join(tmp, "port")
        started = time.perf_counter()
        web = subprocess.Popen([args.web, "--index", args.index, "--listen", "127.0.0.1:0", "--port-file", port_file,
                                "--static-dir", static], stdout=subprocess.DEVNULL)
        try:
            while not os.path.exists(port_file):
                if web.poll() is not None:
                    sys.exit(f"motionsearch-web exited with {web.returncode}")
                time.sleep(0.05)
            print(f"{'start (--index, until the port is written)':44s} {(time.perf_counter() - started) * 1000:.0f} ms")
            base = "http://127.0.0.1:%s" % open(port_file).read().strip()
            status = call(base, "/api/status")
            print(f"index: {status['num_motions']} takes, {status['num_shards']} shards")
            takes = call(base, "/api/motions?limit=1000")["motions"]
            queries = [t for t in takes if t["num_frames"] > args.seconds * t["fps"]]
            if not queries:
                sys.exit("no take is longer than --seconds")

            def search(i):
                t = queries[i * 7919 % len(queries)]
                length = int(args.seconds * t["fps"])
                begin = (i * 31) % max(1, t["num_frames"] - length)
                answer = call(base, "/api/search", {"query": {"motion_id": t["id"], "frames": [begin, begin + length]}})
                if not answer["hits"]:
                    sys.exit(f"no hit for {t['id']}")
                search.inner.append(answer["elapsed_ms"])
            search.inner = []

            call(base, "/api/motions")  # the list is read once and kept
            report("GET /api/motions?offset=..&limit=100", timed(
                lambda i: call(base, f"/api/motions?offset={(i * 100) % max(1, len(takes))}&limit=100"), 50))
            report("GET /api/motions?q=.. (filter)", timed(lambda i: call(base, f"/api/motions?q={i % 10}"), 50))
            search(0)  # warm the channels
            search.inner = []
            report(f"POST /api/search ({args.seconds:g} s stored query), HTTP", timed(search, args.queries))
            report("  of which the gRPC Search call (elapsed_ms)", search.inner)
        finally:
            web.terminate()
            web.wait(timeout=10)


if __name__ == "__main__":
    main()
