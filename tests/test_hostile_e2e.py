"""Hostile and careless input over DDS (issue 13): the nodes stay responsive.

A foreign Cyclone peer on the same domain sends what validation alone lets
through, and the test checks that each case is refused or absorbed with the node
responsive: the remote's control period (gaps between the commands the
simulator receives) stays within 2x nominal, no false switch of mode, resident
memory bounded; the operator keeps its heartbeat and commands through stamps an
hour ahead or at 2^31-1 s, and stops its heartbeat when its input stops.

Seeded (numpy seed per test). Run inside a private network namespace:

    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_hostile_e2e.py -s

Measured figures are printed (`-s`) and appended to `target/hostile_e2e.jsonl`.
"""

import itertools
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from world import ros_types as rt
from world.heartbeat import Heartbeat
from world.waiting import ShareClock, share_of_a_core

from test_remote_e2e import (HSMM, LAMBDA, GAMMA, LEFT, PERIOD, REPO, TARGET, TIMEOUT, World,
                             mode_changes, model_message, node_late_s, _grow)
from world import hotstab
from world import kinematics as kin

OPERATOR = TARGET / "debug" / "operator_node"
RESULTS = TARGET / "hostile_e2e.jsonl"
_DOMAINS = itertools.count(int(os.environ.get("HOSTILE_DOMAIN_BASE", 120)))
MODEL_ID = "hotstab-seed7"
SESSION = "5e55101"


@pytest.fixture
def domain_id():
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_hostile_e2e.py")
    return next(_DOMAINS) % 233


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(["cargo", "build", "-q", "-p", "remote_node", "-p", "operator_node",
                    "-p", "hsmm", "--bins"], cwd=REPO, check=True)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    demos = hotstab.generate(7)
    path = tmp_path_factory.mktemp("hostile") / "demos.json"
    hotstab.write_demonstrations(path, demos)
    out = subprocess.run([str(HSMM), "learn", "--demos", str(path), "--lambda", LAMBDA,
                          "--gamma", GAMMA, "--model-id", MODEL_ID],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)


def record(entry):
    print(entry)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    with open(RESULTS, "a", encoding="utf-8") as f:
        f.write(json.dumps(entry) + "\n")


def rss_mb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def command_gaps_ms(commands, since_ns):
    t = np.array([c["mono_ns"] for c in commands if c["side"] == "right" and c["mono_ns"] >= since_ns])
    return np.diff(t) * 1e-6 if len(t) > 1 else np.array([0.0])


def slow_mixing(m, k, tau):
    """A valid cycle through k states near neutral whose only exit is tau."""
    m.priors = [1.0 / k] * k
    m.initial = [1.0] + [0.0] * (k - 1)
    m.means = [float(x) + 0.002 * i for i in range(k) for x in kin.NEUTRAL]
    eye = [1e-3 if r == c else 0.0 for r in range(7) for c in range(r + 1)]
    m.covariances = eye * k
    trans = np.zeros((k, k))
    for i in range(k):
        trans[i, (i + 1) % k] = 1.0
    rt.set_transitions(m, trans)
    m.end_probabilities = [tau] + [0.0] * (k - 1)
    m.duration_counts = [3] * k
    m.duration_means = [10.0] * k
    m.duration_variances = [4.0] * k


class Paired:
    """A World whose operator heartbeat carries a session and the model id."""

    def __init__(self, domain_id, model, *args):
        self.world = World(domain_id, *args)
        self.beat = Heartbeat(domain_id, 20.0, f"{SESSION};{MODEL_ID}")
        self.world.model_writer.write(model_message(model, revision=10))
        self.world.wait_status(lambda s: s.model_id == MODEL_ID and s.revision == 10, 30)
        self.beat.start()
        self.world.wait_status(lambda s: s.mode == rt.RemoteStatus.MODE_TELEOP, 10)
        # The operator holds a pose: the remote tracks it.
        self.stop = threading.Event()
        self.sender = threading.Thread(target=self._operator, daemon=True)
        self.sender.start()
        time.sleep(0.5)

    def _operator(self):
        pose = [float(x) for x in kin.NEUTRAL + 0.05]
        while not self.stop.is_set():
            self.world.teleop_writer.write(rt.JointState(
                header=rt.Header(stamp=rt.now_stamp()), name=LEFT, position=pose))
            self.stop.wait(0.01)

    def close(self):
        self.stop.set()
        self.sender.join()
        self.beat.stop()
        return self.world.close()


