"""`hsmm learn` with the node's learner flags against the Python replica: the same
state sets per demonstration (--trace) and the same means (1e-9). With BETA > 0
(`--rest-progress-beta BETA`) the reference is progress.py's Progress learner
(variant p="time"), and each state's mean progress is compared too (1e-9; 0 for
start and rest states).

    ../../.venv/bin/python verify.py [HSMM] [BETA] [hot|rt|hot30|all]

HSMM: default target/release/hsmm; BETA: default 0 (the replica without progress)."""
import json, subprocess, tempfile, sys
from pathlib import Path
from replica import *
from progress import Progress
HSMM = sys.argv[1] if len(sys.argv) > 1 else str(Path(__file__).resolve().parents[2] / "target" / "release" / "hsmm")
BETA = float(sys.argv[2]) if len(sys.argv) > 2 else 0.0
which = sys.argv[3] if len(sys.argv) > 3 else "all"
args = ["--lambda", "0.2", "--gamma", "1e-4", "--rest-lambda", "0.14", "--rest-enter-speed", "0.03",
        "--rest-leave-speed", "0.06", "--rest-time-constant", "0.05", "--rest-merge"]
if BETA > 0:
    args += ["--rest-progress-beta", str(BETA)]
bad = 0; n = 0
sets_ = {"hot": [(hotstab, 2, range(1, 11))], "rt": [(reachturn, 3, range(1, 11))],
         "hot30": [(hotstab, 2, range(11, 31))]}
plan = sum(sets_.values(), []) if which == "all" else sets_[which]
with tempfile.TemporaryDirectory() as t:
    t = Path(t)
    for gen, per, seeds in plan:
        for s in seeds:
            demos = gen.generate(s, per_receptacle=per)
            json.dump({"dt": demos[0].dt, "dimension_names": kin.joint_names("left"),
                       "demonstrations": [d.q.tolist() for d in demos]}, open(t / "d.json", "w"))
            subprocess.run([HSMM, "learn", "--demos", t / "d.json", *args, "--out", t / "m.json", "--trace", t / "tr.json"], check=True)
            tr = [set(x) for x in json.load(open(t / "tr.json"))["demonstrations"]]
            L = Progress(demos[0].dt, variant=dict(p="time", beta=BETA)) if BETA > 0 else Learner(demos[0].dt)
            for d in demos: L.learn_demo(d.q)
            mine = [set(v) for v in L.visited]
            m = json.load(open(t / "m.json"))
            K = len(L.mu)
            ok = tr == mine and len(m["means"]) == K and np.allclose(np.array(m["means"]), np.array(L.mu), atol=1e-9)
            pok = True
            if BETA > 0:
                pm = m.get("progress_means")
                motion = [i for i in range(K) if L.kind[i] == MOTION]
                pok = pm is not None and len(pm) == K and all(abs(pm[i] - L.pbar[i]) < 1e-9 for i in motion) \
                    and all(pm[i] == 0.0 for i in range(K) if L.kind[i] != MOTION)
            n += 1
            if not (ok and pok):
                bad += 1; print("MISMATCH", gen.__name__, s, ok, pok, len(m["means"]), K, flush=True)
print("compared", n, "mismatches", bad)
