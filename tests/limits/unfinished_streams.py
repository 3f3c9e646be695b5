#!/usr/bin/env python3
"""Unfinished requests: many HTTP/2 streams on one connection, each sending a
gRPC message that its length prefix says is 16 MB but stopping one byte
short, so that the server holds every unfinished message. A hand-written
HTTP/2 client (preface, SETTINGS, HEADERS with literal HPACK, DATA within the
server's flow-control windows): no gRPC library could send such a thing.

  unfinished_streams.py --server 127.0.0.1:PORT --pid PID [--streams 64] [--mb 16]
      [--max-rss-mb N] [--closed-within-s S]

Prints the server's RSS (from /proc/PID/status) after sending, and how long
the server took to close the connection. With --max-rss-mb and
--closed-within-s it exits 1 when the RSS passed the bound or the connection
was still open after that many seconds (docs/limits.md).
"""
import argparse
import socket
import struct
import sys
import threading
import time

DATA, HEADERS, SETTINGS, PING, GOAWAY, WINDOW_UPDATE, RST_STREAM = 0, 1, 4, 6, 7, 8, 3


def frame(kind, flags, stream, payload=b""):
    return struct.pack(">I", len(payload))[1:] + bytes([kind, flags]) + struct.pack(">I", stream) + payload


def literal(name, value):
    # Literal header field without indexing, new name, no Huffman coding.
    def string(s):
        b = s.encode()
        assert len(b) < 127
        return bytes([len(b)]) + b
    return b"\x00" + string(name) + string(value)


def rss_mb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return 0.0


class Connection:
    def __init__(self, address):
        host, port = address.rsplit(":", 1)
        self.sock = socket.create_connection((host, int(port)))
        self.lock = threading.Condition()
        self.conn_window = 65535
        self.stream_windows = {}
        self.initial_window = 65535
        self.closed_at = None
        self.sock.sendall(b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + frame(SETTINGS, 0, 0))
        threading.Thread(target=self.read_loop, daemon=True).start()

    def send(self, data):
        """Sends or, when the server has closed the connection (a reset or a broken
        pipe, which is what the test waits for), records when it closed."""
        try:
            self.sock.sendall(data)
        except OSError:
            with self.lock:
                if self.closed_at is None:
                    self.closed_at = time.monotonic()
                self.lock.notify_all()

    def read_exact(self, n):
        buf = b""
        while len(buf) < n:
            chunk = self.sock.recv(n - len(buf))
            if not chunk:
                raise EOFError
            buf += chunk
        return buf

    def read_loop(self):
        try:
            while True:
                head = self.read_exact(9)
                length = int.from_bytes(head[:3], "big")
                kind, flags = head[3], head[4]
                stream = int.from_bytes(head[5:9], "big") & 0x7FFFFFFF
                payload = self.read_exact(length)
                with self.lock:
                    if kind == SETTINGS and not flags & 1:
                        for i in range(0, len(payload), 6):
                            ident, value = struct.unpack(">HI", payload[i:i + 6])
                            if ident == 4:  # SETTINGS_INITIAL_WINDOW_SIZE
                                delta = value - self.initial_window
                                self.initial_window = value
                                for s in self.stream_windows:
                                    self.stream_windows[s] += delta
                        self.sock.sendall(frame(SETTINGS, 1, 0))
                    elif kind == PING and not flags & 1:
                        self.sock.sendall(frame(PING, 1, 0, payload))
                    elif kind == WINDOW_UPDATE:
                        inc = int.from_bytes(payload, "big") & 0x7FFFFFFF
                        if stream == 0:
                            self.conn_window += inc
                        elif stream in self.stream_windows:
                            self.stream_windows[stream] += inc
                    elif kind == RST_STREAM:
                        self.stream_windows.pop(stream, None)
                    self.lock.notify_all()
        except (EOFError, OSError):
            pass
        with self.lock:
            if self.closed_at is None:
                self.closed_at = time.monotonic()
            self.lock.notify_all()

    def open_stream(self, stream, path):
        block = b"".join(literal(n, v) for n, v in [
            (":method", "POST"), (":scheme", "http"), (":path", path), (":authority", "localhost"),
            ("content-type", "application/grpc"), ("te", "trailers")])
        with self.lock:
            self.stream_windows[stream] = self.initial_window
        self.send(frame(HEADERS, 0x4, stream, block))

    def send_data(self, stream, data, deadline):
        """Sends `data` within the windows; False if the server stopped granting them."""
        at = 0
        while at < len(data):
            with self.lock:
                while (self.closed_at is None and stream in self.stream_windows and
                       min(self.conn_window, self.stream_windows[stream]) <= 0):
                    if not self.lock.wait(timeout=max(0.0, deadline - time.monotonic())):
                        return False
                if self.closed_at is not None or stream not in self.stream_windows:
                    return False
                n = min(16384, len(data) - at, self.conn_window, self.stream_windows[stream])
                self.conn_window -= n
                self.stream_windows[stream] -= n
            self.send(frame(DATA, 0, stream, data[at:at + n]))
            at += n
        return True


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--server", required=True)
    ap.add_argument("--pid", type=int, required=True)
    ap.add_argument("--streams", type=int, default=64)
    ap.add_argument("--mb", type=int, default=16)
    ap.add_argument("--path", default="/motionsearch.v1.MotionSearch/Search")
    ap.add_argument("--send-timeout-s", type=float, default=20)
    ap.add_argument("--max-rss-mb", type=float)
    ap.add_argument("--closed-within-s", type=float)
    args = ap.parse_args()

    before = rss_mb(args.pid)
    conn = Connection(args.server)
    size = args.mb << 20
    body = struct.pack(">BI", 0, size) + b"\x00" * (size - 1)  # the prefix says size; one byte short
    start = time.monotonic()
    deadline = start + args.send_timeout_s
    sent_full = 0
    for i in range(args.streams):
        stream = 1 + 2 * i
        conn.open_stream(stream, args.path)
        if conn.send_data(stream, body, deadline):
            sent_full += 1
        if time.monotonic() > deadline or conn.closed_at is not None:
            break
    peak = rss_mb(args.pid)
    print(f"sent {sent_full} of {args.streams} unfinished {args.mb} MB messages in {time.monotonic() - start:.1f} s; "
          f"server RSS {before:.0f} MB before, {peak:.0f} MB after sending")
    wait = args.closed_within_s if args.closed_within_s is not None else 0
    with conn.lock:
        while conn.closed_at is None and time.monotonic() < start + args.send_timeout_s + wait:
            conn.lock.wait(timeout=0.5)
    closed = conn.closed_at
    print(f"connection {'closed by the server after %.1f s' % (closed - start) if closed else 'still open'}; "
          f"server RSS now {rss_mb(args.pid):.0f} MB")
    failed = False
    if args.max_rss_mb is not None and peak > args.max_rss_mb:
        print(f"FAIL: RSS {peak:.0f} MB above {args.max_rss_mb:.0f} MB", file=sys.stderr)
        failed = True
    if args.closed_within_s is not None and (closed is None or closed - start > args.send_timeout_s + wait):
        print(f"FAIL: connection not closed within {args.closed_within_s} s", file=sys.stderr)
        failed = True
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
