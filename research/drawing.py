"""The paper's Fig. 3 with our own planar data: letters learned incrementally, one
after the other (`hsmm learn --resume`), stochastic reproductions of each letter,
then three connecting demonstrations, after which one sampled motion runs
through all the letters. Writes four SVG panels and a summary into `--out`.

    python research/drawing.py --hsmm target/release/hsmm --out out/drawing

(`research/drawing.sh` sets up the venv, builds and runs this.) Needs
PYTHONPATH to hold tests/ (for `world.letters`) and launch_scripts/ (for
`scenario.svg`).
"""

import argparse
import json
import subprocess
from pathlib import Path

import numpy as np

from scenario.svg import GREY, LIGHT, PALETTE, Axes, Canvas
from world import letters

LAMBDA = 0.35  # cm: DP-means threshold, about 8-12 states per letter
GAMMA = 1e-3  # cm^2
LQR_R = 1e-4
DEMOS_PER_LETTER = 5


def hsmm(binary, *args):
    out = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"hsmm {' '.join(map(str, args))}: {out.stderr.strip()}")
    return out.stdout


def write(path, demos):
    Path(path).write_text(json.dumps(letters.demonstrations_json(demos)))
    return path


def end_state(model, states):
    """The state of `states` in which most demonstrations ended."""
    ends = model["end_counts"]
    return max(states, key=lambda i: (ends[i], model["end_probabilities"][i]))


def start_state(model, states):
    """The state of `states` most demonstrations started in."""
    starts = model["start_counts"]
    return max(states, key=lambda i: starts[i])


def reproduce(binary, model_path, model, start, goal, steps, seed):
    """A stochastic reproduction from `start`'s mean to `goal`, tracked by LQR."""
    mu = model["means"][start]
    out = json.loads(hsmm(binary, "reproduce", model_path, "--steps", steps, "--start",
                          *mu, "--r", LQR_R, "--seed", seed, "--goal-state", goal))
    return np.array(out["positions"]), out["states"]


