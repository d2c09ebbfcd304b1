"""The learner on what real sensors report (issue 19): every skill, every noise
level, both rates, with and without encoder quantisation, jittered and repeated
stamps, slow and fast operators.

For each skill (hot-stab, reach-and-turn, valve), seed and case it generates the
demonstrations (`tests/world`), passes them through `world.sensors`, learns with
`hsmm learn` under each learner (the operator node's defaults from
config/operator_node.yaml, and the same with the filtered one-step speed of
before, `--rest-window 0`) and reports:

* K, against K of the same skill, seed, rate and learner without noise;
* start states, end states, and whether the end states are the goals (each
  goal's demonstrations all end in one end state, and no two goals share one);
* the end-state error: the gripper tip (FK) of each goal's end-state mean
  against the mean of where that goal's demonstrations rested (noise-free), cm;
* the reproduction error: `hsmm reproduce --goal-state` from the middle of a new
  (noisy) demonstration, the tip of its last sample against the same point, cm.

    .venv/bin/python research/sensors/bench.py [--seeds 1-3] [--out out/sensors]

writes report.json and report.md (the tables of docs/sensors.md).
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(REPO / "tests"), str(REPO / "research")]

from world import hotstab, kinematics as kin, reachturn, sensors, valve  # noqa: E402
from compact import end_state_of, learn, operator_defaults, run  # noqa: E402

SKILLS = {"hot-stab": (hotstab, 2), "reach-and-turn": (reachturn, 3), "valve": (valve, 3)}
SIGMAS_MRAD = [0.0, 0.1, 0.3, 1.0, 3.0]


def learners():
    new = operator_defaults()
    i = new.index("--rest-window")
    old = new[:i] + ["--rest-window", "0"] + new[i + 2:]
    distinct = new + ([] if "--rest-distinct-visits" in new else ["--rest-distinct-visits"])
    return {"defaults (window 0.3 s)": new, "defaults + distinct visits": distinct,
            "one-step speed (window 0)": old}


class Observed:
    """A world demonstration with its joint samples replaced by what the sensors
    report (the clean samples kept for the truth)."""

    def __init__(self, d, q):
        self.receptacle, self.target, self.clean = d.receptacle, d.target, d.q
        self.q, self.dt = q, d.dt


def observe(demos, case, rng):
    out = []
    for d in demos:
        q = d.q
        if case.get("speed", 1.0) != 1.0:
            q = sensors.time_scale(q, case["speed"])
        q = sensors.observe(q, rng, case["sigma"] * 1e-3, case.get("bits"))
        if case.get("stamps"):
            t = sensors.stamps(len(q), d.dt, rng, jitter=0.3, repeat=0.05)
            q = sensors.resample_stamped(t, q, case["grid"])
        o = Observed(d, q)
        o.dt = case.get("grid", d.dt)
        out.append(o)
    return out


_CLEAN = {}


def clean(gen, seed, per_goal, dt):
    """The generator's demonstrations (deterministic: made once per argument set)."""
    key = (gen.__name__, seed, per_goal, dt)
    if key not in _CLEAN:
        _CLEAN[key] = gen.generate(seed, per_receptacle=per_goal, dt=dt)
    return _CLEAN[key]


def measure(hsmm, gen, per_goal, seed, case, config, work, reproduce=True):
    rng = np.random.default_rng(10_000 + seed)
    dt = case["dt"]
    demos = observe(clean(gen, seed, per_goal, dt), case, rng)
    model, info, model_path = learn(hsmm, demos, config, work)
    goals = sorted({d.receptacle for d in demos})
    means = np.array(model["means"])
    ends = {g: [end_state_of(model, info, i, d) for i, d in enumerate(demos)
                if d.receptacle == g] for g in goals}
    goals_ok = (all(len(set(v)) == 1 for v in ends.values())
                and len({v[0] for v in ends.values()}) == len(goals))
    end_err, repro_err = {}, {}
    fresh = observe(clean(gen, seed + 1000, 1, dt), case, rng)
    for g in goals:
        truth = np.mean([kin.fk(d.clean[-1], "left") for d in demos if d.receptacle == g],
                        axis=0)
        end_err[g] = max(float(np.linalg.norm(kin.fk(means[e], "left") - truth)) * 100
                         for e in set(ends[g]))
        if reproduce:
            goal_state = max(set(ends[g]), key=ends[g].count)
            new = next(d for d in fresh if d.receptacle == g)
            start = new.q[len(new.q) // 2]
            out = json.loads(run(hsmm, "reproduce", model_path, "--steps",
                                 int(round(8.0 / demos[0].dt)), "--start",
                                 *[f"{x:.17g}" for x in start], "--r", "1.0",
                                 "--deterministic", "--goal-state", goal_state))
            end = np.array(out["positions"][-1])
            repro_err[g] = float(np.linalg.norm(kin.fk(end, "left") - truth)) * 100
    return {"seed": seed, "K": info["states"], "start_states": len(info["start_states"]),
            "end_states": len(info["end_states"]), "goals": len(goals), "goals_ok": goals_ok,
            "end_state_error_cm": end_err, "reproduction_error_cm": repro_err,
            "rest_noise": model.get("rest_noise")}


def cases():
    out = []
    for hz in (100, 50):
        for bits in (None, 14):
            for s in SIGMAS_MRAD:
                out.append({"name": f"{hz} Hz, σ {s} mrad" + (", 14-bit" if bits else ""),
                            "dt": 1.0 / hz, "sigma": s, "bits": bits, "hz": hz})
    out.append({"name": "50 Hz jittered (±30 %) with 5 % repeated stamps → 100 Hz grid, "
                "σ 1 mrad, 14-bit", "dt": 0.02, "grid": 0.01, "stamps": True, "sigma": 1.0,
                "bits": 14, "hz": "50→100"})
    for speed, who in ((0.6, "slow"), (1.6, "fast")):
        out.append({"name": f"{who} operator (×{speed}), 100 Hz, σ 1 mrad, 14-bit",
                    "dt": 0.01, "speed": speed, "sigma": 1.0, "bits": 14, "hz": 100})
    return out


def parse_seeds(text):
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in text.split(",")]


