#!/usr/bin/python3
"""An example client of motion-search's gRPC API (motionsearch.v1.MotionSearch, served by
motionsearch-coordinator), on Debian's python3-grpcio.

    from motionsearch_client import Client
    with Client("coordinator:50051", ca_file="ca.crt", token=open("my.token").read().strip()) as c:
        result = c.search(motion_id="walk_01", top=5)
        for hit in result.hits:
            print(hit.rank, hit.motion_id, hit.score, hit.frames)

    /usr/bin/python3 motionsearch_client.py --server HOST:PORT --tls-ca ca.crt --token-file my.token \
        search --motion walk_01 --top 5
    /usr/bin/python3 motionsearch_client.py --server HOST:PORT ... export --motion walk_01 --frames 30:200 \
        --out walk_01.bvh

Calls go over TLS (docs/security.md): the server's certificate is checked against `ca_file` (else
the system's roots); `cert_file`/`key_file` present a client certificate to a server that asks for
one; `token` is sent as "authorization: Bearer TOKEN". Plaintext needs insecure=True (--insecure)
and a loopback address.

The Python modules for the protocol are generated from proto/motionsearch/v1/motionsearch.proto
when first needed, into a cache folder ($MOTIONSEARCH_CLIENT_CACHE, else
$XDG_CACHE_HOME/motionsearch-client or ~/.cache/motionsearch-client, else a temporary folder),
one subfolder per version of the .proto, so nothing generated is kept in the repository. Every
call has a deadline (Client(timeout=...), or per call).
"""
import argparse
import dataclasses
import hashlib
import importlib
import ipaddress
import json
import os
import shutil
import subprocess
import sys
import tempfile

import google.protobuf
import grpc

HERE = os.path.dirname(os.path.abspath(__file__))
PROTO_ROOT = os.environ.get("MOTIONSEARCH_PROTO_DIR") or os.path.join(HERE, "..", "..", "proto")
PROTO_FILE = "motionsearch/v1/motionsearch.proto"
DEFAULT_TIMEOUT = 10.0  # seconds, for every call that is not given its own
MAX_MESSAGE_BYTES = 64 * 1024 * 1024  # query files travel inside the request


class ClientError(Exception):
    """A failed call: `code` is the grpc.StatusCode, `details` the server's message."""

    def __init__(self, method, code, details):
        super().__init__(f"{method}: {code.name}: {details}")
        self.method, self.code, self.details = method, code, details


# ---- generated code --------------------------------------------------------------------

def _cache_root():
    explicit = os.environ.get("MOTIONSEARCH_CLIENT_CACHE")
    if explicit:
        return explicit
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "motionsearch-client")


def _generator_commands(proto_root, out):
    """Commands that write motionsearch_pb2(_grpc).py into out, best first.

    Debian 12's python3-grpc-tools (1.14) bundles protoc 3.5, which predates proto3 `optional`
    (used by MatchParams), so the system protoc (protobuf-compiler 3.21, the version of
    python3-protobuf) with grpc_python_plugin (protobuf-compiler-grpc) comes first;
    grpc_tools.protoc serves where it is new enough (a pip-installed grpcio-tools)."""
    src = os.path.join(proto_root, PROTO_FILE)
    common = [f"-I{proto_root}", f"--python_out={out}", f"--grpc_python_out={out}", src]
    protoc, plugin = shutil.which("protoc"), shutil.which("grpc_python_plugin")
    if protoc and plugin:
        yield [protoc, f"--plugin=protoc-gen-grpc_python={plugin}"] + common
    yield [sys.executable, "-m", "grpc_tools.protoc"] + common


