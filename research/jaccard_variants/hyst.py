from replica import *
class Hyst(Learner):
    # stay in the current run's state unless another is nearer by factor rho (d_new < rho*d_cur), while d_cur <= lambda
    def assign(s, x, kind):
        best = s.nearest(x, kind)
        cur = s.run[0] if s.run is not None else None
        if best is not None and cur is not None and s.kind[cur] == kind and best[0] != cur:
            dc = s.dist2(x, cur)
            if math.sqrt(dc) <= s.thr(kind) and best[1] >= s.v["rho"]**2 * dc:
                best = (cur, dc)
        if best is not None and math.sqrt(best[1]) <= s.thr(kind):
            s.update(best[0], x); mp = s.merge_near(best[0])
            return mp(best[0]) if mp else best[0]
        return s.create(x, kind)
if __name__ == "__main__":
    for rho in [0.95, 0.9, 0.8, 0.7, 0.5, 0.0]:
        for gen, per, name in [(hotstab, 2, "hot"), (reachturn, 3, "rt")]:
            o, _ = sweep(Hyst, gen, per, range(1, 11), {"rho": rho})
            print(rho, name, fmt(o), flush=True)
    o, _ = sweep(Learner, reachturn, 3, range(1, 11)); print("base rt", fmt(o))
