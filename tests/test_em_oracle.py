"""Batch EM checked against an independent implementation.

`hsmm hmm-em` (Baum-Welch of a Gaussian HMM with full covariances, the HMM special
case of the crate's batch learning, sharing its Gaussian M-step) against hmmlearn's
`GaussianHMM`, started from the same parameters: the log-likelihood of every
iteration and the final parameters must agree. Then `hsmm em` (the explicit-duration
HSMM EM) on 7-D hot-stab demonstrations with many states, where hmmlearn's EM fails
without regularisation: our model must come out valid.

Runs the debug build `target/debug/hsmm` (tests/run.sh builds it).
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hmmlearn.hmm import GaussianHMM

from world import hotstab

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
HSMM = TARGET / "debug" / "hsmm"


def run_hsmm(*args):
    out = subprocess.run([str(HSMM), *map(str, args)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout


def write_demos(path, demos, names):
    path.write_text(json.dumps({"dt": 0.01, "dimension_names": names,
                                "demonstrations": [[list(map(float, x)) for x in d]
                                                   for d in demos]}))


def synthetic_hmm_demos(rng):
    """Three lengths of a 3-state 2-D HMM with sticky states and correlated noise."""
    trans = np.array([[0.9, 0.08, 0.02], [0.05, 0.9, 0.05], [0.02, 0.08, 0.9]])
    means = np.array([[0.0, 0.0], [1.0, 0.5], [2.0, -0.5]])
    chol = np.array([[0.2, 0.0], [0.05, 0.1]])
    demos = []
    for length in (120, 80, 150):
        q = 0
        seq = []
        for _ in range(length):
            seq.append(means[q] + chol @ rng.standard_normal(2))
            q = rng.choice(3, p=trans[q])
        demos.append(np.array(seq))
    return demos


def initial_parameters(demos, k, rng):
    """A deliberately rough start: means at random samples, broad covariances."""
    x = np.concatenate(demos)
    picks = rng.choice(len(x), size=k, replace=False)
    cov = np.cov(x.T) + 1e-3 * np.eye(x.shape[1])
    trans = np.full((k, k), 0.2 / (k - 1))
    np.fill_diagonal(trans, 0.8)
    return {"startprob": [1.0 / k] * k, "transmat": trans.tolist(),
            "means": x[picks].tolist(), "covars": [cov.tolist()] * k}


def hmmlearn_fit(demos, init, iterations):
    k = len(init["startprob"])
    m = GaussianHMM(n_components=k, covariance_type="full", n_iter=iterations,
                    tol=-np.inf, init_params="", params="stmc", covars_prior=0.0,
                    implementation="log")
    m.startprob_ = np.array(init["startprob"])
    m.transmat_ = np.array(init["transmat"])
    m.means_ = np.array(init["means"])
    m.covars_ = np.array(init["covars"])
    m.fit(np.concatenate(demos), lengths=[len(d) for d in demos])
    return m


@pytest.mark.parametrize("case", ["synthetic-2d", "hotstab-7d"])
def test_baum_welch_agrees_with_hmmlearn(tmp_path, case):
    rng = np.random.default_rng(7)
    if case == "synthetic-2d":
        demos, names, k = synthetic_hmm_demos(rng), ["x", "y"], 3
    else:
        # Encoder-like noise (1 mrad): without it the dwell phases are exactly
        # constant and, with no regulariser, both implementations lose positive
        # definiteness (the failure the HSMM EM's gamma*I prevents).
        demos = [d.q + 1e-3 * rng.standard_normal(d.q.shape)
                 for d in hotstab.generate(seed=3, per_receptacle=1)][:2]
        names, k = [f"q{i}" for i in range(7)], 4
    iterations = 12
    init = initial_parameters(demos, k, rng)
    write_demos(tmp_path / "demos.json", demos, names)
    (tmp_path / "init.json").write_text(json.dumps(init))
    ours = json.loads(run_hsmm("hmm-em", "--demos", tmp_path / "demos.json", "--init",
                               tmp_path / "init.json", "--iterations", iterations))
    theirs = hmmlearn_fit(demos, init, iterations)

    history = np.array(theirs.monitor_.history)
    assert len(history) == iterations
    ll = np.array(ours["log_likelihoods"])
    assert len(ll) == iterations + 1
    np.testing.assert_allclose(ll[:iterations], history, rtol=1e-8, atol=1e-6)
    # The run really learned something (the check is not about a fixed point).
    assert ll[-1] > ll[0] + 1.0
    model = ours["model"]
    np.testing.assert_allclose(model["startprob"], theirs.startprob_, atol=1e-7)
    np.testing.assert_allclose(model["transmat"], theirs.transmat_, atol=1e-7)
    np.testing.assert_allclose(model["means"], theirs.means_, atol=1e-7)
    np.testing.assert_allclose(model["covars"], theirs.covars_, rtol=1e-6, atol=1e-9)
    # Our final log-likelihood is that of the final model: hmmlearn's score agrees.
    score = theirs.score(np.concatenate(demos), lengths=[len(d) for d in demos])
    assert ll[-1] == pytest.approx(score, rel=1e-8)


def test_hsmm_em_with_many_states_on_joint_space_data_stays_valid(tmp_path):
    """hmmlearn's GaussianHMM raises "covars must be symmetric, positive-definite"
    on such data at K = 59; the regularised EM must give a valid model, with a
    non-decreasing log-likelihood, that `hsmm info` and `hsmm sample` accept."""
    demos = [d.q for d in hotstab.generate(seed=1, per_receptacle=1)][:2]
    names = [f"left_q{i}" for i in range(7)]
    write_demos(tmp_path / "demos.json", demos, names)
    model_path, report_path = tmp_path / "em.json", tmp_path / "report.json"
    run_hsmm("em", "--demos", tmp_path / "demos.json", "--states", 59, "--seed", 4,
             "--max-iter", 3, "--out", model_path, "--report", report_path)
    report = json.loads(report_path.read_text())
    ll = report["log_likelihoods"]
    assert len(ll) == 4
    assert all(b >= a - 1e-9 * abs(a) for a, b in zip(ll, ll[1:])), ll
    model = json.loads(model_path.read_text())
    assert model["format"] == "hsmm-model/1" and len(model["priors"]) == 59
    for cov in model["covariances"]:
        assert np.linalg.eigvalsh(np.array(cov)).min() > 0.9e-4
    assert "59 states" in run_hsmm("info", model_path)
    states = json.loads(run_hsmm("sample", model_path, "--steps", 200, "--seed", 1))["states"]
    assert len(states) == 200


def test_hsmm_em_reports_bad_input(tmp_path):
    write_demos(tmp_path / "demos.json", [[[0.0, 1.0], [0.5]]], ["x", "y"])
    out = subprocess.run([str(HSMM), "em", "--demos", str(tmp_path / "demos.json"),
                          "--states", "1"], capture_output=True, text=True)
    assert out.returncode != 0
    assert "demonstration 0, sample 1: 1 values, expected 2" in out.stderr
