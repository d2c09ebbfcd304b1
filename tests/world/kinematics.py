"""Baxter arm kinematics for the Python test world (numpy).

An implementation independent of the Rust `baxter` crate, from the
baxter_description URDF numbers (see shared notes, baxter.md):

* each arm mounts on the torso (the base frame) at `ARM_MOUNT[side]`;
* each of the 7 joints is a fixed transform `Trans(xyz) · RPY(r, p, y)` followed by a
  rotation about its own z axis by the joint angle (URDF: `RPY = Rz(y)·Ry(p)·Rx(r)`);
* after w2: hand +0.11355 z, gripper_base +0.025 z, gripper tip +(0.1127 + 0.02) z
  (the extended narrow finger).

Also: joint limits and velocity limits, the neutral pose, the left -> right mirror
map (`(-s0, s1, -e0, e1, -w0, w1, -w2)`, which is the reflection y -> -y), and a
damped-least-squares position IK with a numerical Jacobian that stays within the
joint limits.
"""

import math

import numpy as np

JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
SIDES = ("left", "right")

# Joint origins (xyz, rpy) relative to the previous link, the same for both arms.
JOINT_ORIGINS = (
    ((0.055695, 0.0, 0.011038), (0.0, 0.0, 0.0)),
    ((0.069, 0.0, 0.27035), (-math.pi / 2, 0.0, 0.0)),
    ((0.102, 0.0, 0.0), (math.pi / 2, 0.0, math.pi / 2)),
    ((0.069, 0.0, 0.26242), (-math.pi / 2, -math.pi / 2, 0.0)),
    ((0.10359, 0.0, 0.0), (math.pi / 2, 0.0, math.pi / 2)),
    ((0.01, 0.0, 0.2707), (-math.pi / 2, -math.pi / 2, 0.0)),
    ((0.115975, 0.0, 0.0), (math.pi / 2, 0.0, math.pi / 2)),
)

# Arm mounts on the torso: (xyz, yaw).
ARM_MOUNT = {
    "left": ((0.024645, 0.219645, 0.118588), math.pi / 4),
    "right": ((0.024645, -0.219645, 0.118588), -math.pi / 4),
}

HAND_OFFSET = 0.11355
GRIPPER_BASE_OFFSET = 0.025
FINGER_LENGTH = 0.1127
TIP_OFFSET = FINGER_LENGTH + 0.02
# From the w2 frame to the gripper tip, along z.
TOOL_Z = HAND_OFFSET + GRIPPER_BASE_OFFSET + TIP_OFFSET

LOWER = np.array([-1.70168, -2.147, -3.05418, -0.05, -3.059, -1.5708, -3.059])
UPPER = np.array([1.70168, 1.047, 3.05418, 2.618, 3.059, 2.094, 3.059])
VEL_MAX = np.array([1.5, 1.5, 1.5, 1.5, 4.0, 4.0, 4.0])

NEUTRAL = np.array([0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0])
MIRROR_SIGNS = np.array([-1.0, 1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def joint_names(side):
    """`left_s0 ... left_w2` (or `right_...`)."""
    if side not in SIDES:
        raise ValueError(f"side must be 'left' or 'right', not {side!r}")
    return [f"{side}_{j}" for j in JOINTS]


def mirror(q):
    """Left-arm joints -> the mirrored right-arm joints (and back; also velocities)."""
    return MIRROR_SIGNS * np.asarray(q, dtype=float) + 0.0  # + 0.0: no -0.0


def neutral(side="left"):
    """The neutral pose of `side` (the right one is the mirrored left one)."""
    return NEUTRAL.copy() if side == "left" else mirror(NEUTRAL)


def within_limits(q, tol=1e-9):
    """True when every joint of `q` is inside its limits."""
    q = np.asarray(q, dtype=float)
    return bool(np.all(q >= LOWER - tol) and np.all(q <= UPPER + tol))


def clamp(q):
    """`q` clamped to the joint limits."""
    return np.clip(np.asarray(q, dtype=float), LOWER, UPPER)


def _rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _transform(xyz, rot):
    t = np.eye(4)
    t[:3, :3] = rot
    t[:3, 3] = xyz
    return t


def _origin(xyz, rpy):
    r, p, y = rpy
    return _transform(xyz, _rot_z(y) @ _rot_y(p) @ _rot_x(r))


_JOINT_FIXED = [_origin(xyz, rpy) for xyz, rpy in JOINT_ORIGINS]
_MOUNT = {side: _transform(xyz, _rot_z(yaw)) for side, (xyz, yaw) in ARM_MOUNT.items()}
_TOOL = _transform((0.0, 0.0, TOOL_Z), np.eye(3))


def tip_pose(q, side="left"):
    """4x4 pose of the gripper tip in the base (torso) frame for joints `q`."""
    q = np.asarray(q, dtype=float)
    if q.shape != (7,):
        raise ValueError(f"expected 7 joint angles, got shape {q.shape}")
    t = _MOUNT[side].copy()
    for fixed, angle in zip(_JOINT_FIXED, q):
        t = t @ fixed @ _transform((0.0, 0.0, 0.0), _rot_z(angle))
    return t @ _TOOL


def fk(q, side="left"):
    """Position (x, y, z) of the gripper tip in the base frame, metres."""
    return tip_pose(q, side)[:3, 3]


def jacobian(q, side="left", eps=1e-6):
    """3x7 position Jacobian of `fk`, by central differences."""
    q = np.asarray(q, dtype=float)
    jac = np.zeros((3, 7))
    for i in range(7):
        dq = np.zeros(7)
        dq[i] = eps
        jac[:, i] = (fk(q + dq, side) - fk(q - dq, side)) / (2 * eps)
    return jac


def ik(target, seed=None, side="left", tol=1e-5, max_iter=300, damping=0.05,
       max_step=0.2):
    """Damped-least-squares position IK; returns `(q, error_m)`.

    Iterates `dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e` from `seed` (default: neutral), each step
    limited to `max_step` rad and clamped to the joint limits; stops when the tip is
    within `tol` metres of `target`. The caller checks `error_m`.
    """
    target = np.asarray(target, dtype=float)
    q = clamp(neutral(side) if seed is None else seed)
    err = target - fk(q, side)
    for _ in range(max_iter):
        if np.linalg.norm(err) < tol:
            break
        jac = jacobian(q, side)
        dq = jac.T @ np.linalg.solve(jac @ jac.T + damping**2 * np.eye(3), err)
        biggest = np.max(np.abs(dq))
        if biggest > max_step:
            dq *= max_step / biggest
        q = clamp(q + dq)
        err = target - fk(q, side)
    return q, float(np.linalg.norm(err))
