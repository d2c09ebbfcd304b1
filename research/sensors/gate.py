"""The remote's goal gate in recorded `evaluate.sh --goal inferred` runs (issue 19):
per drop phase, committed to the right receptacle / committed to a wrong one /
waited ("goal uncertain" in /remote/status), from each run's report.json.

The report's own outcome table counts a wait that happened to hold within 1 cm of
the receptacle (a drop late in the reach) as "intended"; here a trial is a
commitment only if the remote finished a motion to a goal (its reason is not
"goal uncertain"), and it is right only if it then ended within 1 cm of the
receptacle the motion was heading for (the arm's true end point).

    .venv/bin/python research/sensors/gate.py out/goal-clean out/goal-remote-noise
"""

import json
import sys
from pathlib import Path

BINS = ((0.1, 0.3), (0.3, 0.5), (0.5, 0.7), (0.7, 0.9001))


def outcome(t):
    if t.get("waited"):
        return "waited"
    if t.get("finished") and t.get("success"):
        return "right"
    return "wrong"


def main(argv):
    if not argv:
        print(__doc__)
        return 2
    head = " | ".join(f"{lo:.1f}–{min(hi, 0.9):.1f}" for lo, hi in BINS)
    print(f"| run | {head} | all (right / wrong / waited) | commit rate |")
    print("|---|" + "---|" * len(BINS) + "---|---|")
    for run in argv:
        s = json.loads((Path(run) / "report.json").read_text(encoding="utf-8"))
        trials = [t for t in s["trial_records"] if t.get("label") == "evaluation"]
        cells, total = [], {"right": 0, "wrong": 0, "waited": 0}
        for lo, hi in BINS:
            c = {"right": 0, "wrong": 0, "waited": 0}
            for t in trials:
                if lo <= t["phase"] < hi:
                    c[outcome(t)] += 1
            for k in c:
                total[k] += c[k]
            cells.append(f"{c['right']} / {c['wrong']} / {c['waited']}")
        n = sum(total.values())
        committed = total["right"] + total["wrong"]
        print(f"| {run} | " + " | ".join(cells) + f" | **{total['right']} / {total['wrong']} / "
              f"{total['waited']}** | {committed}/{n} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
