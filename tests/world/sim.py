"""A Baxter simulator on Cyclone DDS, behaving like the ROS 2 `baxter_simple_sim`.

It publishes `/robot/joint_states` (sensor_msgs/JointState: `left_s0 ... left_w2`,
`right_s0 ... right_w2`, `head_pan`; position and velocity filled, effort empty; ROS
default QoS) once per step, and takes `/robot/limb/{left,right}/joint_command`
(baxter_core_msgs/JointCommand, reliable, volatile). Every step, per commanded joint:

    vel = clamp(mode == VELOCITY_MODE ? cmd : (cmd - pos) / dt, ±vel_max)
    pos = clamp(pos + vel * dt, joint limits)

Any mode other than VELOCITY_MODE is treated as position. Each joint holds its last
command forever. A malformed command (names/command length mismatch, a name not of
that arm or repeated, a NaN or infinite value) is ignored as a whole with a warning.
The published velocity is the one actually achieved in the step (after the joint
limit clamp). Physics advances a fixed `dt = 1 / rate` per step, whatever the wall
clock does; the loop is paced to real time.

Sensors (issue 19, `--sensor SIDE SIGMA BITS`, `sensors={side: (sigma, bits)}`): the
*published* positions of that arm carry white Gaussian noise of σ = SIGMA rad and,
if BITS > 0, the encoder's quantisation to 2π/2^BITS (`world.sensors.observe`, seeded
by `--sensor-seed`). The physics, the commands and the record stay the true, clean
state (the record is the ground truth); the published velocity stays the achieved one
(a driver's filtered velocity is not modelled).

Record (`--record FILE`, JSON lines, one object per line):

    {"kind": "meta", "rate_hz", "dt", "joints": {"left": [...], "right": [...]},
     "start": {"left": [7], "right": [7]}}
    {"kind": "state", "step", "t", "wall", "mono_ns",
     "left": {"position": [7], "velocity": [7]}, "right": {...}}
                                            # after every step; t = step * dt
    {"kind": "command", "step", "t", "wall", "mono_ns", "side", "mode", "names", "command",
     "accepted", "reason"}                  # every command received, before the step;
                                            # non-finite values are written as null

`--stamp-offset-file FILE`: a number of seconds read from FILE 10 times a second
(missing or empty: 0) is added to the joint states' stamps — a step of the clock
forward or back (the chaos campaign's `clock_step`); the record keeps the true
clocks.

`wall` is seconds since start on the monotonic clock, `mono_ns` that clock itself
(CLOCK_MONOTONIC, as Rust's `Instant`, so it compares across processes). In-process,
the same records are in `BaxterSim.history` and `BaxterSim.commands`.

    python -m world.sim --domain 5 --rate 100 --record sim.jsonl [--duration 10]
    python -m world.sim --domain 5 --sensor left 0.001 14 --sensor right 0.001 0
"""

import argparse
import json
import logging
import math
import signal
import threading
import time
from pathlib import Path

import numpy as np

from . import kinematics as kin
from . import ros_types as rt
from . import sensors as sn

log = logging.getLogger("world.sim")

STATE_TOPIC = "/robot/joint_states"
COMMAND_TOPIC = "/robot/limb/{side}/joint_command"


