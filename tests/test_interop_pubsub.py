"""Live interop between ros2-client (Rust, `msgs` example binaries) and Cyclone DDS
(Python, the test world's ROS 2 types), over real DDS discovery and RTPS.

Every scenario runs in its own private network namespace holding only loopback
(`tests/isolated.sh`) and on its own domain id: pytest, outside, starts
`isolated.sh python <this file> <scenario> --domain N`; inside, this file runs the
Cyclone peer and starts the Rust binary (`interop_sub` / `interop_pub`) as a child.
Nothing here ever speaks DDS outside a namespace.

Checked, bit for bit (the CDR bytes each side sees):
* Cyclone publishes `JointState` with ROS 2's default QoS (reliable, volatile) and
  with the QoS of `ros2 topic pub` on Humble (reliable, transient-local, depth 1);
  a ros2-client subscriber with our `sensor`/default QoS receives it intact; the
  same for a `JointTrajectory` large enough to be fragmented.
* ros2-client publishes `HsmmModel` latched (reliable, transient-local, depth 1)
  with nobody listening; a Cyclone reader that joins 2 s later still gets it, and
  after several revisions gets the newest.
* ros2-client publishes `HsmmModel` reliable + volatile, `JointCommand` with the
  command QoS; Cyclone readers get them.
* A Cyclone latched writer and a late ros2-client latched reader (the remote node's
  side of `/hsmm/model`).

    .venv/bin/python -m pytest tests/test_interop_pubsub.py
"""

import argparse
import json
import os
import queue
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
EXAMPLES = TARGET / "debug" / "examples"
ISOLATED = HERE / "isolated.sh"

SCENARIOS = {}


def scenario(domain):
    """Registers a scenario, run in its own namespace on `domain`."""
    def register(fn):
        SCENARIOS[fn.__name__] = (fn, domain)
        return fn
    return register


# ---------------------------------------------------------- inside the namespace


class Rust:
    """A Rust example binary whose JSON-line events are collected on a thread."""

    def __init__(self, example, *args, stdin=False):
        cmd = [str(EXAMPLES / example), *map(str, args)]
        print("starting", " ".join(cmd), flush=True)
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True,
                                     stdin=subprocess.PIPE if stdin else subprocess.DEVNULL)
        self.events = queue.Queue()
        self.seen = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.events.put(json.loads(line))

    def expect(self, event, timeout=15.0):
        """The next event of kind `event` (earlier events of other kinds are kept)."""
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f"no {event!r} event within {timeout} s; seen {self.seen}")
            try:
                e = self.events.get(timeout=left)
            except queue.Empty:
                continue
            self.seen.append(e.get("event"))
            if e.get("event") == event:
                return e
            if e.get("event") in ("timeout", "error"):
                raise AssertionError(f"{event!r} expected, got {e}")

    def send(self, value: dict):
        self.proc.stdin.write(json.dumps(value) + "\n")
        self.proc.stdin.flush()

    def finish(self, timeout=15.0):
        """Waits for a normal exit; the exit code must be 0."""
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.stop()
            raise AssertionError(f"{self.proc.args[0]} did not exit")
        assert code == 0, f"{self.proc.args[0]} exited {code}"

    def stop(self):
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()


def wait_until(predicate, timeout, what):
    from world.waiting import ShareClock
    clock = ShareClock()  # `timeout` on the fair-share clock (world.waiting)
    while not predicate():
        if clock.elapsed() > timeout:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def as_json(obj):
    import dataclasses
    return dataclasses.asdict(obj)


def joint_states(n):
    from world import ros_types as rt
    from test_wire_conformance import EXTREME, baxter_names
    names = baxter_names()
    out = []
    for i in range(n):
        order = names[i % len(names):] + names[:i % len(names)]  # order is not fixed
        out.append(rt.JointState(
            header=rt.Header(stamp=rt.Time(sec=1_765_000_000 + i, nanosec=i), frame_id="base"),
            name=order,
            position=[0.01 * i + 0.001 * j for j in range(len(order))],
            velocity=EXTREME + [float(i)] * (len(order) - len(EXTREME)),
            effort=[]))
    return out


def model_message(revision):
    from test_wire_conformance import hot_stab_model
    m = hot_stab_model(seed=revision)
    m.revision = revision
    return m


def cyclone_to_rust(domain, ros_type, topic, messages, writer_qos, reader_qos, spacing=0.0):
    """A Cyclone writer publishes `messages` once a ros2-client reader has matched;
    the reader must print each one with exactly the bytes Cyclone serialised."""
    from world import ros_types as rt
    sub = Rust("interop_sub", "--domain", domain, "--topic", topic, "--type", ros_type,
               "--qos", reader_qos, "--count", len(messages), "--timeout", 30)
    dp = rt.participant(domain)
    try:
        sub.expect("subscribed")
        w = rt.writer(dp, topic, type(messages[0]), writer_qos)
        wait_until(lambda: len(w.get_matched_subscriptions()) > 0, 15, "the Rust reader")
        # Both ways: the Rust reader knows the writer too (discovery is not
        # symmetric; a best-effort reader drops what comes before).
        sub.expect("matched", timeout=30)
        for m in messages:
            w.write(m)
            time.sleep(spacing)
        for i, m in enumerate(messages):
            got = sub.expect("message")
            assert got["hex"] == m.serialize().hex(), f"message {i} differs"
        sub.finish()
        print(f"ros2-client received {len(messages)} {ros_type} intact")
    finally:
        sub.stop()
        rt.close(dp)


