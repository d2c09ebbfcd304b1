"""Payloads cut short by 1-3 bytes are refused, not read to their end from padding
(issue 13).

A CDR payload whose length is not a multiple of 4 is padded to one by its sender;
DDS-XTypes 1.3 (7.6.3.1.2) puts the number of padding bytes in the two least
significant bits of the encapsulation header's options, as Cyclone DDS's C writers
do (and Cyclone's reader honours). Before the RustDDS patch (vendor/PATCHES.md, 4)
the nodes read those padding bytes as data: a model, teleop command, goal or joint
state missing its last 1-3 bytes was accepted with its last value completed by
zeros. Here a foreign Cyclone peer sends such payloads (raw, through `ddspy_write`,
with the padding declared) and the test checks that every one is refused, counted
and logged with its topic, and that the node stays responsive (a valid message
right after is taken).

Run inside a private network namespace:

    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_truncated_payload.py -s
"""

import itertools
import json
import os
import re
import signal
import socket
import subprocess
import tempfile
import time
from pathlib import Path

import pytest
from cyclonedds._clayer import ddspy_write

from world import ros_types as rt
from world import hotstab
from world import kinematics as kin

from test_remote_e2e import GAMMA, HSMM, LAMBDA, LEFT, REPO, TARGET, World, model_message

OPERATOR = TARGET / "debug" / "operator_node"
_DOMAINS = itertools.count(int(os.environ.get("TRUNCATED_DOMAIN_BASE", 150)))
ANSI = re.compile(r"\x1b\[[0-9;]*m")


@pytest.fixture
def domain_id():
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_truncated_payload.py")
    return next(_DOMAINS) % 233


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(["cargo", "build", "-q", "-p", "remote_node", "-p", "operator_node",
                    "-p", "hsmm", "--bins"], cwd=REPO, check=True)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    demos = hotstab.generate(7)
    path = tmp_path_factory.mktemp("truncated") / "demos.json"
    hotstab.write_demonstrations(path, demos)
    out = subprocess.run([str(HSMM), "learn", "--demos", str(path), "--lambda", LAMBDA,
                          "--gamma", GAMMA, "--model-id", "truncated-seed7"],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def truncated(sample, cut):
    """`sample`'s XCDR1 payload without its last `cut` bytes, padded to 4 bytes with
    the padding declared in the options, as a conforming writer sends it."""
    data = sample.serialize()
    assert data[:4] == b"\x00\x01\x00\x00", data[:4]  # CDR_LE, options 0
    body = data[4:len(data) - cut]
    pad = -len(body) % 4
    return b"\x00\x01\x00" + bytes([pad]) + body + b"\x00" * pad


def write_raw(writer, payload):
    ret = ddspy_write(writer._ref, payload)
    assert ret >= 0, ret


def stopped_count(text, key):
    """`key=N` of the node's final `stopped` line."""
    lines = [ln for ln in text.splitlines() if "stopped" in ln and f"{key}=" in ln]
    assert lines, text[-3000:]
    return int(re.search(rf"{key}=(\d+)", lines[-1]).group(1))


def refused_on(text, topic):
    return [ln for ln in text.splitlines() if "not decoded, refused" in ln and topic in ln]


def test_truncated_payloads_are_refused_by_the_remote(domain_id, model):
    world = World(domain_id)
    pose = [float(x) for x in kin.NEUTRAL + 0.05]
    try:
        world.model_writer.write(model_message(model, revision=10))
        world.wait_status(lambda s: s.revision == 10, 30)
        for cut in (1, 2, 3):
            # The last field of each: duration_variances (float64[]), effort (an
            # empty float64[]: its length), data (int32; -1 read with a zero high
            # byte would be 16777215).
            write_raw(world.model_writer, truncated(model_message(model, revision=10 + cut), cut))
            write_raw(world.teleop_writer, truncated(rt.JointState(
                header=rt.Header(stamp=rt.now_stamp()), name=LEFT, position=pose), cut))
            write_raw(world.goal_writer, truncated(rt.Int32(data=-1), cut))
            time.sleep(0.3)
        time.sleep(1.0)
        # Responsive: the next valid model is taken.
        world.model_writer.write(model_message(model, revision=20))
        world.wait_status(lambda s: s.revision == 20, 20)
        revisions = {s.revision for _, s in list(world.status.samples)}
    finally:
        code = world.close()
    text = ANSI.sub("", world.node.log())
    assert code == 0, text[-3000:]
    assert not revisions & {11, 12, 13}, (sorted(revisions), text[-3000:])
    for topic in ("/hsmm/model", "/teleop/command", "/remote/goal"):
        assert refused_on(text, topic), (topic, text[-3000:])
    assert "16777215" not in text and "goal set" not in text, text[-3000:]
    assert stopped_count(text, "undecodable") == 9, text[-3000:]
    print(f"remote: 9 truncated payloads refused; revision 20 taken after them")


def test_truncated_joint_states_are_refused_by_the_operator(domain_id):
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), NO_COLOR="1",
                   RUST_LOG="info,rustdds=warn,ros2_client=error")
        log_path = Path(tmp) / "operator.log"
        with open(log_path, "w") as log:
            proc = subprocess.Popen([str(OPERATOR), "--model-file", str(Path(tmp) / "m.json")],
                                    stdout=log, stderr=subprocess.STDOUT, env=env)
        dp = rt.participant(domain_id)
        states = rt.writer(dp, "/robot/joint_states", rt.JointState)
        beats = rt.Collector(rt.reader(dp, "/teleop/heartbeat", rt.Header))
        pose = [float(x) for x in kin.NEUTRAL]
        try:
            def state():
                return rt.JointState(header=rt.Header(stamp=rt.now_stamp()), name=LEFT,
                                     position=pose, velocity=[0.0] * 7)

            end = time.monotonic() + 2.0
            while time.monotonic() < end:
                states.write(state())
                time.sleep(0.01)
            t_bad = time.monotonic_ns()
            for cut in (1, 2, 3):
                write_raw(states, truncated(state(), cut))
                for _ in range(30):
                    states.write(state())
                    time.sleep(0.01)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:
                states.write(state())
                time.sleep(0.01)
            after = [t for t, _ in list(beats.samples) if t > t_bad]
            alive = proc.poll() is None
            proc.send_signal(signal.SIGTERM)
            code = proc.wait(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
            beats.stop()
            rt.close(dp)
        text = log_path.read_text()
    assert alive and code == 0, text[-3000:]
    assert refused_on(text, "/robot/joint_states"), text[-3000:]
    assert stopped_count(text, "undecodable") == 3, text[-3000:]
    # Responsive: the heartbeat (20 Hz) went on through and after them (1.9 s).
    assert len(after) >= 30, len(after)
    print(f"operator: 3 truncated joint states refused; {len(after)} heartbeats after")