def _generate(proto_root, dest):
    """Generates the modules into dest, atomically: a half-written folder is never used."""
    parent = os.path.dirname(dest)
    os.makedirs(parent, exist_ok=True)
    errors = []
    tmp = tempfile.mkdtemp(prefix=".gen-", dir=parent)
    try:
        for cmd in _generator_commands(proto_root, tmp):
            try:
                out = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
            except (OSError, subprocess.TimeoutExpired) as e:
                errors.append(f"{cmd[0]}: {e}")
                continue
            if out.returncode != 0:
                errors.append(f"{' '.join(cmd[:3])} ...: {out.stderr.strip() or f'exit {out.returncode}'}")
                continue
            for pkg in ("motionsearch", os.path.join("motionsearch", "v1")):
                open(os.path.join(tmp, pkg, "__init__.py"), "a").close()
            try:
                os.rename(tmp, dest)
            except OSError:
                if not os.path.isdir(dest):  # else another process got there first: use its copy
                    raise
            return
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    raise RuntimeError("cannot generate the Python modules of " + PROTO_FILE + " (install protobuf-compiler and "
                       "protobuf-compiler-grpc, or grpcio-tools):\n  " + "\n  ".join(errors))


def load_protocol(proto_root=PROTO_ROOT):
    """Returns (motionsearch_pb2, motionsearch_pb2_grpc), generating them on first use."""
    path = os.path.join(proto_root, PROTO_FILE)
    try:
        with open(path, "rb") as f:
            digest = hashlib.sha256(f.read()).hexdigest()[:16]
    except OSError as e:
        raise RuntimeError(f"cannot read the protocol {path} (set MOTIONSEARCH_PROTO_DIR to the proto folder): {e}")
    tag = f"{digest}-grpc{grpc.__version__}-protobuf{google.protobuf.__version__}"
    roots = [_cache_root(), os.path.join(tempfile.gettempdir(), f"motionsearch-client-{os.getuid()}")]
    last = None
    for root in roots:
        dest = os.path.join(root, tag)
        try:
            if not os.path.isfile(os.path.join(dest, "motionsearch", "v1", "motionsearch_pb2_grpc.py")):
                _generate(proto_root, dest)
            break
        except OSError as e:  # not writable: try the next place
            last = e
    else:
        raise RuntimeError(f"no writable cache folder for the generated modules ({roots}): {last}")
    if dest not in sys.path:
        sys.path.insert(0, dest)
    return (importlib.import_module("motionsearch.v1.motionsearch_pb2"),
            importlib.import_module("motionsearch.v1.motionsearch_pb2_grpc"))


# ---- results ---------------------------------------------------------------------------

@dataclasses.dataclass
class Hit:
    rank: int
    motion_id: str
    source_path: str
    score: float
    frames: tuple  # (begin, end), end exclusive: where the query matched, in the take's frames
    shard: int
    node_scores: dict  # body node name -> score, all 18
    query_frames: tuple = (0, 0)  # the part of the query that matched there, in the query's frames
    mirrored: bool = False  # the query's mirror image matched here (search(mirror=True), docs/mirror.md)


@dataclasses.dataclass
class SearchResult:
    hits: list
    shards_total: int
    shards_answered: int
    partial: bool
    shard_errors: list
    motions_searched: int
    library_id: str
    match: dict = dataclasses.field(default_factory=dict)  # the constants the answer used
    # Per shard, in shard order: the index generation its answer came from, 0 if it did not answer.
    shard_generations: list = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class MotionInfo:
    id: str
    source_path: str
    fps: float
    num_frames: int
    shard: int
    # description, category, performer, tags, attributes (docs/metadata.md)
    metadata: dict = dataclasses.field(default_factory=dict)
    duration_seconds: float = 0.0


def _info(m):
    md = m.metadata
    return MotionInfo(m.id, m.source_path, m.fps, m.num_frames, m.shard,
                      metadata={"description": md.description, "category": md.category, "performer": md.performer,
                                "tags": list(md.tags), "attributes": dict(md.attributes)},
                      duration_seconds=m.duration_seconds)


@dataclasses.dataclass
class MotionPage:
    motions: list
    next_page_token: str  # "" on the last page
    partial: bool


@dataclasses.dataclass
class ReplicaStatus:
    address: str
    serving: bool
    error: str
    num_motions: int
    generation: int = 0  # the index generation it serves (docs/repository.md)