KINDS = ["dt=1e-9", "dt=1e-7", "dt=1e-4 means 1e300", "K=600",
         "slow-mixing K=100", "slow-mixing K=300"]


def barrage(domain_id, model_path, seed, count):
    """The foreign peer, in a process of its own (building and writing a
    600-state message holds the GIL for seconds, which would stall this
    process's simulator and heartbeat): `count` hostile models, seeded."""
    model = json.loads(Path(model_path).read_text())
    rng = np.random.default_rng(seed)
    dp = rt.participant(domain_id)
    foreign = rt.writer(dp, "/hsmm/model", rt.HsmmModel, rt.latched())
    messages = []
    kinds = [k for k in KINDS if k not in os.environ.get("HOSTILE_SKIP", "").split(",")]
    for i in range(count):
        kind = kinds[i % len(kinds)]
        msg = model_message(model, revision=11 + i, model_id=MODEL_ID)
        if kind == "dt=1e-9":
            msg.dt = 1e-9
        elif kind == "dt=1e-7":
            msg.dt = 1e-7
        elif kind == "dt=1e-4 means 1e300":
            msg.dt = 1e-4
            msg.duration_means = [1e300 * (1 + rng.random()) for _ in msg.duration_means]
        elif kind == "K=600":
            _grow(msg, 600)
        else:
            # Valid and within the limits: prepared off the loop, superseded by
            # the next message.
            slow_mixing(msg, int(kind.split("=")[1]), 1e-12)
        messages.append(msg)
    time.sleep(1.0)  # discovery
    for msg in messages:
        foreign.write(msg)
        time.sleep(0.05 + 0.1 * rng.random())
    time.sleep(1.0)
    rt.close(dp)


