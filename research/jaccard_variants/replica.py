"""Python replica of hsmm's rest-aware learner (with merging), for quick experiments."""
import sys, math
import numpy as np
from pathlib import Path as _P
sys.path.insert(0, str(_P(__file__).resolve().parents[2] / "tests"))
from world import hotstab, reachturn, kinematics as kin

START, MOTION, REST = 0, 1, 2

class Detector:
    def __init__(s, dt, enter=0.03, leave=0.06, tau=0.05):
        s.dt, s.enter, s.leave = dt, enter, leave
        s.beta = 1 - math.exp(-dt / tau)
    def begin(s):
        s.prev = None; s.speed = 0.0; s.at_rest = True; s.moved = False
    def label(s, x):
        if s.prev is not None:
            step = math.sqrt(float(((x - s.prev) ** 2).sum()))
            s.speed += s.beta * (step / s.dt - s.speed)
        s.prev = x.copy()
        if s.at_rest and s.speed > s.leave:
            s.at_rest = False; s.moved = True
        elif not s.at_rest and s.speed < s.enter:
            s.at_rest = True
        if not s.at_rest: return MOTION
        return START if not s.moved else REST

class Learner:
    def __init__(s, dt, lam=0.2, rest_lam=0.14, merge=True, variant=None):
        s.dt, s.lam, s.rest_lam, s.merge = dt, lam, rest_lam, merge
        s.v = variant or {}
        s.det = Detector(dt)
        s.n = []; s.mu = []; s.kind = []; s.trans = np.zeros((0, 0), int)
        s.cov = []
        s.runs = []; s.dmean = []; s.dm2 = []; s.starts = []; s.ends = []
        s.visited = []
        s.hook_init()
    def hook_init(s):
        pass
    def thr(s, kind):
        return s.rest_lam if kind == REST else s.lam
    def dist2(s, x, i):
        d = x - s.mu[i]
        return float(d @ d)
    def candidates(s, x, kind):
        return [i for i in range(len(s.mu)) if s.kind[i] == kind]
    def nearest(s, x, kind):
        best = None
        for i in s.candidates(x, kind):
            d2 = s.dist2(x, i)
            if best is None or d2 < best[1]:
                best = (i, d2)
        return best
    def update(s, q, x):
        n = s.n[q]; v = x - s.mu[q]
        s.cov[q] = n / (n + 1) * s.cov[q] + n / (n + 1) ** 2 * np.outer(v, v)
        s.mu[q] = s.mu[q] + v / (n + 1); s.n[q] += 1
    def create(s, x, kind):
        s.n.append(1); s.mu.append(x.copy()); s.kind.append(kind); s.cov.append(np.zeros((len(x), len(x))))
        s.runs.append(0); s.dmean.append(0.0); s.dm2.append(0.0); s.starts.append(0); s.ends.append(0)
        k = len(s.mu); t = np.zeros((k, k), int); t[:k-1, :k-1] = s.trans; s.trans = t
        return k - 1
    def merge_near(s, q):
        if not s.merge: return None
        kind = s.kind[q]; best = None
        for j in range(len(s.mu)):
            if j == q or s.kind[j] != kind or s.trans[q, j] or s.trans[j, q]: continue
            d2 = float(((s.mu[j] - s.mu[q]) ** 2).sum())
            if best is None or d2 < best[1]: best = (j, d2)
        if best is None or math.sqrt(best[1]) > s.thr(kind): return None
        return s.do_merge(q, best[0])
    def do_merge(s, a, b):
        kept, rem = min(a, b), max(a, b)
        na, nb = s.n[kept], s.n[rem]; n = na + nb; d = s.mu[rem] - s.mu[kept]
        s.cov[kept] = (na * s.cov[kept] + nb * s.cov[rem]) / n + na * nb / n**2 * np.outer(d, d)
        s.mu[kept] = s.mu[kept] + d * nb / n; s.n[kept] = n
        s.starts[kept] += s.starts[rem]; s.ends[kept] += s.ends[rem]
        ma, mb = s.runs[kept], s.runs[rem]; m = ma + mb
        if m > 0:
            dd = s.dmean[rem] - s.dmean[kept]
            s.dmean[kept] += dd * mb / m; s.dm2[kept] += s.dm2[rem] + dd * dd * ma * mb / m
        s.runs[kept] = m
        t = s.trans.copy(); t[kept, :] += t[rem, :]; t[:, kept] += t[:, rem]
        t = np.delete(np.delete(t, rem, 0), rem, 1); s.trans = t
        for L in (s.n, s.mu, s.kind, s.cov, s.runs, s.dmean, s.dm2, s.starts, s.ends):
            del L[rem]
        mp = lambda i: kept if i == rem else (i - 1 if i > rem else i)
        s.visited = [[mp(i) for i in v] for v in s.visited]
        if s.run is not None: s.run = (mp(s.run[0]), s.run[1])
        s.on_merge(mp)
        return mp
    def on_merge(s, mp):
        pass
    def assign(s, x, kind):
        best = s.nearest(x, kind)
        if best is not None and math.sqrt(best[1]) <= s.thr(kind):
            s.update(best[0], x); mp = s.merge_near(best[0])
            return mp(best[0]) if mp else best[0]
        return s.create(x, kind)
    def close(s, run):
        i, d = run; s.runs[i] += 1; delta = d - s.dmean[i]
        s.dmean[i] += delta / s.runs[i]; s.dm2[i] += delta * (d - s.dmean[i])
    def learn_demo(s, q):
        s.det.begin(); s.run = None; s.visited.append([])
        s.t = 0
        for x in q:
            kind = s.det.label(x)
            st = s.assign(x, kind)
            s.visited[-1].append(st)
            if s.run is None:
                s.starts[st] += 1; s.run = (st, 1)
            elif s.run[0] == st:
                s.run = (st, s.run[1] + 1)
            else:
                s.close(s.run); s.trans[s.run[0], st] += 1; s.run = (st, 1)
            s.t += 1
        s.close(s.run); s.ends[s.run[0]] += 1; s.run = None
    def dvar(s, i):
        return s.dm2[i] / (s.runs[i] - 1) if s.runs[i] >= 2 else 0.0

