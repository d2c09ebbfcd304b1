"""A third skill with a loop: reach a valve's handle, turn it once around, rest.

Two valves in front of Baxter's left arm (base frame, metres):

    V1 = (0.72, 0.52, 0.02)   turned clockwise (seen along the forearm)
    V2 = (0.80, 0.64, 0.02)   turned counter-clockwise

A demonstration:

* starts near `START` (each joint offset by N(0, 0.03) rad, at most 0.08) and
  dwells there 0.3-0.7 s;
* reaches the handle in 1.8-2.6 s along a straight joint-space line timed by
  minimum jerk (end spread N(0, 2 mm) per axis, at most 5 mm);
* pauses on the handle 0.3-0.6 s;
* turns the valve once: the wrist (w0, w1) goes once around a loop of
  0.25 rad amplitude (spread N(1, 0.05)), `q = q_h + A((cos φ − 1)u +
  sin φ·v)`, `φ` from 0 to ±2π by minimum jerk in 2.0-3.0 s — so the arm comes
  back exactly to the pose it started the turn from (the gripper tip runs a
  closed loop of about 20-30 cm);
* rests there 1.0-1.5 s.

The end pose equals the pose of the pause before the turn: a learner that tells
poses apart by where they are only puts the pause and the end in one state.

    python -m world.valve --seed 1 --out demos.json
"""

import argparse
import json
from dataclasses import dataclass

import numpy as np

from . import kinematics as kin

GOALS = {
    "V1": np.array([0.72, 0.52, 0.02]),
    "V2": np.array([0.80, 0.64, 0.02]),
}
DIRECTION = {"V1": 1.0, "V2": -1.0}
START = np.array([0.3, -0.4, -0.3, 1.2, 0.2, 1.0, 0.0])
# The loop's plane in joint space: w0, w1 (indices 4, 5).
U = np.array([0, 0, 0, 0, 0.0, 1.0, 0])
V = np.array([0, 0, 0, 0, 1.0, 0.0, 0])
AMPLITUDE = 0.25


@dataclass
class Demonstration:
    """One demonstration: joint samples `q` (N x 7, left arm) every `dt` seconds;
    `turn` is the slice of samples of the turn."""

    receptacle: str  # the valve's name (for symmetry with world.hotstab)
    target: np.ndarray
    q: np.ndarray
    dt: float
    turn: slice

    @property
    def end_point(self):
        return kin.fk(self.q[-1], "left")

    def tip_path(self, part=None):
        """Gripper tip positions (N x 3) of the samples (of `part`, a slice)."""
        q = self.q if part is None else self.q[part]
        return np.array([kin.fk(x, "left") for x in q])


def arc_length(points):
    """Length of a polyline (N x 3)."""
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def _minimum_jerk(x):
    return x**3 * (10 - 15 * x + 6 * x**2)


def _segment(a, b, seconds, dt):
    n = max(2, int(round(seconds / dt)))
    s = _minimum_jerk(np.arange(1, n + 1) / n)
    return a + s[:, None] * (b - a)


def make_demonstration(rng, goal, dt=0.01):
    """One demonstration at valve `goal` ("V1" or "V2"), drawing from `rng`."""
    q0 = kin.clamp(START + np.clip(rng.normal(0.0, 0.03, 7), -0.08, 0.08))
    end = GOALS[goal] + np.clip(rng.normal(0.0, 0.002, 3), -0.005, 0.005)
    qh, err = kin.ik(end, seed=q0, side="left", tol=1e-6)
    if err > 1e-4:
        raise RuntimeError(f"IK failed for {end}: {err:.4f} m off")
    amp = AMPLITUDE * float(np.clip(rng.normal(1.0, 0.05), 0.85, 1.15))
    n = max(2, int(round(rng.uniform(2.0, 3.0) / dt)))
    phi = DIRECTION[goal] * 2 * np.pi * _minimum_jerk(np.arange(1, n + 1) / n)
    loop = qh + amp * ((np.cos(phi) - 1)[:, None] * U + np.sin(phi)[:, None] * V)
    loop[-1] = qh  # exactly back (cos 2π − 1 and sin 2π round to ~1e-16)
    parts = [
        np.repeat(q0[None], int(round(rng.uniform(0.3, 0.7) / dt)), axis=0),
        _segment(q0, qh, rng.uniform(1.8, 2.6), dt),
        np.repeat(qh[None], int(round(rng.uniform(0.3, 0.6) / dt)), axis=0),
    ]
    first = sum(len(p) for p in parts) - 1  # the last pause sample: the turn's start
    parts += [loop, np.repeat(qh[None], int(round(rng.uniform(1.0, 1.5) / dt)), axis=0)]
    q = np.concatenate(parts)
    speed = np.abs(np.diff(q, axis=0)) / dt
    if not (all(kin.within_limits(row) for row in q) and np.all(speed <= kin.VEL_MAX)):
        raise RuntimeError("demonstration left the joint or velocity limits")
    return Demonstration(goal, GOALS[goal].copy(), q, dt, slice(first, first + n + 1))


def generate(seed=0, per_receptacle=3, dt=0.01):
    """`per_receptacle` demonstrations at each valve, in the order V1, V2, V1, …"""
    rng = np.random.default_rng(seed)
    return [make_demonstration(rng, g, dt) for _ in range(per_receptacle) for g in GOALS]


def demonstrations_json(demos):
    return {
        "dt": demos[0].dt,
        "dimension_names": kin.joint_names("left"),
        "demonstrations": [d.q.tolist() for d in demos],
    }


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m world.valve", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--per-goal", type=int, default=3)
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    demos = generate(args.seed, args.per_goal, args.dt)
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(demonstrations_json(demos), f)
    for d in demos:
        tip = d.tip_path(d.turn)
        print(f"{d.receptacle}: {len(d.q)} samples, turn tip arc {100 * arc_length(tip):.1f} cm, "
              f"back within {1000 * np.linalg.norm(tip[-1] - tip[0]):.2f} mm")


if __name__ == "__main__":
    main()
