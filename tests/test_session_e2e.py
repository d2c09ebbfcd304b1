"""Never on a stale or foreign model (issue 20): the session bugs over DDS.

The Rust nodes against Cyclone peers in this process (the `tests/world`
simulator, heartbeat and latched model writers):

1. `~/reset` of the operator: its heartbeat names the new model id
   (`test_reset_heartbeat_names_the_new_model_id`: operator_node, the service
   called as rmw_cyclonedds_cpp does), and a remote paired with it drops the
   pre-reset model and, when the link then drops, holds instead of running the
   old model's motion (`test_a_reset_drops_the_old_model`);
2. an operator restart whose latched model reaches the remote before the first
   heartbeat of the new pairing: kept pending and used once the pairing comes
   (`test_a_model_before_its_pairing_is_adopted`);
3. a foreign revision 2^64-1 of the operator's model id: never used, and the
   operator's next revision, announced in its heartbeat, is
   (`test_a_foreign_top_revision_pins_nothing`);
4. a heartbeat that announces nothing after one that announced a revision (a
   hand-written `{frame_id: operator}` after one carrying an intent): the
   earlier announcement bounded every later revision for good
   (`test_a_heartbeat_announcing_nothing_bounds_nothing`; found by the faults
   suite, after the others).

Each fails against the binaries of main before issue 20 (docs/sessions.md says
how that was checked).

    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_session_e2e.py
"""

import itertools
import os
import re
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

import test_remote_e2e as e2e
from world import ros_types as rt
from world.sim import BaxterSim
from world.waiting import ShareClock, wait_for
from world.trigger import TriggerRequest, TriggerResponse, service_qos

REPO = Path(__file__).resolve().parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
# Other builds to compare (e.g. main's): REMOTE_NODE, OPERATOR_NODE.
REMOTE = Path(os.environ.get("REMOTE_NODE", TARGET / "debug" / "remote_node"))
OPERATOR = Path(os.environ.get("OPERATOR_NODE", TARGET / "debug" / "operator_node"))
HSMM = TARGET / "debug" / "hsmm"
_DOMAINS = itertools.count(int(os.environ.get("SESSION_DOMAIN_BASE", 120)))
TOP = 2**64 - 1


