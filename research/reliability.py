"""The reliability diagram of the remote's goal posterior (docs/goals.md): the
top goal probability at the switch (binned, mean per bin) against how often that
goal was right, per skill, untempered (evidence weight 1) and with the default
weight; the diagonal is perfect calibration.

    GOAL_EVAL_DIR=/tmp/ge_hot GOAL_CALIBRATION_OUT=/tmp/cal_hot.json GOAL_WEIGHTS=1,0.02 \\
      cargo test --release -p remote_node --test goal_accuracy goal_calibration -- --ignored
    (the same for /tmp/ge_rt -> /tmp/cal_rt.json)
    python3 research/reliability.py --skill "hot stab" /tmp/cal_hot.json \\
        --skill "reach-and-turn" /tmp/cal_rt.json --out docs/figures/goal_reliability.svg

Each input is what `goal_calibration` writes with GOAL_CALIBRATION_OUT; the
goal window drawn is the node's default (0.25 s) unless --window says otherwise.
"""
import argparse
import json
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "launch_scripts"))
from scenario.svg import GREY, PALETTE, Axes, Canvas  # noqa: E402


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--skill", nargs=2, action="append", metavar=("NAME", "JSON"), required=True)
    p.add_argument("--window", type=float, default=0.25)
    p.add_argument("--weights", type=float, nargs="+", default=[1.0, 0.02])
    p.add_argument("--out", required=True)
    args = p.parse_args(argv)

    panels = len(args.skill)
    c = Canvas(360 * panels + 40, 430, title="Goal probability at the switch vs. how often it was right")
    for n, (name, path) in enumerate(args.skill):
        runs = json.loads(Path(path).read_text())
        ax = Axes(c, (60 + 360 * n, 50, 300, 290), xlim=(0, 1), ylim=(0, 1),
                  xlabel="top goal probability (bin mean)", ylabel="right (fraction)",
                  title=name)
        ax.line([0, 1], [0, 1], stroke=GREY, width=1.0, stroke_dasharray="4 3")
        legend = []
        for k, weight in enumerate(args.weights):
            run = next((r for r in runs if math.isclose(r["goal_window"], args.window)
                        and math.isclose(r["goal_evidence_weight"], weight)), None)
            if run is None:
                raise SystemExit(f"{path}: no run with window {args.window}, weight {weight}")
            color = PALETTE[k]
            xs = [b["mean_predicted"] for b in run["bins"]]
            ys = [b["right"] / b["cases"] for b in run["bins"]]
            ax.line(xs, ys, stroke=color, width=1.2)
            for x, y, b in zip(xs, ys, run["bins"]):
                ax.points([x], [y], r=2.5 + 2.0 * math.log10(b["cases"]), fill=color,
                          fill_opacity=0.8)
            legend.append((f"weight {weight:g} (Brier {run['brier']:.3f}, "
                           f"{run['cases']} cases)", color, "dot"))
        c.legend(70 + 360 * n, 400, legend, size=10)
    c.save(args.out)
    print(args.out)


if __name__ == "__main__":
    main()
