"""Both nodes keep talking after SIGSTOP / SIGCONT (Ctrl-Z then `fg`, a debugger,
a paused container) — issue 13.

RustDDS 0.15.1 left its event loop and its discovery loop on the first poll error,
and SIGCONT makes `epoll_wait` fail with EINTR: the process ran on but never sent
again. The patched copy in `vendor/rustdds` (see `vendor/PATCHES.md`) retries.

* operator_node: with the simulator's joint states flowing and one trajectory
  demonstration learned, the node is stopped for 2 s and continued; then its
  heartbeat and `/teleop/command` flow again, and a second demonstration gives a
  new model revision on `/hsmm/model`;
* remote_node: with heartbeats and teleop commands flowing, stopped for 2 s and
  continued; then its joint commands reach the simulator and `/remote/status`
  comes again.

Every test runs inside a private network namespace (the fixture refuses otherwise):

    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_sigstop.py
"""

import itertools
import os
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from world import hotstab
from world import kinematics as kin
from world import ros_types as rt
from world.demonstrator import Demonstrator
from world.heartbeat import Heartbeat
from world.sim import BaxterSim
from world.waiting import ShareClock

REPO = Path(__file__).resolve().parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
OPERATOR = TARGET / "debug" / "operator_node"
REMOTE = TARGET / "debug" / "remote_node"
STOPPED_S = 2.0
_DOMAINS = itertools.count(int(os.environ.get("SIGSTOP_DOMAIN_BASE", 180)))


@pytest.fixture
def domain_id():
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_sigstop.py")
    return next(_DOMAINS) % 233


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(["cargo", "build", "-q", "-p", "operator_node", "-p", "remote_node",
                    "--bins"], cwd=REPO, check=True)


class Child:
    """A node as a child process; its output is collected line by line."""

    def __init__(self, binary, domain_id, *args):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), NO_COLOR="1",
                   RUST_LOG="info,rustdds=error,ros2_client=error")
        self.proc = subprocess.Popen([str(binary), *map(str, args)], stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, env=env)
        self.lines = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())

    def log(self):
        return "\n".join(self.lines[-60:])

    def pause(self, seconds):
        """SIGSTOP, `seconds`, SIGCONT; returns the monotonic ns of the SIGCONT."""
        self.proc.send_signal(signal.SIGSTOP)
        time.sleep(seconds)
        at = time.monotonic_ns()
        self.proc.send_signal(signal.SIGCONT)
        return at

    def stop(self):
        """SIGTERM; the node must exit by itself."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise AssertionError("node did not stop on SIGTERM:\n" + self.log())
        finally:
            self._thread.join(timeout=5)


def wait_until(predicate, timeout, what, node):
    clock = ShareClock()  # `timeout` on the fair-share clock (world.waiting)
    while True:
        value = predicate()
        if value:
            return value
        assert node.proc.poll() is None, f"node exited {node.proc.returncode}:\n{node.log()}"
        if clock.elapsed() > timeout:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}\n{node.log()}")
        time.sleep(0.02)


def after(collector, t_ns):
    """How many samples `collector` received after monotonic time `t_ns`."""
    return sum(1 for at, _ in list(collector.samples) if at > t_ns)


def test_operator_talks_again_after_sigstop_sigcont(domain_id, tmp_path):
    demos = hotstab.generate(seed=2, per_receptacle=1)
    sim = BaxterSim(domain_id, keep_history=False).start()
    dp = rt.participant(domain_id)
    beats = rt.Collector(rt.reader(dp, "/teleop/heartbeat", rt.Header))
    commands = rt.Collector(rt.reader(dp, "/teleop/command", rt.JointState))
    models = rt.Collector(rt.reader(dp, "/hsmm/model", rt.HsmmModel, rt.latched()))
    node = Child(OPERATOR, domain_id, "--fresh", "--model-file", tmp_path / "model.json",
                 "--ros-args", "-p", "segmentation.enabled:=false")
    try:
        wait_until(lambda: len(beats.samples) > 5 and len(commands.samples) > 5, 20,
                   "heartbeats and teleop commands", node)
        with Demonstrator(domain_id) as user:
            user.publish_trajectory(demos[0].q, demos[0].dt, repeat=1, qos="humble",
                                    linger=0.5)
            first = wait_until(lambda: models.values(), 20, "the first model", node)[-1]

            resumed = node.pause(STOPPED_S)

            wait_until(lambda: after(beats, resumed) >= 10, 10,
                       "heartbeats after SIGCONT", node)
            wait_until(lambda: after(commands, resumed) >= 10, 10,
                       "teleop commands after SIGCONT", node)
            user.publish_trajectory(demos[1].q, demos[1].dt, repeat=1, qos="humble",
                                    linger=0.5)
            second = wait_until(
                lambda: [m for at, m in list(models.samples)
                         if at > resumed and m.revision > first.revision],
                20, "a new model revision after SIGCONT", node)[-1]
    finally:
        code = node.stop()
        for c in (beats, commands, models):
            c.stop()
        rt.close(dp)
        sim.stop()
    assert code == 0, node.log()
    assert second.model_id == first.model_id
    print(f"operator: revision {first.revision} before, {second.revision} after a "
          f"{STOPPED_S} s SIGSTOP")


def test_remote_talks_again_after_sigstop_sigcont(domain_id):
    sim = BaxterSim(domain_id).start()
    dp = rt.participant(domain_id)
    teleop = rt.writer(dp, "/teleop/command", rt.JointState)
    status = rt.Collector(rt.reader(dp, "/remote/status", rt.RemoteStatus))
    heartbeat = Heartbeat(domain_id, rate_hz=20.0)
    heartbeat.start()
    node = Child(REMOTE, domain_id)
    pose = [float(x) for x in kin.neutral("left")]
    stop_teleop = threading.Event()

    def operator():
        while not stop_teleop.wait(0.02):
            teleop.write(rt.JointState(header=rt.Header(stamp=rt.now_stamp()),
                                       name=kin.joint_names("left"), position=pose,
                                       velocity=[0.0] * 7))

    sender = threading.Thread(target=operator, daemon=True)
    sender.start()

    def right_commands_after(t_ns):
        return sum(1 for c in list(sim.commands) if c["side"] == "right" and c["mono_ns"] > t_ns)

    try:
        wait_until(lambda: right_commands_after(0) > 10, 20, "joint commands", node)
        wait_until(lambda: any(s.mode == rt.RemoteStatus.MODE_TELEOP for s in status.values()),
                   20, "teleop mode", node)

        resumed = node.pause(STOPPED_S)

        wait_until(lambda: right_commands_after(resumed) >= 20, 10,
                   "joint commands after SIGCONT", node)
        wait_until(lambda: any(s.mode == rt.RemoteStatus.MODE_TELEOP
                               for at, s in list(status.samples) if at > resumed),
                   10, "a teleop status after SIGCONT", node)
    finally:
        stop_teleop.set()
        sender.join(timeout=5)
        code = node.stop()
        heartbeat.stop()
        status.stop()
        rt.close(dp)
        sim.stop()
    assert code == 0, node.log()
    print(f"remote: commands and status again after a {STOPPED_S} s SIGSTOP")
