"""The link emulator's relay: one process, in the parent network namespace, holding
the two TAP devices (one in each site's namespace) and forwarding Ethernet frames
between them through a `shaper.Direction` each way. Single-threaded: a `poll` loop
over the two TAP file descriptors and the control socket, with the time of the next
due frame as its timeout.

    python -m link.relay --ns-a /proc/PID_A/ns/net --ns-b /proc/PID_B/ns/net \
        --control /run/dir/link.sock [--seed 1] [--tap tap0] [--config JSON]

"a" → "b" is the direction `up`, "b" → "a" is `down`. The TAPs are created inside
the sites' namespaces (the relay enters each with setns(2), opens /dev/net/tun,
TUNSETIFF IFF_TAP|IFF_NO_PI, and comes back); their file descriptors work from
the parent namespace. It prints one line `ready` on stdout once both exist; the
caller then configures addresses (`link.netns`). The TAPs disappear when the relay
exits.

Control socket (Unix stream socket, one JSON object per line, one answer per line):

    {"cmd": "set", "dir": "up"|"down"|"both", <setting>: <value>, ...}
            -> {"ok": true, "config": {...}}           settings: shaper.DEFAULTS
    {"cmd": "cut", "dir": "both"}  /  {"cmd": "restore", "dir": "both"}
            -> {"ok": true, "mono_ns": <when it took effect>}
    {"cmd": "get"}    -> {"ok": true, "config": {"up": {...}, "down": {...}}}
    {"cmd": "stats"}  -> {"ok": true, "mono_ns", "up": {counters}, "down": {...},
                          "by_port": {"up": {key: [frames, bytes]}, "down": ...}}
                          (offered traffic by `classify` key: UDP port, ARP, ...)
    {"cmd": "reset"}  -> counters (and queue maxima) back to 0
    {"cmd": "series", "since": i} -> per-0.1-s bins from index i: [t_mono_ns,
            up_out_bytes, down_out_bytes, up_queue_max_bytes, down_queue_max_bytes,
            up_drops, down_drops]
    {"cmd": "watch", "name": N, "dir": "up", "hex": PATTERN}
            -> from now on, count the frames delivered in `dir` that contain the
               bytes PATTERN, and keep the time of the last one
    {"cmd": "watched"} -> {"watches": {N: {"dir", "count", "last_ns"}}}
    {"cmd": "capture", "dir": "up", "path": P} -> from now on, append every frame
               offered to `dir` (before the shaper) to the pcap file P (ns
               timestamps, CLOCK_MONOTONIC); {"cmd": "capture", "dir": "up"}
               without a path stops it (see link.rtps for reading one)
    {"cmd": "quit"}
Errors: {"ok": false, "error": "..."}. Times are CLOCK_MONOTONIC (ns), the clock
of the scenario's records.
"""

import argparse
import ctypes
import errno
import fcntl
import json
import os
import select
import signal
import socket
import struct
import sys
import time
from collections import deque

from .shaper import Direction

TUNSETIFF = 0x400454CA
IFF_TAP = 0x0002
IFF_NO_PI = 0x1000
CLONE_NEWNET = 0x40000000
BIN_S = 0.1

_libc = ctypes.CDLL("libc.so.6", use_errno=True)


def setns(fd, nstype=CLONE_NEWNET):
    """setns(2) for the calling thread (os.setns arrived only in Python 3.12)."""
    if _libc.setns(fd, nstype) != 0:
        e = ctypes.get_errno()
        raise OSError(e, f"setns: {os.strerror(e)}")


def open_tap(ns_path, name="tap0"):
    """Create TAP `name` inside the network namespace `ns_path`; its fd (non-blocking)."""
    own = os.open("/proc/thread-self/ns/net", os.O_RDONLY)
    target = os.open(ns_path, os.O_RDONLY)
    try:
        setns(target)
        try:
            fd = os.open("/dev/net/tun", os.O_RDWR | os.O_NONBLOCK)
            fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TAP | IFF_NO_PI))
        finally:
            setns(own)
    finally:
        os.close(own)
        os.close(target)
    return fd


