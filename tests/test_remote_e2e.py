"""remote_node end to end over DDS, against the Cyclone test world.

Each test runs the Rust `remote_node` (its own domain id) with the Baxter simulator
(`world.sim`), a latched model writer, and an operator peer that sends heartbeats
(`world.heartbeat`) and teleop commands, all from this process:

* hot-stab, per receptacle: a model learned from the seeded demonstrations
  (`hsmm learn`, lambda 0.04) is published latched; the operator plays a new
  demonstration (not learned from) to the receptacle, the remote follows it
  mirrored, the heartbeat stops at 70 % of the reach; the status must switch to
  autonomous within timeout + one control period and the right gripper end
  within 1 cm of the mirrored mean demonstrated end point;
* the plan's markers (`/remote/markers`): received during the autonomous motion,
  the path bounded and ending at the goal's target (own FK), a DELETEALL after;
* a flapping heartbeat: no crash, commands within the limits, mode changes no
  faster than the timeout and resume delay allow;
* invalid models (NaN, wrong sizes, non-SPD covariance, absurd state counts,
  wrong joints, an older revision) and malformed teleop commands: all refused,
  the status keeps the previous model and the arm does not move.

Run inside a private network namespace (the fixture refuses otherwise):

    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_remote_e2e.py -s

Measured figures are printed (`-s`) and appended to `target/remote_e2e.jsonl`.
"""

import itertools
import json
import os
import signal
import socket
import subprocess
import threading
import re
import time
from pathlib import Path

import numpy as np
import pytest

from world import hotstab
from world import kinematics as kin
from world import ros_types as rt
from world.heartbeat import Heartbeat
from world.waiting import ShareClock, share_of_a_core, wait_for
from world.sim import BaxterSim

REPO = Path(__file__).resolve().parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
REMOTE = TARGET / "debug" / "remote_node"
HSMM = TARGET / "debug" / "hsmm"
RESULTS = TARGET / "remote_e2e.jsonl"

LAMBDA, GAMMA = "0.04", "1e-4"
TIMEOUT, PERIOD, RESUME_DELAY = 0.5, 0.01, 0.5
LEFT, RIGHT = kin.joint_names("left"), kin.joint_names("right")
_DOMAINS = itertools.count(int(os.environ.get("REMOTE_DOMAIN_BASE", 200)))


# ------------------------------------------------------------------- fixtures

@pytest.fixture
def domain_id():
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_remote_e2e.py")
    return next(_DOMAINS) % 233


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(["cargo", "build", "-q", "-p", "remote_node", "-p", "hsmm", "--bins"],
                   cwd=REPO, check=True)


@pytest.fixture(scope="module")
def hotstab_model(tmp_path_factory):
    """The model of the seed-7 demonstrations and their mean end points."""
    demos = hotstab.generate(7)
    tmp = tmp_path_factory.mktemp("hotstab")
    path = tmp / "demos.json"
    hotstab.write_demonstrations(path, demos)
    out = subprocess.run([str(HSMM), "learn", "--demos", str(path), "--lambda", LAMBDA,
                          "--gamma", GAMMA, "--model-id", "hotstab-seed7"],
                         check=True, capture_output=True, text=True).stdout
    ends = {name: np.mean([d.end_point for d in demos if d.receptacle == name], axis=0)
            for name in hotstab.RECEPTACLES}
    return json.loads(out), ends


def record(entry):
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    with open(RESULTS, "a", encoding="utf-8") as f:
        f.write(json.dumps(entry) + "\n")


# -------------------------------------------------------------------- helpers

def model_message(m, revision=None, model_id=None):
    """An `hsmm learn` JSON model as hsmm_msgs/HsmmModel."""
    d = len(m["dimension_names"])
    cov = []
    for s in m["covariances"]:
        cov.extend(s[r][c] for r in range(d) for c in range(r + 1))
    return rt.HsmmModel(
        stamp=rt.now_stamp(), model_id=model_id or m["model_id"],
        revision=m["revision"] if revision is None else revision, dt=m["dt"],
        dimension_names=list(m["dimension_names"]), distance_threshold=m["lambda"],
        covariance_regularizer=m["gamma"], priors=list(m["priors"]),
        initial=list(m["initial"]), means=[x for mu in m["means"] for x in mu],
        covariances=cov, **dict(zip(
            ("transition_from", "transition_to", "transition_probabilities"),
            rt.sparse_transitions(m["transitions"]))),
        end_probabilities=list(m["end_probabilities"]),
        duration_counts=list(m["duration_counts"]),
        duration_means=list(m["duration_means"]),
        duration_variances=list(m["duration_variances"]))