def summarise(rows, reference):
    errs = [v for r in rows for v in r["end_state_error_cm"].values()]
    reps = [v for r in rows for v in r["reproduction_error_cm"].values()]
    dk = [100 * (r["K"] - k0) / k0 for r, k0 in zip(rows, reference)]
    return {
        "K": [r["K"] for r in rows], "K_change_max_pct": max(dk, key=abs),
        "start_states_max": max(r["start_states"] for r in rows),
        "end_states": [r["end_states"] for r in rows], "goals": rows[0]["goals"],
        "goals_ok": f"{sum(r['goals_ok'] for r in rows)}/{len(rows)}",
        "end_state_error_cm_max": max(errs),
        "reproduction_error_cm_max": max(reps) if reps else None,
        "reproductions_within_1cm": f"{sum(v <= 1.0 for v in reps)}/{len(reps)}",
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", default="1-3")
    ap.add_argument("--skills", default=",".join(SKILLS))
    ap.add_argument("--out", default=str(REPO / "out" / "sensors"))
    ap.add_argument("--hsmm", default=str(REPO / "target" / "release" / "hsmm"))
    ap.add_argument("--no-reproduce", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = parse_seeds(args.seeds)
    report = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
              "command": " ".join(["research/sensors/bench.py", *(argv or sys.argv[1:])]),
              "learners": learners(), "skills": {}}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for skill in args.skills.split(","):
            gen, per_goal = SKILLS[skill]
            report["skills"][skill] = {}
            for lname, config in learners().items():
                clean_k = {}
                table = {}
                for case in cases():
                    rows = [measure(args.hsmm, gen, per_goal, s, case, config, work,
                                    not args.no_reproduce) for s in seeds]
                    key = (case["dt"] if "grid" not in case else case["grid"])
                    if case["sigma"] == 0 and not case.get("bits"):
                        clean_k[key] = [r["K"] for r in rows]
                    ref = clean_k.get(key, [r["K"] for r in rows])
                    table[case["name"]] = {"summary": summarise(rows, ref), "rows": rows}
                    print(f"{skill} | {lname} | {case['name']}: {table[case['name']]['summary']}",
                          flush=True)
                report["skills"][skill][lname] = table
            with open(out / "report.json", "w", encoding="utf-8") as f:
                json.dump(report, f, indent=1)
    write_markdown(out / "report.md", report, seeds)
    print(f"report: {out / 'report.md'}")


def write_markdown(path, report, seeds):
    lines = [f"Seeds {seeds[0]}-{seeds[-1]}; `{report['command']}`, {report['date']}.", ""]
    for skill, learners_ in report["skills"].items():
        lines += [f"### {skill}", "",
                  "| learner | case | K (per seed) | K vs noise-free, max | start states | "
                  "end states (goals) | end states = goals | end-state error max, cm | "
                  "reproductions within 1 cm (max, cm) |", "|" + "---|" * 9]
        for lname, table in learners_.items():
            for name, t in table.items():
                s = t["summary"]
                rep = (f"{s['reproductions_within_1cm']} ({s['reproduction_error_cm_max']:.2f})"
                       if s["reproduction_error_cm_max"] is not None else "—")
                lines.append(
                    f"| {lname} | {name} | {', '.join(map(str, s['K']))} | "
                    f"{s['K_change_max_pct']:+.0f} % | ≤ {s['start_states_max']} | "
                    f"{', '.join(map(str, s['end_states']))} ({s['goals']}) | {s['goals_ok']} | "
                    f"{s['end_state_error_cm_max']:.2f} | {rep} |")
        lines.append("")
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
