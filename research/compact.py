"""What the operator's model generalises: compactness, sharing and precision of the
learned HSMM on two skills, for the old default (Algorithm 1, lambda 0.04), the
previous default (rest-aware with merging, without progress-aware assignment) and the
operator node's current defaults (read from config/operator_node.yaml).

For each skill and demonstration seed it learns the model with `hsmm learn` (the
same code the operator node runs), traces the demonstrations through it with
`hsmm info --demos --json`, and measures:

* K, the start states, the branch points and the end states (goals);
* sharing: the Jaccard index of the state sets visited by two demonstrations of the
  same goal (every pair);
* duration spread: states that several demonstrations visit but whose duration
  variance is zero;
* precision: the gripper tip (forward kinematics) of each goal's end-state mean
  against the mean demonstrated end point of that goal, and of an LQR reproduction
  (`hsmm reproduce --goal-state`) started from the middle of a new demonstration;
* the size of the model message (hsmm_msgs/HsmmModel, CDR, as Cyclone DDS writes it);
* growth: K and the message size against the number of demonstrations.

    research/compact.sh [--seeds 1-10] [--out out/compact]

writes report.json, report.md and SVG figures.
"""

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO / "launch_scripts"))

from world import hotstab, kinematics as kin, reachturn  # noqa: E402
from scenario.svg import PALETTE, Axes, Canvas, nice_ticks  # noqa: E402

SKILLS = {
    "hot-stab (3 receptacles)": (hotstab, 2, 20),
    "reach-and-turn (4 goals)": (reachturn, 3, 15),
}


def _yaml_scalars(path):
    """`name: value` pairs of a ROS 2 parameter file, nested keys dotted (enough
    for the flat scalars of config/operator_node.yaml; no YAML library needed)."""
    values, stack = {}, []
    for raw in open(path, encoding="utf-8"):
        line = raw.split("#", 1)[0].rstrip()
        if not line.strip() or ":" not in line:
            continue
        indent = len(line) - len(line.lstrip())
        key, _, value = line.strip().partition(":")
        while stack and stack[-1][0] >= indent:
            stack.pop()
        if value.strip():
            values[".".join([k for _, k in stack] + [key])] = value.strip()
        else:
            stack.append((indent, key))
    return values


def operator_defaults():
    """The learner parameters of config/operator_node.yaml."""
    v = _yaml_scalars(REPO / "config" / "operator_node.yaml")
    prefix = "operator_node.ros__parameters."
    p = {k[len(prefix):]: x for k, x in v.items() if k.startswith(prefix)}
    args = ["--lambda", p["lambda"], "--gamma", p["gamma"]]
    rest = {k[5:]: x for k, x in p.items() if k.startswith("rest.")}
    if rest.get("enabled") == "true":
        args += ["--rest-lambda", str(rest["lambda"]),
                 "--rest-enter-speed", str(rest["enter_speed"]),
                 "--rest-leave-speed", str(rest["leave_speed"]),
                 "--rest-time-constant", str(rest["time_constant"])]
        if rest.get("merge") == "true":
            args.append("--rest-merge")
        if float(rest.get("progress_beta", "0")) > 0:
            args += ["--rest-progress-beta", str(rest["progress_beta"])]
    return args


def without_progress(args):
    """`args` with progress-aware assignment off."""
    if "--rest-progress-beta" not in args:
        return list(args)
    i = args.index("--rest-progress-beta")
    return args[:i] + args[i + 2:]


CONFIGS = {
    "Algorithm 1, lambda 0.04 (old default)": ["--lambda", "0.04", "--gamma", "1e-4"],
    "rest-aware with merging, without progress (previous default)":
        without_progress(operator_defaults()),
    "operator defaults (rest-aware, merging, progress)": operator_defaults(),
}


def run(hsmm, *args):
    out = subprocess.run([str(hsmm), *map(str, args)], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"hsmm {' '.join(map(str, args))}: {out.stderr.strip()}")
    return out.stdout