class RemoteNode:
    """`remote_node` as a child process; stderr is collected line by line."""

    def __init__(self, domain_id, *args):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), RUST_LOG=os.environ.get("REMOTE_LOG", "info"))
        self.proc = subprocess.Popen([str(REMOTE), *args], stderr=subprocess.PIPE,
                                     stdout=subprocess.DEVNULL, text=True, env=env)
        self.lines = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for line in self.proc.stderr:
            self.lines.append(line.rstrip())

    def log(self):
        return "\n".join(self.lines)

    def stop(self):
        """SIGTERM; the node must exit by itself, 0."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        code = self.proc.wait(timeout=20)
        self._thread.join(timeout=5)
        return code


class World:
    """The simulator, the operator side and a status collector on one domain."""

    def __init__(self, domain_id, *node_args, sim_rate=100.0):
        self.domain_id = domain_id
        self.sim = BaxterSim(domain_id, rate_hz=sim_rate).start()
        self.dp = rt.participant(domain_id)
        self.model_writer = rt.writer(self.dp, "/hsmm/model", rt.HsmmModel, rt.latched())
        self.teleop_writer = rt.writer(self.dp, "/teleop/command", rt.JointState)
        self.goal_writer = rt.writer(self.dp, "/remote/goal", rt.Int32)
        self.status = rt.Collector(rt.reader(self.dp, "/remote/status", rt.RemoteStatus))
        self.heartbeat = Heartbeat(domain_id, rate_hz=20.0)
        self.node = RemoteNode(domain_id, *node_args)

    def wait_status(self, predicate, timeout):
        """The first status satisfying `predicate` (arriving before the deadline:
        `timeout` on the fair-share clock of `world.waiting`)."""
        clock = ShareClock()
        while clock.elapsed() < timeout:
            for t, s in list(self.status.samples):
                if predicate(s):
                    return t, s
            assert self.node.proc.poll() is None, "remote_node died:\n" + self.node.log()
            time.sleep(0.02)
        raise AssertionError(f"no such status within {timeout} s; last: "
                             f"{self.status.values()[-1:]}\n{self.node.log()}")

    def close(self):
        code = self.node.stop()
        self.heartbeat.stop()
        self.status.stop()
        rt.close(self.dp)
        self.sim.stop()
        return code


def play(world, q, dt, hold_first, stop_index=None):
    """The operator: holds `q[0]` for `hold_first` seconds, then plays `q` at `dt`
    (with finite-difference velocities) on /teleop/command with the heartbeat on;
    at `stop_index` both stop (the link is lost). Returns what was sent:
    [(mono_ns, q)]."""
    sent = []
    lead = [q[0]] * int(round(hold_first / dt))
    samples = list(lead) + list(q[:stop_index])
    t_next = time.monotonic()
    for k, qk in enumerate(samples):
        v = (samples[k] - samples[k - 1]) / dt if k > 0 else np.zeros(7)
        world.teleop_writer.write(rt.JointState(
            header=rt.Header(stamp=rt.now_stamp()), name=LEFT,
            position=[float(x) for x in qk], velocity=[float(x) for x in v]))
        sent.append((time.monotonic_ns(), np.array(qk)))
        t_next += dt
        time.sleep(max(0.0, t_next - time.monotonic()))
    if stop_index is not None:
        world.heartbeat.pause()
    return sent


def node_late_s(world):
    """The remote's largest control-tick lateness (s), from its "stopped" line
    (after `world.close()`); 0 if it printed none."""
    stopped = [line for line in world.node.lines if " stopped" in line and "max_tick_late_ms=" in line]
    if not stopped:
        return 0.0
    return float(re.search(r"max_tick_late_ms=([\d.e+-]+)", stopped[-1]).group(1)) * 1e-3


def longest_gap_s(times_ns):
    """The longest gap between consecutive times (ns) in seconds; 0 for < 2."""
    t = np.sort(np.asarray(times_ns, dtype=np.int64))
    return float(np.diff(t).max()) * 1e-9 if len(t) > 1 else 0.0


def starved(late):
    """On this shared 2-core machine a process can be kept from running for a
    large part of a second. `late` = {what: seconds it ran late}; the timing
    figures of a test are asserted only when none of them reached a fifth of the
    heartbeat timeout (they are always recorded). What the remote decides is
    asserted regardless."""
    return {k: round(v, 3) for k, v in late.items() if v >= 0.2 * TIMEOUT}


def reach_interval(q):
    moving = np.nonzero(np.any(np.abs(np.diff(q, axis=0)) > 1e-9, axis=1))[0]
    return int(moving[0]), int(moving[-1]) + 1


def right_states(history):
    """The simulator's right-arm positions: (mono_ns array, positions array)."""
    states = [h for h in history if h["kind"] == "state"]
    return (np.array([h["mono_ns"] for h in states]),
            np.array([h["right"]["position"] for h in states]))