def evaluate(cls, gen, per, seed, variant=None, **kw):
    demos = gen.generate(seed, per_receptacle=per)
    L = cls(demos[0].dt, variant=variant, **kw)
    for d in demos: L.learn_demo(d.q)
    sets = [set(v) for v in L.visited]
    goals = sorted({d.receptacle for d in demos})
    jac = []; worst = None
    for g in goals:
        idx = [i for i, d in enumerate(demos) if d.receptacle == g]
        for a in range(len(idx)):
            for b in range(a + 1, len(idx)):
                A, B = sets[idx[a]], sets[idx[b]]
                j = len(A & B) / len(A | B); jac.append(j)
    K = len(L.mu)
    starts = sum(1 for i in range(K) if L.starts[i] > 0)
    ends = [i for i in range(K) if L.trans[i].sum() == 0]
    multi = [i for i in range(K) if sum(1 for v in sets if i in v) > 1]
    zv = sum(1 for i in multi if L.dvar(i) == 0.0)
    branches = sum(1 for i in range(K) if (L.trans[i] > 0).sum() > 1)
    # end error
    errs = []
    for g in goals:
        idx = [i for i, d in enumerate(demos) if d.receptacle == g]
        truth = np.mean([kin.fk(demos[i].q[-1], "left") for i in idx], axis=0)
        es = set()
        for i in idx:
            cand = (set(ends) & sets[i]) or set(ends)
            es.add(min(cand, key=lambda e: float(np.linalg.norm(L.mu[e] - demos[i].q[-1]))))
        errs.append(max(float(np.linalg.norm(kin.fk(L.mu[e], "left") - truth)) * 100 for e in es))
    return dict(seed=seed, K=K, starts=starts, ends=len(ends), branches=branches,
                jmin=min(jac), jmean=float(np.mean(jac)), zv=zv, err=max(errs), L=L, demos=demos, sets=sets)

def sweep(cls, gen, per, seeds, variant=None, verbose=False, **kw):
    rows = [evaluate(cls, gen, per, s, variant, **kw) for s in seeds]
    fail = [r["seed"] for r in rows if r["jmin"] < 0.8 - 1e-9]
    out = dict(fail=fail, Kmax=max(r["K"] for r in rows), Kmean=np.mean([r["K"] for r in rows]),
               jmin=min(r["jmin"] for r in rows), jmean=np.mean([r["jmean"] for r in rows]),
               zv=max(r["zv"] for r in rows), err=max(r["err"] for r in rows),
               starts=max(r["starts"] for r in rows), ends=min(r["ends"] for r in rows))
    if verbose:
        for r in rows: print(r["seed"], r["K"], round(r["jmin"], 2), round(r["jmean"], 3), r["zv"], round(r["err"], 2))
    return out, rows

def fmt(o):
    return (f"fail={o['fail']} K={o['Kmax']}({o['Kmean']:.1f}) J={o['jmin']:.2f}/{o['jmean']:.3f} "
            f"zv={o['zv']} err={o['err']:.2f} starts={o['starts']} ends>={o['ends']}")

if __name__ == "__main__":
    o, rows = sweep(Learner, hotstab, 2, range(1, 11), verbose=True)
    print(fmt(o))
