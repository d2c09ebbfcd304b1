"""All variants tried for the per-pair Jaccard (issue 9), through the replica."""
import sys, json
import numpy as np
from replica import *
from scale import Scaled
from hyst import Hyst
from anchor import Anchor
from cont import Cont
from retract import Retract
from progress import Progress


class AnchorSticky(Anchor):
    def assign(s, x, kind):
        cur = s.run[0] if s.run is not None else None
        if cur is not None and s.kind[cur] == kind and kind == MOTION:
            d = x - s.center(cur) if s.v.get("ref") == "anchor" else x - s.mu[cur]
            keep = math.sqrt(float(d @ d)) <= s.thr(kind) * s.v.get("f", 1.0)
            if "c" in s.v and s.n[cur] > 10:
                dm = x - s.mu[cur]; S = s.cov[cur] + s.v.get("g", 3e-4) * np.eye(len(x))
                keep = keep or float(dm @ np.linalg.solve(S, dm)) <= s.v["c"] ** 2
            if keep:
                s.update(cur, x); mp = s.merge_near(cur); return mp(cur) if mp else cur
        return Anchor.assign(s, x, kind)


def extra(r, gen):
    L, demos, sets = r["L"], r["demos"], r["sets"]
    mot = [i for i in range(len(L.mu)) if L.kind[i] == MOTION]
    spec = 0
    for i in mot:
        goals = {demos[k].receptacle for k, v in enumerate(sets) if i in v}
        if len(goals) == 1: spec += 1
    return len(mot), spec

RNG = (kin.UPPER - kin.LOWER); WJ = 1 / RNG**2; WJ = WJ / np.exp(np.mean(np.log(WJ)))
def rms(gen, per, seed):
    demos = gen.generate(seed, per_receptacle=per); Q = np.vstack([d.q for d in demos])
    return float(np.sqrt((Q.std(0)**2).sum()))
def std_w(gen, per, seed):
    demos = gen.generate(seed, per_receptacle=per); Q = np.vstack([d.q for d in demos])
    w = 1 / np.maximum(Q.std(0), 1e-3)**2; return w / np.exp(np.mean(np.log(w)))

# name -> (class, per-seed (variant, kwargs) factory)
VARIANTS = {
 "baseline (defaults: λ 0.2, rest 0.14, merging)": (Learner, lambda g, p, s: (None, {})),
 "λ 0.25": (Learner, lambda g, p, s: (None, {"lam": 0.25})),
 "λ 0.3": (Learner, lambda g, p, s: (None, {"lam": 0.3})),
 "per-joint scaling by joint range (robot constant), λ 0.2": (Scaled, lambda g, p, s: ({"w": WJ}, {})),
 "per-joint scaling by the data's std (oracle), λ 0.2": (Scaled, lambda g, p, s: ({"w": std_w(g, p, s)}, {})),
 "per-joint scaling by the data's std (oracle), λ 0.25": (Scaled, lambda g, p, s: ({"w": std_w(g, p, s)}, {"lam": 0.25})),
 "λ relative to the motion's RMS spread (oracle: λ ≈ 0.2 on hot-stab, ≈ 0.64 on reach-and-turn)": (Learner, lambda g, p, s: (None, {"lam": 0.2 * rms(g, p, s) / 0.1655})),
 "sticky: stay in the current state while within λ": (Hyst, lambda g, p, s: ({"rho": 0.0}, {})),
 "sticky with margin: switch only if 0.8× nearer": (Hyst, lambda g, p, s: ({"rho": 0.8}, {})),
 "leader: accept by the state's first sample (anchor)": (Anchor, lambda g, p, s: ({"mode": "accept"}, {})),
 "duration-aware: current state kept while run < μ^D and within 2λ": (Cont, lambda g, p, s: ({"dur": 1.0, "f": 2.0}, {})),
 "Mahalanobis continuation, c 3 (Σ + 2e-4 I)": (Cont, lambda g, p, s: ({"c": 3, "g": 3e-4}, {})),
 "Mahalanobis continuation, c 4 (Σ + 2e-4 I)": (Cont, lambda g, p, s: ({"c": 4, "g": 3e-4}, {})),
 "Mahalanobis continuation, c 5 (Σ as learned)": (Cont, lambda g, p, s: ({"c": 5, "g": 1e-4}, {})),
 "leader + sticky + Mahalanobis continuation c 3.5": (AnchorSticky, lambda g, p, s: ({"mode": "accept", "c": 3.5}, {})),
 "excursion retraction (p→o→p run given back to p), no merging": (Retract, lambda g, p, s: ({}, {"merge": False})),
 "excursion + young-state retraction, no merging": (Retract, lambda g, p, s: ({"young": True}, {"merge": False})),
 "progress: time since the motion began, ξ = [q, β t], β 0.3 rad/s": (Progress, lambda g, p, s: ({"p": "time", "beta": 0.3}, {})),
 "progress: time, β 0.3 rad/s, sticky in ξ": (Progress, lambda g, p, s: ({"p": "time", "beta": 0.3, "sticky": True}, {})),
 "progress: time, β 0.3 rad/s, λ 0.25": (Progress, lambda g, p, s: ({"p": "time", "beta": 0.3}, {"lam": 0.25})),
 "progress: time, β 0.35 rad/s, λ 0.25": (Progress, lambda g, p, s: ({"p": "time", "beta": 0.35}, {"lam": 0.25})),
 "progress: time, β 0.3 rad/s + Mahalanobis continuation c 4 within 1.25 λ in ξ": (Progress, lambda g, p, s: ({"p": "time", "beta": 0.3, "c": 4, "cf": 1.25}, {})),
 "progress: joint-space arc length since the motion began, β 1.0": (Progress, lambda g, p, s: ({"p": "arc", "beta": 1.0}, {})),
}

def block(cls, fac, gen, per, seeds):
    rows = []
    for s in seeds:
        v, kw = fac(gen, per, s)
        r = evaluate(cls, gen, per, s, v, **kw); r["motion"], r["spec"] = extra(r, gen); rows.append(r)
        del r["L"], r["demos"], r["sets"]
    return dict(fail=[r["seed"] for r in rows if r["jmin"] < 0.8 - 1e-9],
                Kmax=max(r["K"] for r in rows), Kmean=float(np.mean([r["K"] for r in rows])),
                jmin=min(r["jmin"] for r in rows), jmean=float(np.mean([r["jmean"] for r in rows])),
                err=max(r["err"] for r in rows), zv=max(r["zv"] for r in rows),
                starts=max(r["starts"] for r in rows), ends=min(r["ends"] for r in rows),
                motion=float(np.mean([r["motion"] for r in rows])), spec=float(np.mean([r["spec"] for r in rows])))

if __name__ == "__main__":
    names = list(VARIANTS) if len(sys.argv) < 2 else [n for n in VARIANTS if any(a in n for a in sys.argv[1:])]
    out = {}
    for name in names:
        cls, fac = VARIANTS[name]; res = {}
        for gname, gen, per, many in [("hot", hotstab, 2, 20), ("rt", reachturn, 3, 15)]:
            res[gname + " 1-10"] = block(cls, fac, gen, per, range(1, 11))
            res[gname + " 11-30"] = block(cls, fac, gen, per, range(11, 31))
            res[gname + " 60"] = block(cls, fac, gen, many, range(1, 4))
        out[name] = res
        print(name, json.dumps(res), flush=True)
    json.dump(out, open("table.json" if len(sys.argv) < 2 else "table_part.json", "w"), indent=1)
