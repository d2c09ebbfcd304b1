"""Plays demonstrations to the operator side, the two ways a user gives them.

1. **Kinesthetic** (`Demonstrator.play`): a person moves Baxter's left arm. Here the
   arm is the simulator's, so position commands are streamed along the trajectory to
   `/robot/limb/left/joint_command` (baxter_core_msgs/JointCommand, POSITION_MODE,
   reliable volatile) in real time, and the start and end of the demonstration are
   marked on `/operator/recording` (std_msgs/Bool true / false). `move_to` brings the
   arm to a start pose beforehand, outside the recording.
2. **`ros2 topic pub`** (`Demonstrator.publish_trajectory`): the whole demonstration
   as ONE trajectory_msgs/JointTrajectory on `/operator/demonstration` (joint names
   `left_s0 ... left_w2`, positions and `time_from_start` per point), from a fresh
   writer with the QoS of `ros2 topic pub` on Humble (reliable, transient-local,
   depth 1; the default) or Jazzy (reliable, volatile, depth 10), optionally repeated
   like `ros2 topic pub -t 3` users do: same stamp, same content.

    python -m world.demonstrator --domain 5 --seed 1                 # kinesthetic
    python -m world.demonstrator --domain 5 --demos d.json --mode topic-pub --repeat 3
"""

import argparse
import logging
import time

import numpy as np
from cyclonedds.util import duration

from . import hotstab
from . import kinematics as kin
from . import ros_types as rt
from .waiting import ShareClock

log = logging.getLogger("world.demonstrator")

COMMAND_TOPIC = "/robot/limb/left/joint_command"
RECORDING_TOPIC = "/operator/recording"
DEMONSTRATION_TOPIC = "/operator/demonstration"
STATE_TOPIC = "/robot/joint_states"
ACK_TIMEOUT_S = 30.0  # wall: a reader that is there acknowledges well within it


def wait_matched(writer, timeout):
    """Wait up to `timeout` s of the fair-share clock (world.waiting) until `writer`
    has a matched reader; True if it has."""
    clock = ShareClock()
    while not writer.get_matched_subscriptions():
        if clock.elapsed() >= timeout:
            return False
        time.sleep(0.01)
    return True


def trajectory_message(q, dt, stamp=None, with_velocities=False):
    """A JointTrajectory of the left arm: point i at `q[i]`, time_from_start i*dt."""
    q = np.asarray(q, dtype=float)
    vel = np.gradient(q, dt, axis=0) if with_velocities and len(q) > 1 else None
    points = [rt.JointTrajectoryPoint(
        positions=row.tolist(),
        velocities=[] if vel is None else vel[i].tolist(),
        time_from_start=rt.duration_from_sec(i * dt),
    ) for i, row in enumerate(q)]
    return rt.JointTrajectory(
        header=rt.Header(stamp=stamp or rt.now_stamp(), frame_id=""),
        joint_names=kin.joint_names("left"), points=points)