def cyclone_reader(dp, topic, msg_type, qos):
    from world import ros_types as rt
    return rt.Collector(rt.reader(dp, topic, msg_type, qos))


@scenario(domain=41)
def cyclone_joint_state_default_qos(domain):
    from world import ros_types as rt
    cyclone_to_rust(domain, "sensor_msgs/JointState", "/robot/joint_states", joint_states(20),
                    rt.ros_default(), "sensor")


@scenario(domain=42)
def cyclone_joint_state_humble_topic_pub_qos(domain):
    from world import ros_types as rt
    # Keep-last 1 on a reliable writer may replace an unacknowledged sample, as
    # `ros2 topic pub` would; it publishes at 1 Hz, here 5 Hz.
    cyclone_to_rust(domain, "sensor_msgs/JointState", "/robot/joint_states", joint_states(3),
                    rt.humble_topic_pub(), "sensor", spacing=0.2)


@scenario(domain=43)
def cyclone_big_trajectory_humble_topic_pub_qos(domain):
    from world import ros_types as rt
    names = [f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
    traj = rt.JointTrajectory(
        header=rt.Header(stamp=rt.Time(sec=3, nanosec=4), frame_id=""),
        joint_names=names,
        points=[rt.JointTrajectoryPoint(positions=[0.001 * (i + j) for j in range(7)],
                                        velocities=[0.5 - 0.001 * i] * 7,
                                        time_from_start=rt.duration_from_sec(0.02 * i))
                for i in range(1000)])
    size = len(traj.serialize())
    assert size > 100_000, size  # fragmented into many RTPS DATA_FRAGs
    print(f"JointTrajectory of {size} bytes")
    cyclone_to_rust(domain, "trajectory_msgs/JointTrajectory", "/operator/demonstration",
                    [traj], rt.humble_topic_pub(), "default")


def rust_publisher(domain, ros_type, topic, qos, *extra):
    return Rust("interop_pub", "--domain", domain, "--topic", topic, "--type", ros_type,
                "--qos", qos, "--linger", 60, *extra, stdin=True)


@scenario(domain=44)
def rust_model_latched_to_late_cyclone_reader(domain):
    from world import ros_types as rt
    from test_wire_conformance import HsmmModel
    pub = rust_publisher(domain, "hsmm_msgs/HsmmModel", "/hsmm/model", "latched")
    dp = None
    try:
        pub.expect("ready")
        model = model_message(7)
        pub.send(as_json(model))
        sent = pub.expect("published")["hex"]
        assert sent == model.serialize().hex()
        time.sleep(2.0)  # nobody listening yet
        dp = rt.participant(domain)
        reader = cyclone_reader(dp, "/hsmm/model", HsmmModel, rt.latched())
        assert reader.wait_for(lambda v: len(v) >= 1, 10), "the late reader got nothing"
        got = reader.values()[0]
        assert got.serialize().hex() == sent
        reader.stop()
        print(f"late Cyclone reader got the {len(bytes.fromhex(sent))}-byte model intact")
    finally:
        pub.stop()
        if dp is not None:
            rt.close(dp)


@scenario(domain=45)
def rust_model_revisions_late_cyclone_reader_gets_newest(domain):
    from world import ros_types as rt
    from test_wire_conformance import HsmmModel
    pub = rust_publisher(domain, "hsmm_msgs/HsmmModel", "/hsmm/model", "latched")
    dp = None
    try:
        pub.expect("ready")
        sent = {}
        for revision in (1, 2, 3):
            pub.send(as_json(model_message(revision)))
            sent[revision] = pub.expect("published")["hex"]
            time.sleep(0.1)
        time.sleep(2.0)
        dp = rt.participant(domain)
        reader = cyclone_reader(dp, "/hsmm/model", HsmmModel, rt.latched())
        assert reader.wait_for(lambda v: any(m.revision == 3 for m in v), 10), \
            f"newest revision not received: {[m.revision for m in reader.values()]}"
        time.sleep(0.5)
        values = reader.values()
        for m in values:
            assert m.serialize().hex() == sent[m.revision]
        assert values[-1].revision == 3
        reader.stop()
        print(f"late reader (depth 1) received revisions {[m.revision for m in values]}")
    finally:
        pub.stop()
        if dp is not None:
            rt.close(dp)


def rust_to_cyclone_volatile(domain, ros_type, topic, rust_qos, cyclone_qos, messages):
    from world import ros_types as rt
    dp = rt.participant(domain)
    pub = rust_publisher(domain, ros_type, topic, rust_qos, "--wait-subscribers", 1)
    try:
        reader = cyclone_reader(dp, topic, type(messages[0]), cyclone_qos)
        pub.expect("ready")  # the Rust node has discovered the reader ...
        # ... but the reader may not have discovered the writer yet, and a volatile
        # reader drops what was written before it matched. Wait for that too.
        wait_until(lambda: len(reader.reader.get_matched_publications()) > 0, 15,
                   "the Cyclone reader to match the Rust writer")
        # One at a time: the next only after the last arrived (keep-last 1 writers
        # may replace a sample that is not yet acknowledged). Even with both sides
        # matched, a volatile sample written in the first moments can still be lost
        # (seen about once in twenty runs on a loaded machine), exactly as for any
        # ROS 2 volatile topic: so a message not seen within 3 s is sent again, and
        # what is checked is that each arrives, bit-exact, in order.
        def distinct():
            out = []
            for v in reader.values():
                if not out or out[-1] != v.serialize():
                    out.append(v.serialize())
            return out
        for i, m in enumerate(messages):
            for attempt in range(4):
                pub.send(as_json(m))
                assert pub.expect("published")["hex"] == m.serialize().hex()
                if reader.wait_for(lambda v: len(distinct()) > i, 3):
                    break
            assert len(distinct()) > i, f"Cyclone got {len(distinct())} of {len(messages)}"
        assert distinct() == [m.serialize() for m in messages]
        reader.stop()
        print(f"Cyclone received {len(messages)} {ros_type} intact")
    finally:
        pub.stop()
        rt.close(dp)


@scenario(domain=46)
def rust_model_volatile_to_cyclone(domain):
    from world import ros_types as rt
    rust_to_cyclone_volatile(domain, "hsmm_msgs/HsmmModel", "/hsmm/model", "default",
                             rt.ros_default(), [model_message(1), model_message(2)])


@scenario(domain=47)
def rust_joint_command_to_cyclone(domain):
    from world import ros_types as rt
    from test_wire_conformance import EXTREME
    names = [f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
    commands = [rt.JointCommand(mode=rt.JointCommand.POSITION_MODE,
                                command=[0.1, -0.2, 0.3, 0.4, -0.5, 0.6, 0.7], names=names),
                rt.JointCommand(mode=rt.JointCommand.VELOCITY_MODE,
                                command=EXTREME[:7], names=names)]
    rust_to_cyclone_volatile(domain, "baxter_core_msgs/JointCommand",
                             "/robot/limb/right/joint_command", "command",
                             rt.ros_default(), commands)


@scenario(domain=48)
def cyclone_model_latched_to_late_rust_reader(domain):
    from world import ros_types as rt
    from test_wire_conformance import HsmmModel
    dp = rt.participant(domain)
    sub = None
    try:
        w = rt.writer(dp, "/hsmm/model", HsmmModel, rt.latched())
        model = model_message(11)
        w.write(model)
        sub = Rust("interop_sub", "--domain", domain, "--topic", "/hsmm/model",
                   "--type", "hsmm_msgs/HsmmModel", "--qos", "latched", "--count", 1,
                   "--delay", 2, "--timeout", 20)
        got = sub.expect("message", timeout=30)
        assert got["hex"] == model.serialize().hex()
        assert got["value"]["revision"] == 11
        sub.finish()
        print("late ros2-client reader got the Cyclone model intact")
    finally:
        if sub is not None:
            sub.stop()
        rt.close(dp)


# ------------------------------------------------ pytest side (outside namespaces)


@pytest.fixture(scope="module")
def rust_examples():
    subprocess.run(["cargo", "build", "-q", "-p", "msgs",
                    "--example", "interop_pub", "--example", "interop_sub"],
                   cwd=REPO, check=True)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_interop(rust_examples, name):
    _, domain = SCENARIOS[name]
    env = dict(os.environ, PYTHONPATH=str(HERE))
    proc = subprocess.run([str(ISOLATED), sys.executable, str(Path(__file__).resolve()),
                           name, "--domain", str(domain)],
                          capture_output=True, text=True, timeout=120, env=env, cwd=REPO)
    if proc.returncode == 97:
        pytest.fail(f"no private network namespace, refusing to run DDS: {proc.stderr}")
    assert proc.returncode == 0, (
        f"scenario {name} failed (exit {proc.returncode})\n"
        f"--- stdout\n{proc.stdout}\n--- stderr\n{proc.stderr}")
    print(proc.stdout)  # what was seen; shown with `pytest -rP`



def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", choices=sorted(SCENARIOS))
    parser.add_argument("--domain", type=int, required=True)
    args = parser.parse_args()
    interfaces = [name for _, name in socket.if_nameindex()]
    if interfaces != ["lo"]:
        print(f"refusing to run DDS outside a private namespace (interfaces {interfaces});"
              " run through tests/isolated.sh", file=sys.stderr)
        sys.exit(97)
    fn, _ = SCENARIOS[args.scenario]
    fn(args.domain)


if __name__ == "__main__":
    main()
