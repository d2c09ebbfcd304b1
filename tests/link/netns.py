"""Two sites joined by the emulated link: namespaces, TAPs, addresses, the relay.

`Link(run_dir)` makes two private network namespaces, *opsite* (site a) and
*remsite* (site b). Each is held by a child process (`unshare -n -- sleep
infinity`) and named by that process, `/proc/PID/ns/net`: no `ip netns add`, no
bind mount under /run/netns, nothing left behind when the run ends (the holders die
with the orchestrator, `PR_SET_PDEATHSIG`), and runs in parallel cannot clash. The
labels (`opsite-<suffix>`) are for logs only. Inside each site: `lo` up, TAP `tap0`
(created by the relay) up with a fixed MAC, 10.77.0.1/24 (opsite) or 10.77.0.2/24
(remsite), multicast on, a route for 224.0.0.0/4 via the TAP, IPv6 off on the TAP
(no router solicitations or MLD reports on the link), a permanent ARP entry for the
other site (no ARP to lose on a lossy link). The relay runs in the namespace of the
caller (the parent: with `tests/isolated.sh`, a private one holding only loopback);
the TAPs are the only way out of a site, and they lead only to the relay.

Processes are run in a site with `nsenter --net=/proc/PID/ns/net -- ARGV`
(`Link.argv(site, argv)`), which execs ARGV directly (no fork), so its pid is the
program's. Python code that must speak DDS in a site from inside the orchestrator
uses a site agent (`link.agent`).
"""

import ctypes
import json
import os
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

from .ctl import Control

SITES = ("op", "rem")
LABEL = {"op": "opsite", "rem": "remsite"}
ADDR = {"op": "10.77.0.1", "rem": "10.77.0.2"}
MAC = {"op": "02:77:00:00:00:01", "rem": "02:77:00:00:00:02"}
TAP = "tap0"
HERE = Path(__file__).resolve().parent


def _die_with_parent():
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)


def only_loopback():
    import socket
    return [name for _, name in socket.if_nameindex()] == ["lo"]


class Link:
    """Use as a context manager. `config`: {"up": {...}, "down": {...}} settings."""

    def __init__(self, run_dir, seed=0, config=None, suffix=None, allow_network=False):
        self.dir = Path(run_dir)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.seed = seed
        self.config = config or {}
        self.suffix = suffix or uuid.uuid4().hex[:6]
        self.names = {s: f"{LABEL[s]}-{self.suffix}" for s in SITES}
        self.control_path = self.dir / f"link-{self.suffix}.sock"
        self.allow_network = allow_network
        self.holders = {}
        self.relay = None
        self._ctl = None

    # ------------------------------------------------------------ lifetime
    def __enter__(self):
        try:
            return self.start()
        except BaseException:
            self.close()
            raise

    def __exit__(self, *exc):
        self.close()

    def start(self):
        if not self.allow_network and not only_loopback():
            raise RuntimeError("link: run it inside tests/isolated.sh (a private network "
                               "namespace holding only loopback)")
        own = os.readlink("/proc/self/ns/net")
        for s in SITES:
            p = subprocess.Popen(["unshare", "-n", "--", "sleep", "infinity"],
                                 preexec_fn=_die_with_parent, stdin=subprocess.DEVNULL)
            self.holders[s] = p
        deadline = time.monotonic() + 5
        for s, p in self.holders.items():
            while True:  # until the holder has entered its own namespace
                try:
                    if os.readlink(f"/proc/{p.pid}/ns/net") != own:
                        break
                except OSError:
                    pass
                if p.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError(f"link: could not make namespace {self.names[s]}")
                time.sleep(0.005)
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(HERE.parent)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
                                  if p]))
        self._relay_log = open(self.dir / f"relay-{self.suffix}.log", "ab")
        self.relay = subprocess.Popen(
            [sys.executable, "-m", "link.relay", "--ns-a", self.ns_path("op"),
             "--ns-b", self.ns_path("rem"), "--control", str(self.control_path),
             "--seed", str(self.seed), "--tap", TAP, "--config", json.dumps(self.config)],
            stdout=subprocess.PIPE, stderr=self._relay_log, stdin=subprocess.DEVNULL,
            env=env, preexec_fn=_die_with_parent)
        line = self.relay.stdout.readline().decode().strip()
        if line != "ready":
            raise RuntimeError(f"link relay did not start (see {self._relay_log.name})")
        for s in SITES:
            self._configure(s)
        self._ctl = Control(self.control_path)
        return self

    def _configure(self, s):
        other = "rem" if s == "op" else "op"
        cmds = [
            ["ip", "link", "set", "lo", "up"],
            ["ip", "link", "set", TAP, "address", MAC[s]],
            ["ip", "link", "set", TAP, "multicast", "on"],
            # frames wait here until the relay reads them: room for ~10 s at 1000/s
            ["ip", "link", "set", TAP, "txqueuelen", "10000"],
            ["sysctl", "-q", "-w", f"net.ipv6.conf.{TAP}.disable_ipv6=1"],
            ["ip", "link", "set", TAP, "up"],
            ["ip", "addr", "add", f"{ADDR[s]}/24", "dev", TAP],
            ["ip", "route", "add", "224.0.0.0/4", "dev", TAP],
            ["ip", "neigh", "replace", ADDR[other], "lladdr", MAC[other], "dev", TAP,
             "nud", "permanent"],
        ]
        for c in cmds:
            r = subprocess.run(self.argv(s, c), capture_output=True, text=True)
            if r.returncode != 0:
                raise RuntimeError(f"link: {' '.join(c)} in {self.names[s]}: {r.stderr.strip()}")

    def close(self):
        if self._ctl is not None:
            try:
                self._ctl.close()
            except OSError:
                pass
            self._ctl = None
        if self.relay is not None:
            if self.relay.poll() is None:
                self.relay.terminate()
                try:
                    self.relay.wait(5)
                except subprocess.TimeoutExpired:
                    self.relay.kill()
                    self.relay.wait(5)
            self.relay.stdout.close()
            self._relay_log.close()
            self.relay = None
        for p in self.holders.values():
            if p.poll() is None:
                p.terminate()
                p.wait(5)
        self.holders = {}

    # ------------------------------------------------------------ sites
    def ns_path(self, site):
        return f"/proc/{self.holders[site].pid}/ns/net"

    def argv(self, site, argv):
        """`argv` run in `site`'s network namespace."""
        return ["nsenter", f"--net={self.ns_path(site)}", "--"] + [str(a) for a in argv]

    def run(self, site, argv, **kw):
        return subprocess.run(self.argv(site, argv), **kw)

    def popen(self, site, argv, **kw):
        kw.setdefault("preexec_fn", _die_with_parent)
        return subprocess.Popen(self.argv(site, argv), **kw)

    def address(self, site):
        return ADDR[site]

    # ------------------------------------------------------------ control
    @property
    def ctl(self):
        return self._ctl

    def set(self, direction="both", **settings):
        return self._ctl.set(direction, **settings)

    def profile(self, name_or_dict):
        return self._ctl.profile(name_or_dict)

    def cut(self, direction="both"):
        return self._ctl.cut(direction)

    def restore(self, direction="both"):
        return self._ctl.restore(direction)

    def stats(self):
        return self._ctl.stats()

    def reset(self):
        return self._ctl.reset()
