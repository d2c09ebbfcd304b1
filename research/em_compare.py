"""The paper's Fig. 7: the online model against batch HSMM EM on the hot-stab
demonstrations, and what each costs.

1. Six training demonstrations (seed 1, two per receptacle) and six held-out ones
   (seed 2) from `world.hotstab`; with `--skill reach-and-turn` eight and eight
   (two per goal) from `world.reachturn`.
2. Online: `hsmm learn` as Algorithm 1 (lambda 0.04, gamma 1e-4), or with
   `--learner operator` as the operator node learns (the lambda, gamma and rest.*
   of config/operator_node.yaml: rest-aware, merging, progress-aware). Batch:
   `hsmm em` initialised from the online model, and from k-means++ with the same K.
3. `hsmm compare` of online vs each EM model on the training and held-out data.
4. Cost: online learning and EM (from the online model; a fixed number of
   iterations, `--cost-iter`) on 1x, 4x and 16x the demonstrations (seeds 1, 11,
   12, ...): wall time and peak memory of each process.

Writes `report.md`, `report.json` and `fig7_em_vs_online.svg` into `--out`.

    python research/em_compare.py --hsmm target/release/hsmm --out out/em_compare
    python research/em_compare.py --learner operator --out out/em_compare_operator
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from compact import operator_defaults  # noqa: E402
from scenario.svg import GREY, LIGHT, PALETTE, Axes, Canvas
from world import hotstab, reachturn

LAMBDA = 0.04
GAMMA = 1e-4
LEARNERS = {
    "algorithm1": ["--lambda", LAMBDA, "--gamma", GAMMA],
    "operator": operator_defaults(),
}
LEARNER = LEARNERS["algorithm1"]
SKILLS = {"hot-stab": (hotstab, 2), "reach-and-turn": (reachturn, 2)}  # per goal
SKILL = SKILLS["hot-stab"]


def run_rss(args):
    """Runs a command, output discarded; (wall seconds, peak RSS of exactly that
    child in MiB, from wait4)."""
    began = time.monotonic()
    pid = os.fork()
    if pid == 0:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.execv(str(args[0]), [str(a) for a in args])
    _, status, usage = os.wait4(pid, 0)
    wall = time.monotonic() - began
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{' '.join(map(str, args))} failed")
    return wall, usage.ru_maxrss / 1024


def hsmm(binary, *args):
    out = subprocess.run([str(binary), *map(str, args)], capture_output=True, text=True)
    if out.returncode != 0:
        raise RuntimeError(f"hsmm {' '.join(map(str, args))}: {out.stderr.strip()}")
    return out.stdout


def demos_file(path, demos):
    Path(path).write_text(json.dumps(SKILL[0].demonstrations_json(demos)))
    return path


def learn(binary, demos, out):
    hsmm(binary, "learn", "--demos", demos, *LEARNER, "--model-id", "online", "--out", out)
    return out


def em(binary, demos, out, *init, max_iter=200):
    report = Path(str(out) + ".report.json")
    hsmm(binary, "em", "--demos", demos, *init, "--gamma", GAMMA, "--max-iter", max_iter,
         "--out", out, "--report", report)
    return json.loads(report.read_text())


def compare(binary, a, b, demos):
    return json.loads(hsmm(binary, "compare", a, b, "--demos", demos))


def run(binary, out_dir, scales=(1, 4, 16), max_iter=100, cost_iter=5):
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    gen, per_goal = SKILL
    train = gen.generate(seed=1, per_receptacle=per_goal)
    held = gen.generate(seed=2, per_receptacle=per_goal)
    train_path = demos_file(out / "train.json", train)
    held_path = demos_file(out / "held_out.json", held)
    online = learn(binary, train_path, out / "online.json")
    k = len(json.loads(online.read_text())["priors"])
    runs = {
        "em_from_online": em(binary, train_path, out / "em_from_online.json", "--init", online,
                             max_iter=max_iter),
        "em_from_kmeans": em(binary, train_path, out / "em_from_kmeans.json", "--states", k,
                             "--seed", 1, max_iter=max_iter),
    }
    table = {}
    for name in runs:
        table[name] = {
            "train": compare(binary, online, out / f"{name}.json", train_path),
            "held_out": compare(binary, online, out / f"{name}.json", held_path),
        }
    # Cost at 1x, 4x, 16x the demonstrations (the held-out seed excluded).
    cost = []
    for scale in scales:
        demos = list(train)
        for extra in range(scale - 1):
            demos += gen.generate(seed=11 + extra, per_receptacle=per_goal)
        path = demos_file(out / f"cost_{scale}x.json", demos)
        samples = sum(len(d.q) for d in demos)
        model = out / f"cost_{scale}x_online.json"
        t_online, rss_online = run_rss([binary, "learn", "--demos", path, *LEARNER,
                                        "--out", model])
        report = out / f"cost_{scale}x_em.report.json"
        t_em, rss_em = run_rss([binary, "em", "--demos", path, "--init", model, "--gamma", GAMMA,
                                "--max-iter", cost_iter, "--tolerance", 0,
                                "--out", out / f"cost_{scale}x_em.json",
                                "--report", report])
        r = json.loads(report.read_text())
        cost.append({"scale": scale, "demonstrations": len(demos), "samples": samples,
                     "states": len(json.loads(model.read_text())["priors"]),
                     "online_seconds": t_online, "online_peak_mib": rss_online,
                     "em_seconds": t_em, "em_inner_seconds": r["seconds"],
                     "em_iterations": len(r["log_likelihoods"]) - 1,
                     "em_seconds_per_iteration": r["seconds"] / (len(r["log_likelihoods"]) - 1),
                     "em_peak_mib": rss_em})
    report = {"learner": [str(a) for a in LEARNER], "lambda": LAMBDA, "gamma": GAMMA,
              "states": k, "runs": runs, "table": table,
              "cost": cost}
    (out / "report.json").write_text(json.dumps(report, indent=1))
    (out / "report.md").write_text(markdown(report))
    figure(out, train, [("online (Alg. 1)" if LEARNER == LEARNERS["algorithm1"]
                         else "online (operator)", online),
                        ("EM from the online model", out / "em_from_online.json"),
                        ("EM from k-means++", out / "em_from_kmeans.json")], report)
    return report


def markdown(r):
    lines = [f"K = {r['states']} (online: hsmm learn {' '.join(r['learner'])}; "
             f"EM with the same K and gamma = {r['gamma']})", "",
             "| model | log-lik./sample, training (HSMM) | held-out (HSMM) | training (GMM) "
             "| held-out (GMM) | EM iterations | matched-mean distance, mean / max (rad) |",
             "|---|---|---|---|---|---|---|"]
    first = next(iter(r["table"].values()))
    lines.append(f"| online | {first['train']['a']['hsmm_log_likelihood_per_sample']:.3f} "
                 f"| {first['held_out']['a']['hsmm_log_likelihood_per_sample']:.3f} "
                 f"| {first['train']['a']['gmm_log_likelihood_per_sample']:.3f} "
                 f"| {first['held_out']['a']['gmm_log_likelihood_per_sample']:.3f} | - | - |")
    for name, t in r["table"].items():
        run = r["runs"][name]
        lines.append(f"| {name.replace('_', ' ')} "
                     f"| {t['train']['b']['hsmm_log_likelihood_per_sample']:.3f} "
                     f"| {t['held_out']['b']['hsmm_log_likelihood_per_sample']:.3f} "
                     f"| {t['train']['b']['gmm_log_likelihood_per_sample']:.3f} "
                     f"| {t['held_out']['b']['gmm_log_likelihood_per_sample']:.3f} "
                     f"| {len(run['log_likelihoods']) - 1}"
                     f"{'' if run['converged'] else ' (not converged)'} "
                     f"| {t['train']['mean_distance_mean']:.4f} / "
                     f"{t['train']['mean_distance_max']:.4f} |")
    lines += ["", "| demonstrations | samples | K | online: wall s, peak MiB "
              "| EM from online: s per iteration (wall s for the run, iterations), peak MiB |", "|---|---|---|---|---|"]
    for c in r["cost"]:
        lines.append(f"| {c['demonstrations']} ({c['scale']}x) | {c['samples']} | {c['states']} "
                     f"| {c['online_seconds']:.3f}, {c['online_peak_mib']:.1f} "
                     f"| {c['em_seconds_per_iteration']:.2f} ({c['em_seconds']:.1f} s, "
                     f"{c['em_iterations']}), {c['em_peak_mib']:.1f} |")
    return "\n".join(lines) + "\n"


def figure(out, train, models, report):
    """Gaussians of the three models in the two joints that move most, over the
    training demonstrations, plus the log-likelihood table as bars."""
    x = np.concatenate([d.q for d in train])
    dims = list(np.argsort(-x.var(axis=0))[:2])
    names = SKILL[0].demonstrations_json(train)["dimension_names"]
    lo, hi = x[:, dims].min(axis=0), x[:, dims].max(axis=0)
    pad = 0.08 * (hi - lo)
    w, h = 1000, 640
    skill = next(k for k, v in SKILLS.items() if v is SKILL)
    c = Canvas(w, h, title=f"Fig. 7: online learning vs batch HSMM EM ({skill}, joint space)")
    for n, (title, path) in enumerate(models):
        m = json.loads(Path(path).read_text())
        ax = Axes(c, (70 + n * 315, 60, 260, 260), xlim=(lo[0] - pad[0], hi[0] + pad[0]),
                  ylim=(lo[1] - pad[1], hi[1] + pad[1]), title=f"{title}, K = {len(m['priors'])}",
                  xlabel=f"{names[dims[0]]} (rad)", ylabel=f"{names[dims[1]]} (rad)",
                  tick_format=lambda v: f"{v:.2f}")
        for d in train:
            ax.line(d.q[:, dims[0]], d.q[:, dims[1]], stroke=LIGHT, width=1.0)
        for mu, cov in zip(m["means"], m["covariances"]):
            cov = np.array(cov)[np.ix_(dims, dims)]
            ax.cov_ellipse((mu[dims[0]], mu[dims[1]]), cov, 2.0, stroke=PALETTE[n],
                           stroke_width=1.2)
    # Log-likelihood per sample, training and held-out.
    rows = [("online", report["table"]["em_from_online"]["train"]["a"],
             report["table"]["em_from_online"]["held_out"]["a"])]
    for name in ("em_from_online", "em_from_kmeans"):
        t = report["table"][name]
        rows.append((name.replace("_", " "), t["train"]["b"], t["held_out"]["b"]))
    vals = [v for _, a, b in rows for v in (a["hsmm_log_likelihood_per_sample"],
                                             b["hsmm_log_likelihood_per_sample"])]
    ymin, ymax = min(0.0, min(vals)) * 1.1, max(0.0, max(vals)) * 1.1 + 1e-9
    ax = Axes(c, (70, 400, 860, 180), xlim=(-0.5, 2.5), ylim=(ymin, ymax),
              title="HSMM log-likelihood per sample: training (solid) and held-out (light)",
              ylabel="nats", xticks=[], tick_format=lambda v: f"{v:.1f}")
    for n, (name, a, b) in enumerate(rows):
        ax.vbar(n - 0.15, 0.28, 0.0, a["hsmm_log_likelihood_per_sample"], fill=PALETTE[n])
        ax.vbar(n + 0.15, 0.28, 0.0, b["hsmm_log_likelihood_per_sample"], fill=PALETTE[n],
                opacity=0.45)
        ax.text(n, ymin, name, dy=16, anchor="middle", size=11)
    ax.hline(0.0, stroke=GREY)
    c.save(out / "fig7_em_vs_online.svg")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--hsmm", default="target/release/hsmm")
    ap.add_argument("--out", default="out/em_compare")
    ap.add_argument("--max-iter", type=int, default=100)
    ap.add_argument("--cost-iter", type=int, default=5)
    ap.add_argument("--scales", type=int, nargs="+", default=[1, 4, 16])
    ap.add_argument("--learner", choices=sorted(LEARNERS), default="algorithm1",
                    help="the online learner: Algorithm 1 at lambda 0.04, or the operator "
                         "node's defaults (config/operator_node.yaml)")
    ap.add_argument("--skill", choices=sorted(SKILLS), default="hot-stab",
                    help="hot-stab (6 training demonstrations) or reach-and-turn (8), two "
                         "per goal")
    args = ap.parse_args()
    global LEARNER, SKILL
    LEARNER = LEARNERS[args.learner]
    SKILL = SKILLS[args.skill]
    r = run(args.hsmm, args.out, tuple(args.scales), args.max_iter, args.cost_iter)
    print((Path(args.out) / "report.md").read_text())


if __name__ == "__main__":
    main()
