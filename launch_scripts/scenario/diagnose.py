"""Offline diagnostic: how early in a reach can the goal be told from the arm?

No DDS and no nodes: models are learned with the `hsmm` CLI (`hsmm learn`, the same
learner operator_node runs) from the seeded hot-stab demonstrations, in several
representations of a sample; then, for new demonstration-like motions toward each
receptacle, the single most likely state of a sample taken at a phase of the reach
is looked up, and the goal counts as told right when every end state reachable
from that state lies at the motion's receptacle. (A one-sample proxy of the
remote's goal inference, which runs the forward variable over a short window.)

    PYTHONPATH=tests:launch_scripts .venv/bin/python -m scenario diagnose-goals

Representations: `joints` (what the nodes learn today), `relative` (joints minus
the motion's start pose), `joints+vel` / `relative+vel` (plus 0.3 s × joint
velocities, so that the direction of motion counts).
"""

import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from world import hotstab

from .nodes import REPO
from .session import reach_bounds

KINDS = ("joints", "relative", "joints+vel", "relative+vel")
PHASES = np.linspace(0.0, 1.0, 11)


def features(q, kind, dt=0.01):
    """One representation of the samples `q` (N x 7) of a motion."""
    q = np.asarray(q, dtype=float)
    base = q - q[0] if kind.startswith("relative") else q
    if kind.endswith("+vel"):
        return np.hstack([base, 0.3 * np.gradient(q, dt, axis=0)])
    return base


def learn(demos, kind, lam, gamma=1e-4, hsmm=None):
    """The `hsmm learn` model (a dict) of `demos` in representation `kind`."""
    hsmm = hsmm or str(REPO / "target" / "release" / "hsmm")
    with tempfile.TemporaryDirectory() as tmp:
        f = [features(d.q, kind, d.dt) for d in demos]
        data = {"dt": demos[0].dt, "dimension_names": [f"x{i}" for i in range(f[0].shape[1])],
                "demonstrations": [x.tolist() for x in f]}
        (Path(tmp) / "d.json").write_text(json.dumps(data))
        subprocess.run([hsmm, "learn", "--demos", str(Path(tmp) / "d.json"), "--lambda",
                        str(lam), "--gamma", str(gamma), "--out", str(Path(tmp) / "m.json")],
                       check=True)
        return json.loads((Path(tmp) / "m.json").read_text())


def goal_accuracy(model, demos, kind, trials=20, seed=99):
    """Fraction of new motions whose goal is told right, per phase of the reach."""
    mu, cov = np.array(model["means"]), np.array(model["covariances"])
    trans, endp = np.array(model["transitions"]), np.array(model["end_probabilities"])
    k = len(mu)
    ends = [i for i in range(k) if endp[i] > 0 or not trans[i].any()]
    last = [(features(d.q, kind, d.dt)[-1], d.receptacle) for d in demos]
    end_rec = {e: min(last, key=lambda x: np.linalg.norm(x[0] - mu[e]))[1] for e in ends}

    def receptacles(i):
        seen, todo, out = {i}, [i], set()
        while todo:
            j = todo.pop()
            if j in end_rec:
                out.add(end_rec[j])
            for s in np.nonzero(trans[j])[0]:
                if s not in seen:
                    seen.add(s)
                    todo.append(s)
        return out

    reach = [receptacles(i) for i in range(k)]
    inv = [np.linalg.inv(c) for c in cov]
    logdet = [np.linalg.slogdet(c)[1] for c in cov]
    rng = np.random.default_rng(seed)
    right = np.zeros(len(PHASES))
    n = 0
    for r in hotstab.RECEPTACLES:
        for _ in range(trials):
            d = hotstab.make_demonstration(rng, r)
            f = features(d.q, kind, d.dt)
            i0, i1 = reach_bounds(d.q)
            for p, phase in enumerate(PHASES):
                x = f[int(round(i0 + phase * (i1 - i0)))]
                ll = [-0.5 * (x - mu[i]) @ inv[i] @ (x - mu[i]) - 0.5 * logdet[i]
                      for i in range(k)]
                right[p] += reach[int(np.argmax(ll))] == {r}
            n += 1
    return k, right / n


def main(lambdas=(0.1, 0.04), seed=1):
    demos = hotstab.generate(seed)
    print("goal told right, by phase of the reach: " + " ".join(f"{p:.1f}" for p in PHASES))
    rows = []
    for kind in KINDS:
        for lam in lambdas:
            k, acc = goal_accuracy(learn(demos, kind, lam), demos, kind)
            rows.append({"representation": kind, "lambda": lam, "states": k,
                         "accuracy": acc.round(3).tolist()})
            print(f"{kind:13s} λ {lam:<5} K = {k:3d}   " + " ".join(f"{v:.2f}" for v in acc))
    return rows
