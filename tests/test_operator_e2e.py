"""operator_node end to end, over DDS, against the Cyclone test world.

Each scenario runs in its own private network namespace holding only loopback
(`tests/isolated.sh`) on its own domain id: pytest, outside, starts
`isolated.sh python tests/test_operator_e2e.py <scenario> --domain N`; inside, this
file runs the simulator, the node (`target/debug/operator_node`) and the Cyclone
peers. Nothing here speaks DDS outside a namespace.

What is checked:
* kinesthetic hot-stab demonstrations (`world.hotstab`, played into the simulator's
  left arm with the recording gate): the last published model equals `hsmm learn`
  on the same samples, resampled here independently from the joint states the
  simulator published (their stamps), parameters to 1e-9; the model messages are
  exactly the node's publications, come only while recording and at the ends;
  heartbeat and `/teleop/command`;
* a `JointTrajectory` published like `ros2 topic pub` (Humble and Jazzy QoS),
  three times: one demonstration, one model;
* restarts: SIGTERM, and kill -9 between demonstrations: learning resumes from the
  saved file, same model id, revision keeps growing, the result equals learning
  everything in one go;
* a corrupt or incompatible model file: one-line error naming it, file untouched;
  `--fresh` keeps it aside;
* malformed joint states from a Cyclone peer are dropped and counted.

    .venv/bin/python -m pytest tests/test_operator_e2e.py
"""

import argparse
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
NODE = TARGET / "debug" / "operator_node"
HSMM = TARGET / "debug" / "hsmm"
ISOLATED = HERE / "isolated.sh"
LEFT = [f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
GAMMA, DT_NS = 1e-4, 10_000_000  # the defaults of config/operator_node.yaml
# The learner parameters of config/operator_node.yaml, as `hsmm learn` flags.
sys.path[:0] = [str(Path(__file__).resolve().parents[1] / d) for d in ("research", "launch_scripts")]
from compact import operator_defaults  # noqa: E402
LEARN_ARGS = operator_defaults()

SCENARIOS = {}


def scenario(domain, timeout=120):
    def register(fn):
        SCENARIOS[fn.__name__] = (fn, domain, timeout)
        return fn
    return register


# ---------------------------------------------------------- inside the namespace


def wait_until(predicate, timeout, what):
    """`timeout` on the fair-share clock (`world.waiting`): longer in wall time on a
    busy machine, never shorter."""
    from world.waiting import wait_for
    return wait_for(predicate, f"waiting for {what}", timeout=timeout, poll=0.02)


ANSI = re.compile(r"\x1b\[[0-9;]*m")


class Node:
    """operator_node as a child process; its log goes to a file."""

    def __init__(self, domain, workdir, *args, name="node"):
        self.log_path = Path(workdir) / f"{name}-{time.monotonic_ns()}.log"
        self.model_file = Path(workdir) / "model.json"
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), NO_COLOR="1",
                   RUST_LOG="info,rustdds=warn,ros2_client=error")
        cmd = [str(NODE), "--model-file", str(self.model_file), *map(str, args)]
        print("starting", " ".join(cmd), flush=True)
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=env)

    def text(self):
        return ANSI.sub("", self.log_path.read_text())

    def lines(self, message):
        """Log lines with `message`, as dicts of their key=value fields."""
        out = []
        for line in self.text().splitlines():
            if message in line:
                out.append({k: v.strip('"') for k, v in re.findall(r'(\w+)=("[^"]*"|\[[^\]]*\]|\S+)', line)})
        return out

    def demonstrations(self):
        return self.lines("demonstration learned")

    def wait_demonstrations(self, n, timeout=30):
        return wait_until(lambda: len(self.demonstrations()) >= n and self.demonstrations(),
                          timeout, f"{n} demonstrations in the node's log")

    def wait_running(self, timeout=20):
        wait_until(lambda: "operator_node running" in self.text() or self.proc.poll() is not None,
                   timeout, "the node to start")
        assert self.proc.poll() is None, f"node exited {self.proc.returncode}:\n{self.text()}"

    def stop(self, sig=signal.SIGTERM, timeout=20):
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise AssertionError(f"node did not stop on {sig!r}:\n{self.text()[-3000:]}")
        self._log.close()
        return code

    def stopped_stats(self):
        lines = self.lines(" stopped ")
        assert lines, f"no 'stopped' line:\n{self.text()[-2000:]}"
        return lines[-1]