def command_checks(commands, period=PERIOD, catch_up=10):
    """Every accepted right-arm command within the limits; no step between
    consecutive commands beyond what the velocity limit allows in `catch_up`
    periods; over >= 100 ms, no faster than the velocity limit."""
    cmds = [(c["mono_ns"], np.array(c["command"])) for c in commands
            if c["side"] == "right" and c["accepted"] and c["mode"] == 1]
    assert cmds, "no position commands"
    for _, x in cmds:
        assert np.all(x >= kin.LOWER - 1e-12) and np.all(x <= kin.UPPER + 1e-12), x
    worst = 0.0
    for (t0, x0), (t1, x1) in zip(cmds, cmds[1:]):
        step = np.abs(x1 - x0) / (kin.VEL_MAX * period)
        worst = max(worst, float(step.max()))
        assert np.all(step <= catch_up + 1e-9), (t1, step)
    j = 0
    for i, (t1, x1) in enumerate(cmds):
        while j < i and t1 - cmds[j + 1][0] >= 100_000_000:
            j += 1
        t0, x0 = cmds[j]
        if t1 - t0 >= 100_000_000:
            speed = np.abs(x1 - x0) / ((t1 - t0) * 1e-9 + 2 * period)
            assert np.all(speed <= kin.VEL_MAX * 1.0001), (t1, speed)
    return len(cmds), worst


def mode_changes(samples):
    """[(arrival mono_ns, mode)] at each change of the reported mode."""
    out = []
    for t, s in samples:
        if not out or out[-1][1] != s.mode:
            out.append((t, s.mode))
    return out


# ---------------------------------------------------------------------- tests