class Demonstrator:
    """A user giving demonstrations on a DDS domain; `start()` before use."""

    def __init__(self, domain_id, match_timeout=5.0):
        self.domain_id = domain_id
        self.match_timeout = match_timeout
        self.names = kin.joint_names("left")
        self.marks = []  # (monotonic ns, True/False) of every recording mark sent
        self._waited = set()  # writers already waited for (wait once, not every time)

    def start(self):
        self._dp = rt.participant(self.domain_id)
        self._command = rt.writer(self._dp, COMMAND_TOPIC, rt.JointCommand)
        self._recording = rt.writer(self._dp, RECORDING_TOPIC, rt.Bool)
        self._states = rt.reader(self._dp, STATE_TOPIC, rt.JointState)
        return self

    def stop(self):
        rt.close(getattr(self, "_dp", None))
        self._dp = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    def _wait_once(self, writer, topic):
        if topic in self._waited:
            return
        self._waited.add(topic)
        if not wait_matched(writer, self.match_timeout):
            log.warning("nobody subscribes to %s yet; sending anyway", topic)

    # ------------------------------------------------------------- kinesthetic
    def command(self, q):
        """Send one position command for the left arm."""
        self._command.write(rt.JointCommand(mode=rt.JointCommand.POSITION_MODE,
                                            command=[float(v) for v in q],
                                            names=self.names))

    def mark(self, recording):
        """Publish a recording mark (std_msgs/Bool)."""
        self._recording.write(rt.Bool(data=bool(recording)))
        self.marks.append((time.monotonic_ns(), bool(recording)))

    def stream(self, q, dt, rate_hz=None):
        """Stream position commands along `q` (N x 7, every `dt` s) in real time, at
        `rate_hz` (default 1/dt), interpolating linearly between samples."""
        q = np.asarray(q, dtype=float)
        self._wait_once(self._command, COMMAND_TOPIC)
        period = 1.0 / rate_hz if rate_hz else dt
        total = (len(q) - 1) * dt
        t0 = time.monotonic()
        k = 0
        while True:
            t = min(k * period, total)
            x = t / dt
            i = min(int(x), len(q) - 2) if len(q) > 1 else 0
            frac = x - i if len(q) > 1 else 0.0
            self.command(q[i] if len(q) == 1 else (1 - frac) * q[i] + frac * q[i + 1])
            if t >= total:
                return
            k += 1
            delay = t0 + k * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            else:  # late (loaded machine): keep to real time, skip what is past
                k = max(k, int((time.monotonic() - t0) / period))

    def current(self, timeout=2.0):
        """The left arm's joints from the latest `/robot/joint_states` (looked up by
        name), waiting up to `timeout` s; None if nothing arrived."""
        deadline = time.monotonic() + timeout
        latest = None
        while True:
            samples = rt.take(self._states)
            if samples:
                latest = samples[-1]
            elif latest is not None or time.monotonic() >= deadline:
                break
            else:
                time.sleep(0.01)
        if latest is None:
            return None
        index = {n: i for i, n in enumerate(latest.name)}
        if not all(n in index for n in self.names):
            return None
        return np.array([latest.position[index[n]] for n in self.names])

    def move_to(self, q, duration_s=1.5, dt=0.01):
        """Bring the arm from where it is to `q` smoothly (minimum jerk), outside any
        recording. Without joint states it commands `q` directly."""
        q = np.asarray(q, dtype=float)
        start = self.current()
        if start is None:
            start = q
        n = max(1, int(round(duration_s / dt)))
        tau = np.arange(n + 1) / n
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)
        self.stream(start + s[:, None] * (q - start), dt)

    def play(self, q, dt, rate_hz=None, settle=0.2):
        """One kinesthetic demonstration: mark true, stream `q`, wait `settle` s for
        the arm to arrive, mark false."""
        self._wait_once(self._recording, RECORDING_TOPIC)
        self.mark(True)
        self.stream(q, dt, rate_hz)
        time.sleep(settle)
        self.mark(False)

    def play_all(self, demos, dt, pause=1.0, move_s=1.5, rate_hz=None):
        """Move to each demonstration's start, pause, play it, pause."""
        for q in demos:
            q = np.asarray(q, dtype=float)
            self.move_to(q[0], move_s, dt)
            time.sleep(pause)
            self.play(q, dt, rate_hz)
            time.sleep(pause)

    # ------------------------------------------------------------ ros2 topic pub
    def publish_trajectory(self, q, dt, repeat=1, repeat_rate_hz=10.0, qos="humble",
                           linger=1.0, stamp=None, with_velocities=False, ack_each=False):
        """Publish `q` as one JointTrajectory, `repeat` times (same message), from a
        new writer that is deleted after `linger` s, like a `ros2 topic pub` run.
        Waits up to `match_timeout` s for a subscriber first. Returns the message.

        With Humble's QoS (depth 1) a copy the subscriber has not acknowledged yet is
        replaced by the next one, so a subscriber that matches late sees one copy, not
        `repeat`. `ack_each` waits for each copy's acknowledgement before the next, for
        callers that must know every copy arrived."""
        profile = {"humble": rt.humble_topic_pub, "jazzy": rt.jazzy_topic_pub}[qos]()
        msg = trajectory_message(q, dt, stamp, with_velocities)
        w = rt.writer(self._dp, DEMONSTRATION_TOPIC, rt.JointTrajectory, profile)
        try:
            if not wait_matched(w, self.match_timeout):
                log.warning("no subscriber on %s; publishing anyway", DEMONSTRATION_TOPIC)
            for i in range(repeat):
                if i:
                    time.sleep(1.0 / repeat_rate_hz)
                w.write(msg)
                if ack_each and i + 1 < repeat and not acked(w, ACK_TIMEOUT_S):
                    raise TimeoutError(f"copy {i + 1} of {repeat} on {DEMONSTRATION_TOPIC} "
                                       f"not acknowledged within {ACK_TIMEOUT_S} s")
            acked(w, linger)
            time.sleep(min(linger, 0.1))
        finally:
            rt.close(w)
        return msg


def acked(writer, timeout_s) -> bool:
    """Wait up to `timeout_s` for every matched reader to acknowledge what `writer`
    wrote; False if one did not."""
    try:
        return bool(writer.wait_for_acks(duration(seconds=timeout_s)))
    except AttributeError:
        # cyclonedds-python 11.0.1 raises AttributeError instead of a timeout
        # (Exception.DDS_RETCODE_TIMEOUT is missing) when a matched reader never
        # acknowledges, e.g. one killed with -9. The message was sent.
        return False


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m world.demonstrator", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--domain", type=int, default=0)
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--demos", help="an `hsmm learn` demonstrations file")
    src.add_argument("--seed", type=int, help="generate hot-stab demonstrations")
    parser.add_argument("--mode", choices=["stream", "topic-pub"], default="stream")
    parser.add_argument("--rate", type=float, help="stream: command rate (default 1/dt)")
    parser.add_argument("--pause", type=float, default=1.0, help="seconds between demos")
    parser.add_argument("--qos", choices=["humble", "jazzy"], default="humble",
                        help="topic-pub: publisher QoS")
    parser.add_argument("--repeat", type=int, default=1, help="topic-pub: like -t N")
    parser.add_argument("--repeat-rate", type=float, default=10.0, help="topic-pub: like -r")
    parser.add_argument("--with-velocities", action="store_true",
                        help="topic-pub: fill velocities as well as positions")
    parser.add_argument("--ack-each", action="store_true",
                        help="topic-pub: wait for each copy's acknowledgement before the next")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(name)s: %(message)s")

    if args.demos:
        dt, names, demos = hotstab.read_demonstrations(args.demos)
        if names != kin.joint_names("left"):
            raise SystemExit(f"expected dimension_names {kin.joint_names('left')}")
    else:
        gen = hotstab.generate(args.seed)
        dt, demos = gen[0].dt, [d.q for d in gen]
    with Demonstrator(args.domain) as demo:
        for i, q in enumerate(demos):
            log.info("demonstration %d/%d (%d samples)", i + 1, len(demos), len(q))
            if args.mode == "stream":
                demo.play_all([q], dt, pause=args.pause, rate_hz=args.rate)
            else:
                demo.publish_trajectory(q, dt, args.repeat, args.repeat_rate, args.qos,
                                        with_velocities=args.with_velocities,
                                        ack_each=args.ack_each)
                time.sleep(args.pause)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