class Sim:
    """The test world's simulator as a child process."""

    def __init__(self, domain, rate=100):
        env = dict(os.environ, PYTHONPATH=str(HERE))
        self.proc = subprocess.Popen([sys.executable, "-m", "world.sim", "--domain", str(domain),
                                      "--rate", str(rate)], env=env)

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def stamp_ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def left_positions(msg):
    index = {n: i for i, n in enumerate(msg.name)}
    return [msg.position[index[n]] for n in LEFT]


def resample(times, values, first_ns, samples):
    """operator_node's rule at its dt (`world.resample`)."""
    from world.resample import resample as grid
    return grid(times, values, first_ns, samples, DT_NS)


def hsmm_learn(demos, workdir, *extra):
    """`hsmm learn` on `demos` (lists of samples); the model as a dict."""
    path = Path(workdir) / f"demos-{time.monotonic_ns()}.json"
    path.write_text(json.dumps({"dt": DT_NS / 1e9, "dimension_names": LEFT,
                                "demonstrations": [[list(map(float, q)) for q in d]
                                                   for d in demos]}))
    out = subprocess.run([str(HSMM), "learn", "--demos", str(path), *LEARN_ARGS, *extra],
                         check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def assert_message_equals_model(msg, model, what, tol=1e-9):
    """An HsmmModel message against an hsmm JSON model: same shape, numbers to tol."""
    import numpy as np
    from world import ros_types as rt
    k, d = len(model["priors"]), len(model["dimension_names"])
    assert len(msg.priors) == k, f"{what}: {len(msg.priors)} states, hsmm learn {k}"
    assert list(msg.dimension_names) == model["dimension_names"]
    assert msg.dt == model["dt"]
    assert msg.revision == model["revision"], f"{what}: revision"
    lower = [[row[c] for r, row in enumerate(cov) for c in range(r + 1)]
             for cov in model["covariances"]]
    pairs = {
        "priors": (msg.priors, model["priors"]),
        "initial": (msg.initial, model["initial"]),
        "means": (msg.means, np.ravel(model["means"])),
        "covariances": (msg.covariances, np.ravel(lower)),
        "transitions": (np.ravel(rt.dense_transitions(msg)), np.ravel(model["transitions"])),
        "end_probabilities": (msg.end_probabilities, model["end_probabilities"]),
        "duration_counts": (msg.duration_counts, model["duration_counts"]),
        "duration_means": (msg.duration_means, model["duration_means"]),
        "duration_variances": (msg.duration_variances, model["duration_variances"]),
    }
    for field, (got, want) in pairs.items():
        np.testing.assert_allclose(np.asarray(got, dtype=float), np.asarray(want, dtype=float),
                                   rtol=0, atol=tol, err_msg=f"{what}: {field}")
    assert d == 7


def assert_models_equal(a, b, what, tol=1e-9):
    """Two hsmm JSON models (dicts), numbers to tol."""
    import numpy as np
    assert a.keys() == b.keys(), what
    for key in a:
        if key in ("format", "dimension_names", "model_id", "state_kinds"):
            assert a[key] == b[key], f"{what}: {key}"
        elif isinstance(a[key], dict):  # rest (settings), rest_noise (the noise floor)
            assert isinstance(b[key], dict) and a[key].keys() == b[key].keys(), f"{what}: {key}"
            for k in a[key]:
                assert abs(a[key][k] - b[key][k]) <= tol * max(1.0, abs(b[key][k])), \
                    f"{what}: {key}.{k}: {a[key][k]} vs {b[key][k]}"
        else:
            np.testing.assert_allclose(np.asarray(a[key], dtype=float),
                                       np.asarray(b[key], dtype=float), rtol=0, atol=tol,
                                       err_msg=f"{what}: {key}")


def model_reader(dp):
    from world import ros_types as rt
    return rt.Collector(rt.reader(dp, "/hsmm/model", rt.HsmmModel, rt.latched()))


@scenario(domain=61, timeout=170)
def kinesthetic_hotstab_equals_hsmm_learn(domain):
    import numpy as np
    from world import hotstab
    from world import ros_types as rt
    from world.demonstrator import Demonstrator

    demos = hotstab.generate(seed=1)
    work = tempfile.mkdtemp(prefix="operator-e2e-")
    dp = rt.participant(domain)
    # Deep readers: the reference model is learned from what this process received,
    # which must be every sample the node had, however late this thread takes them.
    states = rt.Collector(rt.reader(dp, "/robot/joint_states", rt.JointState, rt.deep()))
    models = model_reader(dp)
    beats = rt.Collector(rt.reader(dp, "/teleop/heartbeat", rt.Header, rt.deep()))
    commands = rt.Collector(rt.reader(dp, "/teleop/command", rt.JointState, rt.deep()))
    sim = Sim(domain)
    node = Node(domain, work, "--fresh", "--ros-args", "-p", "segmentation.enabled:=false")
    try:
        node.wait_running()
        wait_until(lambda: len(states.values()) > 50, 20, "joint states from the simulator")
        wait_until(lambda: len(beats.values()) > 5, 20, "heartbeats")
        # Idle with joint states flowing: no model at all.
        time.sleep(1.5)
        assert models.values() == [], "a model was published while idle"
        with Demonstrator(domain) as user:
            user.play_all([d.q for d in demos], demos[0].dt, pause=0.4, move_s=1.0)
            marks = list(user.marks)
        learned = node.wait_demonstrations(len(demos))
        final_revision = int(learned[-1]["revision"])
        wait_until(lambda: any(m.revision == final_revision for m in models.values()), 15,
                   "the final model")
        idle_from = time.monotonic_ns()
        time.sleep(1.5)
        assert node.stop() == 0
        stats = node.stopped_stats()
    finally:
        if node.proc.poll() is None:
            node.stop(signal.SIGKILL)
        sim.stop()
    received = models.samples
    models.stop()
    states.stop()

    # Every model message came while recording or right at the end, none idle.
    assert len(learned) == len(demos)
    intervals = [(marks[i][0], marks[i + 1][0]) for i in range(0, len(marks), 2)]
    slack = 1_000_000_000
    for at, m in received:
        assert any(on <= at <= off + slack for on, off in intervals), \
            f"model revision {m.revision} arrived outside every demonstration"
    assert all(at < idle_from for at, _ in received), "a model came while idle"
    # Exactly the node's publications (the models it handed to DDS: a revision
    # still waiting for its save when a newer one comes is replaced), revisions growing.
    assert len(received) == int(stats["models_sent"]), (len(received), stats)
    assert int(stats["models_sent"]) <= int(stats["publications"]), stats
    revisions = [m.revision for _, m in received]
    assert revisions == sorted(set(revisions))
    # Rate-limited while running (2 Hz), and always one at the end.
    for demo, (on, off) in zip(learned, intervals):
        seconds = int(demo["samples"]) * DT_NS / 1e9
        n = sum(1 for at, _ in received if on <= at <= off + slack)
        assert 2 <= n <= int(np.ceil(seconds * 2.0)) + 2, (n, seconds)
    # Every published revision was saved first (durable before seen).
    assert int(stats["saves"]) == int(stats["publications"]), stats

    # The samples, resampled here from the simulator's joint states.
    msgs = sorted(states.values(), key=lambda m: stamp_ns(m.header.stamp))
    times = [stamp_ns(m.header.stamp) for m in msgs]
    assert len(set(times)) == len(times)
    values = [left_positions(m) for m in msgs]
    samples = [resample(times, values, int(d["first_ns"]), int(d["samples"])) for d in learned]
    reference = hsmm_learn(samples, work)
    last = received[-1][1]
    assert_message_equals_model(last, reference, "last published model")
    print(f"hot-stab model: {len(last.priors)} states, revision {last.revision}, "
          f"{len(last.serialize())} bytes of CDR (HsmmModel incl. 4-byte header), "
          f"{len(received)} messages for {len(learned)} demonstrations")
    # The saved file is the same model, with its learning statistics.
    saved = json.loads(node.model_file.read_text())
    assert_models_equal(saved, {**reference, "model_id": saved["model_id"]}, "saved file")
    assert re.fullmatch(r"[0-9a-f]{32}", last.model_id), last.model_id
    assert saved["model_id"] == last.model_id

    # Link: heartbeats at ~20 Hz, teleop commands with the left arm only, unmirrored.
    beat_times = [at for at, _ in beats.samples]
    rate = (len(beat_times) - 1) / ((beat_times[-1] - beat_times[0]) / 1e9)
    # Never faster than 20 Hz; slower only when this machine starved someone (the
    # node skips late beats, the collector can fall behind).
    assert rate <= 22, f"heartbeat rate {rate:.1f} Hz"
    from world.waiting import share_of_a_core
    if share_of_a_core() >= 0.5:
        assert rate >= 15, f"heartbeat rate {rate:.1f} Hz"
    cmds = commands.values()
    assert len(cmds) > 100
    assert all(list(c.name) == LEFT for c in cmds)
    by_stamp = dict(zip(times, values))
    matched = [c for c in cmds if stamp_ns(c.header.stamp) in by_stamp]
    assert len(matched) > 0.9 * len(cmds)
    for c in matched[::50]:
        assert list(c.position) == by_stamp[stamp_ns(c.header.stamp)]
    print(f"heartbeat {rate:.1f} Hz, {len(cmds)} teleop commands")
    beats.stop()
    commands.stop()
    rt.close(dp)


def publish_hotstab(user, demo, qos, repeat):
    # Each copy acknowledged before the next: with Humble's depth 1, copies the node
    # has not matched yet would be replaced, and the test counts the repeats it ignored.
    return user.publish_trajectory(demo.q, demo.dt, repeat=repeat, qos=qos, linger=0.5,
                                   ack_each=True)


def trajectory_scenario(domain, qos):
    from world import hotstab
    from world import ros_types as rt
    from world.demonstrator import Demonstrator

    demos = hotstab.generate(seed=2, per_receptacle=1)
    work = tempfile.mkdtemp(prefix="operator-e2e-")
    dp = rt.participant(domain)
    models = model_reader(dp)
    node = Node(domain, work, "--fresh", "--ros-args", "-p", "segmentation.enabled:=false")
    try:
        node.wait_running()
        with Demonstrator(domain) as user:
            publish_hotstab(user, demos[0], qos, repeat=3)
            node.wait_demonstrations(1)
            wait_until(lambda: len(models.values()) >= 1, 10, "the model")
            # the repeats arrive (each was acknowledged) and are ignored
            wait_until(lambda: node.text().count("trajectory repeated") >= 2, 20,
                       "the two repeats ignored")
            time.sleep(0.5)
            first = models.values()
            assert len(first) == 1, [m.revision for m in first]
            assert node.text().count("trajectory repeated") == 2, node.text()[-2000:]
            publish_hotstab(user, demos[1], qos, repeat=1)
            node.wait_demonstrations(2)
            wait_until(lambda: len(models.values()) >= 2, 10, "the second model")
        time.sleep(0.5)
        assert node.stop() == 0
    finally:
        if node.proc.poll() is None:
            node.stop(signal.SIGKILL)
    got = models.values()
    models.stop()
    assert len(got) == 2, [m.revision for m in got]
    assert [d["source"] for d in node.demonstrations()] == ["trajectory", "trajectory"]
    # Points every dt from time_from_start 0: the grid samples are the points.
    reference = hsmm_learn([demos[0].q, demos[1].q], work)
    assert_message_equals_model(got[-1], reference, f"trajectory model ({qos})")
    print(f"{qos}: 3 identical trajectories + 1 → 2 models, equal to hsmm learn")
    rt.close(dp)


@scenario(domain=62)
def trajectory_humble_qos_repeated(domain):
    trajectory_scenario(domain, "humble")


@scenario(domain=63)
def trajectory_jazzy_qos_repeated(domain):
    trajectory_scenario(domain, "jazzy")


class TrajectoryWriter:
    """One writer of `/operator/demonstration` with the Humble `ros2 topic pub` QoS
    for a whole scenario. A node killed with -9 stays matched until its lease runs
    out, so a writer cannot wait for "a" reader: it waits for a reader it has not
    seen before (the restarted node's)."""

    def __init__(self, dp):
        from world import ros_types as rt
        self.writer = rt.writer(dp, "/operator/demonstration", rt.JointTrajectory,
                                rt.humble_topic_pub())
        self.known = set()

    def snapshot(self):
        self.known = set(self.writer.get_matched_subscriptions())

    def publish(self, demo):
        from world.demonstrator import trajectory_message
        wait_until(lambda: set(self.writer.get_matched_subscriptions()) - self.known, 15,
                   "the new node's trajectory subscription")
        self.writer.write(trajectory_message(demo.q, demo.dt))


@scenario(domain=64, timeout=150)
def restart_after_sigterm_and_kill9_resumes(domain):
    from world import hotstab
    from world import ros_types as rt

    demos = hotstab.generate(seed=3, per_receptacle=1)
    work = tempfile.mkdtemp(prefix="operator-e2e-")
    dp = rt.participant(domain)
    trajectories = TrajectoryWriter(dp)
    seen = []

    def run(demo, fresh, expect_start, stop_signal):
        models = model_reader(dp)
        args = ["--fresh"] if fresh else []
        trajectories.snapshot()
        node = Node(domain, work, *args, "--ros-args", "-p", "segmentation.enabled:=false")
        try:
            node.wait_running()
            if expect_start is not None:
                # The saved model is published at start; a late reader gets it.
                wait_until(lambda: models.values(), 10, "the resumed model")
                m = models.values()[0]
                assert (m.model_id, m.revision) == expect_start, (
                    m.model_id, m.revision, [x.revision for x in models.values()], node.text())
            trajectories.publish(demo)
            learned = node.wait_demonstrations(1)
            revision = int(learned[-1]["revision"])
            wait_until(lambda: any(x.revision == revision for x in models.values()), 10,
                       "the new model")
            m = [x for x in models.values() if x.revision == revision][0]
            saved = json.loads(node.model_file.read_text())
            assert saved["revision"] == revision, "saved at the end of the demonstration"
            code = node.stop(stop_signal)
            if stop_signal == signal.SIGTERM:
                assert code == 0, node.text()[-2000:]
            else:
                assert code == -signal.SIGKILL
        finally:
            if node.proc.poll() is None:
                node.stop(signal.SIGKILL)
            models.stop()
        seen.append(m)
        return m

    a = run(demos[0], True, None, signal.SIGTERM)
    b = run(demos[1], False, (a.model_id, a.revision), signal.SIGKILL)
    assert b.model_id == a.model_id and b.revision > a.revision
    c = run(demos[2], False, (a.model_id, b.revision), signal.SIGTERM)
    assert c.model_id == a.model_id and c.revision > b.revision
    reference = hsmm_learn([d.q for d in demos], work)
    assert_message_equals_model(c, reference, "after two restarts")
    print(f"revisions {[m.revision for m in seen]} under model id {a.model_id} "
          "(SIGTERM, then kill -9, then SIGTERM)")
    rt.close(dp)


@scenario(domain=65)
def corrupt_or_incompatible_file_refuses_to_start(domain):
    work = Path(tempfile.mkdtemp(prefix="operator-e2e-"))
    path = work / "model.json"
    garbage = b'{"format": "hsmm-model/1", "means": [[0.1, \x00'
    path.write_bytes(garbage)
    before = os.stat(path)
    for extra in ([], ["--lambda", "0.3"]):
        node = Node(domain, work, *extra)
        code = node.proc.wait(timeout=20)
        text = node.text()
        assert code == 1, text
        errors = [l for l in text.splitlines() if "error" in l.lower()]
        assert len(errors) == 1 and str(path) in errors[0], text
        assert path.read_bytes() == garbage and os.stat(path).st_mtime_ns == before.st_mtime_ns
        print("refused:", errors[0])

    # A good file learned with another lambda: refused too, naming lambda.
    subprocess.run([str(HSMM), "learn", "--demos", str(write_tiny_demos(work)), "--lambda",
                    "0.3", "--gamma", str(GAMMA), "--out", str(work / "other.json")], check=True)
    os.replace(work / "other.json", work / "good-but-other.json")
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), NO_COLOR="1")
    proc = subprocess.run([str(NODE), "--model-file", str(work / "good-but-other.json")],
                          capture_output=True, text=True, env=env, timeout=20)
    assert proc.returncode == 1
    err = [l for l in proc.stderr.splitlines() if "error" in l.lower()]
    assert len(err) == 1 and "lambda" in err[0] and "good-but-other.json" in err[0], proc.stderr

    # --fresh: starts, the bad file kept aside untouched.
    node = Node(domain, work, "--fresh")
    node.wait_running()
    assert node.stop() == 0
    aside = list(work.glob("model.json.bad-*"))
    assert len(aside) == 1 and aside[0].read_bytes() == garbage, list(work.iterdir())
    assert not path.exists() or path.read_bytes() != garbage
    print("--fresh kept the bad file as", aside[0].name)