@pytest.mark.parametrize("receptacle", ["A", "B", "C"])
def test_hotstab_finishes_alone_within_1cm(domain_id, hotstab_model, receptacle):
    model, ends = hotstab_model
    # A new demonstration, not learned from: the operator never repeats exactly.
    rng = np.random.default_rng(4242 + ord(receptacle))
    demo = hotstab.make_demonstration(rng, receptacle)
    first, last = reach_interval(demo.q)
    stop_index = first + int(0.7 * (last - first))

    world = World(domain_id)
    try:
        world.model_writer.write(model_message(model))
        world.wait_status(lambda s: s.revision == model["revision"], 30)
        # The operator's intent rides on the heartbeat (as operator_node sends a
        # goal declared on /operator/goal): the remote commits to it at the drop.
        goal = end_states_to(model, ends, receptacle)[0]
        world.heartbeat.frame_id = f"operator/{model['revision']},{goal},1"
        world.heartbeat.start()
        world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_TELEOP, 10)
        sent = play(world, demo.q, demo.dt, hold_first=1.5, stop_index=stop_index)
        last_beat = world.heartbeat.switches[-1]["last_sent_mono_ns"]
        t_auto, s_auto = world.wait_status(
            lambda s: s.mode == rt.RemoteStatus.MODE_AUTONOMOUS, 10)
        t_hold, s_hold = world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_HOLD, 30)
        time.sleep(0.3)
        q_end = world.sim.positions("right")
        history = list(world.sim.history)
        commands = list(world.sim.commands)
    finally:
        code = world.close()
    assert code == 0, world.node.log()

    # The switch: on the node's clock (from the last heartbeat it received) and
    # end to end (last heartbeat sent -> autonomous status received).
    node_latency = s_auto.since_heartbeat
    e2e_latency = (t_auto - last_beat) * 1e-9
    # When the node published it (its wall-clock stamp, on this machine's clock).
    wall_minus_mono = time.time_ns() - time.monotonic_ns()
    stamp_ns = s_auto.stamp.sec * 1_000_000_000 + s_auto.stamp.nanosec
    published_latency = (stamp_ns - wall_minus_mono - last_beat) * 1e-9
    # Teleop: the arm followed the operator, mirrored (tip distance, after the
    # first second of convergence from the neutral pose).
    times, positions = right_states(history)
    gaps = []
    for t, q in sent[120:]:
        i = int(np.searchsorted(times, t + 30_000_000))
        if i < len(times):
            gaps.append(np.linalg.norm(kin.fk(positions[i], "right")
                                       - kin.fk(kin.mirror(q), "right")))
    target = ends[receptacle] * [1, -1, 1]
    error_cm = 100 * float(np.linalg.norm(kin.fk(q_end, "right") - target))
    n_cmds, worst_step = command_checks(commands)
    late = {"remote_tick": node_late_s(world),
            "operator_sender": longest_gap_s([t for t, _ in sent]) - demo.dt,
            "simulator": longest_gap_s(times[times <= t_auto]) - PERIOD,
            "heartbeat": world.heartbeat.longest_gap_while_on() * 1e-9 - world.heartbeat.period}
    hungry = starved(late)
    result = {
        "test": "hotstab", "receptacle": receptacle, "end_error_cm": round(error_cm, 3),
        "starved_s": hungry,
        "switch_since_heartbeat_s": round(node_latency, 4),
        "switch_published_s": round(published_latency, 4),
        "switch_end_to_end_s": round(e2e_latency, 4),
        "goal": s_auto.goal_state, "goal_probability": round(s_auto.goal_probability, 3),
        "teleop_tip_gap_mean_cm": round(100 * float(np.mean(gaps)), 3),
        "teleop_tip_gap_max_cm": round(100 * float(np.max(gaps)), 3),
        "finished_after_s": round((t_hold - t_auto) * 1e-9, 2),
        "commands": n_cmds, "largest_step_in_periods": round(worst_step, 3),
    }
    print(result)
    record(result)
    # Never before the timeout; after it within a period and the node's own
    # lateness (its clock: the tick that saw the silence ran late).
    assert TIMEOUT < node_latency <= TIMEOUT + PERIOD + 0.05 + late["remote_tick"], result
    if not hungry and share_of_a_core() >= 0.5:
        assert e2e_latency <= TIMEOUT + PERIOD + 0.1 + late["remote_tick"], result
        assert np.mean(gaps) < 0.01 and np.max(gaps) < 0.04, result
    assert error_cm < 1.0, result
    assert s_auto.goal_state == goal and s_auto.goal_explicit, result
    assert "operator's intent" in s_auto.reason, s_auto.reason


def end_states_to(model, ends, receptacle):
    """The model's end states whose mean is nearest to `receptacle` (FK)."""
    out = []
    for g, tau in enumerate(model["end_probabilities"]):
        if tau > 0:
            p = kin.fk(np.array(model["means"][g]), "left")
            if min(ends, key=lambda r: np.linalg.norm(ends[r] - p)) == receptacle:
                out.append(g)
    return out


