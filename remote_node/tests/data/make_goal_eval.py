"""Data for the goal-inference evaluation (remote_node/tests/goal_accuracy.rs,
ignored tests), written to DIR (run from the repo root, after building `hsmm`):
    PYTHONPATH=tests:launch_scripts .venv/bin/python remote_node/tests/data/make_goal_eval.py \
        DIR [--skill hotstab|reachturn] [SEEDS...]
- DIR/model_seed<S>.json: `hsmm learn` with the operator's defaults
  (config/operator_node.yaml: lambda, gamma, rest.*) on the seed-S demonstrations
  of the skill (hot stab: 2 per receptacle; reach-and-turn: 3 per goal); seeds
  1-5 by default;
- DIR/new.json: 8 new demonstrations per goal (seed 5000, learned by no model),
  with each goal's mean demonstrated end point (left tip, FK).
"""
import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from compact import operator_defaults
from world import hotstab, reachturn

REPO = Path(__file__).resolve().parent.parent.parent.parent
SKILLS = {
    "hotstab": (hotstab, hotstab.RECEPTACLES, 2),
    "reachturn": (reachturn, reachturn.GOALS, 3),
}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("out")
    parser.add_argument("seeds", nargs="*", type=int)
    parser.add_argument("--skill", choices=SKILLS, default="hotstab")
    args = parser.parse_args()
    module, goals, per_goal = SKILLS[args.skill]
    out = Path(args.out)
    seeds = args.seeds or [1, 2, 3, 4, 5]
    out.mkdir(parents=True, exist_ok=True)
    ends = {name: [] for name in goals}
    for seed in seeds:
        demos = module.generate(seed, per_goal)
        for d in demos:
            ends[d.receptacle].append(d.end_point)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "demos.json"
            with open(path, "w", encoding="utf-8") as f:
                json.dump(module.demonstrations_json(demos), f)
            subprocess.run([str(REPO / "target/debug/hsmm"), "learn", "--demos", str(path),
                            *operator_defaults(),
                            "--model-id", f"{args.skill}-seed{seed}",
                            "--out", str(out / f"model_seed{seed}.json")], check=True)
    rng = np.random.default_rng(5000)
    new = {"dt": 0.01, "seeds": seeds, "receptacles": {}}
    for name in goals:
        new["receptacles"][name] = {
            "mean_end_point_left": np.mean(ends[name], axis=0).tolist(),
            "demonstrations": [np.round(module.make_demonstration(rng, name).q, 6).tolist()
                               for _ in range(8)],
        }
    with open(out / "new.json", "w", encoding="utf-8") as f:
        json.dump(new, f, separators=(",", ":"))


if __name__ == "__main__":
    main()