@pytest.fixture
def domain_id():
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_session_e2e.py")
    return next(_DOMAINS) % 233


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(["cargo", "build", "-q", "-p", "remote_node", "-p", "operator_node",
                    "-p", "hsmm", "--bins"], cwd=REPO, check=True)
    e2e.REMOTE = REMOTE


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    """A small learned model (hot-stab, seed 7, one demonstration a receptacle)."""
    import json
    from world import hotstab
    demos = hotstab.generate(7, per_receptacle=1)
    path = tmp_path_factory.mktemp("session") / "demos.json"
    hotstab.write_demonstrations(path, demos)
    out = subprocess.run([str(HSMM), "learn", "--demos", str(path), "--lambda", e2e.LAMBDA,
                          "--gamma", e2e.GAMMA, "--model-id", "op"],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def statuses(world):
    return [s for _, s in list(world.status.samples)]


def wait_new_status(world, predicate, timeout):
    """The first status satisfying `predicate` among those arriving from now,
    within `timeout` s of the fair-share clock (world.waiting)."""
    start = len(world.status.samples)
    share = ShareClock()
    while share.elapsed() < timeout:
        for _, s in list(world.status.samples)[start:]:
            if predicate(s):
                return s
        assert world.node.proc.poll() is None, "remote_node died:\n" + world.node.log()
        time.sleep(0.02)
    raise AssertionError(f"no such status within {timeout} s; last: "
                         f"{statuses(world)[-1:]}\n{world.node.log()[-4000:]}")


def test_a_reset_drops_the_old_model(domain_id, model):
    """Bug 1, the remote's half: the paired session names another model id (its
    reset): the old model is dropped at once, and a link lost after it holds."""
    world = e2e.World(domain_id)
    try:
        world.heartbeat.frame_id = "aaaa/1;old"
        world.model_writer.write(e2e.model_message(model, revision=1, model_id="old"))
        world.heartbeat.start()
        world.wait_status(lambda s: s.model_id == "old" and s.mode == rt.RemoteStatus.MODE_TELEOP,
                          30)
        # ~/reset: the same session, a new model id, nothing published yet.
        # Dropped at once: well within pairing_timeout (3 s), after which any
        # remote would pair afresh.
        reset_at = len(world.status.samples)
        world.heartbeat.frame_id = "aaaa/0;new"
        wait_new_status(world, lambda s: s.model_id == "" and s.mode == rt.RemoteStatus.MODE_TELEOP,
                        2.0)
        # The link drops: no model of the session, so hold, never autonomous.
        world.heartbeat.pause()
        held = wait_new_status(world, lambda s: s.mode == rt.RemoteStatus.MODE_HOLD, 10)
        time.sleep(1.0)
        seen = statuses(world)
    finally:
        code = world.close()
    assert code == 0, world.node.log()
    # From the reset on: never autonomous (on the old model or any); once
    # dropped, the old model never again.
    assert not [s for s in seen[reset_at:] if s.mode == rt.RemoteStatus.MODE_AUTONOMOUS], \
        [(s.mode, s.model_id) for s in seen[reset_at:]]
    last_old = max(i for i, s in enumerate(seen) if s.model_id == "old")
    after = seen[last_old + 1:]
    assert all(s.model_id == "" for s in after), [(s.mode, s.model_id) for s in after]
    assert "no model" in held.reason, held.reason
    assert "the paired operator was reset" in world.node.log()


def test_a_model_before_its_pairing_is_adopted(domain_id, model):
    """Bug 2: an operator restarted with --fresh publishes its latched model at
    once; its heartbeats pair only after the old session's silence
    (pairing_timeout): the model, there before them, is used then."""
    world = e2e.World(domain_id, "--ros-args", "-p", "pairing_timeout:=1.0")
    new_dp = None
    try:
        world.heartbeat.frame_id = "aaaa/3;first"
        world.model_writer.write(e2e.model_message(model, revision=3, model_id="first"))
        world.heartbeat.start()
        world.wait_status(lambda s: s.model_id == "first" and s.revision == 3, 30)
        # The restart: the old session falls silent; the new one's writer
        # publishes at once, its heartbeats start at once (ignored for 1 s).
        world.heartbeat.pause()
        new_dp = rt.participant(domain_id)
        writer = rt.writer(new_dp, "/hsmm/model", rt.HsmmModel, rt.latched())
        writer.write(e2e.model_message(model, revision=1, model_id="second"))
        # the model there before the pairing: the node has it pending
        wait_for(lambda: 'model kept pending: model id "second"' in world.node.log(),
                 "the new session's model kept pending", timeout=20)
        world.heartbeat.frame_id = "bbbb/1;second"
        world.heartbeat.resume()
        wait_new_status(world, lambda s: s.model_id == "second" and s.revision == 1, 20)
    finally:
        code = world.close()
        rt.close(new_dp)
    assert code == 0, world.node.log()
    log = world.node.log()
    assert 'model kept pending: model id "second"' in log, log


def test_a_foreign_top_revision_pins_nothing(domain_id, model):
    """Bug 3: another participant publishes the operator's model id at revision
    2^64-1 (no DDS Security): never used; the operator's next revision, which its
    heartbeat announces, is."""
    world = e2e.World(domain_id)
    foreign_dp = None
    try:
        world.heartbeat.frame_id = "aaaa/610;op"
        world.model_writer.write(e2e.model_message(model, revision=610, model_id="op"))
        world.heartbeat.start()
        world.wait_status(lambda s: s.revision == 610, 30)
        foreign_dp = rt.participant(domain_id)
        forged = rt.writer(foreign_dp, "/hsmm/model", rt.HsmmModel, rt.latched())
        forged.write(e2e.model_message(model, revision=TOP, model_id="op"))
        # Until the remote has seen it (its log says it waits).
        deadline = time.monotonic() + 20
        while "model kept pending" not in world.node.log() and time.monotonic() < deadline:
            time.sleep(0.05)
        world.heartbeat.frame_id = "aaaa/611;op"
        world.model_writer.write(e2e.model_message(model, revision=611, model_id="op"))
        wait_new_status(world, lambda s: s.revision == 611, 20)
        time.sleep(0.5)
        seen = statuses(world)
    finally:
        code = world.close()
        rt.close(foreign_dp)
    assert code == 0, world.node.log()
    assert TOP not in {s.revision for s in seen}
    assert seen[-1].revision == 611


def test_a_heartbeat_announcing_nothing_bounds_nothing(domain_id, model):
    """Bug 4: heartbeats carrying an intent for revision 20 announce it; then the
    same session's heartbeats carry nothing: the operator's revision 21 is used
    (it was kept pending for good, "ahead of revision 20 that the paired operator
    announced")."""
    world = e2e.World(domain_id)
    try:
        world.heartbeat.frame_id = "operator/20,0,1"
        world.model_writer.write(e2e.model_message(model, revision=20, model_id="op"))
        world.heartbeat.start()
        world.wait_status(lambda s: s.revision == 20, 30)
        world.heartbeat.frame_id = "operator"
        time.sleep(0.5)  # a few heartbeats without the announcement
        world.model_writer.write(e2e.model_message(model, revision=21, model_id="op"))
        wait_new_status(world, lambda s: s.revision == 21, 20)
    finally:
        code = world.close()
    assert code == 0, world.node.log()


# ------------------------------------------------ ~/reset as rclpy would call it

def call_trigger(dp, service, timeout=30.0):
    """Calls a std_srvs/Trigger service; (success, message)."""
    qos = service_qos()
    req_topic = Topic(dp, f"rq{service}Request", TriggerRequest, qos=qos)
    rep_topic = Topic(dp, f"rr{service}Reply", TriggerResponse, qos=qos)
    writer = DataWriter(dp, req_topic, qos=qos)
    reader = DataReader(dp, rep_topic, qos=qos)
    guid = 0x5E55_1011_2020_0001
    deadline = time.monotonic() + timeout
    # Discovery: wait for the server's request reader, then ask (again, until
    # an answer comes: a request before its reply writer matched us is lost).
    sequence = 0
    while time.monotonic() < deadline:
        if writer.get_matched_subscriptions() and reader.get_matched_publications():
            sequence += 1
            writer.write(TriggerRequest(client_guid=guid, sequence=sequence))
            until = time.monotonic() + 3.0
            while time.monotonic() < until:
                for r in reader.take(N=10):
                    if getattr(r, "client_guid", None) == guid:
                        return r.success, r.message
                time.sleep(0.05)
        time.sleep(0.1)
    raise AssertionError(f"no reply from {service}")


def test_reset_heartbeat_names_the_new_model_id(domain_id, tmp_path):
    """Bug 1, the operator's half: after `~/reset` its heartbeat names the new
    model id (it kept naming the old one)."""
    sim = BaxterSim(domain_id).start()
    dp = rt.participant(domain_id)
    beats = rt.Collector(rt.reader(dp, "/teleop/heartbeat", rt.Header, rt.ros_default()))
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), NO_COLOR="1",
               RUST_LOG="info,rustdds=error,ros2_client=error")
    proc = subprocess.Popen([str(OPERATOR), "--fresh", "--model-file", str(tmp_path / "m.json")],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    lines = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    try:
        assert beats.wait_for(lambda v: len(v) >= 3, 30), "no heartbeat\n" + "".join(lines)
        before = beats.values()[-1].frame_id.split(";", 1)[1]
        ok, message = call_trigger(dp, "/operator_node/reset")
        assert ok, message
        new_id = re.search(r"new model (\S+);", message).group(1)
        assert new_id != before
        assert beats.wait_for(
            lambda v: v and v[-1].frame_id.split(";", 1)[1] == new_id, 10), \
            (new_id, [b.frame_id for b in beats.values()[-3:]])
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
        code = proc.wait(timeout=20)
        beats.stop()
        rt.close(dp)
        sim.stop()
    assert code == 0, "".join(lines)


# ------------------------------------------------ the remote's model file

def test_a_restarted_remote_runs_on_its_model_file(domain_id, model, tmp_path):
    """`model_file`: the paired operator's model in use is written when it goes
    into use; after a kill -9 the restarted remote uses it as soon as the
    operator's heartbeat pairs, with no model on the wire (on a satellite link
    the model would cross again behind the restart's discovery), and runs the
    autonomous motion on it when the link then drops."""
    kept = tmp_path / "remote" / "model.json"
    args = ("--ros-args", "-p", f"model_file:={kept}")
    first = e2e.World(domain_id, *args)
    try:
        first.heartbeat.frame_id = "aaaa/5;op"
        first.model_writer.write(e2e.model_message(model, revision=5, model_id="op"))
        first.heartbeat.start()
        first.wait_status(lambda s: s.model_id == "op" and s.revision == 5
                          and s.mode == rt.RemoteStatus.MODE_TELEOP, 30)
        wait_for(lambda: kept.exists(), "the model file", timeout=20)
        first.node.proc.kill()  # kill -9: nothing is written at the exit
    finally:
        first.close()
    import json
    on_disk = json.loads(kept.read_text())
    assert (on_disk["model_id"], on_disk["revision"]) == ("op", 5)
    assert on_disk["dimension_names"] == model["dimension_names"], "the operator arm's joints"

    # The restart: heartbeats of the same session, no model published at all.
    second = e2e.World(domain_id, *args)
    try:
        second.heartbeat.frame_id = "aaaa/5;op"
        second.heartbeat.start()
        second.wait_status(lambda s: s.model_id == "op" and s.revision == 5
                           and s.mode == rt.RemoteStatus.MODE_TELEOP, 30)
        second.heartbeat.pause()
        wait_new_status(second, lambda s: s.mode == rt.RemoteStatus.MODE_AUTONOMOUS, 10)
    finally:
        code = second.close()
    assert code == 0, second.node.log()
    assert "model file read" in second.node.log(), second.node.log()


def test_a_kept_model_of_another_model_id_is_not_used(domain_id, model, tmp_path):
    """The model file holds model id "old"; the operator heard after the
    restart names "new" (it was reset meanwhile): the kept model stays pending,
    and a link lost then holds instead of running it."""
    kept = tmp_path / "model.json"
    import json
    old = dict(model, model_id="old", revision=9)
    kept.write_text(json.dumps(old))
    world = e2e.World(domain_id, "--ros-args", "-p", f"model_file:={kept}")
    try:
        # Provisional before any heartbeat (the waiting mode never moves on it).
        world.wait_status(lambda s: s.model_id == "old", 30)
        world.heartbeat.frame_id = "bbbb/0;new"
        world.heartbeat.start()
        wait_new_status(world, lambda s: s.model_id == ""
                        and s.mode == rt.RemoteStatus.MODE_TELEOP, 20)
        world.heartbeat.pause()
        held = wait_new_status(world, lambda s: s.mode == rt.RemoteStatus.MODE_HOLD, 10)
        time.sleep(0.5)
        seen = statuses(world)
    finally:
        code = world.close()
    assert code == 0, world.node.log()
    assert not [s for s in seen if s.mode == rt.RemoteStatus.MODE_AUTONOMOUS]
    assert "no model" in held.reason, held.reason
    assert json.loads(kept.read_text())["model_id"] == "old", "a pending model is not written"


def test_an_unusable_model_file_is_set_aside(domain_id, tmp_path):
    """A truncated model file: the remote starts without it, says why naming the
    file, and keeps it as <file>.bad-<time> (nothing is overwritten)."""
    kept = tmp_path / "model.json"
    kept.write_text('{"model_id": "op", "revision": 3, "means": [[0.1, ')
    world = e2e.World(domain_id, "--ros-args", "-p", f"model_file:={kept}")
    try:
        world.heartbeat.frame_id = "aaaa/0;op"
        world.heartbeat.start()
        world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_TELEOP, 30)
    finally:
        code = world.close()
    assert code == 0, world.node.log()
    log = world.node.log()
    assert f"model file {kept}: not a valid model" in log, log
    aside = list(tmp_path.glob("model.json.bad-*"))
    assert len(aside) == 1 and aside[0].read_text().startswith('{"model_id": "op"'), aside
    assert not kept.exists()
