"""Saved before seen, with the saver on its own thread (issue 13): kill -9 the
moment a reader sees a new revision, while operator_node learns, saves and
publishes back to back; no reader may ever have seen a revision newer than the one
in the file.

operator_node saves on a thread of its own and publishes a revision only when a save
of it (or of a newer one) has finished. Here trajectory demonstrations arrive back
to back (each a new revision of a model growing to ~160 states), a latched reader
collects every model message, and the node is killed with SIGKILL as soon as the
reader has received a seeded random number (3–10) of models, i.e. a few
milliseconds after a publication, well within the save of the next one; the next
run resumes from the file. Per run: the file parses, and the highest revision any
reader received is at most the file's revision (with the same model id). A node
that published at the start of the save instead of its end fails this (tried).
Temporary files an interrupted save left (`.model.json.tmp-<pid>`, planted here
too) are gone once the next run has started.

No wall deadline: on a loaded machine (load 13-15 on 2 cores) the first
demonstration was learned 29 s after the writer matched (11 s for the whole test
alone), and a 30 s deadline failed a correct node. The waits give up only when the
node has spent a budget of its own CPU time without the next model
(`world.waiting.wait_for`), or after minutes of wall time without one (a hung
node). Demonstrations go out paced by the reader (at most two it has no model of),
not on a timer.

    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_save_before_publish.py
"""

import itertools
import json
import os
import random
import re
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest

from world import hotstab
from world import ros_types as rt
from world.waiting import wait_for
from world.demonstrator import trajectory_message

REPO = Path(__file__).resolve().parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
OPERATOR = Path(os.environ.get("OPERATOR_NODE", TARGET / "debug" / "operator_node"))
_DOMAINS = itertools.count(int(os.environ.get("KILL9_DOMAIN_BASE", 160)))
RUNS = 8
LEARNED = re.compile(r"demonstration learned .*?revision=(\d+)")


@pytest.fixture
def domain_id():
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: tests/isolated.sh "
                    ".venv/bin/python -m pytest tests/test_save_before_publish.py")
    return next(_DOMAINS) % 233


@pytest.fixture(scope="module", autouse=True)
def built():
    subprocess.run(["cargo", "build", "-q", "-p", "operator_node", "--bins"], cwd=REPO,
                   check=True)


def temp_files(model_file):
    return set(model_file.parent.glob(f".{model_file.name}.tmp-*"))


def run_once(domain_id, model_file, fresh, rng, demos):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), NO_COLOR="1",
               RUST_LOG="info,rustdds=error,ros2_client=error")
    args = [str(OPERATOR), "--model-file", str(model_file), "--lambda", "0.01",
            "--ros-args", "-p", "segmentation.enabled:=false"]
    if fresh:
        args.insert(1, "--fresh")
    stale = temp_files(model_file)
    lines = []
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, env=env)
    reader_thread = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader_thread.start()
    dp = rt.participant(domain_id)
    models = rt.Collector(rt.reader(dp, "/hsmm/model", rt.HsmmModel, rt.latched()))
    writer = rt.writer(dp, "/operator/demonstration", rt.JointTrajectory, rt.jazzy_topic_pub())
    try:
        def alive_and(condition):
            def check():
                assert proc.poll() is None, "operator_node exited:\n" + "".join(lines)
                return condition()
            return check

        # Discovery: a few ms of the node's CPU alone; 20 CPU-seconds without a
        # match is a node that does not come up.
        try:
            wait_for(alive_and(writer.get_matched_subscriptions), "no match",
                     pids=[proc.pid], cpu=20.0, poll=0.02)
        except AssertionError as e:
            raise AssertionError(f"{e}:\n{''.join(lines)}") from None
        assert not stale & temp_files(model_file), f"left behind: {stale}"
        kill_after = len(models.samples) + rng.randint(3, 10)
        sent = [0]
        stop = threading.Event()

        def covered():
            """Demonstrations of this run whose revision (or a newer one) the
            reader has: the node publishes the newest after each save, so one
            model can cover several."""
            newest = max((m.revision for m in models.values()), default=0)
            revisions = [int(r) for r in LEARNED.findall("".join(list(lines)))]
            return sum(1 for r in revisions[first_learned:] if r <= newest)

        # Back to back, paced by the reader: at most two demonstrations the reader
        # has no model of yet, so that the next is being learned (and then saved)
        # whenever one is published, and a model stays in the writer long enough
        # to be delivered. (One every 0.1 s whatever happened: at load 22-25 the
        # node learned 419 demonstrations in 335 s, a new 250 kB revision about
        # every second replacing the last, and the reader got fewer than 3.)
        first_learned = len(LEARNED.findall("".join(list(lines))))

        def publish():
            while not stop.is_set():
                if sent[0] - covered() < 2:
                    demo = demos[sent[0] % len(demos)]
                    writer.write(trajectory_message(demo.q, demo.dt))
                    sent[0] += 1
                stop.wait(0.02)

        publisher = threading.Thread(target=publish, daemon=True)
        publisher.start()
        # Up to 10 models, each a demonstration learned and saved (about a
        # CPU-second alone; the whole test, 8 runs, is 11 s wall on an idle
        # machine): 60 s of the node's CPU without a new model is a node that does
        # not publish; a slow disk (fsync) costs no CPU, the wall cap bounds it.
        try:
            wait_for(alive_and(lambda: len(models.samples) >= kill_after),
                     "too few models", pids=[proc.pid], cpu=60.0, poll=0.0005,
                     progress=lambda: len(models.samples))
        except AssertionError as e:
            raise AssertionError(f"{e}:\n{''.join(lines)}") from None
        proc.send_signal(signal.SIGKILL)
        stop.set()
        publisher.join(timeout=5)
        n = sent[0]
        assert proc.wait(timeout=10) == -signal.SIGKILL
        time.sleep(0.3)  # anything already on the wire arrives
        seen = [(m.model_id, m.revision) for m in models.values()]
    finally:
        if proc.poll() is None:
            proc.kill()
        models.stop()
        rt.close(dp)
        reader_thread.join(timeout=5)
    return seen, n, "".join(lines)


def test_no_reader_ever_sees_a_revision_the_file_lacks(domain_id, tmp_path):
    rng = random.Random(13)
    demos = hotstab.generate(seed=5, per_receptacle=1)
    model_file = tmp_path / "model.json"
    checked = 0
    for run in range(RUNS):
        # An interrupted save of some earlier process, as a kill -9 mid-write leaves.
        (tmp_path / f".model.json.tmp-{4_000_000 + run}").write_text("{\"format\": ")
        seen, sent, log = run_once(domain_id + run, model_file, run == 0, rng, demos)
        if not model_file.exists():
            assert not seen, f"run {run}: models seen but no file:\n{log}"
            continue
        saved = json.loads(model_file.read_text())  # a complete file, never a torn one
        newest_seen = max((r for _, r in seen), default=None)
        print(f"run {run}: {sent} trajectories, {len(seen)} model messages, newest seen "
              f"{newest_seen}, file {saved['revision']}")
        assert all(i == saved["model_id"] for i, _ in seen), (seen, saved["model_id"])
        if newest_seen is not None:
            assert newest_seen <= saved["revision"], \
                f"run {run}: revision {newest_seen} seen, the file has {saved['revision']}"
            checked += 1
    assert checked >= RUNS - 1, "too few runs published anything to check"
