"""The demonstrator: kinesthetic playback into the simulator, and `ros2 topic pub`."""

import os
import subprocess
import sys

import numpy as np
import pytest

from world import hotstab
from world import kinematics as kin
from world import ros_types as rt
from world.demonstrator import DEMONSTRATION_TOPIC, RECORDING_TOPIC, Demonstrator
from world.sim import BaxterSim


@pytest.fixture
def peer(domain_id):
    dp = rt.participant(domain_id)
    yield dp
    rt.close(dp)


def test_kinesthetic_playback_moves_the_sim_arm(domain_id, peer):
    demo = hotstab.generate(11)[2]  # a reach to C
    q = demo.q[::2]  # every 0.02 s, to keep the test short
    marks = rt.Collector(rt.reader(peer, RECORDING_TOPIC, rt.Bool))
    with BaxterSim(domain_id, rate_hz=100) as sim, Demonstrator(domain_id) as user:
        user.move_to(q[0], duration_s=0.5)
        user.play(q, 0.02)
        assert marks.wait_for(lambda v: len(v) == 2, 10)
        final = sim.positions("left")
    marks.stop()
    assert [m.data for m in marks.values()] == [True, False]
    np.testing.assert_allclose(final, q[-1], atol=1e-9)
    np.testing.assert_allclose(kin.fk(final), demo.end_point, atol=1e-6)
    # While recording, the arm stayed on the demonstrated path.
    (t_on, _), (t_off, _) = user.marks
    during = [h["left"]["position"] for h in sim.history
              if h["kind"] == "state" and t_on < h["mono_ns"] < t_off]
    assert len(during) > 100
    for p in during:
        assert np.min(np.max(np.abs(q - p), axis=1)) < 0.01


@pytest.mark.parametrize("qos", ["humble", "jazzy"])
def test_topic_pub_repeats_one_message(domain_id, peer, qos):
    q = hotstab.generate(12)[0].q[::10]
    got = rt.Collector(rt.reader(peer, DEMONSTRATION_TOPIC, rt.JointTrajectory))
    with Demonstrator(domain_id) as user:
        # each copy acknowledged before the next: a late-matching reader of a
        # depth-1 (Humble) writer would see only the last (publish_trajectory)
        sent = user.publish_trajectory(q, 0.1, repeat=3, qos=qos, linger=0.5, ack_each=True)
    assert got.wait_for(lambda v: len(v) == 3, 10)
    got.stop()
    msgs = got.values()
    assert all(m == msgs[0] for m in msgs) and msgs[0] == sent
    m = msgs[0]
    assert m.joint_names == kin.joint_names("left")
    assert len(m.points) == len(q)
    np.testing.assert_array_equal([p.positions for p in m.points], q)
    assert rt.stamp_to_sec(m.points[-1].time_from_start) == pytest.approx(0.1 * (len(q) - 1))
    assert m.points[3].velocities == []


def test_transient_local_reader_does_not_match_jazzy_pub(domain_id, peer):
    got = rt.Collector(rt.reader(peer, DEMONSTRATION_TOPIC, rt.JointTrajectory, rt.latched()))
    with Demonstrator(domain_id, match_timeout=1.0) as user:
        user.publish_trajectory(np.zeros((2, 7)), 0.1, qos="jazzy", linger=0.3)
    assert not got.wait_for(lambda v: v, 0.5)
    got.stop()


def test_cli_topic_pub(domain_id, peer, tmp_path):
    demos = tmp_path / "demos.json"
    hotstab.write_demonstrations(demos, hotstab.generate(1, per_receptacle=1)[:1])
    got = rt.Collector(rt.reader(peer, DEMONSTRATION_TOPIC, rt.JointTrajectory))
    env = dict(os.environ, PYTHONPATH=os.path.dirname(os.path.dirname(__file__)))
    subprocess.run([sys.executable, "-m", "world.demonstrator", "--domain", str(domain_id),
                    "--demos", str(demos), "--mode", "topic-pub", "--repeat", "2",
                    "--ack-each", "--pause", "0"], env=env, check=True, timeout=60)
    assert got.wait_for(lambda v: len(v) == 2, 10)
    got.stop()
    assert len(got.values()[0].points) == len(hotstab.generate(1, 1)[0].q)