class Arm:
    """One simulated arm: joint positions, velocities and the held commands (pure)."""

    def __init__(self, side, start):
        self.side = side
        self.names = kin.joint_names(side)
        self.index = {n: i for i, n in enumerate(self.names)}
        self.position = kin.clamp(start)
        self.velocity = np.zeros(7)
        # Per joint: (mode, value) of the last command, None if never commanded.
        self.held = [None] * 7

    def check(self, cmd):
        """Why `cmd` (a JointCommand) is malformed for this arm, or '' if it is fine."""
        if len(cmd.names) != len(cmd.command):
            return f"{len(cmd.names)} names but {len(cmd.command)} commands"
        unknown = [n for n in cmd.names if n not in self.index]
        if unknown:
            return f"unknown joint names {unknown}"
        if len(set(cmd.names)) != len(cmd.names):
            return "repeated joint names"
        if not all(math.isfinite(v) for v in cmd.command):
            return "non-finite command value"
        return ""

    def apply(self, cmd):
        """Hold a checked command: the commanded joints keep it until the next one."""
        for name, value in zip(cmd.names, cmd.command):
            self.held[self.index[name]] = (int(cmd.mode), float(value))

    def step(self, dt):
        """Advance `dt` seconds (the baxter_simple_sim rule, see the module doc)."""
        before = self.position.copy()
        for i, held in enumerate(self.held):
            if held is None:
                continue
            mode, value = held
            if mode == rt.JointCommand.VELOCITY_MODE:
                vel = value
            else:
                vel = (value - self.position[i]) / dt
            vel = min(max(vel, -kin.VEL_MAX[i]), kin.VEL_MAX[i])
            self.position[i] = min(max(self.position[i] + vel * dt, kin.LOWER[i]),
                                   kin.UPPER[i])
        self.velocity = (self.position - before) / dt


