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


def test_the_run_is_recorded_to_mcap(demo_run):
    """Every run leaves `run.mcap` (`world.recorder`): opened with PyPI's `mcap`
    reader, every topic of the run is there with a count that fits what the
    demo did, and every message decodes with its channel's `ros2msg` schema
    (`mcap-ros2-support`'s decoder, independent of the recorder's types)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out, _ = demo_run
    summary = json.loads((out / "report.json").read_text())
    assert (out / "run.mcap").stat().st_size > 10_000
    counts, decoded, kinds = {}, {}, {}
    with open(out / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
        for schema, channel, message, ros in reader.iter_decoded_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/remote/status":
                kinds.setdefault("modes", set()).add(ros.mode)
            if channel.topic == "/remote/markers":
                kinds.setdefault("marker_ns", set()).update(m.ns for m in ros.markers)
            decoded[channel.topic] = ros
    print(counts)
    assert all(c.message_encoding == "cdr" for c in channels.values())
    # The demo lasts about a minute: the simulator at 100 Hz, heartbeats at
    # 20 Hz while the link is up, teleop commands and joint commands at 100 Hz.
    assert counts.get("/robot/joint_states", 0) > 100 * 10, counts
    assert counts.get("/teleop/heartbeat", 0) > 20 * 5, counts  # 20 Hz while the link is up
    assert counts.get("/teleop/command", 0) > 100, counts
    assert counts.get("/robot/limb/right/joint_command", 0) > 100, counts
    assert counts.get("/remote/status", 0) > 10, counts
    assert kinds["modes"] >= {1, 2, 3}, kinds     # teleop, autonomous, hold
    assert counts.get("/hsmm/model", 0) >= 1, counts
    assert counts.get("/hsmm/markers", 0) == counts["/hsmm/model"], counts
    assert counts.get("/operator/demonstration", 0) >= 6, counts  # --learn topic
    assert counts.get("/remote/goal", 0) >= 3, counts             # --goal explicit
    assert counts.get("/remote/markers", 0) >= 3, counts          # one motion per trial
    assert kinds["marker_ns"] >= {"remote/path", "remote/current", "remote/goals"}, kinds
    assert decoded["/hsmm/model"].revision >= 1
    assert len(decoded["/hsmm/model"].dimension_names) == 7
    assert summary["model"]["states"] * 7 == len(decoded["/hsmm/model"].means)