def test_explicit_goal_over_the_topic(domain_id, hotstab_model):
    """/remote/goal set: the remote can take over early in the reach (30 %)."""
    model, ends = hotstab_model
    receptacle = "B"
    goal = end_states_to(model, ends, receptacle)[0]
    demo = hotstab.make_demonstration(np.random.default_rng(99), receptacle)
    first, last = reach_interval(demo.q)
    world = World(domain_id)
    try:
        world.model_writer.write(model_message(model))
        world.wait_status(lambda s: s.revision == model["revision"], 30)
        world.heartbeat.start()
        world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_TELEOP, 10)
        world.goal_writer.write(rt.Int32(data=goal))
        world.wait_status(lambda s: s.goal_explicit and s.goal_state == goal, 10)
        play(world, demo.q, demo.dt, hold_first=1.5,
             stop_index=first + int(0.3 * (last - first)))
        _, s_auto = world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_AUTONOMOUS, 10)
        world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_HOLD, 30)
        time.sleep(0.3)
        q_end = world.sim.positions("right")
    finally:
        code = world.close()
    assert code == 0, world.node.log()
    error_cm = 100 * float(np.linalg.norm(kin.fk(q_end, "right") - ends[receptacle] * [1, -1, 1]))
    result = {"test": "explicit_goal", "receptacle": receptacle, "goal": goal,
              "status_goal": [s_auto.goal_state, s_auto.goal_explicit],
              "end_error_cm": round(error_cm, 3)}
    print(result)
    record(result)
    assert s_auto.goal_state == goal and s_auto.goal_explicit
    assert error_cm < 1.0, result


def test_plan_markers_during_the_autonomous_motion(domain_id, hotstab_model):
    """/remote/markers over DDS (issue 23): while the remote finishes the task
    alone it publishes the plan at `markers.rate` — a LINE_STRIP of at most
    `markers.max_path_points` tip positions ending at the goal state's target
    (this file's own FK of the mirrored mean, to 1e-9 m), the current state, the
    goal with its probability, in `markers.frame_id` — and a DELETEALL once the
    motion is finished (hold); nothing before the link is lost."""
    model, ends = hotstab_model
    receptacle, max_points = "C", 5
    goal = end_states_to(model, ends, receptacle)[0]
    demo = hotstab.make_demonstration(np.random.default_rng(7), receptacle)
    first, last = reach_interval(demo.q)
    world = World(domain_id, "--ros-args", "-p", "markers.rate:=10.0",
                  "-p", "markers.frame_id:=world",
                  "-p", f"markers.max_path_points:={max_points}")
    markers = rt.Collector(rt.reader(world.dp, "/remote/markers", rt.MarkerArray))
    try:
        world.model_writer.write(model_message(model))
        world.wait_status(lambda s: s.revision == model["revision"], 30)
        world.heartbeat.start()
        world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_TELEOP, 10)
        world.goal_writer.write(rt.Int32(data=goal))
        world.wait_status(lambda s: s.goal_explicit and s.goal_state == goal, 10)
        play(world, demo.q, demo.dt, hold_first=1.5,
             stop_index=first + int(0.3 * (last - first)))
        t_auto, _ = world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_AUTONOMOUS, 10)
        t_hold, _ = world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_HOLD, 30)

        def deleted_after_the_last_plan():
            # Judged on the markers topic alone: its DELETEALL and the hold status
            # go out in the same tick on two topics, and either may be received
            # first (stop 28's CI: the DELETEALL before the status, then waited for).
            arrays = list(markers.samples)
            last = max((t for t, a in arrays if any(m.ns == "remote/path" for m in a.markers)),
                       default=t_auto)
            return any(t > last and a.markers and a.markers[0].action == rt.Marker.DELETEALL
                       for t, a in arrays)

        clock = ShareClock()
        while not deleted_after_the_last_plan():
            assert clock.elapsed() < 10, "no DELETEALL after the motion finished"
            time.sleep(0.05)
        arrays = list(markers.samples)
    finally:
        markers.stop()
        code = world.close()
    assert code == 0, world.node.log()
    assert arrays, "no /remote/markers at all"
    assert all(t > t_auto - 200_000_000 for t, _ in arrays), "markers before the link was lost"
    plans = [a for _, a in arrays if any(m.ns == "remote/path" for m in a.markers)]
    assert len(plans) >= 2, f"{len(plans)} plan arrays"
    target = kin.fk(kin.mirror(model["means"][goal]), "right")
    for a in plans:
        assert all(m.header.frame_id == "world" for m in a.markers)
        strip = next(m for m in a.markers if m.ns == "remote/path")
        assert strip.type == rt.Marker.LINE_STRIP and 2 <= len(strip.points) <= max_points
        end = strip.points[-1]
        assert np.allclose([end.x, end.y, end.z], target, atol=1e-9, rtol=0), (end, target)
        goals = [m for m in a.markers if m.ns == "remote/goals" and m.type == rt.Marker.SPHERE]
        assert [m.id for m in goals] == [goal]
        p = goals[0].pose.position
        assert np.allclose([p.x, p.y, p.z], target, atol=1e-9, rtol=0)
        assert any(m.ns == "remote/current" for m in a.markers)
        assert len(a.markers) <= 5, len(a.markers)
    last_plan = max(t for t, a in arrays if any(m.ns == "remote/path" for m in a.markers))
    deletes = [(t, a) for t, a in arrays if a.markers and a.markers[0].action == rt.Marker.DELETEALL]
    assert deletes and deletes[0][0] > last_plan and len(deletes[0][1].markers) == 1
    lengths = [len(next(m for m in a.markers if m.ns == "remote/path").points) for a in plans]
    assert max(lengths) == max_points, f"the bound never reached: {lengths}"
    result = {"test": "plan_markers", "receptacle": receptacle, "goal": goal,
              "arrays": len(arrays), "plan_arrays": len(plans),
              "strip_points": sorted({len(next(m for m in a.markers if m.ns == "remote/path").points)
                                      for a in plans}),
              "autonomous_s": round((t_hold - t_auto) * 1e-9, 2)}
    print(result)
    record(result)


