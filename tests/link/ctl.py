"""Control of a running link emulator: a client class and a small CLI.

    PYTHONPATH=tests python -m link.ctl SOCKET stats
    PYTHONPATH=tests python -m link.ctl SOCKET get
    PYTHONPATH=tests python -m link.ctl SOCKET set up delay=0.31 jitter=0.02 rate=768000 loss=0.01
    PYTHONPATH=tests python -m link.ctl SOCKET set both 'ge={"p":0.01,"r":0.3}'
    PYTHONPATH=tests python -m link.ctl SOCKET cut [up|down|both]
    PYTHONPATH=tests python -m link.ctl SOCKET restore [up|down|both]
    PYTHONPATH=tests python -m link.ctl SOCKET reset
    PYTHONPATH=tests python -m link.ctl SOCKET profile dexrov

Values of `set` are JSON (`true`, `null`, numbers, objects); anything else is a
string. `profile NAME` sets both directions from `link.profiles.PROFILES`. The socket
is a file path, so the CLI works from any network namespace.
"""

import json
import socket
import sys


class Control:
    """A connection to the relay's control socket; `request(cmd, **fields)`."""

    def __init__(self, path, timeout=5.0):
        self.path = str(path)
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.sock.settimeout(timeout)
        self.sock.connect(self.path)
        self.buf = b""

    def request(self, cmd, **fields):
        self.sock.sendall((json.dumps({"cmd": cmd, **fields}) + "\n").encode())
        while b"\n" not in self.buf:
            data = self.sock.recv(1 << 20)
            if not data:
                raise ConnectionError("the link relay closed the control socket")
            self.buf += data
        line, self.buf = self.buf.split(b"\n", 1)
        ans = json.loads(line)
        if not ans.get("ok"):
            raise RuntimeError(f"link relay: {ans.get('error')}")
        return ans

    def set(self, direction="both", **settings):
        return self.request("set", dir=direction, **settings)["config"]

    def cut(self, direction="both"):
        """Cut (drop everything); returns the monotonic ns at which it took effect."""
        return self.request("cut", dir=direction)["mono_ns"]

    def restore(self, direction="both"):
        return self.request("restore", dir=direction)["mono_ns"]

    def stats(self):
        return self.request("stats")

    def get(self):
        return self.request("get")["config"]

    def reset(self):
        return self.request("reset")

    def series(self, since=0):
        return self.request("series", since=since)

    def watch(self, name, pattern, direction="up"):
        """Count deliveries in `direction` of frames containing `pattern` (bytes)."""
        return self.request("watch", name=name, dir=direction, hex=bytes(pattern).hex())

    def capture(self, path=None, direction="up"):
        """Write the frames offered to `direction` to the pcap file `path` (None: stop)."""
        return self.request("capture", dir=direction, **({"path": str(path)} if path else {}))

    def watched(self):
        return self.request("watched")["watches"]

    def profile(self, name_or_dict):
        from .profiles import PROFILES
        prof = PROFILES[name_or_dict] if isinstance(name_or_dict, str) else name_or_dict
        for d in ("up", "down"):
            self.set(d, **prof[d])
        return self.get()

    def close(self):
        self.sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _value(text):
    try:
        return json.loads(text)
    except ValueError:
        return text


def main(argv=None):
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) < 2 or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    path, cmd, rest = argv[0], argv[1], argv[2:]
    with Control(path) as c:
        if cmd == "set":
            direction = rest[0] if rest and "=" not in rest[0] else "both"
            pairs = [a for a in rest if "=" in a]
            out = c.set(direction, **{k: _value(v) for k, v in (a.split("=", 1) for a in pairs)})
        elif cmd in ("cut", "restore"):
            out = {"mono_ns": getattr(c, cmd)(rest[0] if rest else "both")}
        elif cmd == "profile":
            out = c.profile(rest[0])
        elif cmd in ("stats", "get", "reset", "quit"):
            out = c.request(cmd)
        else:
            print(f"unknown command {cmd!r}\n{__doc__}", file=sys.stderr)
            return 2
    print(json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
