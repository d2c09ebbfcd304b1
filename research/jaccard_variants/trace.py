import sys
from replica import *
def runs(seq):
    out=[]; 
    for s in seq:
        if out and out[-1][0]==s: out[-1][1]+=1
        else: out.append([s,1])
    return out
def show(cls, gen, per, seed, variant=None, **kw):
    r = evaluate(cls, gen, per, seed, variant, **kw); L = r["L"]
    print("seed", seed, "K", r["K"], "jmin", r["jmin"], "kinds", L.kind)
    for i,d in enumerate(r["demos"]):
        print(" ", i, d.receptacle, runs(L.visited[i]))
    M = [i for i in range(len(L.mu)) if L.kind[i]==MOTION]
    for a in M:
        print("   ", a, "n", L.n[a], " ".join(f"{b}:{np.linalg.norm(L.mu[a]-L.mu[b]):.2f}" for b in M if b!=a))
if __name__=="__main__":
    for s in map(int, sys.argv[1:]): show(Learner, hotstab, 2, s)