@dataclasses.dataclass
class ClusterStatus:
    library_id: str
    num_shards: int
    shards: dict  # shard number -> [ReplicaStatus]
    num_motions: int
    healthy: bool
    nodes: list
    generation: int = 0  # the newest index generation a replica serves
    # The library drift (docs/repository.md): {"built": fit, "added": fit}, each fit a dict of
    # takes, mean_fit, outlier_share and segments.
    drift: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class ExportedMotion:
    info: MotionInfo  # source_path "" unless the server shows paths to this caller
    frames: tuple  # (begin, end) written, end exclusive, in the take's frames
    mirrored: bool
    bvh: bytes  # the BVH file, as `motionsearch export` writes it
    joint_nodes: list  # per joint of the file, in its order: the leaf body node it moves, or ""


@dataclasses.dataclass
class AddedTake:
    id: str
    shard: int
    replaced: bool  # a take with this id was live and is no longer
    frames: int
    seconds: float
    fit: dict  # mean_fit, outlier_share, segments: how well the library fits the take


@dataclasses.dataclass
class Commit:
    generation: int  # the index generation that holds the commit, durable when this returns
    added: list = dataclasses.field(default_factory=list)    # [AddedTake], in the request's order
    removed: list = dataclasses.field(default_factory=list)  # ids


def _fit(f):
    return {"takes": f.takes, "mean_fit": f.mean_fit, "outlier_share": f.outlier_share, "segments": f.segments}


# ---- the client ------------------------------------------------------------------------

def motion_source(pb, motion_id=None, file=None, frames=None, asf_file=None):
    """A MotionSource: a take already in the index (motion_id) or a motion file sent with the
    request (file: a .bvh, or an .amc with its .asf beside it or given as asf_file); frames is
    (begin, end), end exclusive, None for the whole take."""
    if (motion_id is None) == (file is None):
        raise ValueError("give exactly one of motion_id and file")
    src = pb.MotionSource()
    if motion_id is not None:
        src.motion_id = motion_id
    else:
        with open(file, "rb") as f:
            src.file.content = f.read()
        src.file.name = os.path.basename(file)
        if file.lower().endswith(".amc"):
            with open(asf_file or find_asf(file), "rb") as f:
                src.file.asf_content = f.read()
    if frames is not None:
        src.frames.begin, src.frames.end = int(frames[0]), int(frames[1])
    return src


def find_asf(amc):
    """The skeleton of a CMU trial SS_TT.amc: SS.asf beside it, else the only .asf there."""
    folder = os.path.dirname(amc) or "."
    named = os.path.join(folder, os.path.basename(amc).split("_")[0].rsplit(".", 1)[0] + ".asf")
    if os.path.isfile(named):
        return named
    asfs = [n for n in os.listdir(folder) if n.lower().endswith(".asf")]
    if len(asfs) == 1:
        return os.path.join(folder, asfs[0])
    raise ValueError(f"{amc}: expected {named} or exactly one .asf file in its folder, found {len(asfs)}")


def is_loopback(address):
    """Whether HOST:PORT names this machine only (127.0.0.0/8, ::1, localhost)."""
    host = address.rsplit(":", 1)[0] if not address.endswith("]") else address
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _read(path, what):
    try:
        with open(path, "rb") as fh:
            return fh.read()
    except OSError as e:
        raise ClientError("connect", grpc.StatusCode.INVALID_ARGUMENT, f"{what} {path}: {e.strerror}") from None


def channel_credentials(ca_file=None, cert_file=None, key_file=None):
    """TLS credentials: the server checked against ca_file (else the system's roots), and a client
    certificate when cert_file and key_file are given."""
    if (cert_file is None) != (key_file is None):
        raise ClientError("connect", grpc.StatusCode.INVALID_ARGUMENT, "cert_file and key_file go together")
    return grpc.ssl_channel_credentials(
        root_certificates=_read(ca_file, "CA file") if ca_file else None,
        private_key=_read(key_file, "key file") if key_file else None,
        certificate_chain=_read(cert_file, "certificate file") if cert_file else None)