class BaxterSim:
    """The simulator as an object: `start()` runs it in a thread, `stop()` ends it.

    `history` (states) and `commands` (received commands) fill while it runs, in the
    record format of the module doc; `record` names a JSON-lines file to write too.
    `scramble_names=True` publishes the joints in another fixed order (head_pan
    first, right arm before left, shuffled), to check that peers look joints up by
    name. `sensors={"left": (sigma, bits), ...}`: what that arm's published
    positions carry (see the module doc); `sensor_seed` seeds the noise.
    """

    def __init__(self, domain_id, rate_hz=100.0, left_start=None, right_start=None,
                 record=None, scramble_names=False, keep_history=True, sensors=None,
                 sensor_seed=0):
        if rate_hz <= 0:
            raise ValueError("rate_hz must be positive")
        self.sensors = check_sensors(sensors)
        self._sensor_rng = np.random.default_rng(sensor_seed)
        self.domain_id = domain_id
        self.dt = 1.0 / rate_hz
        self.rate_hz = rate_hz
        self.arms = {
            "left": Arm("left", kin.neutral("left") if left_start is None else left_start),
            "right": Arm("right", kin.neutral("right") if right_start is None
                         else right_start),
        }
        self.record_path = record
        self.keep_history = keep_history
        self.history = []
        self.commands = []
        self.step_count = 0
        self.names = self.arms["left"].names + self.arms["right"].names + ["head_pan"]
        self.order = list(range(len(self.names)))
        if scramble_names:
            self.order = [14, 10, 7, 12, 8, 13, 9, 11, 3, 0, 6, 1, 5, 2, 4]
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None
        self._file = None
        self._t0 = 0.0
        # added to the joint states' stamps (a step of the publisher's clock)
        self.stamp_offset_ns = 0

    # ------------------------------------------------------------- observation
    def positions(self, side):
        """Current joint positions of `side` (a copy)."""
        with self._lock:
            return self.arms[side].position.copy()

    def velocities(self, side):
        """Velocities of `side` in the last step (a copy)."""
        with self._lock:
            return self.arms[side].velocity.copy()

    # ------------------------------------------------------------------ running
    def start(self):
        """Open DDS on the domain and start stepping in a background thread."""
        self._dp = rt.participant(self.domain_id)
        self._state_writer = rt.writer(self._dp, STATE_TOPIC, rt.JointState)
        self._readers = {side: rt.reader(self._dp, COMMAND_TOPIC.format(side=side),
                                         rt.JointCommand) for side in self.arms}
        if self.record_path:
            self._file = open(self.record_path, "w", encoding="utf-8")
        self._t0 = time.monotonic()
        self._emit(self.history, {
            "kind": "meta", "rate_hz": self.rate_hz, "dt": self.dt,
            "joints": {s: a.names for s, a in self.arms.items()},
            "start": {s: a.position.tolist() for s, a in self.arms.items()},
            "sensors": {s: {"sigma": sg, "bits": b} for s, (sg, b) in self.sensors.items()},
        })
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="baxter-sim", daemon=True)
        self._thread.start()
        return self

    def stop(self):
        """Stop stepping, write out the record, and leave the DDS domain."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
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

    def _run(self):
        next_t = time.monotonic()
        while not self._stop.is_set():
            try:
                self._step_once()
            except Exception:  # keep the simulated robot alive, but say why
                log.exception("simulation step failed")
            next_t += self.dt
            delay = next_t - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)
            elif delay < -10 * self.dt:
                # far behind (loaded machine): no burst to catch up longer than a
                # ROS default reader's depth (10), which a burst would overflow
                next_t = time.monotonic()

    def _step_once(self):
        for side, rdr in self._readers.items():
            for cmd in rt.take(rdr):
                self._handle_command(side, cmd)
        with self._lock:
            for arm in self.arms.values():
                arm.step(self.dt)
            self.step_count += 1
            pos = np.concatenate([self.arms["left"].position,
                                  self.arms["right"].position, [0.0]])
            vel = np.concatenate([self.arms["left"].velocity,
                                  self.arms["right"].velocity, [0.0]])
        published = self.observed(pos)
        self._state_writer.write(rt.JointState(
            header=rt.Header(stamp=rt.stamp_from_ns(time.time_ns() + self.stamp_offset_ns),
                             frame_id=""),
            name=[self.names[i] for i in self.order],
            position=[float(published[i]) for i in self.order],
            velocity=[float(vel[i]) for i in self.order],
            effort=[],
        ))
        self._emit(self.history, {
            "kind": "state", "step": self.step_count, "t": self.step_count * self.dt,
            "wall": time.monotonic() - self._t0, "mono_ns": time.monotonic_ns(),
            "left": {"position": pos[:7].tolist(), "velocity": vel[:7].tolist()},
            "right": {"position": pos[7:14].tolist(), "velocity": vel[7:14].tolist()},
        })

    def observed(self, pos):
        """What the joint-state topic reports of the true positions `pos` (15: left,
        right, head): each arm with a sensor noised and quantised."""
        out = np.array(pos, dtype=float)
        for side, (sigma, bits) in self.sensors.items():
            lo = 0 if side == "left" else 7
            out[lo:lo + 7] = sn.observe(out[lo:lo + 7], self._sensor_rng, sigma=sigma,
                                        bits=bits or None)
        return out

    def _handle_command(self, side, cmd):
        arm = self.arms[side]
        reason = arm.check(cmd)
        if reason:
            log.warning("ignoring malformed %s joint command: %s", side, reason)
        else:
            with self._lock:
                arm.apply(cmd)
        self._emit(self.commands, {
            "kind": "command", "step": self.step_count, "t": self.step_count * self.dt,
            "wall": time.monotonic() - self._t0, "mono_ns": time.monotonic_ns(),
            "side": side, "mode": int(cmd.mode),
            "names": list(cmd.names),
            "command": [float(v) if math.isfinite(v) else None for v in cmd.command],
            "accepted": not reason, "reason": reason,
        })

    def _emit(self, memory, entry):
        if self.keep_history:
            memory.append(entry)
        if self._file is not None:
            self._file.write(json.dumps(entry) + "\n")


def check_sensors(sensors):
    """`{side: (sigma, bits)}` checked: sides "left"/"right", σ ≥ 0 finite (rad),
    bits a whole number 0 (none) or 1-32; a clear error otherwise."""
    out = {}
    for side, spec in (sensors or {}).items():
        if side not in ("left", "right"):
            raise ValueError(f"sensor side must be left or right, not {side!r}")
        try:
            sigma, bits = spec
        except (TypeError, ValueError):
            raise ValueError(f"sensor of the {side} arm must be (sigma, bits), not {spec!r}")
        try:
            sigma = float(sigma)
        except (TypeError, ValueError):
            sigma = math.nan
        if not math.isfinite(sigma) or sigma < 0:
            raise ValueError(f"sensor noise of the {side} arm must be a finite σ ≥ 0 rad, "
                             f"not {spec[0]!r}")
        try:
            nbits = float(bits)
        except (TypeError, ValueError):
            nbits = math.nan
        if not (math.isfinite(nbits) and nbits == int(nbits) and 0 <= nbits <= 32):
            raise ValueError(f"encoder bits of the {side} arm must be a whole number 0 "
                             f"(none) to 32, not {bits!r}")
        out[side] = (sigma, int(nbits))
    return out


def _pose(values):
    if values is None:
        return None
    if len(values) != 7:
        raise SystemExit("a start pose needs 7 joint angles (s0 s1 e0 e1 w0 w1 w2)")
    return np.array(values, dtype=float)


def read_offset_ns(path):
    """The stamp offset in `path`, ns: seconds as text; 0 when the file is missing or
    empty. Anything else is an error naming the file and what it held."""
    try:
        text = Path(path).read_text(encoding="utf-8").strip()
    except FileNotFoundError:
        return 0
    if not text:
        return 0
    try:
        seconds = float(text)
    except ValueError:
        raise ValueError(f"{path}: a stamp offset in seconds expected, got {text[:40]!r}") \
            from None
    if not np.isfinite(seconds):
        raise ValueError(f"{path}: the stamp offset must be finite, got {text[:40]!r}")
    return int(round(seconds * 1e9))


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m world.sim", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--domain", type=int, default=0, help="DDS domain (ROS_DOMAIN_ID)")
    parser.add_argument("--rate", type=float, default=100.0,
                        help="steps and joint_states per second (100 real, 20 simple_sim)")
    parser.add_argument("--record", help="write a JSON-lines record to this file")
    parser.add_argument("--left-start", type=float, nargs=7, metavar="Q",
                        help="left arm start pose (default neutral)")
    parser.add_argument("--right-start", type=float, nargs=7, metavar="Q",
                        help="right arm start pose (default mirrored neutral)")
    parser.add_argument("--scramble-names", action="store_true",
                        help="publish joint_states in a non-standard joint order")
    parser.add_argument("--sensor", nargs=3, action="append", default=[],
                        metavar=("SIDE", "SIGMA", "BITS"),
                        help="publish SIDE's positions with white noise of SIGMA rad and "
                             "BITS-bit quantisation (0: none); the record stays true")
    parser.add_argument("--sensor-seed", type=int, default=0, help="seed of the sensor noise")
    parser.add_argument("--duration", type=float, help="stop after this many seconds")
    parser.add_argument("--stamp-offset-file", metavar="FILE",
                        help="seconds read from FILE (10 Hz) added to the stamps")
    args = parser.parse_args(argv)
    try:
        sensors = check_sensors({side: (sigma, bits) for side, sigma, bits in args.sensor})
    except ValueError as e:
        parser.error(str(e))
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")

    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    sim = BaxterSim(args.domain, rate_hz=args.rate, left_start=_pose(args.left_start),
                    right_start=_pose(args.right_start), record=args.record,
                    scramble_names=args.scramble_names, keep_history=False,
                    sensors=sensors, sensor_seed=args.sensor_seed)
    sim.start()
    log.info("simulating Baxter on domain %d at %g Hz", args.domain, args.rate)
    if args.stamp_offset_file is None:
        stop.wait(args.duration)
    else:
        end = None if args.duration is None else time.monotonic() + args.duration
        while not stop.wait(0.1) and (end is None or time.monotonic() < end):
            sim.stamp_offset_ns = read_offset_ns(args.stamp_offset_file)
    sim.stop()
    log.info("stopped after %d steps", sim.step_count)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