def message_size(model):
    """Bytes of the model as a serialised hsmm_msgs/HsmmModel (with a 36-character
    model id, as the operator's)."""
    from world import ros_types as rt
    d = len(model["dimension_names"])
    cov = [s[r][c] for s in model["covariances"] for r in range(d) for c in range(r + 1)]
    msg = rt.HsmmModel(
        model_id="0" * 36, revision=model["revision"], dt=model["dt"],
        dimension_names=list(model["dimension_names"]), distance_threshold=model["lambda"],
        covariance_regularizer=model["gamma"], priors=model["priors"],
        initial=model["initial"], means=[x for m in model["means"] for x in m],
        covariances=cov,
        **dict(zip(("transition_from", "transition_to", "transition_probabilities"),
                   rt.sparse_transitions(model["transitions"]))),
        end_probabilities=model["end_probabilities"],
        duration_counts=model["duration_counts"], duration_means=model["duration_means"],
        duration_variances=model["duration_variances"])
    return len(msg.serialize())


def dense_message_size(model):
    """Bytes of the model in the former HsmmModel layout (before issue 9's sparse
    transitions): `float64[] transitions`, K×K row-major, in place of the three
    sparse arrays. For the before/after figures of `--message-sizes`."""
    from dataclasses import dataclass, field

    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl import types as t

    from world import ros_types as rt

    @dataclass
    class DenseHsmmModel(IdlStruct, typename="hsmm_msgs::msg::dds_::HsmmModel_"):
        stamp: rt.Time = field(default_factory=rt.Time)
        model_id: str = ""
        revision: t.uint64 = 0
        dt: t.float64 = 0.0
        dimension_names: t.sequence[str] = field(default_factory=list)
        distance_threshold: t.float64 = 0.0
        covariance_regularizer: t.float64 = 0.0
        priors: t.sequence[t.float64] = field(default_factory=list)
        initial: t.sequence[t.float64] = field(default_factory=list)
        means: t.sequence[t.float64] = field(default_factory=list)
        covariances: t.sequence[t.float64] = field(default_factory=list)
        transitions: t.sequence[t.float64] = field(default_factory=list)
        end_probabilities: t.sequence[t.float64] = field(default_factory=list)
        duration_counts: t.sequence[t.uint64] = field(default_factory=list)
        duration_means: t.sequence[t.float64] = field(default_factory=list)
        duration_variances: t.sequence[t.float64] = field(default_factory=list)
        goal_names: t.sequence[str] = field(default_factory=list)

    d = len(model["dimension_names"])
    cov = [s[r][c] for s in model["covariances"] for r in range(d) for c in range(r + 1)]
    msg = DenseHsmmModel(
        model_id="0" * 36, revision=model["revision"], dt=model["dt"],
        dimension_names=list(model["dimension_names"]), distance_threshold=model["lambda"],
        covariance_regularizer=model["gamma"], priors=model["priors"],
        initial=model["initial"], means=[x for m in model["means"] for x in m],
        covariances=cov, transitions=[float(x) for row in model["transitions"] for x in row],
        end_probabilities=model["end_probabilities"],
        duration_counts=model["duration_counts"], duration_means=model["duration_means"],
        duration_variances=model["duration_variances"])
    return len(msg.serialize())


