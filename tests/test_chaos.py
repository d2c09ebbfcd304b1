"""The chaos campaign (`launch_scripts/scenario/chaos.py`): its parts, and its
short form over DDS.

* the fault plan is a function of the seed (a replay runs the same faults);
* the jump check finds a command that leaps and passes a ramp at the limit, a
  burst of late commands, and a restart that starts where the arm is;
* `test_chaos_short`: three minutes of random faults on the two sites over the
  emulated DexROV link, every invariant checked, 0 violations (the 30-minute
  campaign is `launch_scripts/chaos.sh`, its figures in docs/sessions.md).

Run inside a private network namespace:

    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_chaos.py -s
"""

import argparse
import json
import os
import random
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path[:0] = [str(HERE), str(REPO / "launch_scripts")]

from scenario import chaos  # noqa: E402
from world import kinematics as kin  # noqa: E402


class FakeRecord:
    """The parts of `metrics.SimRecord` the jump check reads."""

    def __init__(self, states, commands):
        self.mono_ns = np.asarray([t for t, _ in states], dtype=np.int64)
        self.right = np.asarray([q for _, q in states], dtype=float).reshape(-1, 7)
        self.left = self.right
        self.commands = [{"side": "right", "mode": 1, "accepted": True, "mono_ns": t,
                          "names": kin.joint_names("right"), "command": list(q)}
                         for t, q in commands]

    def index_at(self, mono_ns):
        return max(0, int(np.searchsorted(self.mono_ns, mono_ns, side="right")) - 1)


def ramp(n, speed, t0=0, period=0.01, q0=None):
    q0 = np.zeros(7) if q0 is None else q0
    return [(int(t0 + k * period * 1e9), q0 + speed * k * period) for k in range(n)]


def test_the_plan_is_the_seeds():
    a = chaos.draw_plan(random.Random(7), 50)
    b = chaos.draw_plan(random.Random(7), 50)
    c = chaos.draw_plan(random.Random(8), 50)
    assert a == b and a != c
    assert {k for k, _ in chaos.draw_plan(random.Random(1), 2000)} == set(chaos.FAULTS)


def test_a_ramp_at_the_limit_and_a_late_burst_are_no_jumps():
    cmds = ramp(100, kin.VEL_MAX * 0.99)
    # a tick 80 ms late, then its commands delivered 30 us apart
    late = [(cmds[-1][0] + int(0.09e9) + 30_000 * k, cmds[-1][1] + kin.VEL_MAX * 0.09)
            for k in range(3)]
    rec = FakeRecord(ramp(100, kin.VEL_MAX * 0.99), cmds + late)
    r = chaos.command_jumps(rec, "right", 0.01)
    assert r["jumps"] == 0 and r["pairs_checked"] == 103, r


def test_a_leap_is_a_jump():
    cmds = ramp(50, np.zeros(7))
    t, q = cmds[-1]
    leap = q.copy()
    leap[3] += 0.4  # 0.4 rad in one period: far beyond any joint's speed
    rec = FakeRecord(ramp(50, np.zeros(7)), cmds + [(t + int(0.01e9), leap)])
    r = chaos.command_jumps(rec, "right", 0.01)
    assert r["jumps"] == 1 and r["examples"][0]["joint"] == "right_e1", r


def test_a_restart_is_checked_against_the_arm():
    states = ramp(300, np.zeros(7), q0=np.full(7, 0.2))
    before = ramp(10, np.zeros(7), q0=np.full(7, 0.2))
    # 2 s without commands, then the new process starts where the arm is ...
    good = [(before[-1][0] + int(2e9), np.full(7, 0.2))]
    r = chaos.command_jumps(FakeRecord(states, before + good), "right", 0.01)
    assert r["jumps"] == 0, r
    # ... or, wrongly, at another pose
    bad = [(before[-1][0] + int(2e9), np.full(7, 0.8))]
    r = chaos.command_jumps(FakeRecord(states, before + bad), "right", 0.01)
    assert r["jumps"] == 1, r


@pytest.mark.skipif(os.environ.get("HSMM_CHAOS") != "1",
                    reason="the short chaos campaign runs with HSMM_CHAOS=1")