def run(binary, out_dir, seed=1):
    """The whole example; returns the summary (also written to summary.json)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    letter_demos, ranges, steps_models = {}, {}, []
    model_path, k = None, 0
    # 1. Letters, one at a time, each resuming from the stored model.
    for name in letters.ORDER:
        demos = [letters.letter_demo(rng, name) for _ in range(DEMOS_PER_LETTER)]
        letter_demos[name] = demos
        demo_path = write(out / f"demos_{name}.json", demos)
        new_path = out / f"model_{len(steps_models) + 1}_{name}.json"
        args = ["learn", "--demos", demo_path, "--lambda", LAMBDA, "--gamma", GAMMA,
                "--model-id", "drawing", "--out", new_path]
        if model_path:
            args += ["--resume", model_path]
        hsmm(binary, *args)
        model_path = new_path
        steps_models.append(str(new_path))
        model = json.loads(model_path.read_text())
        ranges[name] = list(range(k, len(model["priors"])))
        k = len(model["priors"])
    letters_model_path = model_path
    letters_model = json.loads(letters_model_path.read_text())
    # 2. Stochastic reproductions of each letter.
    samples = {}
    for name in letters.ORDER:
        s, g = start_state(letters_model, ranges[name]), end_state(letters_model, ranges[name])
        samples[name] = [reproduce(binary, letters_model_path, letters_model, s, g, 260,
                                   seed * 100 + n)[0] for n in range(3)]
    # 3. Three connecting demonstrations, each resuming.
    connections = []
    for a, b in zip(letters.ORDER, letters.ORDER[1:]):
        demo = letters.connect_demo(rng, a, b)
        connections.append(demo)
        demo_path = write(out / f"demos_{a}{b}.json", [demo])
        new_path = out / f"model_{len(steps_models) + 1}_{a}{b}.json"
        hsmm(binary, "learn", "--demos", demo_path, "--lambda", LAMBDA, "--gamma", GAMMA,
             "--resume", model_path, "--out", new_path)
        model_path = new_path
        steps_models.append(str(new_path))
    joined_model = json.loads(model_path.read_text())
    connect_states = list(range(k, len(joined_model["priors"])))
    # 4. One motion from the start of the first letter to the end of the last.
    first, last = letters.ORDER[0], letters.ORDER[-1]
    s = start_state(joined_model, ranges[first])
    g = end_state(letters_model, ranges[last])
    joined, joined_states = reproduce(binary, model_path, joined_model, s, g, 1400, seed)
    owner = {i: name for name, r in ranges.items() for i in r}
    visited = []
    for q in joined_states:
        name = owner.get(q)
        if name and (not visited or visited[-1] != name):
            visited.append(name)
    summary = {
        "lambda": LAMBDA, "gamma": GAMMA, "lqr_r": LQR_R, "seed": seed,
        "states_per_letter": {n: ranges[n] for n in letters.ORDER},
        "connection_states": connect_states,
        "models": steps_models,
        "joined_states": joined_states,
        "letters_visited_in_order": visited,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    draw(out, letter_demos, letters_model, ranges, samples, connections, joined_model,
         connect_states, joined)
    return summary


def _axes(canvas, box, title):
    return Axes(canvas, box, xlim=(-0.4, 11.4), ylim=(-0.6, 3.0), equal=True, title=title,
                xlabel="x (cm)", ylabel="y (cm)")


def _gaussians(ax, model, states, colour):
    for i in states:
        mu = model["means"][i]
        cov = np.array(model["covariances"][i])
        ax.cov_ellipse(mu, cov, 2.0, stroke=colour, stroke_width=1.0)


def draw(out, letter_demos, model, ranges, samples, connections, joined_model,
         connect_states, joined):
    w, h = 760, 300
    panels = []
    # (a) demonstrations and the Gaussians learned letter by letter.
    c = Canvas(w, h)
    ax = _axes(c, (60, 40, 680, 210), "(a) demonstrations, learned letter by letter")
    for n, name in enumerate(letters.ORDER):
        for d in letter_demos[name]:
            ax.line(d[:, 0], d[:, 1], stroke=LIGHT, width=1.0)
        _gaussians(ax, model, ranges[name], PALETTE[n])
    panels.append(c.save(out / "panel_a_letters.svg"))
    # (b) stochastic reproductions of each letter.
    c = Canvas(w, h)
    ax = _axes(c, (60, 40, 680, 210), "(b) stochastic reproductions of each letter (LQR)")
    for n, name in enumerate(letters.ORDER):
        for d in letter_demos[name]:
            ax.line(d[:, 0], d[:, 1], stroke=LIGHT, width=1.0)
        for x in samples[name]:
            ax.line(x[:, 0], x[:, 1], stroke=PALETTE[n], width=1.3)
    panels.append(c.save(out / "panel_b_samples.svg"))
    # (c) the connecting demonstrations and the states they added.
    c = Canvas(w, h)
    ax = _axes(c, (60, 40, 680, 210), "(c) three connecting demonstrations")
    for name in letters.ORDER:
        _gaussians(ax, joined_model, ranges[name], GREY)
    for d in connections:
        ax.line(d[:, 0], d[:, 1], stroke=PALETTE[7], width=1.3)
    _gaussians(ax, joined_model, connect_states, PALETTE[1])
    panels.append(c.save(out / "panel_c_connections.svg"))
    # (d) one sampled motion through all letters.
    c = Canvas(w, h)
    ax = _axes(c, (60, 40, 680, 210), "(d) one sampled motion through all letters")
    for name in letters.ORDER:
        for d in letter_demos[name]:
            ax.line(d[:, 0], d[:, 1], stroke=LIGHT, width=1.0)
    ax.line(joined[:, 0], joined[:, 1], stroke=PALETTE[0], width=1.6)
    panels.append(c.save(out / "panel_d_joined.svg"))
    # All four stacked, for docs/paper-figures.md.
    body = []
    for n, p in enumerate(panels):
        text = Path(p).read_text()
        inner = text[text.index(">", text.index("<svg")) + 1:text.rindex("</svg>")]
        body.append(f'<g transform="translate(0,{n * h})">{inner}</g>')
    Path(out / "fig3_drawing.svg").write_text(
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{4 * h}" '
        f'viewBox="0 0 {w} {4 * h}">\n' + "\n".join(body) + "\n</svg>\n")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hsmm", default="target/release/hsmm")
    ap.add_argument("--out", default="out/drawing")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    summary = run(args.hsmm, args.out, args.seed)
    print(f"states per letter: { {n: len(r) for n, r in summary['states_per_letter'].items()} }, "
          f"connection states: {len(summary['connection_states'])}")
    print(f"joined motion visits: {' -> '.join(summary['letters_visited_in_order'])}")
    print(f"figure: {Path(args.out) / 'fig3_drawing.svg'}")


if __name__ == "__main__":
    main()