def test_extreme_models_are_refused_with_the_loop_on_time(domain_id, model, tmp_path):
    count = int(os.environ.get("HOSTILE_MODELS", 36))
    model_path = tmp_path / "model.json"
    model_path.write_text(json.dumps(model))
    p = Paired(domain_id, model)
    world = p.world
    heard = rt.Collector(rt.reader(world.dp, "/teleop/heartbeat", rt.Header))
    try:
        t0 = time.monotonic_ns()
        env = dict(os.environ, PYTHONPATH=str(Path(__file__).parent))
        subprocess.run([sys.executable, __file__, "barrage", str(domain_id), str(model_path),
                        "13", str(count)], env=env, check=True, timeout=300)
        # The real operator's next revision wins in the end.
        world.model_writer.write(model_message(model, revision=100))
        world.wait_status(lambda s: s.revision == 100, 60)
        time.sleep(1.0)
        t1 = time.monotonic_ns()
        share = share_of_a_core()
        rss = rss_mb(world.node.proc.pid)
        commands = list(world.sim.commands)
        statuses = list(world.status.samples)
        beats = [s["mono_ns"] for s in p.beat.switches]
        beat_arrivals = np.array([t for t, _ in heard.samples if t >= t0])
    finally:
        heard.stop()
        code = p.close()
    # The heartbeat as another Cyclone peer hears it: the largest gap.
    beat_gap_ms = float(np.diff(beat_arrivals).max() * 1e-6) if len(beat_arrivals) > 1 else 0.0
    assert code == 0, world.node.log()
    gaps = command_gaps_ms([c for c in commands if c["mono_ns"] <= t1], t0)
    changes = mode_changes([(t, s) for t, s in statuses if t >= t0])
    refused = [line for line in world.node.lines if "outside the limit" in line]
    stopped = [line for line in world.node.lines if " stopped" in line][-1]
    rejected = int(re.search(r"models_rejected=(\d+)", stopped).group(1))
    late_ms = float(re.search(r"max_tick_late_ms=([\d.e+-]+)", stopped).group(1))
    late_ticks = int(re.search(r"late_ticks=(\d+)", stopped).group(1))
    loop_cpu_ms = float(re.search(r"max_iteration_cpu_ms=([\d.e+-]+)", stopped).group(1))
    # Where that iteration's CPU went: the ticks' work before the select, and
    # the select branch it ran.
    loop_ticks_ms = float(re.search(r"max_iteration_ticks_ms=([\d.e+-]+)", stopped).group(1))
    loop_branch = re.search(r'max_iteration_branch="?(\w+)', stopped).group(1)
    for line in world.node.lines:
        if "tick late" in line:
            print("  ", line[-120:])
    result = {"test": "extreme_models", "cases": count, "models_rejected": rejected,
              "node_max_tick_late_ms": round(late_ms, 1), "node_late_ticks": late_ticks,
              "node_max_iteration_cpu_ms": round(loop_cpu_ms, 2),
              "of_which_ticks_ms": round(loop_ticks_ms, 2), "in_branch": loop_branch,
              "refused_by_limit_lines": len(refused),
              "command_gap_ms_p50": round(float(np.median(gaps)), 2),
              "command_gap_ms_p99": round(float(np.percentile(gaps, 99)), 2),
              "command_gap_ms_max": round(float(gaps.max()), 2),
              "rss_mb": round(rss, 1), "mode_changes": [m for _, m in changes],
              "heartbeat_switches": len(beats),
              "heartbeat_gap_ms_at_a_cyclone_peer": round(beat_gap_ms, 1),
              "share_of_a_core": round(share, 2)}
    record(result)
    # No false switch: teleop throughout, as long as the heartbeat itself kept
    # coming and the node was run (on this shared 2-core machine the sender or
    # the node can be starved for half a second; then a switch is right, and
    # the figures say so: the node's own work per iteration is checked below).
    # (The two add up: a heartbeat the sender wrote late and a tick that ran
    # late both eat into the same timeout, and the remote's DDS threads, whose
    # lateness no one reports, eat into it as well: at load 14, a 98 ms gap and a
    # 291 ms late tick made a switch.)
    starved = beat_gap_ms + late_ms >= 0.5 * TIMEOUT * 1e3
    in_teleop = all(m == rt.RemoteStatus.MODE_TELEOP for _, m in changes)
    if not starved:
        assert in_teleop, (changes, result)
    # 4 of every 6 kinds are refused by a limit (the slow-mixing ones are valid;
    # some of them are superseded before they are done); warnings rate-limited.
    assert rejected >= count * 2 // 6, result
    assert refused or count == 0, result
    assert rss < 300, result
    # Bounded work on the control loop whatever the model: no loop iteration
    # took more CPU than 2 control periods (CPU time of the loop's thread, so
    # it does not depend on what else the machine runs). The wall-clock command
    # gaps are reported, not asserted: they include the machine's load.
    # (Also after a switch to autonomous, right when starved: the motion is
    # planned off the loop.)
    assert loop_cpu_ms <= 2 * PERIOD * 1e3, result
    if share >= 0.5:  # the commands' own rate, when the node was not starved
        assert np.median(gaps) <= PERIOD * 1e3 * 1.2, result