class Client:
    """A connection to a motionsearch-coordinator, over TLS unless insecure=True (loopback only).
    Every call takes `timeout` (seconds), by default the client's; a failed call raises
    ClientError with the gRPC status code (UNAUTHENTICATED: no or a wrong token)."""

    def __init__(self, address, timeout=DEFAULT_TIMEOUT, channel=None, ca_file=None, cert_file=None, key_file=None,
                 token=None, insecure=False):
        self.pb, self._grpc_mod = load_protocol()
        self.address, self.timeout = address, timeout
        self._metadata = [("authorization", f"Bearer {token}")] if token else None
        options = [("grpc.max_send_message_length", MAX_MESSAGE_BYTES),
                   ("grpc.max_receive_message_length", MAX_MESSAGE_BYTES)]
        if channel is not None:
            self._channel = channel
        elif insecure:
            if ca_file or cert_file or key_file or token:
                raise ClientError("connect", grpc.StatusCode.INVALID_ARGUMENT,
                                  "insecure=True goes with no TLS file and no token (a token in plaintext can be read)")
            if not is_loopback(address):
                raise ClientError("connect", grpc.StatusCode.INVALID_ARGUMENT,
                                  f"plaintext (insecure) is allowed only to a loopback address, not {address}")
            self._channel = grpc.insecure_channel(address, options=options)
        else:
            self._channel = grpc.secure_channel(address, channel_credentials(ca_file, cert_file, key_file),
                                                options=options)
        self._stub = self._grpc_mod.MotionSearchStub(self._channel)
        self._nodes = None

    def close(self):
        self._channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _call(self, name, request, timeout):
        try:
            return getattr(self._stub, name)(request, timeout=self.timeout if timeout is None else timeout,
                                             metadata=self._metadata)
        except grpc.RpcError as e:
            raise ClientError(name, e.code(), e.details()) from None

    def wait_ready(self, timeout=DEFAULT_TIMEOUT):
        """Waits until the channel connects (not that the cluster is healthy: see status())."""
        try:
            grpc.channel_ready_future(self._channel).result(timeout=timeout)
        except grpc.FutureTimeoutError:
            raise ClientError("connect", grpc.StatusCode.UNAVAILABLE,
                              f"no connection to {self.address} within {timeout} s") from None

    def node_names(self, timeout=None):
        """The 18 body node names in wire order (from the cluster status, asked once)."""
        if self._nodes is None:
            self._nodes = list(self._call("GetClusterStatus", self.pb.ClusterStatusRequest(), timeout).nodes)
        return self._nodes

    def search(self, motion_id=None, file=None, frames=None, parts=None, top=10, weights=None, preset="",
               exclude_ids=(), include_self=False, strict=False, rig_maps=(), max_tolerance=None,
               min_con_num=None, alpha=None, mode=None, salience=None, asf_file=None, timeout=None, mirror=None,
               where=()):
        """Ranks the indexed takes against a query. The query is a take in the index (motion_id),
        a motion file (file), either with frames=(begin, end); or a hybrid: parts=[(node,
        source), ...] where source is a dict of motion_source's arguments, e.g.
        ("upper_body", {"motion_id": "punch_01"}). weights: {node: weight}, applied after preset
        ("upper-body", "lower-body", "arms", "legs"). rig_maps: rig map files for a query file on
        another rig. strict: fail rather than answer without every shard. mode: "subsequence" or
        "whole"; salience: True or False, weigh matches by how rare their patterns are (subsequence
        mode only); mirror: True or False, also match the query's left/right mirror image (each hit's
        `mirrored` says whether it did); they and the match constants default to the index's (the
        answer's `match` says which were used). where: filter expressions on the takes' metadata,
        all of which must hold, e.g. ["category=kick", "duration<5"] (docs/metadata.md)."""
        pb = self.pb
        req = pb.SearchRequest(top_n=top, preset=preset, exclude_ids=list(exclude_ids), include_self=include_self,
                               strict=strict, where=list(where))
        if parts:
            if motion_id is not None or file is not None or frames is not None:
                raise ValueError("give either parts or one query (motion_id or file, with frames)")
            for node, source in parts:
                req.parts.add(node=node, source=motion_source(pb, **source))
        else:
            req.query.CopyFrom(motion_source(pb, motion_id, file, frames, asf_file))
        for node, w in (weights or {}).items():
            req.weights[node] = float(w)
        for path in rig_maps:
            with open(path) as f:
                req.rig_maps.append(f.read())
        if max_tolerance is not None:
            req.match.max_tolerance = max_tolerance
        if min_con_num is not None:
            req.match.min_con_num = min_con_num
        if alpha is not None:
            req.match.alpha = alpha
        if mode is not None:
            modes = {"subsequence": pb.MATCH_MODE_SUBSEQUENCE, "whole": pb.MATCH_MODE_WHOLE}
            if mode not in modes:
                raise ValueError(f"mode must be subsequence or whole, not {mode!r}")
            req.match.mode = modes[mode]
        if salience is not None:
            if not isinstance(salience, bool):
                raise ValueError(f"salience must be True or False, not {salience!r}")
            req.match.salience = salience
        if mirror is not None:
            if not isinstance(mirror, bool):
                raise ValueError(f"mirror must be True or False, not {mirror!r}")
            req.mirror = mirror
        resp = self._call("Search", req, timeout)
        nodes = self.node_names(timeout) if resp.hits else []
        hits = [Hit(rank=i + 1, motion_id=h.motion_id, source_path=h.source_path, score=h.score,
                    frames=(h.frames.begin, h.frames.end), shard=h.shard,
                    node_scores=dict(zip(nodes, h.node_scores)),
                    query_frames=(h.query_frames.begin, h.query_frames.end), mirrored=h.mirrored)
                for i, h in enumerate(resp.hits)]
        m = resp.match
        match = {"mode": "whole" if m.mode == pb.MATCH_MODE_WHOLE else "subsequence",
                 "max_tolerance": m.max_tolerance, "min_con_num": m.min_con_num, "alpha": m.alpha,
                 "salience": m.salience, "mirror": m.mirror}
        return SearchResult(hits=hits, shards_total=resp.shards_total, shards_answered=resp.shards_answered,
                            partial=resp.partial, shard_errors=list(resp.shard_errors),
                            motions_searched=resp.motions_searched, library_id=resp.library_id, match=match,
                            shard_generations=list(resp.shard_generations))

    def status(self, timeout=None):
        """The cluster's status: every shard's replicas, whether each serves, the totals."""
        s = self._call("GetClusterStatus", self.pb.ClusterStatusRequest(), timeout)
        self._nodes = list(s.nodes)
        return ClusterStatus(library_id=s.library_id, num_shards=s.num_shards, num_motions=s.num_motions,
                             healthy=s.healthy, nodes=list(s.nodes),
                             shards={sh.shard: [ReplicaStatus(r.address, r.serving, r.error, r.num_motions,
                                                              r.generation)
                                                for r in sh.replicas] for sh in s.shards},
                             generation=s.generation,
                             drift={"built": _fit(s.drift.built), "added": _fit(s.drift.added)})

    def list_motions(self, page_size=100, page_token="", timeout=None, where=()):
        """One page of the indexed takes, by id; pass next_page_token on for the next (with the
        same where: filter expressions, as search takes them)."""
        req = self.pb.ListMotionsRequest(page_size=page_size, page_token=page_token, where=list(where))
        r = self._call("ListMotions", req, timeout)
        return MotionPage(motions=[_info(m) for m in r.motions], next_page_token=r.next_page_token, partial=r.partial)

    def iter_motions(self, page_size=100, timeout=None, where=()):
        """Every indexed take, page by page (each page its own call with its own deadline)."""
        token = ""
        while True:
            page = self.list_motions(page_size, token, timeout, where)
            yield from page.motions
            token = page.next_page_token
            if not token:
                return

    def get_motion(self, motion_id, timeout=None):
        """A take's info and its 18 pattern index lists, as the protocol's Motion message."""
        return self._call("GetMotion", self.pb.GetMotionRequest(id=motion_id), timeout)

    def add_motions(self, takes, timeout=None):
        """Adds (or replaces) takes in one commit of a living index (docs/repository.md), through
        the cluster's writer coordinator. takes: [(id, file)] or [(id, file, asf_file)], file a
        .bvh or an .amc (its .asf beside it unless given). All or none: a file that does not import
        or a bad id refuses the whole batch (INVALID_ARGUMENT naming each)."""
        req = self.pb.AddMotionsRequest()
        for take in takes:
            take_id, file = take[0], take[1]
            asf_file = take[2] if len(take) > 2 else None
            src = motion_source(self.pb, file=file, asf_file=asf_file)
            req.takes.add(id=take_id, file=src.file)
        r = self._call("AddMotions", req, timeout)
        added = [AddedTake(t.id, t.shard, t.replaced, t.frames, t.seconds,
                           {"mean_fit": t.fit.mean_fit, "outlier_share": t.fit.outlier_share,
                            "segments": t.fit.segments}) for t in r.takes]
        return Commit(generation=r.generation, added=added)

    def remove_motions(self, ids, timeout=None):
        """Deletes live takes in one commit; NOT_FOUND (and nothing removed) if any id is not live."""
        r = self._call("RemoveMotions", self.pb.RemoveMotionsRequest(ids=list(ids)), timeout)
        return Commit(generation=r.generation, removed=list(r.removed))

    def reindex(self, timeout=3600):
        """Builds a new pattern library from every live take and switches the cluster to it
        (docs/repository.md, "Reindex"), through the writer coordinator; returns the response's
        fields as a dict. A reindex once started runs to its end whatever the timeout."""
        r = self._call("Reindex", self.pb.ReindexRequest(), timeout)
        return {"generation": r.generation, "old_library_id": r.old_library_id, "library_id": r.library_id,
                "takes": r.takes, "caught_up": r.caught_up, "fit_before": _fit(r.fit_before),
                "fit": _fit(r.fit), "seconds": r.seconds}

    def export_motion(self, motion_id, frames=None, mirror=False, timeout=None):
        """A stored take's frames as a BVH file (docs/export.md): frames=(begin, end), end exclusive
        (end 0: to the take's end), None for the whole take; mirror=True for its left/right mirror
        image. The coordinator reads the take's source file: FAILED_PRECONDITION when it cannot."""
        req = self.pb.ExportMotionRequest(motion_id=motion_id, mirror=bool(mirror))
        if frames is not None:
            req.frames.begin, req.frames.end = int(frames[0]), int(frames[1])
        r = self._call("ExportMotion", req, timeout)
        i = r.info
        return ExportedMotion(info=_info(i),
                              frames=(r.frames.begin, r.frames.end), mirrored=r.mirrored, bvh=r.bvh,
                              joint_nodes=list(r.joint_nodes))


