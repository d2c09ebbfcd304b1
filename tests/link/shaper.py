"""One direction of the emulated link, pure (no sockets, no clock of its own).

A frame that enters a `Direction` at time `now` goes through, in this order:

0. **multicast filter** — with `mcast_ports` a list, a UDP datagram to a multicast
   address passes only if its destination port is in it (e.g. only DDS discovery,
   SPDP on 7400 + 250·domain); everything else is forwarded.
1. **up/down** — while the direction is down (cut) every frame is dropped at once;
   cutting also drops every frame queued or in flight at that moment.
2. **token bucket** (`rate` bit/s, `bucket` bytes) with a bounded FIFO queue in front
   of it (`queue_bytes`, `queue_frames`): a frame that does not fit in the queue is
   dropped (tail drop). A frame leaves the queue when the bucket holds its size in
   tokens. `rate` 0 means unlimited (no queue). Frame size = Ethernet frame as read
   from the TAP (14-byte header + IP packet; no preamble, FCS or inter-frame gap).
3. **loss** — Bernoulli (`loss`, probability per frame) or, when `ge` is set,
   Gilbert–Elliott: a two-state Markov chain stepped once per frame, P(good→bad) =
   `ge.p`, P(bad→good) = `ge.r`, loss probability `ge.good` in the good state and
   `ge.bad` in the bad one (mean loss p·bad/(p+r) + r·good/(p+r), mean bad-burst
   length 1/r frames). Loss is applied after the bucket: a lost frame used link
   capacity, as on a radio link.
4. **delay line** — `delay` s plus jitter, uniform in [−`jitter`, +`jitter`]
   (`jitter_dist` "uniform") or normal with standard deviation `jitter` ("normal"),
   never below 0. With `reorder` false (the default) frames stay in FIFO order: a
   frame is never released before the one ahead of it (its delay is then
   max(own draw, previous frame's release)), as on a real modem whose jitter comes
   from queueing; with `reorder` true each frame keeps its own draw and may overtake.

Randomness: one `random.Random` stream per direction and purpose (loss, jitter),
seeded from (seed, direction name, purpose), so a run is reproducible and changing
the jitter does not change which frames are lost.
"""

import heapq
import math
import random
from collections import deque

DEFAULTS = {
    "up": True,
    "delay": 0.0,  # s
    "jitter": 0.0,  # s
    "jitter_dist": "uniform",  # uniform | normal
    "reorder": False,
    "loss": 0.0,  # Bernoulli, per frame
    "ge": None,  # {"p": ..., "r": ..., "good": 0.0, "bad": 1.0}
    "rate": 0,  # bit/s, 0 = unlimited
    "bucket": 3028,  # bytes (two full frames)
    "queue_bytes": 65536,  # bytes waiting for tokens at most
    "queue_frames": 1000,  # frames waiting for tokens at most
    "mcast_ports": None,  # None: every multicast frame passes; [ports]: only UDP to these
}
MIN_BUCKET = 1600  # a bucket must hold a full frame (MTU 1500 + header)
EPS = 1e-3  # bytes: rounding of the token count must not stall the queue

COUNTERS = ("in_frames", "in_bytes", "out_frames", "out_bytes", "drop_filter_frames",
            "drop_filter_bytes", "drop_cut_frames",
            "drop_cut_bytes", "drop_loss_frames", "drop_loss_bytes", "drop_queue_frames",
            "drop_queue_bytes")


def validate(cfg):
    """Raise ValueError naming the key if a setting is out of range."""
    for key in cfg:
        if key not in DEFAULTS:
            raise ValueError(f"unknown setting {key!r}")
    for key in ("delay", "jitter", "rate", "loss"):
        if key in cfg and not (isinstance(cfg[key], (int, float)) and cfg[key] >= 0
                               and math.isfinite(cfg[key])):
            raise ValueError(f"{key} must be a finite number >= 0")
    if "loss" in cfg and cfg["loss"] > 1:
        raise ValueError("loss must be in [0, 1]")
    for key in ("bucket", "queue_bytes", "queue_frames"):
        if key in cfg and not (isinstance(cfg[key], int) and cfg[key] >= 1):
            raise ValueError(f"{key} must be an integer >= 1")
    mp = cfg.get("mcast_ports")
    if mp is not None and not (isinstance(mp, list) and all(isinstance(x, int) for x in mp)):
        raise ValueError("mcast_ports must be null or a list of UDP ports")
    if "jitter_dist" in cfg and cfg["jitter_dist"] not in ("uniform", "normal"):
        raise ValueError("jitter_dist must be uniform or normal")
    if cfg.get("ge") is not None:
        ge = cfg["ge"]
        if not isinstance(ge, dict) or not {"p", "r"} <= set(ge) or \
                not set(ge) <= {"p", "r", "good", "bad"}:
            raise ValueError("ge must be {p, r[, good, bad]}")
        for k, v in ge.items():
            if not (isinstance(v, (int, float)) and 0 <= v <= 1):
                raise ValueError(f"ge.{k} must be in [0, 1]")