class Series:
    """Bytes out, queue maxima and drops per 0.1-s bin, both directions."""

    def __init__(self, maxlen=72000):
        self.bins = deque(maxlen=maxlen)
        self.first = 0  # index of bins[0]
        self.cur = None

    def add(self, now_ns, up, down):
        t = now_ns - now_ns % int(BIN_S * 1e9)
        if self.cur is None or self.cur[0] != t:
            if self.cur is not None:
                if len(self.bins) == self.bins.maxlen:
                    self.first += 1
                self.bins.append(self.cur)
            self.cur = [t, 0, 0, 0, 0, 0, 0]
            self._base = (up.c["out_bytes"], down.c["out_bytes"], _drops(up), _drops(down))
        c = self.cur
        c[1] = up.c["out_bytes"] - self._base[0]
        c[2] = down.c["out_bytes"] - self._base[1]
        c[3] = max(c[3], up.q_bytes)
        c[4] = max(c[4], down.q_bytes)
        c[5] = _drops(up) - self._base[2]
        c[6] = _drops(down) - self._base[3]

    def since(self, i):
        i = max(int(i), self.first)
        return i, [list(b) for b in list(self.bins)[i - self.first:]]


def classify(frame):
    """A short key for accounting: "u<port>" / "m<port>" (UDP to a unicast /
    multicast address, by destination port), "ipfrag", "arp", "ip<proto>", "other"."""
    if len(frame) < 34:
        return "other"
    etype = frame[12:14]
    if etype == b"\x08\x06":
        return "arp"
    if etype != b"\x08\x00":
        return "other"
    ihl = (frame[14] & 0x0F) * 4
    if int.from_bytes(frame[20:22], "big") & 0x1FFF:
        return "ipfrag"
    if frame[23] != 17:
        return f"ip{frame[23]}"
    off = 14 + ihl
    if len(frame) < off + 4:
        return "other"
    port = int.from_bytes(frame[off + 2:off + 4], "big")
    return f"{'m' if frame[30] >= 224 else 'u'}{port}"


def _drops(d):
    return d.c["drop_cut_frames"] + d.c["drop_loss_frames"] + d.c["drop_queue_frames"]


