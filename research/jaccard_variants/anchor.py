from replica import *
class Anchor(Learner):
    # v: kinds using anchors; mode 'both' (argmin+accept by anchor), 'accept' (argmin by mean, accept by anchor)
    def hook_init(s): s.anc = []
    def create(s, x, kind):
        s.anc.append(x.copy()); return Learner.create(s, x, kind)
    def do_merge(s, a, b):
        kept, rem = min(a, b), max(a, b)
        if s.v.get("merge_anchor") == "mean":
            na, nb = s.n[kept], s.n[rem]
            s.anc[kept] = (na*s.anc[kept] + nb*s.anc[rem])/(na+nb)
        del s.anc[rem]
        return Learner.do_merge(s, a, b)
    def uses(s, kind): return kind in s.v.get("kinds", (START, MOTION))
    def center(s, i): return s.anc[i] if s.uses(s.kind[i]) else s.mu[i]
    def assign(s, x, kind):
        best = None
        for i in s.candidates(x, kind):
            c = s.center(i) if s.v.get("mode", "both") == "both" else s.mu[i]
            d2 = float(((x - c)**2).sum())
            if best is None or d2 < best[1]: best = (i, d2)
        if best is not None:
            da = float(((x - s.center(best[0]))**2).sum())
            if math.sqrt(da) <= s.thr(kind):
                s.update(best[0], x); mp = s.merge_near(best[0])
                return mp(best[0]) if mp else best[0]
        return s.create(x, kind)
    def merge_near(s, q):
        if not s.merge: return None
        kind = s.kind[q]; best = None
        for j in range(len(s.mu)):
            if j == q or s.kind[j] != kind or s.trans[q, j] or s.trans[j, q]: continue
            ref = s.v.get("merge_by", "mean")
            a, b = (s.center(j), s.center(q)) if ref == "center" else (s.mu[j], s.mu[q])
            d2 = float(((a - b) ** 2).sum())
            if best is None or d2 < best[1]: best = (j, d2)
        if best is None or math.sqrt(best[1]) > s.thr(kind): return None
        return s.do_merge(q, best[0])
if __name__ == "__main__":
    import itertools
    for kinds, mode, mb, lam in itertools.product([(START, MOTION), (START, MOTION, REST)], ["both", "accept"], ["mean", "center"], [0.2]):
        for gen, per, name in [(hotstab, 2, "hot"), (reachturn, 3, "rt")]:
            o, _ = sweep(Anchor, gen, per, range(1, 11), {"kinds": kinds, "mode": mode, "merge_by": mb}, lam=lam)
            print(len(kinds), mode, mb, lam, name, fmt(o), flush=True)
