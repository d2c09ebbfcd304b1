"""Golden values for the TP-HSMM product of Gaussians (hsmm/tests/task.rs).

Sigma_hat = (sum_j (A_j S_j A_j^T)^-1)^-1,
mu_hat    = Sigma_hat sum_j (A_j S_j A_j^T)^-1 (A_j mu_j + b_j)
computed by numpy (np.linalg.inv) for random frames and Gaussians, written with
every digit (repr) to tp_product.json next to this script.

Run: .venv/bin/python hsmm/tests/data/tp_product.py
"""
import json
import os

import numpy as np

rng = np.random.default_rng(21)
cases = []
for p, d in [(1, 2), (2, 2), (2, 3), (3, 3), (2, 6), (4, 6)]:
    frames, gaussians = [], []
    for _ in range(p):
        a = rng.normal(size=(d, d)) + 2.0 * np.eye(d)
        b = rng.normal(size=d)
        m = rng.normal(size=(d, d))
        s = m @ m.T + 0.1 * np.eye(d)
        mu = rng.normal(size=d)
        frames.append({"a": a.tolist(), "b": b.tolist()})
        gaussians.append({"mean": mu.tolist(), "covariance": s.tolist()})
    precision = np.zeros((d, d))
    eta = np.zeros(d)
    for f, g in zip(frames, gaussians):
        a, b = np.array(f["a"]), np.array(f["b"])
        s, mu = np.array(g["covariance"]), np.array(g["mean"])
        inv = np.linalg.inv(a @ s @ a.T)
        precision += inv
        eta += inv @ (a @ mu + b)
    cov = np.linalg.inv(precision)
    cases.append({
        "frames": frames,
        "gaussians": gaussians,
        "mean": (cov @ eta).tolist(),
        "covariance": cov.tolist(),
    })

out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "tp_product.json")
with open(out, "w") as f:
    json.dump({"numpy": np.__version__, "cases": cases}, f, indent=1)
    f.write("\n")
print(f"{len(cases)} cases -> {out}")