class Direction:
    """The shaping pipeline of one direction (see the module docstring)."""

    def __init__(self, name, seed=0, **cfg):
        self.name = name
        self.cfg = dict(DEFAULTS)
        self.rng_loss = random.Random(f"{seed}/{name}/loss")
        self.rng_jitter = random.Random(f"{seed}/{name}/jitter")
        self.ge_bad = False
        self.queue = deque()  # (frame, enqueued_at)
        self.q_bytes = 0
        self.tokens = 0.0
        self.t_tokens = None
        self.line = []  # heap of (due, seq, frame)
        self.seq = 0
        self.last_due = 0.0
        self.reset_counters()
        self.set(**cfg)

    # ------------------------------------------------------------ settings
    def set(self, now=None, **cfg):
        validate(cfg)
        if "bucket" in cfg:
            cfg["bucket"] = max(cfg["bucket"], MIN_BUCKET)
        if "rate" in cfg and now is not None:
            self._refill(now)
        was_up = self.cfg["up"]
        self.cfg.update(cfg)
        if self.cfg["ge"] is not None:
            self.cfg["ge"] = {"good": 0.0, "bad": 1.0, **self.cfg["ge"]}
        if self.t_tokens is None:
            self.tokens = float(self.cfg["bucket"])
        self.tokens = min(self.tokens, float(self.cfg["bucket"]))
        if was_up and not self.cfg["up"]:
            self._flush()
        return dict(self.cfg)

    def _flush(self):
        for frame, _ in self.queue:
            self._count("drop_cut", len(frame))
        for _, _, frame in self.line:
            self._count("drop_cut", len(frame))
        self.queue.clear()
        self.q_bytes = 0
        self.line = []

    # ------------------------------------------------------------ counters
    def reset_counters(self):
        self.c = {k: 0 for k in COUNTERS}
        self.q_max_frames = 0
        self.q_max_bytes = 0
        self.last_out = None  # time of the last frame delivered

    def _count(self, what, nbytes):
        self.c[what + "_frames"] += 1
        self.c[what + "_bytes"] += nbytes

    def stats(self):
        return {**self.c, "queue_frames": len(self.queue), "queue_bytes": self.q_bytes,
                "queue_max_frames": self.q_max_frames, "queue_max_bytes": self.q_max_bytes,
                "in_flight": len(self.line), "ge_bad": self.ge_bad, "last_out": self.last_out}

    # ------------------------------------------------------------ pipeline
    def push(self, frame, now, key=None):
        """A frame entered this direction at `now` (`key`: `relay.classify(frame)`,
        for the multicast filter)."""
        self._count("in", len(frame))
        mp = self.cfg["mcast_ports"]
        if mp is not None and key is not None and key.startswith("m") and \
                int(key[1:]) not in mp:
            self._count("drop_filter", len(frame))
            return
        if not self.cfg["up"]:
            self._count("drop_cut", len(frame))
            return
        if self.cfg["rate"] <= 0:
            self._transmit(frame, now)
            return
        if (self.q_bytes + len(frame) > self.cfg["queue_bytes"]
                or len(self.queue) + 1 > self.cfg["queue_frames"]):
            self._count("drop_queue", len(frame))
            return
        self.queue.append((frame, now))
        self.q_bytes += len(frame)
        self.q_max_frames = max(self.q_max_frames, len(self.queue))
        self.q_max_bytes = max(self.q_max_bytes, self.q_bytes)
        self._serve(now)

    def _refill(self, now):
        if self.t_tokens is not None and self.cfg["rate"] > 0:
            self.tokens = min(float(self.cfg["bucket"]),
                              self.tokens + (now - self.t_tokens) * self.cfg["rate"] / 8.0)
        self.t_tokens = now

    def _serve(self, now):
        """Move frames from the queue through the bucket while tokens allow."""
        if self.cfg["rate"] <= 0:
            while self.queue:  # the rate limit was lifted: send what waits
                frame, _ = self.queue.popleft()
                self.q_bytes -= len(frame)
                self._transmit(frame, now)
            self.t_tokens = now
            return
        self._refill(now)
        while self.queue and self.tokens + EPS >= len(self.queue[0][0]):
            frame, _ = self.queue.popleft()
            self.q_bytes -= len(frame)
            self.tokens -= len(frame)
            self._transmit(frame, now)

    def _lost(self):
        ge = self.cfg["ge"]
        if ge is not None:
            u = self.rng_loss.random()
            if self.ge_bad:
                self.ge_bad = not (u < ge["r"])
            else:
                self.ge_bad = u < ge["p"]
            p = ge["bad"] if self.ge_bad else ge["good"]
            return self.rng_loss.random() < p
        p = self.cfg["loss"]
        return p > 0 and self.rng_loss.random() < p

    def _transmit(self, frame, now):
        if self._lost():
            self._count("drop_loss", len(frame))
            return
        j = self.cfg["jitter"]
        d = self.cfg["delay"]
        if j > 0:
            if self.cfg["jitter_dist"] == "normal":
                d += self.rng_jitter.gauss(0.0, j)
            else:
                d += self.rng_jitter.uniform(-j, j)
        due = now + max(0.0, d)
        if not self.cfg["reorder"]:
            due = max(due, self.last_due)
        self.last_due = due
        self.seq += 1
        heapq.heappush(self.line, (due, self.seq, frame))

    def due(self, now):
        """Frames whose time has come (to be written to the far TAP), in order."""
        self._serve(now)
        out = []
        while self.line and self.line[0][0] <= now:
            _, _, frame = heapq.heappop(self.line)
            self._count("out", len(frame))
            self.last_out = now
            out.append(frame)
        return out

    def next_event(self, now):
        """When this direction next needs attention (None: only on a new frame)."""
        times = []
        if self.line:
            times.append(self.line[0][0])
        if self.queue and self.cfg["rate"] > 0:
            need = len(self.queue[0][0]) - self.tokens
            t0 = now if self.t_tokens is None else self.t_tokens
            times.append(t0 + max(0.0, need + EPS) * 8.0 / self.cfg["rate"])
        return min(times) if times else None