def write_tiny_demos(work):
    path = Path(work) / "tiny.json"
    q = [[0.01 * i] * 7 for i in range(50)]
    path.write_text(json.dumps({"dt": DT_NS / 1e9, "dimension_names": LEFT,
                                "demonstrations": [q]}))
    return path


@scenario(domain=66)
def malformed_joint_states_are_dropped(domain):
    import numpy as np
    from world import ros_types as rt

    work = tempfile.mkdtemp(prefix="operator-e2e-")
    dp = rt.participant(domain)
    models = model_reader(dp)
    gate = rt.writer(dp, "/operator/recording", rt.Bool)
    states = rt.writer(dp, "/robot/joint_states", rt.JointState)
    # The stamps below run ahead of the clock (50 Hz stamps written at ~200 Hz):
    # allow that (max_stamp_skew), this scenario is about malformed messages.
    node = Node(domain, work, "--fresh", "--ros-args", "-p", "segmentation.enabled:=false",
                "-p", "max_stamp_skew:=30.0")
    try:
        node.wait_running()
        wait_until(lambda: states.get_matched_subscriptions() and gate.get_matched_subscriptions(),
                   10, "the node's subscriptions")
        names = LEFT + ["head_pan"]
        t0 = time.time_ns()
        good_times, good_values = [], []
        sent = {"missing": 0, "length": 0, "nan": 0}
        gate.write(rt.Bool(data=True))
        time.sleep(0.2)
        for k in range(200):
            t = t0 + k * 20_000_000  # 50 Hz, stamps exact
            q = [0.5 * np.sin(0.02 * k + j) for j in range(7)]
            states.write(rt.JointState(header=rt.Header(stamp=rt.stamp_from_ns(t)), name=names,
                                       position=q + [0.0], velocity=[], effort=[]))
            good_times.append(t)
            good_values.append(q)
            bad = None
            if k % 3 == 0:
                bad = rt.JointState(header=rt.Header(stamp=rt.stamp_from_ns(t + 1)),
                                    name=names[1:], position=q[1:] + [0.0])
                sent["missing"] += 1
            elif k % 3 == 1:
                bad = rt.JointState(header=rt.Header(stamp=rt.stamp_from_ns(t + 1)),
                                    name=names, position=q)
                sent["length"] += 1
            else:
                bad = rt.JointState(header=rt.Header(stamp=rt.stamp_from_ns(t + 1)),
                                    name=names, position=[float("nan")] + q[1:] + [0.0])
                sent["nan"] += 1
            states.write(bad)
            # at the stamps' 50 Hz: the node's depth-10 reader then holds 100 ms of
            # them, so a node starved that long still counts every one
            time.sleep(0.02)
        time.sleep(0.3)
        gate.write(rt.Bool(data=False))
        learned = node.wait_demonstrations(1)
        revision = int(learned[0]["revision"])
        wait_until(lambda: any(m.revision == revision for m in models.values()), 10, "the model")
        assert node.stop() == 0
    finally:
        if node.proc.poll() is None:
            node.stop(signal.SIGKILL)
    stats = node.stopped_stats()
    dropped = [int(x) for x in re.findall(r"\d+", stats["dropped"])]
    # [missing joint, duplicate joint, length mismatch, not finite, stale stamp, bad stamp]
    assert dropped == [sent["missing"], 0, sent["length"], sent["nan"], 0, 0], (dropped, sent)
    assert int(stats["joint_states"]) == len(good_times)
    assert node.text().count("joint state dropped") <= 3 * 2 + 3, "warnings are rate-limited"
    demo = learned[0]
    samples = resample(good_times, good_values, int(demo["first_ns"]), int(demo["samples"]))
    assert int(demo["samples"]) == (good_times[-1] - good_times[0]) // DT_NS + 1
    reference = hsmm_learn([samples], work)
    last = [m for m in models.values() if m.revision == revision][0]
    models.stop()
    assert_message_equals_model(last, reference, "model from the good joint states only")
    print(f"dropped {dropped}; the model equals hsmm learn on the good ones")
    rt.close(dp)


