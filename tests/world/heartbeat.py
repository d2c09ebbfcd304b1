"""The operator's heartbeat, as a test peer: `std_msgs/Header` on `/teleop/heartbeat`.

Publishes at a rate (stamp = now, frame_id configurable; reliable, volatile) and can
be switched off and on, or made to flap (off and on at a frequency for a time), to
test the remote node's watchdog. Every switch is logged with the monotonic clock
(`CLOCK_MONOTONIC`, the clock Rust's `Instant` reads, so times compare across
processes) and the time of the last heartbeat sent before it, so tests can measure
detection latencies.

Switch log (`Heartbeat.switches`, or JSON lines with `--log FILE`):

    {"state": "on" | "off", "mono_ns", "wall_ns", "last_sent_mono_ns", "sent"}

`last_sent_mono_ns` is null before the first heartbeat; `sent` counts heartbeats
published so far.

    python -m world.heartbeat --domain 5 --rate 20 --schedule on:3,off:2,flap:2:4,on:1
"""

import argparse
import collections
import json
import logging
import signal
import threading
import time

from . import ros_types as rt

log = logging.getLogger("world.heartbeat")

TOPIC = "/teleop/heartbeat"


class Heartbeat:
    """Publishes heartbeats from a thread; `pause()`, `resume()`, `flap()` switch it."""

    def __init__(self, domain_id, rate_hz=20.0, frame_id="operator", topic=TOPIC,
                 log_path=None):
        if rate_hz <= 0:
            raise ValueError("rate_hz must be positive")
        self.domain_id = domain_id
        self.period = 1.0 / rate_hz
        self.frame_id = frame_id
        self.topic = topic
        self.switches = []
        self.sent = 0
        self.last_sent_mono_ns = None
        # When each heartbeat was sent (monotonic ns; the last 100 000): a test
        # tells a sender starved by the machine from a deliberate switch off.
        self.sent_mono_ns = collections.deque(maxlen=100_000)
        self._log_path = log_path
        self._file = None
        self._on = False
        self._cond = threading.Condition()
        self._closing = False
        self._thread = None
        self._flapper = None
        self._flap_stop = threading.Event()

    @property
    def on(self):
        """Whether heartbeats are being sent."""
        return self._on

    def start(self, on=True):
        """Open DDS and start the publishing thread (sending if `on`)."""
        self._dp = rt.participant(self.domain_id)
        self._writer = rt.writer(self._dp, self.topic, rt.Header)
        if self._log_path:
            self._file = open(self._log_path, "w", encoding="utf-8")
        self._thread = threading.Thread(target=self._run, name="heartbeat", daemon=True)
        self._thread.start()
        self._switch(on)
        return self

    def stop(self):
        """Stop sending for good and leave the DDS domain."""
        self._flap_stop.set()
        if self._flapper is not None:
            self._flapper.join(timeout=5)
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None
        if self._file is not None:
            self._file.close()
            self._file = None
        rt.close(getattr(self, "_dp", None))
        self._dp = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def pause(self):
        """Stop sending (a link loss, as the remote sees it)."""
        self._switch(False)

    def resume(self):
        """Start sending again; the first heartbeat goes out at once."""
        self._switch(True)

    def flap(self, frequency_hz, duration_s, block=False, end_on=True):
        """Switch off and on `frequency_hz` times a second (half a period each) for
        `duration_s` seconds, starting with off; then stay on (or off if not
        `end_on`). Runs in its own thread unless `block`."""
        half = 0.5 / frequency_hz

        def run():
            t0 = time.monotonic()
            k = 0
            while not self._flap_stop.is_set():
                due = t0 + k * half
                if due >= t0 + duration_s:
                    break
                if self._flap_stop.wait(max(0.0, due - time.monotonic())):
                    return
                self._switch(k % 2 == 1)
                k += 1
            self._flap_stop.wait(max(0.0, t0 + duration_s - time.monotonic()))
            self._switch(end_on)

        self._flap_stop.clear()
        if block:
            run()
        else:
            self._flapper = threading.Thread(target=run, name="heartbeat-flap", daemon=True)
            self._flapper.start()

    def wait_flap(self, timeout=None):
        """Wait for a non-blocking `flap` to finish."""
        if self._flapper is not None:
            self._flapper.join(timeout)

    def longest_gap_while_on(self, since_ns=0):
        """The longest time between two heartbeats sent after `since_ns` with no
        switch between them (ns; 0 if none): how long the sender was starved while
        it should have been sending (its period is the floor)."""
        with self._cond:
            sent = [t for t in self.sent_mono_ns if t >= since_ns]
            switches = [s["mono_ns"] for s in self.switches]
        longest, j = 0, 0
        for a, b in zip(sent, sent[1:]):
            while j < len(switches) and switches[j] <= a:
                j += 1
            if j < len(switches) and switches[j] < b:
                continue  # a deliberate switch between them
            longest = max(longest, b - a)
        return longest

    def _switch(self, on):
        with self._cond:
            if on == self._on and self.switches:
                return
            self._on = on
            entry = {"state": "on" if on else "off", "mono_ns": time.monotonic_ns(),
                     "wall_ns": time.time_ns(),
                     "last_sent_mono_ns": self.last_sent_mono_ns, "sent": self.sent}
            self.switches.append(entry)
            if self._file is not None:
                self._file.write(json.dumps(entry) + "\n")
                self._file.flush()
            self._cond.notify_all()
        log.info("heartbeat %s", entry["state"])

    def _run(self):
        next_t = time.monotonic()
        with self._cond:
            while not self._closing:
                if not self._on:
                    self._cond.wait()
                    next_t = time.monotonic()
                    continue
                now = time.monotonic()
                if now < next_t:
                    self._cond.wait(next_t - now)
                    continue
                self._writer.write(rt.Header(stamp=rt.now_stamp(), frame_id=self.frame_id))
                self.sent += 1
                self.last_sent_mono_ns = time.monotonic_ns()
                self.sent_mono_ns.append(self.last_sent_mono_ns)
                next_t = max(next_t + self.period, now)


