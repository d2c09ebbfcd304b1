"""Seeded planar drawing demonstrations: letter-like strokes and the motions that
join them (the 2-D example of the paper's Fig. 3, made here, no data files).

Four letters, each one continuous stroke, side by side on a sheet (units: cm):
"C", "U", "Z", "S" (`ORDER`, the sheet of the paper's Fig. 3); and two more,
beside them (`EXTRA`): "O", a closed stroke (it ends where it began, the first
control point's jitter is the last one's), and "alpha", a stroke that crosses
itself (an α on its side: down through the middle, round a loop on the left and
back through the middle). A demonstration of a letter, as a hand would draw it:

* the letter's control polygon is jittered: each control point by N(0, 0.06 cm)
  per axis, the whole letter scaled by N(1, 0.04), rotated by N(0, 2 deg) and moved
  by N(0, 0.1 cm) per axis;
* the pen passes through the points along a Catmull-Rom spline, timed by a
  minimum-jerk phase with a random skew, in N(1.6, 0.12) s (at least 1.2 s);
* it rests 0.2-0.4 s at the start and at the end;
* sampled every `dt` (default 0.01 s), plus N(0, 0.01 cm) of sensor noise.

A connecting demonstration goes from the end of one letter to the start of the
next (a smooth arc lifted above the line, 0.9-1.1 s, same rests and noise), so that
after learning them a single motion can run through all the letters.

    python -m world.letters --seed 1 --letter C --count 5 --out c.json
    python -m world.letters --seed 1 --connect C U --count 1 --out cu.json

write `hsmm learn` demonstrations files
`{"dt": 0.01, "dimension_names": ["x", "y"], "demonstrations": [[[x, y], ...], ...]}`.
"""

import argparse
import json

import numpy as np

# Control polygons (cm), one stroke each, in drawing order; a letter is about
# 2 cm tall and its origin is the lower left corner of its 2.2 cm wide cell.
SHAPES = {
    "C": [(1.8, 1.7), (1.0, 2.0), (0.2, 1.4), (0.2, 0.6), (1.0, 0.0), (1.8, 0.3)],
    "U": [(0.2, 2.0), (0.2, 0.8), (0.5, 0.1), (1.0, 0.0), (1.5, 0.1), (1.8, 0.8),
          (1.8, 2.0)],
    "Z": [(0.2, 2.0), (1.0, 2.0), (1.8, 2.0), (1.0, 1.0), (0.2, 0.0), (1.0, 0.0),
          (1.8, 0.0)],
    "S": [(1.8, 1.8), (1.0, 2.0), (0.2, 1.5), (1.0, 1.0), (1.8, 0.5), (1.0, 0.0),
          (0.2, 0.2)],
    "O": [(1.0, 2.0), (0.35, 1.75), (0.1, 1.0), (0.35, 0.25), (1.0, 0.0), (1.65, 0.25),
          (1.9, 1.0), (1.65, 1.75), (1.0, 2.0)],
    "alpha": [(1.9, 2.0), (1.0, 1.0), (0.4, 0.2), (0.1, 1.0), (0.4, 1.8), (1.0, 1.0),
              (1.9, 0.0)],
}
ORDER = ["C", "U", "Z", "S"]
EXTRA = ["O", "alpha"]
LETTERS = ORDER + EXTRA
CLOSED = {"O"}  # strokes that end where they began
CELL = 3.0  # cm between the letters' origins
DIMENSIONS = ["x", "y"]


def origin(letter):
    return np.array([CELL * LETTERS.index(letter), 0.0])


def nominal(letter):
    """The letter's control points on the sheet."""
    return np.array(SHAPES[letter], dtype=float) + origin(letter)


