"""The Rust `baxter` crate against the test world's independent numpy description
(`tests/world/kinematics.py`): both transcribe `shared/notes/baxter.md` (the
baxter_description URDF, finger_length 0.1127), written by different people.

Compared: joint names, limits, velocity limits, neutral pose, mirror signs, and the
gripper-tip pose (position and orientation) at the zero and neutral poses and at
500 seeded random configurations within the limits, for both arms. No DDS.

    .venv/bin/python -m pytest tests/test_interop_kinematics.py
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from world import kinematics as kin

REPO = Path(__file__).resolve().parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))


@pytest.fixture(scope="module")
def rust_fk():
    subprocess.run(["cargo", "build", "-q", "-p", "baxter", "--example", "fk"],
                   cwd=REPO, check=True)
    proc = subprocess.Popen([str(TARGET / "debug" / "examples" / "fk")],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)

    def ask(request):
        proc.stdin.write(json.dumps(request) + "\n")
        proc.stdin.flush()
        reply = json.loads(proc.stdout.readline())
        assert "error" not in reply, reply
        return reply

    yield ask
    proc.stdin.close()
    assert proc.wait(timeout=10) == 0


def test_constants_agree(rust_fk):
    c = rust_fk({"constants": True})
    for side in ("left", "right"):
        assert c["names"][side] == kin.joint_names(side)
    assert c["lower"] == kin.LOWER.tolist()
    assert c["upper"] == kin.UPPER.tolist()
    assert c["velocity"] == kin.VEL_MAX.tolist()
    assert c["neutral"] == kin.NEUTRAL.tolist()
    assert c["mirror_signs"] == kin.MIRROR_SIGNS.tolist()


def configurations():
    rng = np.random.default_rng(20261213)
    fixed = [np.zeros(7), kin.NEUTRAL, kin.LOWER, kin.UPPER]
    return fixed + [rng.uniform(kin.LOWER, kin.UPPER) for _ in range(500)]


@pytest.mark.parametrize("side", ["left", "right"])
def test_tip_pose_agrees(rust_fk, side):
    worst = 0.0
    for q in configurations():
        got = rust_fk({"arm": side, "q": q.tolist()})
        want = kin.tip_pose(q, side)
        np.testing.assert_allclose(got["position"], want[:3, 3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(got["rotation"], want[:3, :3], rtol=0, atol=1e-12)
        worst = max(worst, float(np.abs(np.array(got["position"]) - want[:3, 3]).max()))
    print(f"{side}: largest position difference {worst:.2e} m")


def test_mirrored_joints_reflect_the_tip_in_both(rust_fk):
    for q in configurations()[:50]:
        left = np.array(rust_fk({"arm": "left", "q": q.tolist()})["position"])
        right = np.array(rust_fk({"arm": "right", "q": kin.mirror(q).tolist()})["position"])
        np.testing.assert_allclose(right, left * [1, -1, 1], rtol=0, atol=1e-12)
