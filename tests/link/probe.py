"""UDP probes across the link, to measure what the emulator does.

Each probe carries its sequence number and its send time on CLOCK_MONOTONIC, which
is one clock for the whole machine (network namespaces do not change it), so the
receiver reads the one-way delay directly.

    python -m link.probe send --to 10.77.0.2 --port 9000 --count 500 --interval 0.01 [--size 200]
    python -m link.probe recv --port 9000 --duration 6      # prints JSON, see `receive`
"""

import argparse
import json
import socket
import struct
import sys
import time

HEADER = struct.Struct("!QQ")  # seq, send mono_ns
FRAME_OVERHEAD = 14 + 20 + 8  # Ethernet + IPv4 + UDP headers, bytes


def send(to, port, count, interval, size=64):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
    pad = b"\0" * max(0, size - HEADER.size)
    t0 = time.monotonic()
    for i in range(count):
        delay = t0 + i * interval - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        s.sendto(HEADER.pack(i, time.monotonic_ns()) + pad, (to, port))
    s.close()
    return count


def receive(port, duration, idle=None):
    """Receive for `duration` s (or until `idle` s without a probe after the first);
    returns {"size": payload bytes, "probes": [[seq, sent_ns, received_ns], ...]}."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    s.bind(("0.0.0.0", port))
    end = time.monotonic() + duration
    out, size = [], 0
    while True:
        left = end - time.monotonic()
        if idle is not None and out:
            left = min(left, idle)
        if left <= 0:
            break
        s.settimeout(left)
        try:
            data = s.recv(65536)
        except socket.timeout:
            if idle is not None and out:
                break
            continue
        now = time.monotonic_ns()
        seq, sent = HEADER.unpack_from(data)
        size = len(data)
        out.append([seq, sent, now])
    s.close()
    return {"size": size, "probes": out}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m link.probe", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("send")
    a.add_argument("--to", required=True)
    a.add_argument("--port", type=int, default=9000)
    a.add_argument("--count", type=int, default=100)
    a.add_argument("--interval", type=float, default=0.01)
    a.add_argument("--size", type=int, default=64, help="UDP payload bytes (>= 16)")
    b = sub.add_parser("recv")
    b.add_argument("--port", type=int, default=9000)
    b.add_argument("--duration", type=float, default=5.0)
    b.add_argument("--idle", type=float, help="stop this long after the last probe")
    args = p.parse_args(argv)
    if args.cmd == "send":
        send(args.to, args.port, args.count, args.interval, args.size)
    else:
        sys.stdout.write(json.dumps(receive(args.port, args.duration, args.idle)) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