def test_a_late_remote_gets_the_last_model_at_once(domain_id, hotstab_model):
    """Reliable + transient-local: a remote started after the model was published
    gets the newest revision without a new publication."""
    model, _ = hotstab_model
    dp = rt.participant(domain_id)
    writer = rt.writer(dp, "/hsmm/model", rt.HsmmModel, rt.latched())
    for revision in (3, 4, 5):
        writer.write(model_message(model, revision=revision, model_id="late"))
    time.sleep(0.5)
    world = World(domain_id)
    try:
        t0 = time.monotonic_ns()
        t, _ = world.wait_status(lambda s: s.model_id == "late" and s.revision == 5, 20)
        time.sleep(0.3)
        revisions = sorted({s.revision for s in world.status.values() if s.model_id == "late"})
    finally:
        code = world.close()
        rt.close(dp)
    assert code == 0, world.node.log()
    result = {"test": "late_joiner", "revisions_seen": revisions,
              "first_status_with_model_s": round((t - t0) * 1e-9, 3)}
    print(result)
    record(result)
    assert revisions == [5]


def test_flapping_heartbeat(domain_id, hotstab_model):
    model, _ = hotstab_model
    timeout, resume = 0.25, 0.5
    world = World(domain_id, "--heartbeat-timeout", str(timeout),
                  "--ros-args", "-p", f"resume_delay:={resume}")
    try:
        world.model_writer.write(model_message(model))
        world.wait_status(lambda s: s.revision == model["revision"], 30)
        world.heartbeat.start()
        world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_TELEOP, 10)
        # The operator holds a pose a little away from neutral while the link
        # flaps: 5 Hz (gaps <= 0.1 s + one heartbeat period, shorter than the
        # timeout: no switch), 0.8 Hz (0.625 s off: lost; 0.625 s on: longer than
        # resume_delay, back to teleop), 1.5 Hz (0.33 s off: lost; 0.33 s on: too
        # short to resume), then steady.
        pose = kin.NEUTRAL + [0.1, -0.05, 0.05, 0.1, 0.0, -0.05, 0.1]
        stop = threading.Event()

        def operator():
            while not stop.is_set():
                world.teleop_writer.write(rt.JointState(
                    header=rt.Header(stamp=rt.now_stamp()), name=LEFT,
                    position=[float(x) for x in pose]))
                stop.wait(0.01)

        sender = threading.Thread(target=operator, daemon=True)
        sender.start()
        time.sleep(1.0)
        phases = []
        for hz, seconds in [(5, 3.0), (0.8, 5.0), (1.5, 3.0)]:
            phases.append((time.monotonic_ns(), hz))
            world.heartbeat.flap(hz, seconds, block=True)
        time.sleep(1.5)
        # back in teleop with the heartbeat steady (later on a starved machine)
        wait_for(lambda: (world.status.values() or [None])[-1] is not None
                 and world.status.values()[-1].mode == rt.RemoteStatus.MODE_TELEOP,
                 "teleop again after the flapping", timeout=10)
        stop.set()
        sender.join()
        alive = world.node.proc.poll() is None
        statuses = list(world.status.samples)
        switches = list(world.heartbeat.switches)
        commands = list(world.sim.commands)
        sender_late = world.heartbeat.longest_gap_while_on(phases[0][0]) * 1e-9 \
            - world.heartbeat.period
    finally:
        code = world.close()
    assert alive and code == 0, world.node.log()
    n_cmds, worst_step = command_checks(commands)
    changes = mode_changes(statuses)
    # The heartbeat's own sender (a Python thread) or the remote starved for
    # part of the 0.25 s timeout: the remote is right to see a loss the flap
    # schedule did not make, so the schedule's timing is not asserted then
    # (what it decided still is: no exit, bounded commands, a loss seen, back to
    # teleop at the end).
    hungry = {k: round(v, 3) for k, v in {"heartbeat_sender": sender_late,
                                          "remote_tick": node_late_s(world)}.items()
              if v >= 0.4 * timeout}
    result = {"test": "flapping", "mode_changes": [(round((t - changes[0][0]) * 1e-9, 2), m)
                                                   for t, m in changes],
              "commands": n_cmds, "largest_step_in_periods": round(worst_step, 3),
              "starved_s": hungry}
    print(result)
    record(result)
    assert rt.RemoteStatus.MODE_AUTONOMOUS in [m for _, m in changes], result
    assert changes[-1][1] == rt.RemoteStatus.MODE_TELEOP, result
    if hungry:
        return
    # Each entry into autonomous >= timeout after the last heartbeat sent; each
    # return to teleop after >= resume_delay of steady heartbeat (the switch log
    # is on the same monotonic clock; statuses arrive after the decision).
    slack = 0.03e9
    for (t, mode), (_, before) in zip(changes[1:], changes):
        if mode == rt.RemoteStatus.MODE_AUTONOMOUS:
            off = [s for s in switches if s["state"] == "off" and s["mono_ns"] <= t]
            assert off, f"autonomous at {t} with no switch-off before it: {result}"
            assert t - off[-1]["last_sent_mono_ns"] >= timeout * 1e9, (t, off[-1])
        if mode == rt.RemoteStatus.MODE_TELEOP and before != rt.RemoteStatus.MODE_WAITING:
            on = [s for s in switches if s["state"] == "on" and s["mono_ns"] <= t][-1]
            assert t - on["mono_ns"] >= resume * 1e9 - slack, (t, on)
            # No loss of the link (a gap longer than the timeout) in between.
            lost = [s for s in switches if s["state"] == "off"
                    and on["mono_ns"] < s["mono_ns"] < t
                    and _gap_after(switches, s) > timeout * 1e9]
            assert not lost, (t, on, lost)
    # 5 Hz: the link is never lost.
    five_hz = (phases[0][0], phases[1][0])
    assert not [c for c in changes if five_hz[0] <= c[0] < five_hz[1]], changes
    # 5 Hz: no change; 0.8 Hz: about 4 losses and 3 returns; 1.5 Hz: one loss;
    # steady: one return. Never more than the policy allows.
    assert len(changes) <= 14, changes


