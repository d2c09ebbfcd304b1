"""The demo launcher end to end, reduced for CI (about a minute).

Runs `python -m scenario demo` as the demo command does — the Cyclone simulator,
operator_node and remote_node as child processes, on a DDS domain of its own — but
with the six demonstrations sent as JointTrajectory messages instead of played
kinesthetically in real time. Then one teleoperated reproduction per receptacle
with the link dropped half-way. Checks the report and its numbers.

Needs the node binaries (`cargo build`; release ones are used if present) and a
private network namespace: run as `tests/isolated.sh .venv/bin/python -m pytest
tests/test_demo_smoke.py` (tests/run.sh does).
"""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "launch_scripts"))

from scenario import nodes  # noqa: E402


def _only_loopback():
    return [name for _, name in socket.if_nameindex()] == ["lo"]


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    if not _only_loopback():
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_demo_smoke.py")
    missing = nodes.missing_binaries(os.environ.get("DEMO_SMOKE_PROFILE"))
    if missing:
        pytest.fail(f"build the nodes first ({', '.join(missing)} missing): cargo build "
                    f"-p operator_node -p remote_node")
    out = tmp_path_factory.mktemp("demo")
    domain = 150 + os.getpid() % 50
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO / "tests"),
                                                       str(REPO / "launch_scripts")]))
    profile = os.environ.get("DEMO_SMOKE_PROFILE")  # release or debug; default: release if built
    extra = ["--profile", profile] if profile else []
    proc = subprocess.run([sys.executable, "-m", "scenario", "demo", "--learn", "topic",
                           "--out", str(out), "--domain", str(domain)] + extra,
                          cwd=REPO, env=env, capture_output=True, text=True, timeout=240)
    print(proc.stdout[-4000:])
    print(proc.stderr[-4000:], file=sys.stderr)
    return out, proc


def test_demo_writes_the_report(demo_run):
    out, proc = demo_run
    assert (out / "report.md").exists(), proc.stderr[-2000:]
    summary = json.loads((out / "report.json").read_text())
    assert summary["model"]["states"] >= 3
    assert len(summary["demonstrations"]) == 6
    for fig in ("fig_demonstrations.svg", "fig_graph.svg", "fig_reproductions.svg",
                "fig_endpoints.svg", "fig_timeline.svg"):
        assert (out / fig).stat().st_size > 1000, fig
    assert "Table I" in (out / "report.md").read_text()


def test_every_reproduction_switched_finished_and_ended_in_a_receptacle(demo_run):
    """The link drops at 70 % of each reach; the remote must switch, finish and end
    within 1 cm of a receptacle. (Which one is the goal inference's business, and
    is measured by evaluate.sh; here the count is only checked to be reported.)"""
    out, proc = demo_run
    summary = json.loads((out / "report.json").read_text())
    trials = summary["trial_records"]
    assert [t["receptacle"] for t in trials] == ["A", "B", "C"]
    for t in trials:
        assert t["switched"] and t["finished"], t
        assert 0.3 < t["latency_s"] < 2.0, t
        assert t["at_some_receptacle"], t
    assert summary["successes"] == sum(1 for t in trials if t["success"])
    assert f"{summary['successes']}/3 reproductions within 1 cm" in proc.stdout


def test_no_joint_limit_violations(demo_run):
    out, _ = demo_run
    summary = json.loads((out / "report.json").read_text())
    assert summary["limits"]["commands_checked"] > 100
    assert summary["limits"]["violations"] == 0, summary["limits"]["examples"]