@scenario(domain=67)
def declared_goal_rides_on_the_heartbeat(domain):
    """/operator/goal (issue 12): an end state of the model becomes the intent in
    every heartbeat's frame_id, `<session>/<revision>,<state>,1;<model_id>`; a
    state that is not an end state is refused with a warning and sends none; -1
    clears it (the heartbeat then announces the revision alone,
    `<session>/<revision>;<model_id>`)."""
    from world import hotstab
    from world import ros_types as rt
    from world.demonstrator import Demonstrator

    demo = hotstab.generate(seed=2, per_receptacle=1)[0]
    work = tempfile.mkdtemp(prefix="operator-goal-")
    dp = rt.participant(domain)
    models = model_reader(dp)
    beats = rt.Collector(rt.reader(dp, "/teleop/heartbeat", rt.Header, rt.ros_default()))
    goal = rt.writer(dp, "/operator/goal", rt.Int32, rt.ros_default())
    goal_name = rt.writer(dp, "/operator/goal_name", rt.String, rt.ros_default())
    sim = Sim(domain)
    node = Node(domain, work, "--fresh", "--ros-args", "-p", "segmentation.enabled:=false")
    try:
        node.wait_running()
        # A new name before the demonstration names its end state.
        wait_until(lambda: len(goal_name.get_matched_subscriptions()) > 0, 10, "the name reader")
        goal_name.write(rt.String(data="A"))
        wait_until(lambda: "new goal name" in node.text(), 5, "the pending name")
        with Demonstrator(domain) as user:
            publish_hotstab(user, demo, "jazzy", repeat=1)
            node.wait_demonstrations(1)
        model = wait_until(lambda: models.values() and models.values()[-1], 10, "the model")
        ends = [i for i, e in enumerate(model.end_probabilities) if e > 0]
        named = [i for i, n in enumerate(model.goal_names) if n == "A"]
        assert len(named) == 1 and named[0] in ends, list(model.goal_names)
        saved = json.loads(Path(node.model_file).read_text())
        assert saved["goal_names"] == list(model.goal_names)
        not_end = next(i for i in range(len(model.priors)) if i not in ends)

        def frames_since(t):
            return [s.frame_id for at, s in list(beats.samples) if at > t]

        wait_until(lambda: len(goal.get_matched_subscriptions()) > 0, 10, "the goal reader")
        t = time.monotonic_ns()
        goal.write(rt.Int32(data=ends[0]))
        want = f"/{model.revision},{ends[0]},1;"
        wait_until(lambda: any(want in f for f in frames_since(t)), 5, f"a heartbeat with {want}")
        t = time.monotonic_ns()
        goal.write(rt.Int32(data=not_end))
        wait_until(lambda: "/operator/goal refused" in node.text(), 5, "the refusal")
        time.sleep(0.5)
        # Refused: the declared goal stays.
        assert all(want in f for f in frames_since(t)), frames_since(t)[-3:]
        goal.write(rt.Int32(data=-1))
        wait_until(lambda: "operator goal cleared" in node.text(), 10, "the clearing")
        # From the first heartbeat without the intent on, none has it (a heartbeat
        # sent before the clearing may arrive after its log line).
        wait_until(lambda: any(want not in f for f in frames_since(t)), 10,
                   "a heartbeat without the intent")
        t = next(at for at, s in list(beats.samples) if at > t and want not in s.frame_id)
        wait_until(lambda: len(frames_since(t)) >= 5, 10, "five more heartbeats")
        after = frames_since(t)
        # Cleared: no intent, the revision still announced (issue 20).
        assert after and all(f.split(";")[0].endswith(f"/{model.revision}") for f in after), \
            after[-3:]
        print(f"intent {want!r} on the heartbeat, refused {not_end}, cleared")
        assert node.stop() == 0
    finally:
        if node.proc.poll() is None:
            node.stop(signal.SIGKILL)
        sim.stop()
        beats.stop()
        models.stop()
        rt.close(dp)