def message_sizes(hsmm, seed):
    """CDR bytes of HsmmModel, dense (before) and sparse (now), for docs/compact-models.md's
    cases: each skill at its few and many demonstrations, under every config."""
    print("| skill | learner | demos | K | non-zero a_ij | dense B | sparse B | change |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for skill, (gen, per_goal, per_goal_many) in SKILLS.items():
            for name, config in CONFIGS.items():
                for per in (per_goal, per_goal_many):
                    if name.startswith("Algorithm 1") and per == per_goal_many:
                        continue  # thousands of states: not a case worth the minutes
                    demos = gen.generate(seed, per_receptacle=per)
                    model, info, _ = learn(hsmm, demos, config, Path(tmp))
                    nz = sum(1 for row in model["transitions"] for x in row if x != 0)
                    dense, sparse = dense_message_size(model), message_size(model)
                    print(f"| {skill} | {name} | {len(demos)} | {info['states']} | {nz} | "
                          f"{dense} | {sparse} | {100 * (sparse - dense) / dense:+.0f} % |",
                          flush=True)


def learn(hsmm, demos, config, work):
    """Learns `demos` (world demonstrations) with `config`; returns (model dict,
    info dict, demos file path)."""
    demos_path = work / "demos.json"
    with open(demos_path, "w", encoding="utf-8") as f:
        json.dump({"dt": demos[0].dt, "dimension_names": kin.joint_names("left"),
                   "demonstrations": [d.q.tolist() for d in demos]}, f)
    model_path = work / "model.json"
    trace_path = work / "trace.json"
    run(hsmm, "learn", "--demos", demos_path, *config, "--out", model_path,
        "--trace", trace_path)
    info = json.loads(run(hsmm, "info", model_path, "--json"))
    with open(trace_path, encoding="utf-8") as f:
        # The states each demonstration was assigned to while it was learned.
        info["demonstrations"] = [{"states": s} for s in json.load(f)["demonstrations"]]
    with open(model_path, encoding="utf-8") as f:
        model = json.load(f)
    return model, info, model_path


def end_state_of(model, info, demo_index, demo):
    """The end state a demonstration finished in: of the end states it visits,
    the nearest to its last sample."""
    ends = set(info["end_states"]) & set(info["demonstrations"][demo_index]["states"])
    ends = ends or set(info["end_states"])
    means = np.array(model["means"])
    return min(ends, key=lambda i: float(np.linalg.norm(means[i] - demo.q[-1])))


def measure(hsmm, gen, per_goal, seed, config, work, reproduce=True):
    demos = gen.generate(seed, per_receptacle=per_goal)
    model, info, model_path = learn(hsmm, demos, config, work)
    goals = sorted({d.receptacle for d in demos})
    visits = [set(v["states"]) for v in info["demonstrations"]]
    jaccard = []
    for g in goals:
        idx = [i for i, d in enumerate(demos) if d.receptacle == g]
        for a in range(len(idx)):
            for b in range(a + 1, len(idx)):
                A, B = visits[idx[a]], visits[idx[b]]
                jaccard.append(len(A & B) / len(A | B))
    means = np.array(model["means"])
    end_errors, repro_errors = {}, {}
    fresh = gen.generate(seed + 1000, per_receptacle=1)
    for g in goals:
        idx = [i for i, d in enumerate(demos) if d.receptacle == g]
        truth = np.mean([kin.fk(demos[i].q[-1], "left") for i in idx], axis=0)
        ends = sorted({end_state_of(model, info, i, demos[i]) for i in idx})
        end_errors[g] = max(float(np.linalg.norm(kin.fk(means[e], "left") - truth)) * 100
                            for e in ends)
        if reproduce:
            # The goal state: the end state most of this goal's demonstrations ended in.
            votes = [end_state_of(model, info, i, demos[i]) for i in idx]
            goal_state = max(set(votes), key=votes.count)
            new = next(d for d in fresh if d.receptacle == g)
            start = new.q[len(new.q) // 2]
            out = json.loads(run(hsmm, "reproduce", model_path, "--steps", 800, "--start",
                                 *[f"{x:.17g}" for x in start], "--r", "1.0",
                                 "--deterministic", "--goal-state", goal_state))
            end = np.array(out["positions"][-1])
            repro_errors[g] = float(np.linalg.norm(kin.fk(end, "left") - truth)) * 100
    multi = [i for i in range(info["states"])
             if sum(1 for v in visits if i in v) > 1]
    zero_var = [i for i in multi if info["duration_variances"][i] == 0.0]
    kinds = info.get("state_kinds") or ["motion"] * info["states"]
    motion = [i for i in range(info["states"]) if kinds[i] == "motion"]
    # Motion states only one goal's demonstrations visit: what tells the goals
    # apart before the arm comes to rest.
    goal_specific = [i for i in motion
                     if len({d.receptacle for d, v in zip(demos, visits) if i in v}) == 1]
    return {
        "seed": seed, "demonstrations": len(demos), "K": info["states"],
        "start_states": len(info["start_states"]),
        "branch_points": len(info["branch_points"]),
        "end_states": len(info["end_states"]),
        "jaccard_min": min(jaccard), "jaccard_mean": float(np.mean(jaccard)),
        "shared_zero_variance": len(zero_var),
        "end_state_error_cm": end_errors, "reproduction_error_cm": repro_errors,
        "message_bytes": message_size(model),
        "motion_states": len(motion), "goal_specific_motion_states": len(goal_specific),
    }


def parse_seeds(text):
    if "-" in text:
        a, b = text.split("-")
        return list(range(int(a), int(b) + 1))
    return [int(s) for s in text.split(",")]


def growth_figure(path, growth):
    c = Canvas(860, 345 + 17 * len(growth),
               "Model size against the number of demonstrations (hot-stab, seed 1)")
    counts = sorted({n for rows in growth.values() for n, _, _ in rows})
    for panel, (key, label, scale) in enumerate([(1, "states K", 1), (2, "message (KiB)", 1024)]):
        top = max(v[key] / scale for rows in growth.values() for v in rows)
        ax = Axes(c, (70 + panel * 420, 50, 340, 250), xlim=(0, max(counts) * 1.05),
                  ylim=(0, top * 1.1), xlabel="demonstrations", ylabel=label,
                  xticks=nice_ticks(0, max(counts)), yticks=nice_ticks(0, top * 1.1))
        for n, (name, rows) in enumerate(growth.items()):
            xs = [r[0] for r in rows]
            ys = [r[key] / scale for r in rows]
            ax.line(xs, ys, stroke=PALETTE[n], width=2)
            ax.points(xs, ys, fill=PALETTE[n])
    c.legend(70, 340, [(name, PALETTE[n], "line") for n, name in enumerate(growth)])
    return c.save(path)


def summarise(rows):
    errs = [v for r in rows for v in r["end_state_error_cm"].values()]
    reps = [v for r in rows for v in r["reproduction_error_cm"].values()]
    return {
        "K_max": max(r["K"] for r in rows), "K_mean": float(np.mean([r["K"] for r in rows])),
        "start_states_max": max(r["start_states"] for r in rows),
        "end_states_min": min(r["end_states"] for r in rows),
        "jaccard_min": min(r["jaccard_min"] for r in rows),
        "jaccard_mean": float(np.mean([r["jaccard_mean"] for r in rows])),
        "shared_zero_variance_max": max(r["shared_zero_variance"] for r in rows),
        "end_state_error_cm_max": max(errs), "end_state_error_cm_mean": float(np.mean(errs)),
        "reproduction_error_cm_max": max(reps) if reps else None,
        "reproductions_within_1cm": f"{sum(1 for v in reps if v <= 1.0)}/{len(reps)}",
        "message_bytes_max": max(r["message_bytes"] for r in rows),
        "motion_states_mean": float(np.mean([r["motion_states"] for r in rows])),
        "goal_specific_motion_states_mean":
            float(np.mean([r["goal_specific_motion_states"] for r in rows])),
        "seeds_with_a_pair_below_0.8": [r["seed"] for r in rows if r["jaccard_min"] < 0.8 - 1e-9],
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", default="1-10")
    parser.add_argument("--out", default=str(REPO / "out" / "compact"))
    parser.add_argument("--hsmm", default=str(REPO / "target" / "release" / "hsmm"))
    parser.add_argument("--no-growth", action="store_true")
    parser.add_argument("--skip-old", action="store_true",
                        help="leave Algorithm 1 at lambda 0.04 out of the table (the slowest "
                             "part; the growth figure keeps it)")
    parser.add_argument("--message-sizes", action="store_true",
                        help="only print the model message's CDR bytes, dense (the former "
                             "layout) and sparse, for the first seed's models")
    args = parser.parse_args(argv)
    if args.message_sizes:
        message_sizes(args.hsmm, parse_seeds(args.seeds)[0])
        return
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = parse_seeds(args.seeds)
    report = {"configs": {k: v for k, v in CONFIGS.items()}, "skills": {}, "growth": {}}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        for skill, (gen, per_goal, per_goal_many) in SKILLS.items():
            report["skills"][skill] = {}
            for name, config in CONFIGS.items():
                if args.skip_old and name.startswith("Algorithm 1"):
                    continue
                rows = [measure(args.hsmm, gen, per_goal, s, config, work) for s in seeds]
                many = [measure(args.hsmm, gen, per_goal_many, s, config, work)
                        for s in seeds[:3]]
                report["skills"][skill][name] = {
                    "few": {"per_goal": per_goal, "summary": summarise(rows), "rows": rows},
                    "many": {"per_goal": per_goal_many, "summary": summarise(many),
                             "rows": many},
                }
                print(f"{skill} | {name}: {per_goal}/goal {summarise(rows)}", flush=True)
                print(f"{skill} | {name}: {per_goal_many}/goal {summarise(many)}", flush=True)
        if not args.no_growth:
            for name, config in CONFIGS.items():
                rows = []
                for per in (1, 2, 4, 8, 14, 20):
                    demos = hotstab.generate(1, per_receptacle=per)
                    model, info, _ = learn(args.hsmm, demos, config, work)
                    rows.append((len(demos), info["states"], message_size(model)))
                report["growth"][name] = rows
            growth_figure(out / "growth.svg", report["growth"])
    with open(out / "report.json", "w", encoding="utf-8") as f:
        json.dump(report, f, indent=1)
    write_markdown(out / "report.md", report, seeds)
    print(f"report: {out / 'report.md'}")


def write_markdown(path, report, seeds):
    lines = [f"# Compact models (seeds {seeds[0]}-{seeds[-1]})", ""]
    head = ("| skill | learner | demos | K max (mean) | start states | goals | Jaccard same goal "
            "min / mean | shared states with zero duration variance | end-state error max "
            "(mean), cm | reproductions within 1 cm (max error) | message | motion states "
            "(goal-specific), mean | seeds with a pair < 0.8 |")
    lines += [head, "|" + "---|" * 12]
    for skill, configs in report["skills"].items():
        for name, parts in configs.items():
            for part in ("few", "many"):
                s = parts[part]["summary"]
                n = parts[part]["rows"][0]["demonstrations"]
                lines.append(
                    f"| {skill} | {name} | {n} | {s['K_max']} ({s['K_mean']:.1f}) | "
                    f"≤ {s['start_states_max']} | ≥ {s['end_states_min']} | "
                    f"{s['jaccard_min']:.2f} / {s['jaccard_mean']:.2f} | "
                    f"{s['shared_zero_variance_max']} | {s['end_state_error_cm_max']:.2f} "
                    f"({s['end_state_error_cm_mean']:.2f}) | {s['reproductions_within_1cm']} "
                    f"({s['reproduction_error_cm_max']:.2f} cm) | "
                    f"{s['message_bytes_max'] / 1024:.1f} KiB | "
                    f"{s['motion_states_mean']:.1f} ({s['goal_specific_motion_states_mean']:.1f}) | "
                    f"{', '.join(map(str, s['seeds_with_a_pair_below_0.8'])) or 'none'} |")
    if report["growth"]:
        lines += ["", "Growth (hot-stab, seed 1): demonstrations → K, message bytes", ""]
        for name, rows in report["growth"].items():
            lines.append(f"- {name}: " + ", ".join(f"{n} → {k}, {b} B" for n, k, b in rows))
    with open(path, "w", encoding="utf-8") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
