"""Table I's claim on noisy joint states, through the nodes, reduced for CI (issue 19).

Runs `python -m scenario evaluate --trials 1 --sensor operator 0.001 14` — the
simulator, operator_node and remote_node over DDS, the six hot-stab demonstrations
played kinesthetically into the left arm, whose published joint states carry
σ = 1 mrad white noise and 14-bit quantisation (2π/2¹⁴) — then one reproduction per
receptacle (the goal given, the link dropped at a phase in [0.2, 0.8] of the reach).
Every one must end within 1 cm of its receptacle (the arm's true end point, from the
simulator's record); the simulator's record must say it published the noisy,
quantised states; and the learner's noise floor (`rest_noise` in the model file,
`σ̂² = Σ_d σ_d²`) must not exceed what σ = 1 mrad allows (see
`test_the_learner_measured_the_noise`; measured 0.52, 0.80 and 0.43 mrad per joint).

The whole run is waited for on the fair-share clock (`world.waiting.run_patiently`),
never a wall deadline. 92 s at a load of 17-19 on 2 cores (2026-12-25). Needs the node binaries
(release if built) and a private network namespace:

    tests/isolated.sh .venv/bin/python -m pytest tests/test_noisy_sensors_e2e.py
"""

import json
import math
import os
import socket
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "launch_scripts"))
sys.path.insert(0, str(REPO / "tests"))

from scenario import nodes  # noqa: E402
from world.waiting import run_patiently  # noqa: E402

SIGMA = 1e-3
BITS = 14


def _only_loopback():
    return [name for _, name in socket.if_nameindex()] == ["lo"]


@pytest.fixture(scope="module")
def noisy_run(tmp_path_factory):
    if not _only_loopback():
        pytest.fail("DDS tests must run in a private network namespace: tests/isolated.sh "
                    ".venv/bin/python -m pytest tests/test_noisy_sensors_e2e.py")
    profile = os.environ.get("DEMO_SMOKE_PROFILE")  # release or debug; default: release if built
    missing = nodes.missing_binaries(profile)
    if missing:
        pytest.fail(f"build the nodes first ({', '.join(missing)} missing): cargo build "
                    f"-p operator_node -p remote_node")
    out = tmp_path_factory.mktemp("noisy")
    domain = 100 + os.getpid() % 40
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "tests"),
                                                       str(REPO / "launch_scripts")]))
    extra = ["--profile", profile] if profile else []
    proc = run_patiently([sys.executable, "-m", "scenario", "evaluate", "--trials", "1",
                          "--goal", "explicit", "--sensor", "operator", str(SIGMA), str(BITS),
                          "--out", str(out), "--domain", str(domain), "--quiet"] + extra,
                         600, cwd=REPO, env=env)
    print(proc.stdout[-4000:])
    print(proc.stderr[-4000:], file=sys.stderr)
    assert (out / "report.json").exists(), (
        f"the scenario wrote no report (exit {proc.returncode})\n{proc.stderr[-3000:]}")
    return out, proc


def test_the_simulator_published_noisy_quantised_operator_states(noisy_run):
    out, _ = noisy_run
    meta = json.loads((out / "run_meta.json").read_text())
    assert meta["sensors"] == {"left": {"sigma": SIGMA, "bits": BITS}}
    with open(out / "sim.jsonl", encoding="utf-8") as f:
        sim_meta = json.loads(f.readline())
    assert sim_meta["kind"] == "meta"
    assert sim_meta["sensors"] == {"left": {"sigma": SIGMA, "bits": BITS}}


def test_the_learner_measured_the_noise(noisy_run):
    """The operator's noise floor against σ = 1 mrad on 7 joints. The operator
    resamples the states onto its 0.01 s grid by linear interpolation,
    `y_k = (1−a)·x_k + a·x_{k+1}` (a: the grid's offset from the stamps): with
    steady stamps a third difference of `y` weighs the white samples by
    (1−a, 4a−3, 3−6a, 4a−1, −a), `E(Δ³y)² = σ²·[(1−a)² + (4a−3)² + (3−6a)² +
    (4a−1)² + a²]`, 20σ² at a = 0 and 2.5σ² at a = 0.5: σ̂ (which divides by 20)
    lies in [0.35, 1]·σ. Quantisation adds (2π/2¹⁴)²/12 per joint (0.01 mrad²).

    Only the upper bound (1.2 mrad) is asserted. Under load the simulator's
    wall-clock stamps bunch and gap; grid points inside a gap interpolate the same
    pair of samples, which are then strongly correlated, and σ̂ falls below 0.35σ
    (docs/sensors.md: 0.35-0.80 mrad at σ = 1 mrad, 0.29σ at σ = 3 mrad, at a load
    of ~20), while the noise-free run's floor rises to 0.16-0.22 mrad (a stamp late
    by δ moves a sample by q̇·δ): no lower bound separates the two at every load.
    That the states were noisy is checked on the simulator's side (above)."""
    out, _ = noisy_run
    model = json.loads((out / "operator_model.json").read_text())
    floor = model["rest_noise"]
    assert floor["count"] > 1000, floor
    sigma_hat = math.sqrt(floor["sum_squares"] / (20 * floor["count"]) / 7)
    print(f"learner's noise floor: σ̂ = {1000 * sigma_hat:.3f} mrad per joint "
          f"({floor['count']} third differences)")
    assert 0.0 < sigma_hat <= 1.2e-3, sigma_hat


def test_every_reproduction_ends_within_1_cm_of_its_receptacle(noisy_run):
    out, proc = noisy_run
    summary = json.loads((out / "report.json").read_text())
    trials = summary["trial_records"]
    assert sorted(t["receptacle"] for t in trials) == ["A", "B", "C"]
    for t in trials:
        assert t["switched"] and t["finished"], t
        assert t["success"], (f"{t['receptacle']}: {t['error_cm']:.2f} cm from the "
                              f"receptacle (goal state {t['goal_state']})")
    assert summary["successes"] == summary["trials"] == 3
    assert all(r["rmse_cm"] <= 1.0 for r in summary["table"])
    assert proc.returncode == 0, proc.stdout[-2000:]
