"""Forward kinematics, mirroring and IK of world.kinematics."""

import math

import numpy as np
import pytest

from world import kinematics as kin


def random_configs(n, seed=0, margin=0.1):
    rng = np.random.default_rng(seed)
    return rng.uniform(kin.LOWER + margin, kin.UPPER - margin, size=(n, 7))


def test_zero_pose_by_hand():
    # At q = 0 every joint frame keeps the arm straight along the mount's x axis:
    # reach = the x offsets of s0, s1, e0 + the z offset of e1 + x of w0 + z of w1
    # + x of w2 + the tool; height = mount + s0 z + s1 z - e1 x - w1 x.
    reach = 0.055695 + 0.069 + 0.102 + 0.26242 + 0.10359 + 0.2707 + 0.115975 + kin.TOOL_Z
    height = 0.118588 + 0.011038 + 0.27035 - 0.069 - 0.01
    c = math.cos(math.pi / 4)
    np.testing.assert_allclose(kin.fk(np.zeros(7), "left"),
                               [0.024645 + c * reach, 0.219645 + c * reach, height],
                               atol=1e-9)
    np.testing.assert_allclose(kin.fk(np.zeros(7), "right"),
                               [0.024645 + c * reach, -0.219645 - c * reach, height],
                               atol=1e-9)


def test_tool_offset():
    assert kin.TOOL_Z == pytest.approx(0.11355 + 0.025 + 0.1127 + 0.02)


def test_mirrored_joints_reflect_the_tip():
    for q in random_configs(20):
        left = kin.fk(q, "left")
        right = kin.fk(kin.mirror(q), "right")
        np.testing.assert_allclose(right, left * [1, -1, 1], atol=1e-9)


def test_mirror_is_an_involution_within_limits():
    for q in random_configs(20, seed=1, margin=0.0):
        assert kin.within_limits(kin.mirror(q))
        np.testing.assert_array_equal(kin.mirror(kin.mirror(q)), q)
    assert kin.within_limits(kin.NEUTRAL)
    np.testing.assert_array_equal(kin.neutral("right"),
                                  [0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0])


def test_s0_rotates_the_tip_about_the_mount():
    # s0 is a vertical axis through the mount (plus its small x offset).
    q = kin.NEUTRAL.copy()
    a = kin.fk(q)
    q[0] = 0.5
    b = kin.fk(q)
    assert a[2] == pytest.approx(b[2], abs=1e-9)
    axis = np.array(kin.ARM_MOUNT["left"][0][:2]) + 0.055695 * math.cos(math.pi / 4)
    assert np.linalg.norm(a[:2] - axis) == pytest.approx(np.linalg.norm(b[:2] - axis))


def test_ik_round_trip():
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = kin.clamp(kin.NEUTRAL + rng.normal(0, 0.25, 7))
        target = kin.fk(q)
        sol, err = kin.ik(target, seed=kin.NEUTRAL)
        assert err < 1e-4
        assert kin.within_limits(sol)
        np.testing.assert_allclose(kin.fk(sol), target, atol=1e-4)


def test_ik_right_arm():
    target = kin.fk(kin.mirror(kin.NEUTRAL), "right") + [0.1, -0.05, 0.05]
    sol, err = kin.ik(target, seed=kin.neutral("right"), side="right")
    assert err < 1e-4 and kin.within_limits(sol)


def test_ik_out_of_reach_stays_within_limits():
    sol, err = kin.ik([3.0, 3.0, 3.0], max_iter=100)
    assert err > 1.0
    assert kin.within_limits(sol)
