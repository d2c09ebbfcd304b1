from replica import *
class Cont(Learner):
    """Continuation: the current run's state keeps the sample if it is within an extended
    region: Mahalanobis w.r.t. (Sigma + g I) <= c (v['c']), or Euclidean <= lambda (sticky),
    or (v['dur']) the run is shorter than the state's mean duration and within f*lambda."""
    def assign(s, x, kind):
        cur = s.run[0] if s.run is not None else None
        if cur is not None and s.kind[cur] == kind and kind in s.v.get("kinds", (MOTION,)):
            d = x - s.mu[cur]; keep = False
            if s.v.get("sticky", True) and math.sqrt(float(d @ d)) <= s.thr(kind): keep = True
            if "c" in s.v and s.n[cur] > s.v.get("nmin", 10):
                S = s.cov[cur] + s.v.get("g", 1e-3) * np.eye(len(x))
                m2 = float(d @ np.linalg.solve(S, d))
                if m2 <= s.v["c"] ** 2: keep = True
            if "dur" in s.v and s.runs[cur] >= 1 and s.run[1] < s.v["dur"] * s.dmean[cur] \
                    and math.sqrt(float(d @ d)) <= s.v.get("f", 1.5) * s.thr(kind):
                keep = True
            if keep:
                s.update(cur, x); mp = s.merge_near(cur)
                return mp(cur) if mp else cur
        return Learner.assign(s, x, kind)
if __name__ == "__main__":
    V = [dict(c=c, g=g) for c in (2, 3, 4) for g in (1e-4, 1e-3, 1e-2)] + \
        [dict(dur=dr, f=f) for dr in (0.5, 1.0) for f in (1.25, 1.5, 2.0)]
    for v in V:
        for gen, per, name in [(hotstab, 2, "hot"), (reachturn, 3, "rt")]:
            o, _ = sweep(Cont, gen, per, range(1, 11), v)
            print(v, name, fmt(o), flush=True)
