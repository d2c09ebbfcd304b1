"""Planar letters in cm learned with no λ/γ flags (issue 19): how many states, and
how close a reproduction's shape is to the demonstrated letter.

For each letter of `tests/world/letters.py` (the open C, U, Z, S; the closed O; the
self-crossing alpha) and each seed: five demonstrations
(`python -m world.letters --seed S --letter L --count 5`), learned by `hsmm learn`
with no `--lambda`/`--gamma` (auto) under three learners:

* `auto`: Algorithm 1 (`hsmm learn --demos F`);
* `rest`: rest-aware, `--rest-lambda auto --rest-merge`;
* `rest, distinct visits`: the same with `--rest-distinct-visits` (the loop-aware
  option: a demonstration never rejoins a state it has left).

Each model is reproduced by `hsmm reproduce` from every demonstration's first
sample, goal-conditioned (`--goal-state`) to the end state most demonstrations
ended in (`end_counts`), LQR r = 1e-4 (as research/drawing.py), 400 steps (4 s,
the demonstrations take about 2.1 s), by the most likely state sequence
(`--sequence`), by the most likely state per step (`--deterministic`), and by the
most likely sequence begun in the state most demonstrations started in
(`--sequence --start-state S`: the start state known, not guessed from one sample). The start state of `hsmm reproduce` is the situation of that one
sample (the most likely state for it): for a closed letter the start and the end
state share the pose, and a reproduction may begin at the end.

Shape error of a reproduction against the mean demonstrated path (each
demonstration thinned to points 0.05 cm apart, so that the rests' sensor noise
adds no length, resampled to 400 points evenly spaced in arc length, averaged
point by point): the distance from each reproduced point to the nearest point of
the path (densified to 4000 points) and from each point of the path to the
nearest reproduced point — a reproduction that stops early or cuts a corner
scores badly in the second. `mean` is the larger of the two mean distances,
`Hausdorff` the larger of the two maxima; both in % of the letter's size, the
diagonal of the mean path's bounding box. For scale, the same measures of each
demonstration itself against the mean path (the last column). `end` is the distance of the
reproduction's last point from the mean of the demonstrations' last samples, in %
of the size. A reproduction is good when its mean shape error is ≤ 5 % and its end
within 5 %; a letter (at a seed) passes when K is in 5–20 and all five are good.

    .venv/bin/python research/letters/shape.py [--seeds 1-3] [--hsmm target/release/hsmm] \\
        [--out out/letters]

writes report.json and report.md (every row, and the summary of docs/sensors.md,
"## Units"); `--tabulate out/letters/report.json` prints the tables again.
"""

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(REPO / "tests")]

from world import letters  # noqa: E402

LEARNERS = {
    "auto": [],
    "rest": ["--rest-lambda", "auto", "--rest-merge"],
    "rest, distinct visits": ["--rest-lambda", "auto", "--rest-merge",
                              "--rest-distinct-visits"],
}
GENERATIONS = ["--sequence", "--deterministic", "--sequence --start-state"]
DEMOS = 5
STEPS = 400
LQR_R = 1e-4
LIMIT = 5.0  # % of the letter's size


def hsmm(binary, *args):
    out = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"hsmm {' '.join(map(str, args))}: {out.stderr.strip()}")
    return out.stdout


def parse_seeds(text):
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in text.split(",")]


def thin(path, step=0.05):
    """The points of `path` each at least `step` from the last one kept (and the
    last point), so that noise at rest adds no arc length."""
    kept = [path[0]]
    for p in path[1:]:
        if np.linalg.norm(p - kept[-1]) >= step:
            kept.append(p)
    if np.linalg.norm(path[-1] - kept[-1]) > 0:
        kept.append(path[-1])
    return np.array(kept)


