from replica import *
import itertools
class Scaled(Learner):
    # variant: w (per-dim weights on squared diffs), kinds (which kinds use it)
    def dist2(s, x, i):
        d = x - s.mu[i]
        if s.kind[i] in s.v.get("kinds", (START, MOTION)):
            return float((d * d) @ s.v["w"])
        return float(d @ d)
    def merge_near(s, q):
        if not s.merge: return None
        kind = s.kind[q]; best = None
        for j in range(len(s.mu)):
            if j == q or s.kind[j] != kind or s.trans[q, j] or s.trans[j, q]: continue
            d = s.mu[j] - s.mu[q]
            d2 = float((d*d) @ s.v["w"]) if kind in s.v.get("kinds",(START,MOTION)) else float(d@d)
            if best is None or d2 < best[1]: best = (j, d2)
        if best is None or math.sqrt(best[1]) > s.thr(kind): return None
        return s.do_merge(q, best[0])

def oracle_w(gen, per, seed, how):
    demos = gen.generate(seed, per_receptacle=per)
    Q = np.vstack([d.q for d in demos])
    if how == "std": sc = Q.std(0)
    elif how == "range": sc = Q.max(0) - Q.min(0)
    sc = np.maximum(sc, 1e-3)
    w = 1 / sc**2
    return w / np.exp(np.mean(np.log(w)))  # geometric mean 1

if __name__ == "__main__":
    for gen, per, name in [(hotstab, 2, "hot"), (reachturn, 3, "rt")]:
        demos = gen.generate(1, per_receptacle=per); Q = np.vstack([d.q for d in demos])
        print(name, "std", np.round(Q.std(0), 3), "range", np.round(Q.max(0)-Q.min(0), 3))
    for how in ["std", "range"]:
        for lam in [0.15, 0.2, 0.25, 0.3]:
            for gen, per, name in [(hotstab, 2, "hot"), (reachturn, 3, "rt")]:
                rows = []
                for seed in range(1, 11):
                    w = oracle_w(gen, per, seed, how)
                    rows.append(evaluate(Scaled, gen, per, seed, {"w": w}, lam=lam))
                fail = [r["seed"] for r in rows if r["jmin"] < 0.8 - 1e-9]
                print(how, lam, name, "fail", fail, "K", max(r["K"] for r in rows), "J %.2f/%.3f" % (min(r["jmin"] for r in rows), np.mean([r["jmean"] for r in rows])), "err %.2f" % max(r["err"] for r in rows), "ends", min(r['ends'] for r in rows), flush=True)