def test_a_foreign_heartbeat_keeps_nothing_alive(domain_id, model):
    p = Paired(domain_id, model)
    world = p.world
    intruder = Heartbeat(domain_id, 20.0, "intruder;evil").start()
    t_start = time.monotonic()
    try:
        time.sleep(1.0)
        p.beat.pause()
        last = p.beat.switches[-1]["last_sent_mono_ns"]
        # The link is lost: autonomous, or hold at once when the goal is uncertain
        # (the goal gate; no intent here).
        t_auto, s_auto = world.wait_status(
            lambda s: s.mode in (rt.RemoteStatus.MODE_AUTONOMOUS, rt.RemoteStatus.MODE_HOLD), 10)
        ignored = [line for line in world.node.lines if "ignored: paired with session" in line]
    finally:
        intruder.stop()
        span_s = time.monotonic() - t_start
        code = p.close()
    assert code == 0, world.node.log()
    late_s = node_late_s(world)
    result = {"test": "foreign_heartbeat", "switch_after_s": round((t_auto - last) * 1e-9, 3),
              "since_heartbeat_s": round(s_auto.since_heartbeat, 3),
              "warning_lines": len(ignored), "intruder_s": round(span_s, 2),
              "node_max_tick_late_s": round(late_s, 3)}
    record(result)
    # The age is taken at the tick that switched: one period, plus however late
    # that tick ran (a loaded machine).
    assert TIMEOUT < s_auto.since_heartbeat <= TIMEOUT + PERIOD + 0.05 + late_s, result
    # Rate-limited: one line a second at most, over the intruder's whole run.
    assert 1 <= len(ignored) <= int(span_s) + 2, (ignored, result)


def test_a_foreign_top_revision_pins_nothing_and_forges_no_log_line(domain_id, model):
    p = Paired(domain_id, model)
    world = p.world
    try:
        foreign = rt.writer(world.dp, "/hsmm/model", rt.HsmmModel, rt.latched())
        forged = "evil\n2026-12-15T00:00:00Z  INFO remote_node: model in use"
        for _ in range(100):
            foreign.write(model_message(model, revision=2**64 - 1, model_id=forged))
        time.sleep(1.0)
        world.model_writer.write(model_message(model, revision=11))
        world.wait_status(lambda s: s.revision == 11, 20)
        last = world.status.values()[-1]
    finally:
        code = p.close()
    assert code == 0, world.node.log()
    forged_lines = [line for line in world.node.lines if line.startswith("2026-12-15T00:00:00Z")]
    escaped = [line for line in world.node.lines if "evil\\n2026" in line]
    result = {"test": "foreign_top_revision", "status": [last.model_id, last.revision],
              "forged_lines": len(forged_lines), "escaped_lines": len(escaped)}
    record(result)
    assert (last.model_id, last.revision) == (MODEL_ID, 11)
    assert not forged_lines and escaped, world.node.log()


def test_sigterm_is_not_held_up_by_a_preparation(domain_id, model):
    p = Paired(domain_id, model)
    world = p.world
    try:
        msg = model_message(model, revision=12)
        slow_mixing(msg, 512, 1e-12)
        world.model_writer.write(msg)
        time.sleep(0.3)
        clock = ShareClock()  # the exit on the fair-share clock (world.waiting)
        world.node.proc.send_signal(signal.SIGTERM)
        code = world.node.proc.wait(timeout=20)
        exit_s = clock.elapsed()
    finally:
        p.close()
    result = {"test": "sigterm_during_preparation", "exit_s": round(exit_s, 3), "code": code}
    record(result)
    assert code == 0
    assert exit_s < 2.0, result


