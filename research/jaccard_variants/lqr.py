"""Exports replica models in hsmm's model format and runs compact.py's reproduction check."""
import json, os, subprocess, tempfile, sys
from pathlib import Path
from replica import *
from cont import Cont
from progress import Progress
HSMM = os.environ.get("HSMM", str(Path(__file__).resolve().parents[2] / "target" / "release" / "hsmm"))
# HSMM_MERGE_FIELD=0: leave rest.merge out of the exported model, for an hsmm built before merging
# (reproduce does not read it)
MERGE_FIELD = os.environ.get("HSMM_MERGE_FIELD", "1") != "0"
KN = {START: "start", MOTION: "motion", REST: "rest"}
def export(L, path, gamma=1e-4):
    K = len(L.mu); n = np.array(L.n, float); st = np.array(L.starts, float)
    rows = L.trans.sum(1)
    T = [[(L.trans[i, j] / rows[i]) if rows[i] else 0.0 for j in range(K)] for i in range(K)]
    endp = [1.0 if rows[i] == 0 else L.ends[i] / (L.ends[i] + rows[i]) for i in range(K)]
    m = {"format": "hsmm-model/1", "model_id": "", "revision": 1, "dimension_names": kin.joint_names("left"),
         "dt": L.dt, "lambda": L.lam, "gamma": gamma, "priors": list(n / n.sum()), "initial": list(st / st.sum()),
         "means": [list(map(float, x)) for x in L.mu],
         "covariances": [(c + gamma * np.eye(len(c))).tolist() for c in L.cov],
         "transitions": T, "end_probabilities": endp, "duration_counts": [int(x) for x in L.runs],
         "duration_means": [float(x) for x in L.dmean], "duration_variances": [float(L.dvar(i)) for i in range(K)],
         "state_counts": [int(x) for x in L.n], "start_counts": [int(x) for x in L.starts],
         "transition_counts": L.trans.astype(int).tolist(), "duration_m2": [float(x) for x in L.dm2],
         "end_counts": [int(x) for x in L.ends],
         "rest": {"lambda": L.rest_lam, "enter_speed": 0.03, "leave_speed": 0.06, "time_constant": 0.05, "merge": True},
         "state_kinds": [KN[k] for k in L.kind]}
    if not MERGE_FIELD: del m["rest"]["merge"]
    json.dump(m, open(path, "w"))
def repro(cls, v, gen, per, seeds, **kw):
    errs = []
    with tempfile.TemporaryDirectory() as t:
        p = Path(t) / "m.json"
        for seed in seeds:
            r = evaluate(cls, gen, per, seed, v, **kw); L, demos, sets = r["L"], r["demos"], r["sets"]
            export(L, p)
            ends = [i for i in range(len(L.mu)) if L.trans[i].sum() == 0]
            fresh = gen.generate(seed + 1000, per_receptacle=1)
            for g in sorted({d.receptacle for d in demos}):
                idx = [i for i, d in enumerate(demos) if d.receptacle == g]
                truth = np.mean([kin.fk(demos[i].q[-1], "left") for i in idx], axis=0)
                def endst(i):
                    c = (set(ends) & sets[i]) or set(ends)
                    return min(c, key=lambda e: float(np.linalg.norm(L.mu[e] - demos[i].q[-1])))
                votes = [endst(i) for i in idx]; gs = max(set(votes), key=votes.count)
                new = next(d for d in fresh if d.receptacle == g); start = new.q[len(new.q) // 2]
                out = subprocess.run([HSMM, "reproduce", str(p), "--steps", "800", "--start", *[f"{x:.17g}" for x in start],
                                      "--r", "1.0", "--deterministic", "--goal-state", str(gs)], capture_output=True, text=True)
                if out.returncode: print(out.stderr); continue
                end = np.array(json.loads(out.stdout)["positions"][-1])
                errs.append(float(np.linalg.norm(kin.fk(end, "left") - truth)) * 100)
    return f"{sum(e <= 1 for e in errs)}/{len(errs)} within 1 cm, max {max(errs):.2f} cm"
if __name__ == "__main__":
    rows = [("baseline", Learner, None, {}), ("mahalanobis c4", Cont, {"c": 4, "g": 3e-4}, {}), ("mahalanobis c5", Cont, {"c": 5, "g": 1e-4}, {}),
            ("progress time beta 0.3", Progress, {"p": "time", "beta": 0.3}, {}),
            ("progress time beta 0.3 lambda 0.25", Progress, {"p": "time", "beta": 0.3}, {"lam": 0.25})]
    for name, cls, v, kw in rows:
        if len(sys.argv) > 1 and not any(a in name for a in sys.argv[1:]): continue
        print(name, "hot 1-10", repro(cls, v, hotstab, 2, range(1, 11), **kw), "| rt 1-10", repro(cls, v, reachturn, 3, range(1, 11), **kw), flush=True)