def resample(path, n):
    """`n` points evenly spaced in arc length along the polyline `path`."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    u = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(u, s, path[:, k]) for k in range(path.shape[1])])


def mean_path(demos, n=400):
    return np.mean([resample(thin(d), n) for d in demos], axis=0)


def nearest(a, b):
    """For each point of `a`, the distance to the nearest point of `b`."""
    return np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2)).min(axis=1)


def shape_error(reproduction, path):
    """(mean, Hausdorff) distance between a reproduction and the path, both ways."""
    dense = resample(path, 4000)
    there, back = nearest(reproduction, dense), nearest(dense, reproduction)
    return max(there.mean(), back.mean()), max(there.max(), back.max())


def end_state(model):
    """The state most demonstrations ended in."""
    ends = model["end_counts"]
    return max(range(len(ends)), key=lambda i: (ends[i], model["end_probabilities"][i]))


def measure(binary, letter, seed, work):
    rng = np.random.default_rng(seed)  # as `python -m world.letters --seed S`
    demos = [letters.letter_demo(rng, letter) for _ in range(DEMOS)]
    demo_path = work / "demos.json"
    demo_path.write_text(json.dumps(letters.demonstrations_json(demos)))
    path = mean_path(demos)
    size = float(np.linalg.norm(path.max(axis=0) - path.min(axis=0)))
    end = np.mean([d[-1] for d in demos], axis=0)
    # The demonstrations' own spread about their mean path, for scale.
    spread = [shape_error(d, path) for d in demos]
    own = (100 * max(m for m, _ in spread) / size, 100 * max(h for _, h in spread) / size)
    rows = []
    for lname, flags in LEARNERS.items():
        model_path = work / "model.json"
        hsmm(binary, "learn", "--demos", demo_path, *flags, "--out", model_path)
        model = json.loads(model_path.read_text())
        k = len(model["priors"])
        goal = end_state(model)
        begin = max(range(k), key=lambda i: model["start_counts"][i])
        for gen in GENERATIONS:
            flags = [str(begin) if f == "START" else f
                     for f in gen.replace("--start-state", "--start-state START").split()]
            means, hausdorffs, ends, first = [], [], [], []
            for d in demos:
                out = json.loads(hsmm(binary, "reproduce", model_path, "--steps", STEPS,
                                      "--start", *[f"{x:.17g}" for x in d[0]], "--r", LQR_R,
                                      *flags, "--goal-state", goal))
                x = np.array(out["positions"])
                m, h = shape_error(x, path)
                means.append(100 * m / size)
                hausdorffs.append(100 * h / size)
                ends.append(100 * float(np.linalg.norm(x[-1] - end)) / size)
                first.append(out["states"][0])
            good = [bool(m <= LIMIT and e <= LIMIT) for m, e in zip(means, ends)]
            ok = 5 <= k <= 20 and all(good)
            rows.append({"letter": letter, "seed": seed, "learner": lname, "generation": gen,
                         "K": k, "lambda": model["lambda"], "goal_state": goal,
                         "size_cm": size, "demonstrations_pct": own, "mean_pct": means, "hausdorff_pct": hausdorffs,
                         "end_pct": ends, "first_states": first,
                         "start_states": [i for i, c in enumerate(model["start_counts"]) if c],
                         "good": good, "pass": bool(ok)})
    return rows


def markdown(report):
    lines = ["| letter | seed | learner | generation | K | λ (cm) | size (cm) | shape error, "
             "mean: median / worst of 5 (%) | Hausdorff: median / worst (%) "
             "| end: worst (%) | started in a start state | reproductions ≤ 5 % | pass "
             "| demonstrations against their mean path, mean / Hausdorff: worst (%) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in report["rows"]:
        began = sum(s in r["start_states"] for s in r["first_states"])
        lines.append(f"| {r['letter']} | {r['seed']} | {r['learner']} | `{r['generation']}` "
                     f"| {r['K']} | {r['lambda']:.2f} | {r['size_cm']:.2f} "
                     f"| {np.median(r['mean_pct']):.1f} / {max(r['mean_pct']):.1f} "
                     f"| {np.median(r['hausdorff_pct']):.1f} / {max(r['hausdorff_pct']):.1f} "
                     f"| {max(r['end_pct']):.1f} | {began}/{DEMOS} "
                     f"| {sum(r['good'])}/{DEMOS} | {'yes' if r['pass'] else '**no**'} "
                     f"| {r['demonstrations_pct'][0]:.1f} / {r['demonstrations_pct'][1]:.1f} |")
    lines += ["", "| learner | generation | letters × seeds passing | reproductions ≤ 5 % |",
              "|---|---|---|---|"]
    for lname in LEARNERS:
        for gen in GENERATIONS:
            rs = [r for r in report["rows"] if r["learner"] == lname and r["generation"] == gen]
            failed = [f"{r['letter']} {r['seed']}" for r in rs if not r["pass"]]
            good = sum(sum(r["good"]) for r in rs)
            lines.append(f"| {lname} | `{gen}` | {sum(r['pass'] for r in rs)}/{len(rs)}"
                         f"{' (not: ' + ', '.join(failed) + ')' if failed else ''} "
                         f"| {good}/{DEMOS * len(rs)} |")
    return "\n".join(lines) + "\n"


def summary(report):
    """One row per letter and seed: K and the worst mean shape error of each learner
    with `--sequence`, and of the loop-aware learner begun in its start state."""
    cols = [("auto", "--sequence"), ("rest", "--sequence"),
            ("rest, distinct visits", "--sequence"),
            ("rest, distinct visits", "--sequence --start-state")]
    lines = ["| letter | seed | K: auto / rest / distinct | shape error (mean, worst of 5, %): "
             "auto | rest | distinct | distinct, start state known | the last: Hausdorff, "
             "worst (%) | the last: end, worst (%) | demonstrations against their mean path, "
             "mean / Hausdorff, worst (%) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    by = {(r["letter"], r["seed"], r["learner"], r["generation"]): r for r in report["rows"]}
    for letter, seed in dict.fromkeys((r["letter"], r["seed"]) for r in report["rows"]):
        rs = [by[(letter, seed, lname, gen)] for lname, gen in cols]
        cell = lambda r: f"{max(r['mean_pct']):.1f}" if r["pass"] else f"**{max(r['mean_pct']):.1f}**"
        last = rs[-1]
        lines.append(f"| {letter} | {seed} | {rs[0]['K']} / {rs[1]['K']} / {rs[2]['K']} | "
                     + " | ".join(cell(r) for r in rs)
                     + f" | {max(last['hausdorff_pct']):.1f} | {max(last['end_pct']):.1f} "
                     f"| {last['demonstrations_pct'][0]:.1f} / "
                     f"{last['demonstrations_pct'][1]:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="1-3")
    ap.add_argument("--letters", nargs="+", default=letters.LETTERS, choices=letters.LETTERS)
    ap.add_argument("--hsmm", default=str(REPO / "target" / "release" / "hsmm"))
    ap.add_argument("--out", default=str(REPO / "out" / "letters"))
    ap.add_argument("--tabulate", metavar="REPORT_JSON",
                    help="only print the tables of an earlier run's report.json")
    args = ap.parse_args(argv)
    if args.tabulate:
        report = json.loads(Path(args.tabulate).read_text())
        print(markdown(report) + "\n" + summary(report))
        return
    report = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "command": " ".join(["research/letters/shape.py", *(argv or sys.argv[1:])]),
              "rows": []}
    with tempfile.TemporaryDirectory() as tmp:
        for letter in args.letters:
            for seed in parse_seeds(args.seeds):
                report["rows"] += measure(args.hsmm, letter, seed, Path(tmp))
                print(f"{letter} seed {seed} done", file=sys.stderr, flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=1))
    (out / "report.md").write_text(markdown(report) + "\n" + summary(report))
    print(markdown(report) + "\n" + summary(report))


if __name__ == "__main__":
    main()