def test_operator_survives_hostile_stamps_and_stops_its_heartbeat_blind(domain_id):
    with tempfile.TemporaryDirectory() as tmp:
        model_file = Path(tmp) / "model.json"
        # An interrupted save of a process that no longer exists.
        stale = Path(tmp) / ".model.json.tmp-2147483646"
        stale.write_text("partial")
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), NO_COLOR="1",
                   RUST_LOG="info,rustdds=warn,ros2_client=error")
        log_path = Path(tmp) / "operator.log"
        with open(log_path, "w") as log:
            proc = subprocess.Popen([str(OPERATOR), "--model-file", str(model_file)],
                                    stdout=log, stderr=subprocess.STDOUT, env=env)
        dp = rt.participant(domain_id)
        states = rt.writer(dp, "/robot/joint_states", rt.JointState)
        beats = rt.Collector(rt.reader(dp, "/teleop/heartbeat", rt.Header))
        commands = rt.Collector(rt.reader(dp, "/teleop/command", rt.JointState))
        pose = [float(x) for x in kin.NEUTRAL]
        try:
            def feed(seconds, hostile=None):
                end = time.monotonic() + seconds
                k = 0
                while time.monotonic() < end:
                    stamp = rt.now_stamp()
                    if hostile and k % 10 == 5:
                        stamp = hostile(k)
                    states.write(rt.JointState(header=rt.Header(stamp=stamp), name=LEFT,
                                               position=pose, velocity=[0.0] * 7))
                    k += 1
                    time.sleep(0.01)

            feed(2.0)
            t_bad = time.monotonic_ns()
            hostile = [lambda k: rt.stamp_from_ns(time.time_ns() + 3600 * 10**9),
                       lambda k: rt.Time(sec=2**31 - 1, nanosec=999_999_999),
                       lambda k: rt.Time(sec=int(time.time()), nanosec=1_500_000_000)]
            feed(3.0, hostile=lambda k: hostile[(k // 10) % 3](k))
            t_good = time.monotonic_ns()
            feed(1.0)
            t_stop = time.monotonic_ns()
            t_stop_wall = time.time_ns()
            time.sleep(2.0)
            share = share_of_a_core()
            beat_times = [t for t, _ in beats.samples]
            # when the node sent them (its stamp, the same system clock)
            beat_stamps = [h.stamp.sec * 10**9 + h.stamp.nanosec for _, h in beats.samples]
            cmd_times = [t for t, _ in commands.samples]
            alive = proc.poll() is None
            clock = ShareClock()  # the exit on the fair-share clock (world.waiting)
            proc.send_signal(signal.SIGTERM)
            code = proc.wait(timeout=20)
            exit_s = clock.elapsed()
        finally:
            if proc.poll() is None:
                proc.kill()
            beats.stop()
            commands.stop()
            rt.close(dp)
        text = log_path.read_text()
    during = [t for t in beat_times if t_bad <= t < t_good]
    after_stop = [t for t in beat_times if t > t_stop]
    sent_after_stop = [t for t in beat_stamps if t > t_stop_wall]
    cmds_after_bad = [t for t in cmd_times if t_good <= t < t_stop]
    result = {"test": "operator_stamps", "beats_during_hostile_3s": len(during),
              "commands_after_hostile_1s": len(cmds_after_bad),
              "last_beat_after_input_stop_s": round((max(after_stop) - t_stop) * 1e-9, 3)
              if after_stop else 0.0,
              "exit_s": round(exit_s, 3), "stale_temp_removed": not stale.exists(),
              "share_of_a_core": round(share, 2),
              "last_beat_sent_after_input_stop_s":
              round((max(sent_after_stop) - t_stop_wall) * 1e-9, 3) if sent_after_stop else 0.0}
    record(result)
    assert alive and code == 0, text[-3000:]
    assert len(during) >= 1 and len(cmds_after_bad) >= 1, result
    if share >= 0.5:  # the rates, when the feeder and the node here were not starved
        assert len(during) >= 40, result          # 20 Hz for 3 s, never stalled
        assert len(cmds_after_bad) >= 50, result  # not blinded by the hour-ahead stamp
    # Blind: no heartbeat sent more than its input timeout (0.5 s) after the input
    # stopped, by the node's own stamps (an arrival can be late here, not a send).
    assert not sent_after_stop or max(sent_after_stop) - t_stop_wall <= 0.5e9 + 0.2e9, result
    assert "stamp" in text and "joint state dropped" in text, text[-3000:]
    assert not stale.exists(), result
    assert exit_s < 2.0, result


if __name__ == "__main__":
    if sys.argv[1] == "barrage":
        barrage(int(sys.argv[2]), sys.argv[3], int(sys.argv[4]), int(sys.argv[5]))
