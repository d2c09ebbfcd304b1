"""Progress-augmented assignment: the states' Gaussians stay over q (the model message is
unchanged), but a motion sample is assigned on xi = [q, beta * p], where p is a progress
variable known online, and every state keeps the running mean of p of its samples (one
scalar per state: a count-weighted mean, exact under merging).

v['p']:    'time'  seconds since the motion began (the first sample labelled motion after
                   start/rest has p = 0; +dt per motion sample)
           'arc'   joint-space arc length since the motion began, sum |dq| (rad)
           'disp'  straight-line joint-space distance from the motion's first sample (rad)
v['beta']: weight of p in xi (rad per second for 'time', dimensionless for 'arc'/'disp')
v['accept']: 'xi' (default) the threshold lambda is on the xi distance (DP-means in xi);
             'q'  argmin on xi, acceptance (and merging) on q only
v['merge']:  'xi' (default) or 'q': the distance two motion states are merged by
v['sticky']: stay in the current run's (motion) state while its xi distance <= lambda
v['c']:      Mahalanobis continuation (as cont.py) on q, with the xi distance <= v['cf'] * lambda
             (default: no xi bound)
Start and rest samples are assigned exactly as in the replica (p is not used for them).
Per learner it keeps, beyond the replica: the previous sample's kind, the motion's first
sample (for 'disp'), and p: O(D) per learner, one scalar per state."""
from replica import *


class Progress(Learner):
    def hook_init(s):
        s.pbar = []; s.p = 0.0; s.pkind = None; s.px = None; s.q0 = None

    # --- the progress variable, advanced once per sample (assign is called once per sample)
    def advance(s, x, kind):
        if s.run is None:  # first sample of a demonstration
            s.pkind = None; s.px = None
        if kind == MOTION:
            if s.pkind != MOTION:
                s.p = 0.0; s.q0 = x.copy()
            else:
                how = s.v.get("p", "time")
                if how == "time": s.p += s.dt
                elif how == "arc": s.p += math.sqrt(float(((x - s.px) ** 2).sum()))
                elif how == "disp": s.p = math.sqrt(float(((x - s.q0) ** 2).sum()))
                else: raise ValueError(how)
        s.pkind = kind; s.px = x.copy()

    def uses(s, kind):
        return kind == MOTION

    def dist2(s, x, i):
        d = x - s.mu[i]; d2 = float(d @ d)
        if s.uses(s.kind[i]):
            b = s.v["beta"]; d2 += (b * (s.p - s.pbar[i])) ** 2
        return d2

    def qdist2(s, x, i):
        d = x - s.mu[i]; return float(d @ d)

    def update(s, q, x):
        n = s.n[q]
        s.pbar[q] = s.pbar[q] + (s.p - s.pbar[q]) / (n + 1)
        Learner.update(s, q, x)

    def create(s, x, kind):
        s.pbar.append(s.p if s.uses(kind) else 0.0)
        return Learner.create(s, x, kind)

    def do_merge(s, a, b):
        kept, rem = min(a, b), max(a, b)
        na, nb = s.n[kept], s.n[rem]
        s.pbar[kept] = (na * s.pbar[kept] + nb * s.pbar[rem]) / (na + nb)
        del s.pbar[rem]
        return Learner.do_merge(s, a, b)

    def merge_near(s, q):
        if not s.merge: return None
        kind = s.kind[q]; best = None
        xi = s.uses(kind) and s.v.get("merge", "xi") == "xi" and s.v.get("accept", "xi") == "xi"
        for j in range(len(s.mu)):
            if j == q or s.kind[j] != kind or s.trans[q, j] or s.trans[j, q]: continue
            d2 = float(((s.mu[j] - s.mu[q]) ** 2).sum())
            if xi: d2 += (s.v["beta"] * (s.pbar[j] - s.pbar[q])) ** 2
            if best is None or d2 < best[1]: best = (j, d2)
        if best is None or math.sqrt(best[1]) > s.thr(kind): return None
        return s.do_merge(q, best[0])

    def keep(s, i, mp):
        return mp(i) if mp else i

    def assign(s, x, kind):
        s.advance(x, kind)
        cur = s.run[0] if s.run is not None else None
        if cur is not None and s.kind[cur] == kind and s.uses(kind):
            keep = False
            if s.v.get("sticky") and math.sqrt(s.dist2(x, cur)) <= s.thr(kind): keep = True
            if "c" in s.v and s.n[cur] > s.v.get("nmin", 10):
                d = x - s.mu[cur]
                S = s.cov[cur] + s.v.get("g", 3e-4) * np.eye(len(x))
                if float(d @ np.linalg.solve(S, d)) <= s.v["c"] ** 2 and \
                        ("cf" not in s.v or math.sqrt(s.dist2(x, cur)) <= s.v["cf"] * s.thr(kind)):
                    keep = True
            if keep:
                s.update(cur, x); return s.keep(cur, s.merge_near(cur))
        best = s.nearest(x, kind)
        if best is not None:
            acc = best[1] if s.v.get("accept", "xi") == "xi" or not s.uses(kind) else s.qdist2(x, best[0])
            if math.sqrt(acc) <= s.thr(kind):
                s.update(best[0], x); return s.keep(best[0], s.merge_near(best[0]))
        return s.create(x, kind)


if __name__ == "__main__":
    import sys
    from table import extra
    gens = [(hotstab, 2, "hot")] + ([(reachturn, 3, "rt")] if "rt" in sys.argv else [])
    V = []
    for b in (0.05, 0.1, 0.15, 0.2, 0.3):
        V.append(dict(p="time", beta=b))
    for b in (0.25, 0.5, 0.75, 1.0, 1.5):
        V.append(dict(p="arc", beta=b))
        V.append(dict(p="disp", beta=b))
    for v in V:
        for gen, per, name in gens:
            o, rows = sweep(Progress, gen, per, range(1, 11), v)
            ms = [extra(r, gen) for r in rows]
            print(v, name, fmt(o), "motion %.1f (%.1f)" % (np.mean([m[0] for m in ms]), np.mean([m[1] for m in ms])),
                  "branches>=%d" % min(r["branches"] for r in rows), flush=True)
