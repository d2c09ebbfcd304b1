"""The planar drawing example (the paper's Fig. 3, `research/drawing.py`) run
end to end with the debug `hsmm`: letters learned one after the other by
`hsmm learn --resume`, three connecting demonstrations, one sampled motion.

Checks: every stored model is valid and grows; resuming from the stored files is
bit-exact (the last model equals one `hsmm learn` over all demonstrations in the
same order, to the byte); the joined motion runs through every letter's states in
the drawing order, never back; the letter generator is seeded and varied.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from world import letters

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path[:0] = [str(REPO / "research"), str(REPO / "launch_scripts")]
import drawing  # noqa: E402

TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
HSMM = TARGET / "debug" / "hsmm"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("drawing")
    return out, drawing.run(HSMM, out, seed=3)


def test_every_stored_model_is_valid_and_grows(run):
    out, summary = run
    sizes = []
    for path in summary["models"]:
        info = subprocess.run([str(HSMM), "info", path], capture_output=True, text=True)
        assert info.returncode == 0, info.stderr
        sizes.append(len(json.loads(Path(path).read_text())["priors"]))
    assert len(sizes) == len(letters.ORDER) + len(letters.ORDER) - 1
    assert sizes == sorted(sizes) and sizes[0] > 3
    for name in letters.ORDER:
        assert len(summary["states_per_letter"][name]) >= 4
    assert summary["connection_states"], "the connections added no state"


def test_resuming_from_the_files_is_bit_exact(run):
    out, summary = run
    files = [f"demos_{n}.json" for n in letters.ORDER]
    files += [f"demos_{a}{b}.json" for a, b in zip(letters.ORDER, letters.ORDER[1:])]
    demos = []
    for name, model_path in zip(files, summary["models"]):
        demos += json.loads((out / name).read_text())["demonstrations"]
        all_path = out / "all.json"
        all_path.write_text(json.dumps({"dt": 0.01, "dimension_names": ["x", "y"],
                                        "demonstrations": demos}))
        once = subprocess.run([str(HSMM), "learn", "--demos", str(all_path), "--lambda",
                               str(drawing.LAMBDA), "--gamma", str(drawing.GAMMA),
                               "--model-id", "drawing"], capture_output=True, text=True)
        assert once.returncode == 0, once.stderr
        assert once.stdout == Path(model_path).read_text(), f"differs after {name}"


def test_the_joined_motion_runs_through_every_letter_in_order(run):
    _, summary = run
    assert summary["letters_visited_in_order"] == letters.ORDER
    owner = {i: n for n, r in summary["states_per_letter"].items() for i in r}
    seen = [owner[q] for q in summary["joined_states"] if q in owner]
    ranks = [letters.ORDER.index(n) for n in seen]
    assert ranks == sorted(ranks)
    # Every letter is really drawn, not just touched: it holds for a while.
    for name in letters.ORDER:
        assert seen.count(name) > 50, (name, seen.count(name))


def test_figures_are_svg(run):
    out, _ = run
    for name in ["panel_a_letters", "panel_b_samples", "panel_c_connections",
                 "panel_d_joined", "fig3_drawing"]:
        text = (out / f"{name}.svg").read_text()
        assert text.startswith("<svg") and text.rstrip().endswith("</svg>")
        assert "<polyline" in text


def test_letter_generator_is_seeded_and_varied():
    a = letters.letter_demo(np.random.default_rng(5), "Z")
    b = letters.letter_demo(np.random.default_rng(5), "Z")
    c = letters.letter_demo(np.random.default_rng(6), "Z")
    np.testing.assert_array_equal(a, b)
    assert a.shape[1] == 2 and 150 <= len(a) <= 260
    assert len(a) != len(c) or np.abs(a - c).max() > 0.05
    # Starts and ends near the letter's first and last control points.
    nominal = letters.nominal("Z")
    assert np.linalg.norm(a[0] - nominal[0]) < 0.6
    assert np.linalg.norm(a[-1] - nominal[-1]) < 0.6
