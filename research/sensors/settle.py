"""How long the remote takes to call a finished reproduction settled (issue 19),
from recorded `evaluate.sh` runs — to see whether noisy joint states of the
remote's own arm delay or break its "settled" test (remote_node/src/autonomy.rs,
`Plan::finished`: the reference at rest on the last state's mean, and the arm
within `settle_position` = 2 mrad of the reference on every joint, else
`settle_timeout`).

Per finished trial (mode autonomous, then hold; not the waits, "goal uncertain") from the run's events and the
simulator's record (the arm's *true* state):

* arrival: the first time after which the true right arm stays within 2 mrad
  (every joint) of where it was when the remote held;
* delay: hold (first /remote/status in mode hold, the monitor's clock) − arrival.

A delay near `settle_timeout` (10 s) means the test never passed and the timeout
ended the task.

    .venv/bin/python research/sensors/settle.py out/evaluate-clean out/evaluate-noisy ...
"""

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "launch_scripts"))
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))

from scenario import metrics  # noqa: E402

BOUND = 0.002  # rad, settle_position's default


def delays(run_dir):
    """[(receptacle, phase, delay s, autonomous duration s)] of the finished trials."""
    run_dir = Path(run_dir)
    sim = metrics.SimRecord(run_dir / "sim.jsonl")
    out = []
    with open(run_dir / "events.jsonl", encoding="utf-8") as f:
        events = [json.loads(line) for line in f if line.strip()]
    for e in events:
        if (e["kind"] != "trial" or not e.get("finished") or not e.get("autonomous_ns")
                or e.get("waited")):
            continue
        t_auto, t_hold = e["autonomous_ns"], e["hold_ns"]
        w = sim.window(t_auto, t_hold)
        q = sim.right[w]
        t = sim.mono_ns[w]
        if len(q) == 0:
            continue
        q_hold = sim.right[sim.index_at(t_hold)]
        off = np.max(np.abs(q - q_hold), axis=1) >= BOUND
        last_off = int(np.nonzero(off)[0][-1]) if off.any() else -1
        t_arrive = t[last_off + 1] if last_off + 1 < len(t) else t_hold
        out.append((e["receptacle"], e["phase"], (t_hold - t_arrive) / 1e9,
                    (t_hold - t_auto) / 1e9))
    return out


def main(argv):
    if not argv:
        print(__doc__)
        return 2
    print("| run | finished trials | delay p50 (s) | delay max (s) | autonomous p50 (s) |")
    print("|---|---|---|---|---|")
    for run in argv:
        d = delays(run)
        if not d:
            print(f"| {run} | 0 | – | – | – |")
            continue
        dl = np.array([x[2] for x in d])
        au = np.array([x[3] for x in d])
        print(f"| {run} | {len(d)} | {np.median(dl):.3f} | {dl.max():.3f} | {np.median(au):.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
