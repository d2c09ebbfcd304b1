"""The Baxter simulator: its stepping rule (pure) and its behaviour over DDS."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from world import kinematics as kin
from world import ros_types as rt
from world.conftest import wait_until
from world.sim import COMMAND_TOPIC, STATE_TOPIC, Arm, BaxterSim

P, V = rt.JointCommand.POSITION_MODE, rt.JointCommand.VELOCITY_MODE
LEFT = kin.joint_names("left")


def cmd(mode, values, names=None):
    return rt.JointCommand(mode=mode, command=list(values),
                           names=list(LEFT[:len(values)] if names is None else names))


# ----------------------------------------------------------------- stepping rule

def test_position_command_is_velocity_limited_then_converges():
    arm = Arm("left", kin.NEUTRAL)
    target = kin.NEUTRAL + [1.0, 0.3, -0.2, 0.5, 2.0, 0.1, -1.0]
    arm.apply(cmd(P, target))
    dt = 0.01
    for _ in range(20):
        before = arm.position.copy()
        arm.step(dt)
        assert np.all(np.abs(arm.position - before) <= kin.VEL_MAX * dt + 1e-12)
    np.testing.assert_allclose(np.abs(arm.velocity[[0, 4]]), [1.5, 4.0])
    for _ in range(200):
        arm.step(dt)
    np.testing.assert_allclose(arm.position, target, atol=1e-12)
    np.testing.assert_allclose(arm.velocity, 0, atol=1e-9)


def test_velocity_mode_integrates_and_is_clamped():
    arm = Arm("left", kin.NEUTRAL)
    arm.apply(cmd(V, [0.5, -9.0]))
    for _ in range(50):
        arm.step(0.02)
    assert arm.position[0] == pytest.approx(0.5 * 50 * 0.02)
    assert arm.position[1] == pytest.approx(-0.55 - 1.5 * 50 * 0.02)
    assert arm.position[2:].tolist() == kin.NEUTRAL[2:].tolist()  # not commanded


def test_joint_limits_clamp_positions():
    arm = Arm("left", kin.NEUTRAL)
    arm.apply(cmd(P, [5.0, -5.0]))
    arm.apply(cmd(V, [4.0], names=["left_w1"]))  # joints hold their own commands
    for _ in range(400):
        arm.step(0.01)
    assert arm.position[0] == kin.UPPER[0] and arm.position[1] == kin.LOWER[1]
    assert arm.position[5] == kin.UPPER[5] and arm.velocity[5] == 0.0


def test_other_modes_are_position():
    arm = Arm("left", kin.NEUTRAL)
    arm.apply(cmd(rt.JointCommand.TORQUE_MODE, [0.01]))
    arm.step(0.01)
    assert arm.position[0] == pytest.approx(0.01)


def test_malformed_commands_are_recognised():
    arm = Arm("left", kin.NEUTRAL)
    assert arm.check(cmd(P, [0.1, 0.2], names=["left_s0"]))
    assert arm.check(cmd(P, [0.1], names=["right_s0"]))
    assert arm.check(cmd(P, [0.1, 0.2], names=["left_s0", "left_s0"]))
    assert arm.check(cmd(P, [float("nan")]))
    assert arm.check(cmd(V, [float("inf")]))
    assert arm.check(cmd(P, [0.1, 0.2])) == ""


# ------------------------------------------------------------------ over DDS

@pytest.fixture
def peer(domain_id):
    dp = rt.participant(domain_id)
    yield dp
    rt.close(dp)


def send(writer, command, reader_timeout=10.0):
    from world.demonstrator import wait_matched
    assert wait_matched(writer, reader_timeout), "simulator never matched the writer"
    writer.write(command)


def test_sim_follows_commands_over_dds(domain_id, peer):
    with BaxterSim(domain_id, rate_hz=100) as sim:
        states = rt.Collector(rt.reader(peer, STATE_TOPIC, rt.JointState))
        left = rt.writer(peer, COMMAND_TOPIC.format(side="left"), rt.JointCommand)
        right = rt.writer(peer, COMMAND_TOPIC.format(side="right"), rt.JointCommand)
        send(left, cmd(P, [0.6, -0.3]))
        send(right, rt.JointCommand(mode=V, command=[-0.5],  names=["right_e0"]))
        assert wait_until(lambda: abs(sim.positions("left")[0] - 0.6) < 1e-9, 10)
        assert wait_until(lambda: sim.positions("right")[2] < -0.3, 10)
        assert states.wait_for(lambda v: len(v) > 50, 10)
        states.stop()

    js = states.values()
    assert js[0].name[:7] == LEFT and js[0].name[14] == "head_pan"
    assert all(len(m.position) == len(m.velocity) == 15 and m.effort == [] for m in js)
    s0 = np.array([m.position[0] for m in js])
    v0 = np.array([m.velocity[0] for m in js])
    assert np.all(np.abs(v0) <= 1.5 + 1e-9) and v0.max() == pytest.approx(1.5)
    assert np.all(np.diff(s0) >= -1e-12)
    assert s0[-1] == pytest.approx(0.6)
    # Right e0 in velocity mode: exactly -0.5 rad/s per simulated step (record).
    e0 = np.array([h["right"]["position"][2] for h in sim.history if h["kind"] == "state"])
    steps = np.diff(e0)
    moving = steps[steps < 0]
    np.testing.assert_allclose(moving[1:-1], -0.5 * sim.dt, rtol=1e-9)
    accepted = [c for c in sim.commands if c["accepted"]]
    assert {c["side"] for c in accepted} == {"left", "right"}


def test_sim_ignores_malformed_commands(domain_id, peer):
    with BaxterSim(domain_id, rate_hz=50) as sim:
        w = rt.writer(peer, COMMAND_TOPIC.format(side="left"), rt.JointCommand)
        start = sim.positions("left")
        send(w, cmd(P, [0.5, 0.1], names=["left_s0"]))
        send(w, cmd(P, [0.5], names=["right_s0"]))
        send(w, cmd(P, [float("nan")]))
        send(w, cmd(P, [-0.2], names=["left_w2"]))  # a good one, last
        assert wait_until(lambda: len(sim.commands) == 4, 10)
        assert wait_until(lambda: abs(sim.positions("left")[6] + 0.2) < 1e-9, 10)
        np.testing.assert_array_equal(sim.positions("left")[:6], start[:6])
    assert [c["accepted"] for c in sim.commands] == [False, False, False, True]
    assert sim.commands[2]["command"] == [None]


def test_sim_scrambled_names_and_start_pose(domain_id, peer):
    start = kin.NEUTRAL + 0.1
    with BaxterSim(domain_id, rate_hz=20, left_start=start, scramble_names=True):
        states = rt.Collector(rt.reader(peer, STATE_TOPIC, rt.JointState))
        assert states.wait_for(lambda v: len(v) >= 2, 10)
        states.stop()
    m = states.values()[-1]
    assert m.name[0] == "head_pan" and sorted(m.name) == sorted(
        LEFT + kin.joint_names("right") + ["head_pan"])
    by_name = dict(zip(m.name, m.position))
    np.testing.assert_allclose([by_name[n] for n in LEFT], start)
    np.testing.assert_allclose([by_name[n] for n in kin.joint_names("right")],
                               kin.neutral("right"))


def test_sim_cli_records_and_stops_on_sigterm(domain_id, peer, tmp_path):
    record = tmp_path / "sim.jsonl"
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(__file__)))
    proc = subprocess.Popen([sys.executable, "-m", "world.sim", "--domain", str(domain_id),
                             "--rate", "50", "--record", str(record)], env=env)
    try:
        w = rt.writer(peer, COMMAND_TOPIC.format(side="left"), rt.JointCommand)
        send(w, cmd(P, [0.3]), reader_timeout=20)
        states = rt.Collector(rt.reader(peer, STATE_TOPIC, rt.JointState))
        assert states.wait_for(lambda v: any(abs(m.position[0] - 0.3) < 1e-9 for m in v), 20)
        states.stop()
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
    lines = [json.loads(x) for x in record.read_text().splitlines()]
    assert lines[0]["kind"] == "meta" and lines[0]["dt"] == pytest.approx(0.02)
    commands = [x for x in lines if x["kind"] == "command"]
    assert commands and commands[0]["names"] == ["left_s0"] and commands[0]["accepted"]
    last = [x for x in lines if x["kind"] == "state"][-1]
    assert last["left"]["position"][0] == pytest.approx(0.3)


# ----------------------------------------------------------------- sensors

def test_sensor_settings_are_checked():
    from world.sim import check_sensors
    assert check_sensors({"left": ("0.001", "14")}) == {"left": (0.001, 14)}
    for bad, what in (({"head": (0.001, 14)}, "side"), ({"left": (-1, 14)}, "finite"),
                      ({"left": ("x", 14)}, "finite"), ({"left": (0.001, 3.5)}, "whole"),
                      ({"left": (0.001, 40)}, "whole"), ({"left": 0.001}, "(sigma, bits)")):
        with pytest.raises(ValueError, match=what):
            check_sensors(bad)


def test_sim_publishes_noisy_quantised_states_and_records_true_ones(domain_id, peer):
    step = 2 * np.pi / 2 ** 14
    with BaxterSim(domain_id, rate_hz=100, sensors={"left": (1e-3, 14), "right": (1e-3, 0)},
                   sensor_seed=3) as sim:
        states = rt.Collector(rt.reader(peer, STATE_TOPIC, rt.JointState))
        assert states.wait_for(lambda v: len(v) > 200, 20)
        states.stop()
    js = np.array([m.position for m in states.values()])
    true_left, true_right = kin.clamp(kin.neutral("left")), kin.clamp(kin.neutral("right"))
    # The arms rest: the record is the true pose, always.
    rec = [h for h in sim.history if h["kind"] == "state"]
    assert all(h["left"]["position"] == true_left.tolist() for h in rec)
    assert sim.history[0]["sensors"] == {"left": {"sigma": 1e-3, "bits": 14},
                                         "right": {"sigma": 1e-3, "bits": 0}}
    left, right = js[:, :7], js[:, 7:14]
    # Left: on the 14-bit grid, and noisy about the true pose with σ ≈ 1 mrad.
    np.testing.assert_allclose(left / step, np.round(left / step), atol=1e-6)
    assert 0.8e-3 < np.std(left - true_left) < 1.2e-3
    # Right: not quantised, σ ≈ 1 mrad; the head untouched.
    assert not np.allclose(right / step, np.round(right / step), atol=1e-6)
    assert 0.8e-3 < np.std(right - true_right) < 1.2e-3
    assert np.all(js[:, 14] == 0.0)
