"""Makes the fixtures of remote_node's known-answer tests (run from the repo root):

    PYTHONPATH=tests .venv/bin/python remote_node/tests/data/make_fixtures.py

- hotstab_model.json: `hsmm learn` on the seed-1 hot-stab demonstrations
  (world.hotstab, 2 per receptacle), lambda 0.04, gamma 1e-4;
- hotstab_check.json: per receptacle, the mean demonstrated end point of the left
  gripper tip (FK) and one held-out demonstration (seed 1001, not learned from),
  joint values rounded to 1e-6 rad.
"""

import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from world import hotstab

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent.parent
LAMBDA, GAMMA = "0.04", "1e-4"


def main():
    demos = hotstab.generate(1)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "demos.json"
        hotstab.write_demonstrations(path, demos)
        subprocess.run([str(REPO / "target/debug/hsmm"), "learn", "--demos", str(path),
                        "--lambda", LAMBDA, "--gamma", GAMMA, "--model-id", "hotstab-seed1",
                        "--out", str(HERE / "hotstab_model.json")], check=True)
    rng = np.random.default_rng(1001)
    check = {"dt": demos[0].dt, "receptacles": {}}
    for name in hotstab.RECEPTACLES:
        ends = [d.end_point for d in demos if d.receptacle == name]
        held_out = hotstab.make_demonstration(rng, name)
        check["receptacles"][name] = {
            "mean_end_point_left": np.mean(ends, axis=0).tolist(),
            "held_out": np.round(held_out.q, 6).tolist(),
        }
    with open(HERE / "hotstab_check.json", "w", encoding="utf-8") as f:
        json.dump(check, f, separators=(",", ":"))


if __name__ == "__main__":
    main()