# ------------------------------------------------ pytest side (outside namespaces)


@pytest.fixture(scope="module")
def binaries():
    subprocess.run(["cargo", "build", "-q", "-p", "operator_node", "-p", "hsmm"], cwd=REPO,
                   check=True)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_operator(binaries, name):
    _, domain, timeout = SCENARIOS[name]
    env = dict(os.environ, PYTHONPATH=str(HERE))
    from world.waiting import run_patiently
    proc = run_patiently([str(ISOLATED), sys.executable, str(Path(__file__).resolve()),
                          name, "--domain", str(domain)], timeout, env=env, cwd=REPO)
    if proc.returncode == 97:
        pytest.fail(f"no private network namespace, refusing to run DDS: {proc.stderr}")
    assert proc.returncode == 0, (
        f"scenario {name} failed (exit {proc.returncode})\n"
        f"--- stdout\n{proc.stdout[-6000:]}\n--- stderr\n{proc.stderr[-6000:]}")
    print(proc.stdout)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", choices=sorted(SCENARIOS))
    parser.add_argument("--domain", type=int, required=True)
    args = parser.parse_args()
    interfaces = [name for _, name in socket.if_nameindex()]
    if interfaces != ["lo"]:
        print(f"refusing to run DDS outside a private namespace (interfaces {interfaces});"
              " run through tests/isolated.sh", file=sys.stderr)
        sys.exit(97)
    fn, _, _ = SCENARIOS[args.scenario]
    fn(args.domain)


if __name__ == "__main__":
    main()