def test_chaos_short(tmp_path):
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_chaos.py")
    subprocess.run(["cargo", "build", "-q", "-p", "remote_node", "-p", "operator_node",
                    "--bins"], cwd=REPO, check=True)
    out = tmp_path / "chaos"
    p = subprocess.run([sys.executable, "-m", "scenario.chaos", "--minutes", "3", "--seed", "3",
                        "--profile", "debug", "--domain", "61", "--out", str(out)],
                       cwd=REPO, capture_output=True, text=True, timeout=1500,
                       env=dict(os.environ,
                                PYTHONPATH=f"{REPO / 'tests'}:{REPO / 'launch_scripts'}"))
    print(p.stdout[-4000:])
    report = json.loads((out / "report.json").read_text())
    assert report["violation"] is None, (report["violation"], p.stdout[-3000:], p.stderr[-2000:])
    assert p.returncode == 0, p.stderr[-3000:]
    assert sum(report["faults"].values()) >= 10, report["faults"]
    # checked only after a fault of their own: a teleop cut, a service call, a reset
    drawn = ("receptacle", "services", "pre_reset_autonomy")
    assert all(v > 0 for k, v in report["checks"].items() if k not in drawn), report["checks"]


def a_campaign(tmp_path):
    args = argparse.Namespace(out=str(tmp_path / "out"), teleop_within=5.0)
    c = chaos.Campaign(args, say=lambda _: None)
    c.model_file = tmp_path / "model.json"
    c.model_file.write_text(json.dumps({"model_id": "new", "revision": 9}))
    return c


def test_autonomy_on_a_model_from_before_a_reset_is_a_violation(tmp_path):
    c = a_campaign(tmp_path)
    c.resets.append(("new", {"old"}))
    # before the remote has the new model, the old one may still be in use ...
    c.check_status((1, chaos.AUTONOMOUS, "old", 0, 0.0, 5, True))
    assert c.violation is None
    # ... once it used the new one, going back to the old one is a violation
    c.check_status((2, chaos.TELEOP, "new", 3, 0.0, -1, False))
    c.check_status((3, chaos.AUTONOMOUS, "new", 3, 0.0, 5, True))
    assert c.violation is None and c.checks["pre_reset_autonomy"] == 1
    c.check_status((4, chaos.AUTONOMOUS, "old", 0, 0.0, 5, True))
    assert c.violation["invariant"] == "never autonomous on a model from before a reset"


def test_the_share_timeline_counts_a_share_of_the_wall():
    tl = chaos.ShareTimeline()
    tl.mono, tl.shares = [0, 10_000_000_000], [0.0, 2.0]  # 10 s wall at a fifth of a core
    assert abs(tl.at(5_000_000_000) - 1.0) < 1e-9
    assert abs(tl.at(10_000_000_000) - tl.at(0) - 2.0) < 1e-9


def test_a_stamp_offset_file(tmp_path):
    from world import sim
    f = tmp_path / "offset"
    assert sim.read_offset_ns(f) == 0
    f.write_text("-3.5\n")
    assert sim.read_offset_ns(f) == -3_500_000_000
    f.write_text("soon")
    with pytest.raises(ValueError, match="offset"):
        sim.read_offset_ns(f)


def test_a_remote_deaf_to_the_heartbeats_of_its_site_is_a_violation(tmp_path):
    c = a_campaign(tmp_path)
    c.hb_arrivals = [int(k * 0.05e9) for k in range(2000)]  # 100 s of heartbeats at 20 Hz
    # heard one 4 s ago (a SIGSTOP): 80 missed, no violation
    c.check_status((int(100e9), chaos.TELEOP, "new", 3, 4.0, -1, False))
    assert c.violation is None and c.checks["hears_heartbeats"] == 1
    # a status read late (the monitor's first poll reads the backlog): only the
    # heartbeats before it count
    c.check_status((int(10e9), chaos.TELEOP, "new", 3, 0.01, -1, False))
    assert c.violation is None
    # heard none for 60 s while 1 200 reached its site
    c.check_status((int(100e9), chaos.AUTONOMOUS, "new", 3, 60.0, 5, True))
    assert c.violation["invariant"] == "the remote hears the heartbeats its site carries"
