"""The valve's loop (issue 19, item 4): does goal-conditioned reproduction to the
end state run the whole turn? From the pose the turn began at (the pause), to
the end state the valve's demonstrations ended in: the gripper tip's arc length
against the demonstrated turn's, and where it ends against where the turn began.
Learners: the operator's defaults, and the same with distinct visits; generation
by the most likely state per step (`--deterministic`) and by the most likely
state sequence (`--sequence`).

    .venv/bin/python research/sensors/loop.py [--seeds 1-3] [--hsmm target/release/hsmm]
"""

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parents[1] / "research"), str(HERE.parents[1] / "tests")]

import bench  # noqa: E402
from compact import end_state_of, learn, run  # noqa: E402
from world import kinematics as kin, valve  # noqa: E402

CASES = ["100 Hz, σ 0.0 mrad", "100 Hz, σ 1.0 mrad, 14-bit", "100 Hz, σ 3.0 mrad",
         "50 Hz, σ 1.0 mrad, 14-bit"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="1-3")
    ap.add_argument("--hsmm", default=str(HERE.parents[1] / "target" / "release" / "hsmm"))
    args = ap.parse_args(argv)
    seeds = bench.parse_seeds(args.seeds)
    cases = [c for c in bench.cases() if c["name"] in CASES]
    learners = {k: v for k, v in bench.learners().items() if not k.startswith("one-step")}
    print("| learner | generation | case | arc vs demonstrated, min | end from the turn's start, max (cm) | runs ≥ 95 % and ≤ 1 cm |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for lname, config in learners.items():
            for gen_flag in ("--deterministic", "--sequence"):
                for case in cases:
                    ratios, ends, good = [], [], 0
                    for seed in seeds:
                        rng = np.random.default_rng(10_000 + seed)
                        clean = bench.clean(valve, seed, 3, case["dt"])
                        demos = bench.observe(clean, case, rng)
                        model, info, path = learn(args.hsmm, demos, config, Path(tmp))
                        for i, (d, c) in enumerate(zip(demos, clean)):
                            if i >= 2:
                                break  # one demonstration of each valve
                            goal = end_state_of(model, info, i, d)
                            start = d.q[c.turn.start]
                            out = json.loads(run(args.hsmm, "reproduce", path, "--steps",
                                                 int(round(8.0 / d.dt)), "--start",
                                                 *[f"{x:.17g}" for x in start], "--r", "1.0",
                                                 gen_flag, "--goal-state", goal))
                            tip = np.array([kin.fk(np.array(x), "left") for x in out["positions"]])
                            demo_tip = c.tip_path(c.turn)
                            ratio = valve.arc_length(tip) / valve.arc_length(demo_tip)
                            end = float(np.linalg.norm(tip[-1] - kin.fk(c.q[c.turn.start], "left"))) * 100
                            ratios.append(ratio)
                            ends.append(end)
                            good += ratio >= 0.95 and end <= 1.0
                    print(f"| {lname} | {gen_flag} | {case['name']} | {min(ratios):.2f} | "
                          f"{max(ends):.2f} | {good}/{len(ratios)} |", flush=True)


if __name__ == "__main__":
    main()
