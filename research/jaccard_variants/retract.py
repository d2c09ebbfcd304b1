"""Excursion retraction: within a demonstration, a run p -> o -> p (o of the same kind) whose
run mean lies within the kind's threshold of p's mean is given back to p, exactly (the open
run's sufficient statistics are kept: n, sum, sum of outer products). v['young']: also give a
young state (all its samples from its one run in this demo) back to the previous run's state
when its run ends, if its mean is within the threshold of that state's mean."""
from replica import *
class Retract(Learner):
    def stats_remove(s, i, n, sx, sxx):
        # state i's (count, mean, cov-without-gamma) minus n samples with sums sx, sxx
        N = s.n[i]; mu = s.mu[i]; S = s.cov[i]
        tot = N * mu; tt = N * (S + np.outer(mu, mu))
        N2 = N - n
        if N2 == 0: return 0, None, None
        m2 = (tot - sx) / N2; S2 = (tt - sxx) / N2 - np.outer(m2, m2)
        return N2, m2, S2
    def stats_add(s, i, n, sx, sxx):
        N = s.n[i]; mu = s.mu[i]; S = s.cov[i]
        tot = N * mu + sx; tt = N * (S + np.outer(mu, mu)) + sxx; N2 = N + n
        m2 = tot / N2; s.n[i] = N2; s.mu[i] = m2; s.cov[i] = tt / N2 - np.outer(m2, m2)
    def unclose(s, i, d):
        m = s.runs[i]
        if m == 1: s.runs[i] = 0; s.dmean[i] = 0.0; s.dm2[i] = 0.0; return
        mu = s.dmean[i]; mu2 = (m * mu - d) / (m - 1)
        s.dm2[i] -= (d - mu2) * (d - mu); s.dmean[i] = mu2; s.runs[i] = m - 1
    def remove_state(s, i):
        assert s.trans[i].sum() == 0 and s.trans[:, i].sum() == 0
        for L in (s.n, s.mu, s.kind, s.cov, s.runs, s.dmean, s.dm2, s.starts, s.ends): del L[i]
        s.trans = np.delete(np.delete(s.trans, i, 0), i, 1)
        mp = lambda j: j - 1 if j > i else j
        s.visited = [[mp(j) for j in v] for v in s.visited]
        return mp
    def give_back(s, o, p, Lp, Lo, sx, sxx, n):
        """samples of o's open run (n, sx, sxx) go to p; p's last closed run (Lp) is reopened."""
        N2, m2, S2 = s.stats_remove(o, n, sx, sxx)
        s.stats_add(p, n, sx, sxx)
        s.trans[p, o] -= 1
        s.unclose(p, Lp)
        # relabel this demo's samples of the run
        v = s.visited[-1]
        for k in range(len(v) - n, len(v)): v[k] = p
        s.removed = False
        if N2 == 0:
            mp = s.remove_state(o); p = mp(p); s.removed = True
        else:
            s.n[o] = N2; s.mu[o] = m2; s.cov[o] = S2
        s.retracted += 1
        return p
    def learn_demo(s, q):
        s.det.begin(); s.run = None; s.visited.append([]); s.prev = None
        s.retracted = getattr(s, "retracted", 0)
        for x in q:
            kind = s.det.label(x)
            K0 = len(s.mu)
            st = s.assign(x, kind)
            assert len(s.mu) >= K0  # no merges on these tests
            s.visited[-1].append(st)
            if s.run is None:
                s.starts[st] += 1; s.run = (st, 1); s.acc = (1, x.copy(), np.outer(x, x))
            elif s.run[0] == st:
                s.run = (st, s.run[1] + 1); n, sx, sxx = s.acc; s.acc = (n + 1, sx + x, sxx + np.outer(x, x))
            else:
                o, Lo = s.run; n, sx, sxx = s.acc
                done = False
                thr = s.thr(s.kind[o])
                runmean = sx / n
                if s.prev is not None and s.kind[s.prev[0]] == s.kind[o]:
                    p, Lp = s.prev
                    young = s.n[o] == Lo and s.runs[o] == 0 and s.trans[o].sum() == 0 and s.trans[:, o].sum() == 1
                    near = np.linalg.norm(runmean - s.mu[p]) <= thr
                    if near and (st == p or (s.v.get("young") and young)):
                        # give the run back to p; p's run continues
                        pidx = s.give_back(o, p, Lp, Lo, sx, sxx, n)
                        # the current sample's state, under the indices after a removal of o
                        if st == p:
                            st = pidx
                        elif s.removed and st > o:
                            st -= 1
                        s.visited[-1][-1] = st
                        prev_state = pidx
                        if st == prev_state:
                            s.run = (pidx, Lp + Lo + 1); s.prev = s.prev_prev
                            pn, psx, psxx = s.pacc
                            s.acc = (pn + n + 1, psx + sx + x, psxx + sxx + np.outer(x, x))
                        else:
                            # young case: p's reopened run (Lp+Lo) closes now, transition p->st
                            s.close((pidx, Lp + Lo)); s.trans[pidx, st] += 1
                            s.prev = (pidx, Lp + Lo); pn, psx, psxx = s.pacc
                            s.pacc = (pn + n, psx + sx, psxx + sxx)
                            s.run = (st, 1); s.acc = (1, x.copy(), np.outer(x, x))
                        done = True
                if not done:
                    s.close(s.run); s.trans[o, st] += 1
                    s.prev_prev = s.prev; s.prev = (o, Lo); s.pacc = s.acc
                    s.run = (st, 1); s.acc = (1, x.copy(), np.outer(x, x))
        s.close(s.run); s.ends[s.run[0]] += 1; s.run = None
if __name__ == "__main__":
    for v in [dict(), dict(young=True)]:
        for gen, per, name in [(hotstab, 2, "hot"), (reachturn, 3, "rt")]:
            o, rows = sweep(Retract, gen, per, range(1, 11), v, merge=False)
            o2, rows2 = sweep(Retract, gen, per, range(11, 31), v, merge=False)
            print(v, name, "1-10:", fmt(o), [r["L"].retracted for r in rows], "| 11-30:", fmt(o2), flush=True)
