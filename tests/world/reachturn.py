"""A second skill for checking defaults: reach, then turn the wrist (a valve turn).

Four goals on a horizontal plane in front of Baxter's left arm, 12 cm apart on a
square (z = 0.0 m of the base frame):

    G1 = (0.70, 0.50, 0.0)   G2 = (0.82, 0.50, 0.0)
    G3 = (0.70, 0.62, 0.0)   G4 = (0.82, 0.62, 0.0)

A demonstration:

* starts near a pose of its own (`START`, each joint offset by N(0, 0.03) rad, at
  most 0.08) and dwells there 0.3-0.7 s;
* reaches the goal in 1.8-2.6 s along a straight joint-space line timed by minimum
  jerk (end spread N(0, 2 mm) per axis, at most 5 mm);
* pauses 0.3-0.6 s, then turns the wrist (w2) by +0.9 rad (G1, G2) or -0.9 rad
  (G3, G4), spread N(0, 0.05) rad, in 0.8-1.2 s;
* rests there 1.0-1.5 s.

So it has a different shape from the hot-stab task: no via point, a pause in the
middle, a second motion that is a pure wrist rotation, four goals that differ in
both position and turn direction.

    python -m world.reachturn --seed 1 --out demos.json

writes the `hsmm learn` demonstrations file (like `world.hotstab`).
"""

import argparse
import json
from dataclasses import dataclass

import numpy as np

from . import kinematics as kin

GOALS = {
    "G1": np.array([0.70, 0.50, 0.0]),
    "G2": np.array([0.82, 0.50, 0.0]),
    "G3": np.array([0.70, 0.62, 0.0]),
    "G4": np.array([0.82, 0.62, 0.0]),
}
TURN = {"G1": 0.9, "G2": 0.9, "G3": -0.9, "G4": -0.9}
START = np.array([0.3, -0.4, -0.3, 1.2, 0.2, 1.0, 0.0])


@dataclass
class Demonstration:
    """One demonstration: joint samples `q` (N x 7, left arm) every `dt` seconds."""

    receptacle: str  # the goal's name (called so for symmetry with world.hotstab)
    target: np.ndarray
    q: np.ndarray
    dt: float

    @property
    def end_point(self):
        return kin.fk(self.q[-1], "left")


def _minimum_jerk(x):
    return x**3 * (10 - 15 * x + 6 * x**2)


def _segment(a, b, seconds, dt):
    n = max(2, int(round(seconds / dt)))
    s = _minimum_jerk(np.arange(1, n + 1) / n)
    return a + s[:, None] * (b - a)


def make_demonstration(rng, goal, dt=0.01):
    """One demonstration to `goal` ("G1" .. "G4"), drawing from `rng`."""
    q0 = kin.clamp(START + np.clip(rng.normal(0.0, 0.03, 7), -0.08, 0.08))
    end = GOALS[goal] + np.clip(rng.normal(0.0, 0.002, 3), -0.005, 0.005)
    qe, err = kin.ik(end, seed=q0, side="left", tol=1e-6)
    if err > 1e-4:
        raise RuntimeError(f"IK failed for {end}: {err:.4f} m off")
    qt = qe.copy()
    qt[6] += TURN[goal] + float(np.clip(rng.normal(0.0, 0.05), -0.15, 0.15))
    parts = [
        np.repeat(q0[None], int(round(rng.uniform(0.3, 0.7) / dt)), axis=0),
        _segment(q0, qe, rng.uniform(1.8, 2.6), dt),
        np.repeat(qe[None], int(round(rng.uniform(0.3, 0.6) / dt)), axis=0),
        _segment(qe, qt, rng.uniform(0.8, 1.2), dt),
        np.repeat(qt[None], int(round(rng.uniform(1.0, 1.5) / dt)), axis=0),
    ]
    q = np.concatenate(parts)
    speed = np.abs(np.diff(q, axis=0)) / dt
    if not (all(kin.within_limits(row) for row in q) and np.all(speed <= kin.VEL_MAX)):
        raise RuntimeError("demonstration left the joint or velocity limits")
    return Demonstration(goal, GOALS[goal].copy(), q, dt)


def generate(seed=0, per_receptacle=3, dt=0.01):
    """`per_receptacle` demonstrations to each goal, in the order G1..G4, G1..."""
    rng = np.random.default_rng(seed)
    return [make_demonstration(rng, g, dt) for _ in range(per_receptacle) for g in GOALS]


def demonstrations_json(demos):
    return {
        "dt": demos[0].dt,
        "dimension_names": kin.joint_names("left"),
        "demonstrations": [d.q.tolist() for d in demos],
    }


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m world.reachturn", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--per-goal", type=int, default=3)
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    demos = generate(args.seed, args.per_goal)
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(demonstrations_json(demos), f)


if __name__ == "__main__":
    main()
