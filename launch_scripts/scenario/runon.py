"""The protective stop on the link: how far the remote arm runs on after a cut.

    PYTHONPATH=tests:launch_scripts tests/isolated.sh .venv/bin/python -m scenario.runon \
        [--cuts 20] [--seed 1] [--profile debug] [--out out/runon]

Two sites over the emulated DexROV link (tests/link/), **no model** (so the
remote holds after the heartbeat timeout instead of finishing the task: what is
measured is the stop alone). Each trial teleoperates a reach like a hot-stab
demonstration and cuts the link both ways at a random phase of it, while the
operator's arm is moving; then restores it and waits for teleop.

From the remote simulator's record (`sim_rem.jsonl`, every 10 ms) over the 2 s
after each cut: the tip's **run-on** (its farthest distance from where it was at
the cut), whether it **reversed** (came back more than 2 mm from that farthest
point), and the tip's speed at the cut. Writes report.json and report.md to
`--out`.
"""

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import numpy as np

from world import hotstab
from world import kinematics as kin

from link import Link, PROFILES
from link.netns import only_loopback
from link.twosite import TELEOP, TwoSites, d_list

from scenario import metrics
from scenario.session import reach_bounds

WINDOW_S = 2.0
REVERSAL_M = 0.002
STALE_NS = 100_000_000


def run_on(record, cut_ns):
    """Run-on of the tip over WINDOW_S after `cut_ns` (`record`: the remote
    simulator's `metrics.SimRecord`): a dict, or None if the record does not
    cover the cut."""
    t, q = record.mono_ns, record.right
    i0 = int(np.searchsorted(t, cut_ns))
    i1 = int(np.searchsorted(t, cut_ns + int(WINDOW_S * 1e9)))
    if i0 == 0 or i1 - i0 < 10:
        return None
    tips = np.array([kin.fk(q[i], "right") for i in range(i0 - 1, i1)])
    dist = np.linalg.norm(tips - tips[0], axis=1)
    far = int(np.argmax(dist))
    back = float(dist[far] - dist[far:].min())
    # The tip's mean speed over the 50 ms before the cut.
    j = max(0, int(np.searchsorted(t, cut_ns - 50_000_000)) - 1)
    span = max((t[i0 - 1] - t[j]) * 1e-9, 1e-3)
    speed = float(np.linalg.norm(tips[0] - kin.fk(q[j], "right")) / span)
    # From 0.1 s after the cut (the remote's command_timeout: when the last
    # command that crossed went stale, if the cut dropped what was in flight),
    # as the virtual-time test measures it.
    k = int(np.searchsorted(t[i0 - 1:i1], cut_ns + STALE_NS))
    late = float(np.linalg.norm(tips[k:] - tips[k], axis=1).max()) if k < len(tips) else None
    return {"run_on_m": float(dist[far]), "run_on_after_stale_m": late, "at_s": float((t[i0 - 1 + far] - cut_ns) * 1e-9),
            "came_back_m": back, "reversed": back > REVERSAL_M, "tip_speed_at_cut_mps": speed}


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m scenario.runon", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="out/runon")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--domain", type=int, default=52)
    p.add_argument("--profile", choices=["release", "debug"])
    p.add_argument("--link", default="dexrov", choices=sorted(PROFILES))
    p.add_argument("--cuts", type=int, default=20)
    p.add_argument("--report", metavar="DIR", help="only rebuild the report of a run in DIR")
    args = p.parse_args(argv)
    if args.report:
        out = Path(args.report)
        report(out, json.loads((out / "report.json").read_text()))
        return 0
    if not only_loopback():
        print("runon: run inside tests/isolated.sh", file=sys.stderr)
        return 97
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()

    def say(text):
        print(f"[{time.monotonic() - t0:6.1f} s] {text}", flush=True)

    rng = np.random.default_rng(args.seed + 7000)
    link = Link(out / "link", seed=args.seed, config=PROFILES[args.link]).start()
    s = TwoSites(link, out, args.domain, profile=args.profile, say=say)
    trials = []
    try:
        s.start()
        for n in range(args.cuts):
            d = hotstab.make_demonstration(rng, "ABC"[n % 3])
            i0, i1 = reach_bounds(d.q)
            phase = float(rng.uniform(0.2, 0.8))
            s.wait_status(lambda x: x[1] == TELEOP, 60)
            s.engage(d.q[0])
            # The cut while the operator's arm moves: the reach streamed on a
            # thread, cut at `phase` of it.
            streamer = threading.Thread(target=s.op.stream, args=(d_list(d.q[:i1 + 1]), d.dt))
            streamer.start()
            time.sleep((i0 + phase * (i1 - i0)) * d.dt)
            cut_ns = link.cut("both")
            streamer.join()
            time.sleep(WINDOW_S + 0.5)
            link.restore("both")
            back = s.wait_status(lambda x: x[1] == TELEOP, 60, since_ns=cut_ns)
            trials.append({"phase": phase, "cut_ns": cut_ns, "receptacle": d.receptacle,
                           "teleop_again": back is not None})
            say(f"cut {n + 1}/{args.cuts} at phase {phase:.2f}")
    finally:
        s.close()
        link.close()
    res = {"command": " ".join(["python -m scenario.runon"] + (argv or sys.argv[1:])),
           "date": time.strftime("%Y-%m-%d"), "link": args.link, "seed": args.seed,
           "trials": trials}
    report(out, res)
    return 0


