"""Seeded demonstrations of the paper's hot-stabbing task, for Baxter's left arm.

Three receptacles on a vertical panel (the plane x = 0.80 m of the base frame, in
front of the robot and to its left, facing it), 16 cm from each other:

    A = (0.80, 0.66, 0.10)   lower right      B = (0.80, 0.82, 0.10)   lower left
    C = (0.80, 0.74, 0.24)   upper middle

(the left gripper tip of the neutral pose is at about (0.646, 0.841, 0.063)). A
demonstration, as a person moving the arm would make it:

* starts near the neutral pose (each joint offset by N(0, 0.03) rad, at most 0.08);
* dwells there 0.4-0.8 s;
* reaches, in 2.4-3.4 s with a skewed bell-shaped speed profile, through a via point
  10 cm in front of the receptacle (spread N(0, 2 cm) per axis, at most 4 cm) to the
  receptacle (end spread N(0, 2 mm) per axis, at most 5 mm);
* rests in the receptacle for 1.0-1.6 s.

Joint-space path: position IK (`kinematics.ik`) at the start, via and end points,
joined by a C1 piecewise-cubic Hermite curve, timed by a warped minimum-jerk phase;
sampled every `dt` (default 0.01 s), within joint limits and below 80 % of the
velocity limits (the motion is slowed down until it is). Orientation is not
controlled (position-only IK).

    python -m world.hotstab --seed 1 --out demos.json [--info info.json]

writes the `hsmm learn` demonstrations file:
`{"dt": 0.01, "dimension_names": ["left_s0", ...], "demonstrations": [[[7], ...], ...]}`.
"""

import argparse
import json
from dataclasses import dataclass

import numpy as np

from . import kinematics as kin

RECEPTACLES = {
    "A": np.array([0.80, 0.66, 0.10]),
    "B": np.array([0.80, 0.82, 0.10]),
    "C": np.array([0.80, 0.74, 0.24]),
}
PANEL_NORMAL = np.array([-1.0, 0.0, 0.0])  # points from the panel towards the robot
STANDOFF = 0.10


@dataclass
class Demonstration:
    """One demonstration: joint samples `q` (N x 7, left arm) every `dt` seconds."""

    receptacle: str
    target: np.ndarray  # the receptacle's position
    q: np.ndarray
    dt: float

    @property
    def end_point(self):
        """Gripper tip position of the last sample (FK)."""
        return kin.fk(self.q[-1], "left")

    @property
    def duration(self):
        return (len(self.q) - 1) * self.dt


def _minimum_jerk(x):
    return x**3 * (10 - 15 * x + 6 * x**2)


def _hermite(s, knots, values, tangents):
    """Piecewise-cubic Hermite curve through (knots[i], values[i]) at phases `s`."""
    out = np.empty((len(s), values.shape[1]))
    seg = np.clip(np.searchsorted(knots, s, side="right") - 1, 0, len(knots) - 2)
    for i, (si, k) in enumerate(zip(s, seg)):
        h = knots[k + 1] - knots[k]
        u = (si - knots[k]) / h
        h00, h10 = 2 * u**3 - 3 * u**2 + 1, u**3 - 2 * u**2 + u
        h01, h11 = -2 * u**3 + 3 * u**2, u**3 - u**2
        out[i] = (h00 * values[k] + h10 * h * tangents[k]
                  + h01 * values[k + 1] + h11 * h * tangents[k + 1])
    return out


def _solve(target, seed):
    q, err = kin.ik(target, seed=seed, side="left", tol=1e-6)
    if err > 1e-4:
        raise RuntimeError(f"IK failed for {target}: {err:.4f} m off")
    return q


