import json, subprocess, tempfile, sys
from pathlib import Path
from replica import *
HSMM = str(Path(__file__).resolve().parents[2] / "target" / "release" / "hsmm")
args = ["--lambda", "0.2", "--gamma", "1e-4", "--rest-lambda", "0.14", "--rest-enter-speed", "0.03",
        "--rest-leave-speed", "0.06", "--rest-time-constant", "0.05", "--rest-merge"]
bad = 0
with tempfile.TemporaryDirectory() as t:
    t = Path(t)
    for gen, per, seeds in [(hotstab, 2, range(1, 11)), (reachturn, 3, range(1, 11)), (hotstab, 2, range(11, 31))]:
        for s in seeds:
            demos = gen.generate(s, per_receptacle=per)
            json.dump({"dt": demos[0].dt, "dimension_names": kin.joint_names("left"),
                       "demonstrations": [d.q.tolist() for d in demos]}, open(t / "d.json", "w"))
            subprocess.run([HSMM, "learn", "--demos", t / "d.json", *args, "--out", t / "m.json", "--trace", t / "tr.json"], check=True)
            tr = [set(x) for x in json.load(open(t / "tr.json"))["demonstrations"]]
            L = Learner(demos[0].dt)
            for d in demos: L.learn_demo(d.q)
            mine = [set(v) for v in L.visited]
            m = json.load(open(t / "m.json"))
            ok = tr == mine and len(m["means"]) == len(L.mu) and np.allclose(np.array(m["means"]), np.array(L.mu), atol=1e-9)
            if not ok: bad += 1; print("MISMATCH", gen.__name__, s)
print("mismatches", bad)