def parse_schedule(text):
    """`"on:3,off:2,flap:2:4"` -> [("on", 3.0), ("off", 2.0), ("flap", 2.0, 4.0)]."""
    steps = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        parts = item.split(":")
        try:
            if parts[0] in ("on", "off") and len(parts) == 2:
                steps.append((parts[0], float(parts[1])))
            elif parts[0] == "flap" and len(parts) == 3:
                steps.append(("flap", float(parts[1]), float(parts[2])))
            else:
                raise ValueError
        except ValueError:
            raise SystemExit(f"bad schedule step {item!r}: use on:S, off:S or flap:HZ:S")
    return steps


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m world.heartbeat", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--domain", type=int, default=0)
    parser.add_argument("--rate", type=float, default=20.0, help="heartbeats per second")
    parser.add_argument("--frame-id", default="operator")
    parser.add_argument("--topic", default=TOPIC)
    parser.add_argument("--schedule", default="",
                        help="comma list of on:S, off:S, flap:HZ:S run from the start; "
                             "the last state is kept afterwards")
    parser.add_argument("--log", help="write the switch log (JSON lines) here")
    parser.add_argument("--duration", type=float, help="exit after this many seconds")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")
    steps = parse_schedule(args.schedule)

    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    hb = Heartbeat(args.domain, args.rate, args.frame_id, args.topic, args.log)
    t_end = None if args.duration is None else time.monotonic() + args.duration
    hb.start(on=not steps or steps[0][0] == "on")
    for step in steps:
        if stop.is_set():
            break
        if step[0] == "flap":
            hb.flap(step[1], step[2])
            wait = step[2]
        else:
            hb.resume() if step[0] == "on" else hb.pause()
            wait = step[1]
        if t_end is not None:
            wait = min(wait, max(0.0, t_end - time.monotonic()))
        if stop.wait(wait):
            break
        hb.wait_flap()
    stop.wait(None if t_end is None else max(0.0, t_end - time.monotonic()))
    hb.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