def _catmull_rom(points, n):
    """`n` points along the centripetal-free (uniform) Catmull-Rom spline through
    `points`, parametrised by arc length of the control polygon."""
    p = np.vstack([2 * points[0] - points[1], points, 2 * points[-1] - points[-2]])
    seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
    knots = np.concatenate([[0.0], np.cumsum(seg)]) / seg.sum()
    s = np.linspace(0.0, 1.0, n)
    out = np.empty((n, 2))
    for k, u in enumerate(s):
        i = min(np.searchsorted(knots, u, side="right") - 1, len(points) - 2)
        t = (u - knots[i]) / (knots[i + 1] - knots[i])
        p0, p1, p2, p3 = p[i], p[i + 1], p[i + 2], p[i + 3]
        out[k] = 0.5 * ((2 * p1) + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t ** 2
                        + (-p0 + 3 * p1 - 3 * p2 + p3) * t ** 3)
    return out


def _phase(n, skew):
    """A minimum-jerk phase 0 -> 1 over `n` samples, warped by `skew` (> 0)."""
    x = np.linspace(0.0, 1.0, n) ** skew
    return 10 * x ** 3 - 15 * x ** 4 + 6 * x ** 5


def _timed(rng, path_fn, duration, dt):
    """Samples of a path (a function of the phase in [0, 1]) with rests."""
    n = max(int(round(duration / dt)), 10)
    phase = _phase(n, rng.uniform(0.85, 1.15))
    dense = path_fn(2000)
    idx = np.clip((phase * (len(dense) - 1)).round().astype(int), 0, len(dense) - 1)
    moving = dense[idx]
    rest = lambda: int(round(rng.uniform(0.2, 0.4) / dt))
    xs = np.vstack([np.repeat(moving[:1], rest(), axis=0), moving,
                    np.repeat(moving[-1:], rest(), axis=0)])
    return xs + rng.normal(0.0, 0.01, xs.shape)


def letter_demo(rng, letter, dt=0.01):
    """One demonstration of `letter`: an array of samples (N x 2), cm."""
    pts = np.array(SHAPES[letter], dtype=float)
    pts = pts + rng.normal(0.0, 0.06, pts.shape)
    if letter in CLOSED:
        pts[-1] = pts[0]
    centre = pts.mean(axis=0)
    a = np.deg2rad(rng.normal(0.0, 2.0))
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    pts = (pts - centre) @ rot.T * rng.normal(1.0, 0.04) + centre
    pts = pts + origin(letter) + rng.normal(0.0, 0.1, 2)
    duration = max(rng.normal(1.6, 0.12), 1.2)
    return _timed(rng, lambda n: _catmull_rom(pts, n), duration, dt)


def connect_demo(rng, a, b, dt=0.01):
    """From the end of letter `a` to the start of letter `b`, an arc over the line."""
    start = nominal(a)[-1] + rng.normal(0.0, 0.05, 2)
    end = nominal(b)[0] + rng.normal(0.0, 0.05, 2)
    lift = rng.uniform(0.5, 0.8)

    def path(n):
        s = np.linspace(0.0, 1.0, n)[:, None]
        line = (1 - s) * start + s * end
        return line + np.array([0.0, lift]) * 4 * s * (1 - s)

    return _timed(rng, path, rng.uniform(0.9, 1.1), dt)


def demonstrations_json(demos, dt=0.01):
    return {"dt": dt, "dimension_names": DIMENSIONS,
            "demonstrations": [[[float(v) for v in x] for x in d] for d in demos]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seed", type=int, default=0)
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument("--letter", choices=LETTERS)
    what.add_argument("--connect", nargs=2, choices=LETTERS, metavar=("FROM", "TO"))
    ap.add_argument("--count", type=int, default=5)
    ap.add_argument("--dt", type=float, default=0.01)
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    if args.count < 1:
        ap.error("--count must be at least 1")
    rng = np.random.default_rng(args.seed)
    if args.letter:
        demos = [letter_demo(rng, args.letter, args.dt) for _ in range(args.count)]
    else:
        demos = [connect_demo(rng, *args.connect, args.dt) for _ in range(args.count)]
    with open(args.out, "w", encoding="utf-8") as f:
        json.dump(demonstrations_json(demos, args.dt), f)


if __name__ == "__main__":
    main()