# ---- command line ----------------------------------------------------------------------

def _frames(text):
    a, sep, b = text.partition(":")
    if not sep or not a.isdigit() or not (b.isdigit() or b == ""):
        raise argparse.ArgumentTypeError(f"expected A:B (end exclusive), found {text!r}")
    return int(a), int(b or 0)


def _part(text):
    """NODE=SOURCE with SOURCE a file or motion:ID, either with an optional @A:B."""
    node, sep, source = text.partition("=")
    if not sep or not node or not source:
        raise argparse.ArgumentTypeError(f"expected NODE=SOURCE, found {text!r}")
    spec = {}
    if "@" in source:
        source, _, rng = source.rpartition("@")
        spec["frames"] = _frames(rng)
    if source.startswith("motion:"):
        spec["motion_id"] = source[len("motion:"):]
    else:
        spec["file"] = source
    return node, spec


def _weights(text):
    out = {}
    for item in filter(None, text.split(",")):
        node, sep, w = item.partition("=")
        try:
            out[node] = float(w)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected NODE=W, found {item!r}") from None
        if not sep:
            raise argparse.ArgumentTypeError(f"expected NODE=W, found {item!r}")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description="Calls a motion-search coordinator (motionsearch.v1.MotionSearch).")
    ap.add_argument("--server", required=True, help="the coordinator, HOST:PORT")
    ap.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT, help="deadline of each call, in seconds")
    ap.add_argument("--json", action="store_true", help="print JSON")
    ap.add_argument("--tls-ca", metavar="FILE", help="the CA of the server's certificate (default: the system's)")
    ap.add_argument("--tls-cert", metavar="FILE", help="a client certificate, for a server that asks for one")
    ap.add_argument("--tls-key", metavar="FILE", help="the key of --tls-cert")
    ap.add_argument("--token-file", metavar="FILE", help="send the bearer token in FILE's first line")
    ap.add_argument("--insecure", action="store_true", help="plaintext, no TLS: loopback addresses only")
    sub = ap.add_subparsers(dest="verb", required=True)
    s = sub.add_parser("search", help="rank the indexed takes against a query motion")
    q = s.add_mutually_exclusive_group(required=True)
    q.add_argument("--motion", metavar="ID", help="a take already in the index")
    q.add_argument("--bvh", metavar="FILE", help="a motion file (.bvh, or .amc with its .asf beside it)")
    q.add_argument("--part", metavar="NODE=SOURCE", type=_part, action="append",
                   help="one node of a hybrid query (SOURCE: FILE or motion:ID, with an optional @A:B); repeatable")
    s.add_argument("--frames", metavar="A:B", type=_frames, help="frame range of the query take (end exclusive)")
    s.add_argument("--top", type=int, default=10, help="how many results (default 10)")
    s.add_argument("--preset", default="", help="upper-body, lower-body, arms or legs")
    s.add_argument("--weights", metavar="NODE=W,...", type=_weights, action="append", default=[])
    s.add_argument("--include-self", action="store_true",
                   help="with --motion, keep the query's own frames (by default hits overlapping them are left out)")
    s.add_argument("--match", choices=["subsequence", "whole"],
                   help="subsequence: rank takes by their best-matching region; whole: the paper's whole-take "
                        "scoring (default: the index's)")
    s.add_argument("--max-tolerance", type=float, help="the paper's MaxTolerance (default: the index's)")
    s.add_argument("--min-con-num", type=int, help="the paper's MinConNum (default: the index's)")
    s.add_argument("--alpha", type=float, help="the parent's own share in propagation (default: the index's)")
    s.add_argument("--salience", choices=["on", "off"],
                   help="subsequence mode: weigh each match by how rare its pattern is (default: the index's)")
    s.add_argument("--strict", action="store_true", help="fail rather than answer without every shard")
    s.add_argument("--rig-map", metavar="MAP", action="append", default=[], help="rig map file for the query file")
    ex = sub.add_parser("export", help="write a stored take, or a range of its frames, as a BVH file")
    ex.add_argument("--motion", metavar="ID", required=True, help="the take, as search results name it")
    ex.add_argument("--frames", metavar="A:B", type=_frames, help="frame range to write (end exclusive; default all)")
    ex.add_argument("--mirror", action="store_true", help="write it mirrored left for right (docs/mirror.md)")
    ex.add_argument("--out", metavar="FILE.bvh", required=True, help="the file to write (replaced if it exists)")
    sub.add_parser("status", help="the cluster's shards and replicas")
    ls = sub.add_parser("list", help="the indexed takes, by id")
    ls.add_argument("--page-size", type=int, default=100)
    args = ap.parse_args(argv)
    if args.verb == "search" and args.frames and args.part:
        ap.error("--frames goes with --motion or --bvh; use SOURCE@A:B in --part")

    token = None
    if args.token_file:
        try:
            with open(args.token_file) as fh:
                token = (fh.readline().split() or [""])[0]
        except OSError as e:
            ap.error(f"--token-file {args.token_file}: {e.strerror}")
        if not token:
            ap.error(f"--token-file {args.token_file}: no token on its first line")

    try:
        with Client(args.server, timeout=args.timeout, ca_file=args.tls_ca, cert_file=args.tls_cert,
                    key_file=args.tls_key, token=token, insecure=args.insecure) as c:
            if args.verb == "search":
                weights = {}
                for w in args.weights:
                    weights.update(w)
                r = c.search(motion_id=args.motion, file=args.bvh, frames=args.frames, parts=args.part, top=args.top,
                             preset=args.preset, weights=weights, include_self=args.include_self, strict=args.strict,
                             rig_maps=args.rig_map, mode=args.match, max_tolerance=args.max_tolerance,
                             min_con_num=args.min_con_num, alpha=args.alpha,
                             salience=None if args.salience is None else args.salience == "on")
                if args.json:
                    print(json.dumps(dataclasses.asdict(r), indent=2))
                else:
                    m = r.match
                    print(f"{len(r.hits)} results of {r.motions_searched} takes; {r.shards_answered} of "
                          f"{r.shards_total} shards answered{' (PARTIAL)' if r.partial else ''} (match {m['mode']}, "
                          f"max-tolerance {m['max_tolerance']:g}, min-con-num {m['min_con_num']}, "
                          f"alpha {m['alpha']:g}, salience {'on' if m['salience'] else 'off'})")
                    for e in r.shard_errors:
                        print(f"  {e}")
                    print(f"{'rank':>4}  {'motion':<22} {'score':>7} {'frames':>13} {'query frames':>13} {'upper':>6} "
                          f"{'lower':>6} {'shard':>5}  source")
                    for h in r.hits:
                        print(f"{h.rank:>4}  {h.motion_id:<22} {h.score:>7.4f} {f'{h.frames[0]}:{h.frames[1]}':>13} "
                              f"{f'{h.query_frames[0]}:{h.query_frames[1]}':>13} "
                              f"{h.node_scores.get('upper_body', 0):>6.3f} {h.node_scores.get('lower_body', 0):>6.3f} "
                              f"{h.shard:>5}  {h.source_path}")
            elif args.verb == "export":
                e = c.export_motion(args.motion, frames=args.frames, mirror=args.mirror)
                tmp = f"{args.out}.tmp{os.getpid()}"
                with open(tmp, "wb") as fh:  # written whole, then renamed: never a partial file
                    fh.write(e.bvh)
                os.replace(tmp, args.out)
                if args.json:
                    d = dataclasses.asdict(e)
                    del d["bvh"]
                    d["out"], d["bytes"] = args.out, len(e.bvh)
                    print(json.dumps(d, indent=2))
                else:
                    print(f"wrote {args.out}: motion {e.info.id} frames {e.frames[0]}:{e.frames[1]}"
                          f"{' mirrored' if e.mirrored else ''} ({len(e.bvh)} bytes; {sum(1 for n in e.joint_nodes if n)} of "
                          f"{len(e.joint_nodes)} joints on body nodes)")
            elif args.verb == "status":
                st = c.status()
                if args.json:
                    print(json.dumps(dataclasses.asdict(st), indent=2))
                else:
                    print(f"library {st.library_id}: {st.num_shards} shards, {st.num_motions} motions, "
                          f"{'healthy' if st.healthy else 'NOT healthy'}")
                    for shard, replicas in sorted(st.shards.items()):
                        for rep in replicas:
                            what = f"serving, {rep.num_motions} motions" if rep.serving else f"NOT serving: {rep.error}"
                            print(f"  shard {shard}  {rep.address:<40} {what}")
                return 0 if st.healthy else 1
            else:
                motions = list(c.iter_motions(args.page_size))
                if args.json:
                    print(json.dumps([dataclasses.asdict(m) for m in motions], indent=2))
                else:
                    for m in motions:
                        print(f"{m.id:<22} {m.num_frames:>7} frames {m.fps:>6.1f} fps  shard {m.shard}  {m.source_path}")
    except ClientError as e:
        print(f"motionsearch_client: {e}", file=sys.stderr)
        return 1
    except (OSError, ValueError, RuntimeError) as e:
        print(f"motionsearch_client: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