def report(out, res):
    """Run-on of each trial from the remote simulator's record; report.json and
    report.md."""
    record = metrics.SimRecord(out / "sim_rem.jsonl")
    trials = res["trials"]
    for tr in trials:
        tr.update(run_on(record, tr["cut_ns"]) or {"run_on_m": None})
    got = [tr for tr in trials if tr.get("run_on_m") is not None]
    runs = np.array([tr["run_on_m"] for tr in got])
    res.update(window_s=WINDOW_S, reversal_m=REVERSAL_M, measured=len(got),
               run_on_cm=None if not len(runs) else {
                   "p50": float(np.percentile(runs, 50) * 100),
                   "max": float(runs.max() * 100)},
               run_on_after_stale_cm=None if not len(runs) else {
                   "p50": float(np.percentile([tr["run_on_after_stale_m"] for tr in got], 50) * 100),
                   "max": float(max(tr["run_on_after_stale_m"] for tr in got) * 100)},
               reversed=sum(tr["reversed"] for tr in got),
               teleop_again=sum(tr["teleop_again"] for tr in trials))
    (out / "report.json").write_text(json.dumps(res, indent=1))
    lines = [f"# Run-on after a cut, {res['date']}", "", f"`{res['command']}`", "",
             f"{len(trials)} cuts, {len(got)} measured; run-on p50 "
             f"{res['run_on_cm']['p50']:.2f} cm, max {res['run_on_cm']['max']:.2f} cm; "
             f"(from 0.1 s after the cut: p50 {res['run_on_after_stale_cm']['p50']:.2f} cm, max "
             f"{res['run_on_after_stale_cm']['max']:.2f} cm); "
             f"reversed {res['reversed']}; teleop again after {res['teleop_again']}"
             if got else f"{len(trials)} cuts, none measured", "",
             "| phase | tip speed before the cut (m/s, 50 ms mean) | run-on (cm) | at (s) "
             "| from 0.1 s after the cut (cm) | came back (mm) |",
             "|---|---|---|---|---|---|"]
    for tr in got:
        lines.append(f"| {tr['phase']:.2f} | {tr['tip_speed_at_cut_mps']:.3f} | "
                     f"{tr['run_on_m'] * 100:.2f} | {tr['at_s']:.2f} | "
                     f"{tr['run_on_after_stale_m'] * 100:.2f} | {tr['came_back_m'] * 1000:.1f} |")
    (out / "report.md").write_text("\n".join(lines) + "\n")
    print(lines[4])

if __name__ == "__main__":
    sys.exit(main())