def test_invalid_models_and_commands_are_refused(domain_id, hotstab_model):
    model, _ = hotstab_model
    good = model_message(model, revision=50, model_id="good")
    world = World(domain_id)
    try:
        world.model_writer.write(good)
        world.wait_status(lambda s: s.model_id == "good" and s.revision == 50, 30)
        bad_writer = rt.writer(world.dp, "/hsmm/model", rt.HsmmModel, rt.latched())

        def variant(change, **kw):
            m = model_message(model, **{"revision": 60, "model_id": "good", **kw})
            change(m)
            return m

        k = len(model["priors"])
        invalid = {
            "NaN mean": variant(lambda m: m.means.__setitem__(3, float("nan"))),
            "wrong size": variant(lambda m: m.means.pop()),
            "not SPD": variant(lambda m: m.covariances.__setitem__(0, -1.0)),
            "absurd K": variant(lambda m: setattr(m, "priors", [1e-6] * 100_000)),
            "K beyond max_states": variant(lambda m: _grow(m, 600)),
            "wrong joints": variant(lambda m: setattr(m, "dimension_names", RIGHT)),
            "rows do not sum to 1": variant(
                lambda m: m.transition_probabilities.__setitem__(0, 0.5)),
            "transition index >= K": variant(lambda m: m.transition_to.__setitem__(0, k)),
            "duplicate transition": variant(lambda m: (m.transition_from.insert(0, m.transition_from[0]),
                                                        m.transition_to.insert(0, m.transition_to[0]),
                                                        m.transition_probabilities.insert(0, 0.5))),
        }
        assert k < 600
        for name, msg in invalid.items():
            before = len(world.node.lines)
            bad_writer.write(msg)
            deadline = time.monotonic() + 10
            while not any("model rejected" in line for line in world.node.lines[before:]):
                assert time.monotonic() < deadline, f"{name}: no rejection\n{world.node.log()}"
                time.sleep(0.02)
        # An older revision with no operator paired (no heartbeat yet) is not
        # refused for good but kept pending (remote_node::session): not used.
        before = len(world.node.lines)
        bad_writer.write(variant(lambda m: None, revision=10))
        deadline = time.monotonic() + 10
        while not any("model kept pending" in line for line in world.node.lines[before:]):
            assert time.monotonic() < deadline, f"older revision: not kept pending\n{world.node.log()}"
            time.sleep(0.02)
        time.sleep(0.5)
        last = world.status.values()[-1]
        reasons = [line for line in world.node.lines if "model rejected" in line]

        # Malformed teleop commands while the link is up: ignored, the arm stays.
        world.heartbeat.start()
        world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_TELEOP, 10)
        time.sleep(0.5)
        q0 = world.sim.positions("right")
        far = list(kin.NEUTRAL + 0.5)
        bad_from = time.monotonic()
        for k in range(150):
            bad = [
                rt.JointState(name=LEFT, position=far[:6]),                       # lengths
                rt.JointState(name=LEFT[:6], position=far[:6]),                   # missing
                rt.JointState(name=LEFT, position=[float("nan")] + far[1:]),      # NaN
                rt.JointState(name=LEFT, position=far, velocity=[0.0] * 3),       # velocity
            ][k % 4]
            world.teleop_writer.write(bad)
            time.sleep(0.01)
        bad_s = time.monotonic() - bad_from
        moved = float(np.abs(world.sim.positions("right") - q0).max())
        ignored = [line for line in world.node.lines if "ignored a teleop command" in line]
        # A good revision is still taken.
        world.model_writer.write(model_message(model, revision=51, model_id="good"))
        world.wait_status(lambda s: s.revision == 51, 10)
    finally:
        code = world.close()
    assert code == 0, world.node.log()
    result = {"test": "invalid", "status_model": [last.model_id, last.revision],
              "rejections": len(reasons), "teleop_warnings": len(ignored),
              "arm_moved_rad": moved}
    print(result)
    for line in reasons:
        print("  ", line[line.find("model rejected"):][:160])
    record(result)
    assert (last.model_id, last.revision) == ("good", 50)
    assert len(reasons) == len(invalid)
    assert moved < 1e-9, moved
    # Rate-limited: at most one warning a second (+1) over the bad commands'
    # span (1.5 s; longer when the writer here was starved).
    assert 1 <= len(ignored) <= int(bad_s) + 2, (bad_s, ignored)


def _gap_after(switches, off):
    """How long no heartbeat was sent from the last one before `off` until the
    heartbeat came back on (or forever)."""
    later = [s["mono_ns"] for s in switches if s["state"] == "on" and s["mono_ns"] > off["mono_ns"]]
    return (later[0] if later else float("inf")) - off["last_sent_mono_ns"]


def _grow(m, k):
    """A structurally valid model with `k` states (more than max_states)."""
    d = 7
    m.priors = [1.0 / k] * k
    m.initial = [1.0] + [0.0] * (k - 1)
    m.means = list(kin.NEUTRAL) * k
    eye = [1e-3 if r == c else 0.0 for r in range(d) for c in range(r + 1)]
    m.covariances = eye * k
    trans = np.zeros((k, k))
    for i in range(k - 1):
        trans[i, i + 1] = 1.0
    rt.set_transitions(m, trans)
    m.end_probabilities = [0.0] * (k - 1) + [1.0]
    m.duration_counts = [1] * k
    m.duration_means = [10.0] * k
    m.duration_variances = [1.0] * k