def make_demonstration(rng, receptacle, dt=0.01):
    """One demonstration to `receptacle` ("A", "B" or "C"), drawing from `rng`."""
    target = RECEPTACLES[receptacle]
    q0 = kin.clamp(kin.NEUTRAL + np.clip(rng.normal(0.0, 0.03, 7), -0.08, 0.08))
    via = target + STANDOFF * PANEL_NORMAL + np.clip(rng.normal(0.0, 0.02, 3), -0.04, 0.04)
    end = target + np.clip(rng.normal(0.0, 0.002, 3), -0.005, 0.005)
    qv = _solve(via, q0)
    qe = _solve(end, qv)

    dwell_start = rng.uniform(0.4, 0.8)
    dwell_end = rng.uniform(1.0, 1.6)
    move = rng.uniform(2.4, 3.4)
    skew = rng.uniform(-0.3, 0.3)  # < 0: slow start, > 0: quick start
    s_via = rng.uniform(0.55, 0.7)
    knots = np.array([0.0, s_via, 1.0])
    values = np.stack([q0, qv, qe])
    tangents = np.stack([np.zeros(7), qe - q0, np.zeros(7)])

    while True:
        n = int(round(move / dt))
        tau = np.arange(n + 1) / n
        s = _minimum_jerk(tau + skew * tau * (1 - tau))
        path = _hermite(s, knots, values, tangents)
        speed = np.abs(np.diff(path, axis=0)) / dt
        if np.all(speed <= 0.8 * kin.VEL_MAX):
            break
        move *= 1.25
    q = np.concatenate([
        np.repeat(q0[None], int(round(dwell_start / dt)), axis=0),
        path,
        np.repeat(qe[None], int(round(dwell_end / dt)), axis=0),
    ])
    if not all(kin.within_limits(row) for row in q):
        raise RuntimeError("demonstration left the joint limits")
    return Demonstration(receptacle, target.copy(), q, dt)


def generate(seed=0, per_receptacle=2, dt=0.01):
    """The default set: `per_receptacle` demonstrations to each receptacle, in the
    order A, B, C, A, B, C, ...; the same `seed` gives the same demonstrations."""
    rng = np.random.default_rng(seed)
    return [make_demonstration(rng, name, dt)
            for _ in range(per_receptacle) for name in RECEPTACLES]


def demonstrations_json(demos):
    """The `hsmm learn` demonstrations file content (a dict) for `demos`."""
    dts = {d.dt for d in demos}
    if len(dts) != 1:
        raise ValueError("all demonstrations must have the same dt")
    return {
        "dt": dts.pop(),
        "dimension_names": kin.joint_names("left"),
        "demonstrations": [d.q.tolist() for d in demos],
    }


def write_demonstrations(path, demos):
    """Write `demos` as an `hsmm learn` demonstrations file."""
    with open(path, "w", encoding="utf-8") as f:
        json.dump(demonstrations_json(demos), f)


def read_demonstrations(path):
    """Read an `hsmm learn` demonstrations file: `(dt, names, [N x D arrays])`."""
    with open(path, encoding="utf-8") as f:
        data = json.load(f)
    return data["dt"], data["dimension_names"], [np.array(d) for d in data["demonstrations"]]


def info(demos):
    """What each demonstration is: receptacle, target, FK end point, duration."""
    return {
        "receptacles": {k: v.tolist() for k, v in RECEPTACLES.items()},
        "demonstrations": [{
            "receptacle": d.receptacle, "target": d.target.tolist(),
            "end_point": d.end_point.tolist(), "samples": len(d.q),
            "duration": d.duration,
        } for d in demos],
    }


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m world.hotstab", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", required=True, help="demonstrations file to write")
    parser.add_argument("--per-receptacle", type=int, default=2)
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--info", help="also write receptacles and end points (JSON)")
    args = parser.parse_args(argv)
    demos = generate(args.seed, args.per_receptacle, args.dt)
    write_demonstrations(args.out, demos)
    if args.info:
        with open(args.info, "w", encoding="utf-8") as f:
            json.dump(info(demos), f, indent=1)
    for d in demos:
        err_mm = 1000 * np.linalg.norm(d.end_point - d.target)
        print(f"{d.receptacle}: {len(d.q)} samples, {d.duration:.2f} s, "
              f"end {np.round(d.end_point, 4).tolist()} ({err_mm:.1f} mm from target)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
