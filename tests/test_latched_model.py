"""The latched model: a late joiner gets only the newest revision (issue 10 item 7).

RustDDS 0.15.1 kept every sample of a transient-local keep-last-1 writer that some
reader had not acknowledged (and every sample when no reader was matched), so a
late `ros2 topic echo /hsmm/model` printed old revisions first and the operator's
memory grew with every revision. The patched copy in `vendor/rustdds` keeps the
newest `depth` samples (`vendor/PATCHES.md`).

operator_node learns three trajectory demonstrations, publishing three revisions;
then a late Cyclone reader asking for up to 10 samples of history (reliable,
transient-local, keep-last 10) must receive exactly one: the newest revision, the
one in the node's file. Twice: with no model reader at all while the revisions were
published, and with a depth-1 reader that was there all along.

    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_latched_model.py

The memory figure (1 000 revisions) is `tests/bench_model_history.py`.
"""

import itertools
import json
import os
import re
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest
from cyclonedds.core import Policy
from cyclonedds.qos import Qos
from cyclonedds.util import duration

from world import hotstab
from world import ros_types as rt
from world.demonstrator import Demonstrator
from world.waiting import ShareClock

REPO = Path(__file__).resolve().parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
# OPERATOR_NODE: another build to compare (e.g. one without the patch).
OPERATOR = Path(os.environ.get("OPERATOR_NODE", TARGET / "debug" / "operator_node"))
_DOMAINS = itertools.count(int(os.environ.get("LATCHED_DOMAIN_BASE", 170)))


@pytest.fixture
def domain_id():
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_latched_model.py")
    return next(_DOMAINS) % 233


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(["cargo", "build", "-q", "-p", "operator_node", "--bins"], cwd=REPO,
                   check=True)


def history_reader_qos(depth):
    """A late joiner that would take up to `depth` stored samples."""
    return Qos(
        Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(depth),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


class Operator:
    def __init__(self, domain_id, workdir):
        self.model_file = Path(workdir) / "model.json"
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), NO_COLOR="1",
                   RUST_LOG="info,rustdds=error,ros2_client=error")
        self.proc = subprocess.Popen(
            [str(OPERATOR), "--fresh", "--model-file", str(self.model_file),
             "--ros-args", "-p", "segmentation.enabled:=false"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
        self.lines = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line.rstrip())

    def learned(self):
        return [line for line in self.lines if "demonstration learned" in line]

    def wait(self, predicate, timeout, what):
        clock = ShareClock()  # `timeout` on the fair-share clock (world.waiting)
        while not predicate():
            assert self.proc.poll() is None, "operator_node exited:\n" + "\n".join(self.lines)
            if clock.elapsed() > timeout:
                raise AssertionError(f"timed out waiting for {what}:\n" + "\n".join(self.lines))
            time.sleep(0.02)

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout=20)
        finally:
            self._thread.join(timeout=5)


def late_joiner_sees(domain_id, tmp_path, reader_all_along):
    demos = hotstab.generate(seed=3, per_receptacle=1)
    node = Operator(domain_id, tmp_path)
    early_dp = rt.participant(domain_id) if reader_all_along else None
    early = (rt.Collector(rt.reader(early_dp, "/hsmm/model", rt.HsmmModel, rt.latched()))
             if reader_all_along else None)
    late_dp = None
    try:
        node.wait(lambda: any("operator_node running" in line for line in node.lines), 20,
                  "the node to start")
        with Demonstrator(domain_id) as user:
            for n, demo in enumerate(demos, start=1):
                user.publish_trajectory(demo.q, demo.dt, repeat=1, qos="humble", linger=0.3)
                node.wait(lambda: len(node.learned()) >= n, 20, f"demonstration {n}")
        # The last revision is saved, then published (at most model_publish_rate):
        # wait until the file holds it, then for its publication.
        newest = int(re.search(r"revision=(\d+)", node.learned()[-1]).group(1))
        node.wait(lambda: node.model_file.exists() and json.loads(
            node.model_file.read_text())["revision"] == newest, 20, "the last save")
        if early is not None:
            assert early.wait_for(lambda v: v and v[-1].revision == newest, 10), \
                [m.revision for m in early.values()]
        else:
            time.sleep(1.0)  # the publication, to no reader

        late_dp = rt.participant(domain_id)
        late = rt.Collector(rt.reader(late_dp, "/hsmm/model", rt.HsmmModel,
                                      history_reader_qos(10)))
        assert late.wait_for(lambda v: len(v) >= 1, 15), "the late joiner got no model"
        time.sleep(1.5)  # anything older would arrive now
        got = [m.revision for m in late.values()]
        late.stop()
    finally:
        code = node.stop()
        if early is not None:
            early.stop()
        rt.close(early_dp)
        rt.close(late_dp)
    assert code == 0, "\n".join(node.lines)
    assert len(node.learned()) == 3
    return got, newest


@pytest.mark.parametrize("reader_all_along", [False, True], ids=["no-reader", "early-reader"])
def test_a_late_joiner_gets_only_the_newest_revision(domain_id, tmp_path, reader_all_along):
    got, newest = late_joiner_sees(domain_id, tmp_path, reader_all_along)
    print(f"late joiner (depth 10) received revisions {got}; newest {newest}")
    assert got == [newest]