class Relay:
    def __init__(self, fd_a, fd_b, control_path, seed=0, config=None):
        config = config or {}
        self.fd = {"a": fd_a, "b": fd_b}
        self.dirs = {"up": Direction("up", seed, **config.get("up", {})),
                     "down": Direction("down", seed, **config.get("down", {}))}
        self.route = {fd_a: ("up", fd_b), fd_b: ("down", fd_a)}
        self.out_fd = {"up": fd_b, "down": fd_a}
        self.write_errors = 0
        self.by_port = {"up": {}, "down": {}}  # key -> [frames, bytes] offered
        self.watches = {}  # name -> {"dir", "pattern", "count", "last_ns"}
        self.captures = {}  # dir -> open pcap file
        self.series = Series()
        self.ctl = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        if os.path.exists(control_path):
            os.unlink(control_path)
        self.ctl.bind(control_path)
        self.ctl.listen(8)
        self.ctl.setblocking(False)
        self.clients = {}  # fd -> (socket, buffer)
        self.running = True

    def _dirs(self, which):
        if which in (None, "both"):
            return list(self.dirs.values())
        if which not in self.dirs:
            raise ValueError(f"dir must be up, down or both, not {which!r}")
        return [self.dirs[which]]

    def handle(self, req):
        now = time.monotonic()
        cmd = req.pop("cmd", None)
        which = req.pop("dir", "both")
        if cmd == "set":
            for d in self._dirs(which):
                d.set(now=now, **req)
            return {"config": {n: d.cfg for n, d in self.dirs.items()}}
        if cmd in ("cut", "restore"):
            for d in self._dirs(which):
                d.set(now=now, up=(cmd == "restore"))
            return {"mono_ns": time.monotonic_ns()}
        if cmd == "get":
            return {"config": {n: d.cfg for n, d in self.dirs.items()}}
        if cmd == "stats":
            return {"mono_ns": time.monotonic_ns(), "write_errors": self.write_errors,
                    "by_port": self.by_port, **{n: d.stats() for n, d in self.dirs.items()}}
        if cmd == "reset":
            for d in self.dirs.values():
                d.reset_counters()
            self.by_port = {"up": {}, "down": {}}
            return {}
        if cmd == "series":
            first, bins = self.series.since(req.get("since", 0))
            return {"first": first, "bins": bins, "bin_s": BIN_S}
        if cmd == "watch":
            name = req.get("name", "w")
            pattern = bytes.fromhex(req["hex"])
            if not pattern:
                raise ValueError("watch: empty pattern")
            self._dirs(which)
            self.watches[name] = {"dir": which, "pattern": pattern, "count": 0, "last_ns": None}
            return {}
        if cmd == "watched":
            return {"watches": {n: {k: v for k, v in w.items() if k != "pattern"}
                                for n, w in self.watches.items()}}
        if cmd == "capture":
            for d in self._dirs(which):
                old = self.captures.pop(d.name, None)
                if old is not None:
                    old.close()
                if req.get("path"):
                    f = open(req["path"], "wb")
                    # pcap, nanosecond timestamps, Ethernet
                    f.write(struct.pack("<IHHiIII", 0xA1B23C4D, 2, 4, 0, 0, 65535, 1))
                    self.captures[d.name] = f
            return {}
        if cmd == "quit":
            self.running = False
            return {}
        raise ValueError(f"unknown cmd {cmd!r}")

    def _client(self, fd):
        sock, buf = self.clients[fd]
        try:
            data = sock.recv(65536)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            self.poll.unregister(fd)
            sock.close()
            del self.clients[fd]
            return
        buf += data
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            try:
                req = json.loads(line)
                if not isinstance(req, dict):
                    raise ValueError("a request is a JSON object")
                ans = {"ok": True, **self.handle(req)}
            except Exception as e:  # answer every request, whatever it was
                ans = {"ok": False, "error": f"{type(e).__name__}: {e}"}
            sock.setblocking(True)
            try:
                sock.sendall((json.dumps(ans) + "\n").encode())
            except OSError:
                pass
            sock.setblocking(False)
        self.clients[fd] = (sock, buf)

    def run(self):
        self.poll = select.poll()
        for fd in self.fd.values():
            self.poll.register(fd, select.POLLIN)
        self.poll.register(self.ctl.fileno(), select.POLLIN)
        while self.running:
            now = time.monotonic()
            nxt = [t for t in (d.next_event(now) for d in self.dirs.values()) if t is not None]
            timeout_ms = None if not nxt else max(0.0, (min(nxt) - now) * 1000.0)
            # at most 0.1 s without a look at the clock (the series' bins)
            timeout_ms = 100.0 if timeout_ms is None else min(timeout_ms, 100.0)
            try:
                events = self.poll.poll(timeout_ms)
            except InterruptedError:
                continue
            for fd, _ in events:
                if fd in self.route:
                    name, _ = self.route[fd]
                    d = self.dirs[name]
                    for _ in range(256):
                        try:
                            frame = os.read(fd, 65536)
                        except BlockingIOError:
                            break
                        key = classify(frame)
                        c = self.by_port[name].setdefault(key, [0, 0])
                        c[0] += 1
                        c[1] += len(frame)
                        cap = self.captures.get(name)
                        if cap is not None:
                            t = time.monotonic_ns()
                            cap.write(struct.pack("<IIII", t // 1_000_000_000,
                                                  t % 1_000_000_000, len(frame), len(frame)))
                            cap.write(frame)
                        d.push(frame, time.monotonic(), key)
                elif fd == self.ctl.fileno():
                    try:
                        sock, _ = self.ctl.accept()
                        sock.setblocking(False)
                        self.clients[sock.fileno()] = (sock, b"")
                        self.poll.register(sock.fileno(), select.POLLIN)
                    except BlockingIOError:
                        pass
                elif fd in self.clients:
                    self._client(fd)
            now = time.monotonic()
            for name, d in self.dirs.items():
                for frame in d.due(now):
                    for w in self.watches.values():
                        if w["dir"] in (name, "both") and w["pattern"] in frame:
                            w["count"] += 1
                            w["last_ns"] = time.monotonic_ns()
                    try:
                        os.write(self.out_fd[name], frame)
                    except OSError as e:
                        if e.errno not in (errno.EAGAIN, errno.EIO, errno.EINVAL):
                            raise
                        self.write_errors += 1
            self.series.add(time.monotonic_ns(), self.dirs["up"], self.dirs["down"])


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m link.relay", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--ns-a", required=True, help="network namespace of site a (a path)")
    p.add_argument("--ns-b", required=True, help="network namespace of site b (a path)")
    p.add_argument("--control", required=True, help="path of the control socket")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tap", default="tap0", help="TAP name in each namespace")
    p.add_argument("--config", default="{}", help='JSON {"up": {...}, "down": {...}}')
    args = p.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    fd_a = open_tap(args.ns_a, args.tap)
    fd_b = open_tap(args.ns_b, args.tap)
    relay = Relay(fd_a, fd_b, args.control, args.seed, json.loads(args.config))
    print("ready", flush=True)
    try:
        relay.run()
    finally:
        try:
            os.unlink(args.control)
        except OSError:
            pass
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
