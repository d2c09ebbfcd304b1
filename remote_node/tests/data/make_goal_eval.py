"""Data for the goal-inference evaluation (remote_node/tests/goal_accuracy.rs,
ignored test), written to DIR (run from the repo root, after building `hsmm`):

    PYTHONPATH=tests .venv/bin/python remote_node/tests/data/make_goal_eval.py DIR [SEEDS...]

- DIR/model_seed<S>.json: `hsmm learn` on the seed-S hot-stab demonstrations
  (world.hotstab, 2 per receptacle), lambda 0.04, gamma 1e-4 (seeds 1-5 by default);
- DIR/new.json: 8 new demonstrations per receptacle (seed 5000, learned by no
  model), with each receptacle's mean demonstrated end point (left tip, FK).
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from world import hotstab

REPO = Path(__file__).resolve().parent.parent.parent.parent
LAMBDA, GAMMA = "0.04", "1e-4"


def main():
    out = Path(sys.argv[1])
    seeds = [int(s) for s in sys.argv[2:]] or [1, 2, 3, 4, 5]
    out.mkdir(parents=True, exist_ok=True)
    ends = {name: [] for name in hotstab.RECEPTACLES}
    for seed in seeds:
        demos = hotstab.generate(seed)
        for d in demos:
            ends[d.receptacle].append(d.end_point)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "demos.json"
            hotstab.write_demonstrations(path, demos)
            subprocess.run([str(REPO / "target/debug/hsmm"), "learn", "--demos", str(path),
                            "--lambda", LAMBDA, "--gamma", GAMMA,
                            "--model-id", f"hotstab-seed{seed}",
                            "--out", str(out / f"model_seed{seed}.json")], check=True)
    rng = np.random.default_rng(5000)
    new = {"dt": 0.01, "seeds": seeds, "receptacles": {}}
    for name in hotstab.RECEPTACLES:
        new["receptacles"][name] = {
            "mean_end_point_left": np.mean(ends[name], axis=0).tolist(),
            "demonstrations": [np.round(hotstab.make_demonstration(rng, name).q, 6).tolist()
                               for _ in range(8)],
        }
    with open(out / "new.json", "w", encoding="utf-8") as f:
        json.dump(new, f, separators=(",", ":"))


if __name__ == "__main__":
    main()
