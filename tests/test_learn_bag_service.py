"""`~/learn_bag` over DDS: a running operator_node taught from an MCAP recording
written by an independent writer (`mcap` / `mcap-ros2-support` from PyPI).

In a private network namespace (`tests/isolated.sh`), a fresh operator_node
with `learn_bag.file` naming a path; over Cyclone DDS:

* the file there is first a truncated recording: the call answers
  success=false naming the offset, and no model is published;
* then two minutes of 100 Hz joint states with the gate, stamped a year ago:
  the call answers success=true when learned (a second call meanwhile is
  refused at once, "a bag is being learned already"), the heartbeat kept
  coming while it was learned, the model arrives on /hsmm/model, the file the
  node saved is byte for byte `hsmm learn --bag` of the same recording with
  the same settings, and the heartbeat names its revision.

No wall deadline decides the result: the waits are for events, with caps of
minutes for a hung node.

    tests/isolated.sh .venv/bin/python -m pytest -q -p no:cacheprovider tests/test_learn_bag_service.py
"""

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
PROFILE = os.environ.get("LEARN_BAG_PROFILE", "debug")
# LEARN_BAG_BINARIES: a directory with operator_node, hsmm and hsmm-bag to run
# instead of building (a target directory shared with other worktrees' builds
# may hold their binaries under these names: copy yours out right after a build).
GIVEN = os.environ.get("LEARN_BAG_BINARIES")
BINARIES = Path(GIVEN) if GIVEN else TARGET / PROFILE
HSMM = BINARIES / "hsmm"
NODE = BINARIES / "operator_node"
ISOLATED = HERE / "isolated.sh"
CONFIG = REPO / "config" / "operator_node.yaml"
SECONDS = float(os.environ.get("LEARN_BAG_SECONDS", "120"))
DOMAIN = 86

from world import bagfile  # noqa: E402


def test_learn_bag_service_over_dds():
    build = ["cargo", "build", "-q", "-p", "operator_node", "-p", "hsmm", "--bins"]
    if PROFILE == "release":
        build.append("--release")
    if not GIVEN:
        subprocess.run(build, cwd=REPO, check=True)
    printed = subprocess.run([str(NODE), "--print-parameters"], capture_output=True,
                             text=True).stdout
    assert "learn_bag" in printed, f"{NODE} has no learn_bag parameters: not this tree's build"
    env = dict(os.environ, PYTHONPATH=str(HERE), LEARN_BAG_BINARIES=str(BINARIES))
    proc = subprocess.run([str(ISOLATED), sys.executable, str(Path(__file__).resolve()),
                           "--domain", str(DOMAIN)],
                          capture_output=True, text=True, timeout=1800, env=env, cwd=REPO)
    if proc.returncode == 97:
        raise AssertionError(f"no private network namespace, refusing to run DDS: {proc.stderr}")
    assert proc.returncode == 0, (
        f"scenario failed (exit {proc.returncode})\n"
        f"--- stdout\n{proc.stdout[-6000:]}\n--- stderr\n{proc.stderr[-6000:]}")
    print(proc.stdout)


class Heartbeats:
    """Every heartbeat's receive time and frame_id, collected on a thread."""

    def __init__(self, dp, rt):
        self.reader = rt.reader(dp, "/teleop/heartbeat", rt.Header, rt.ros_default())
        self.beats = []
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        while not self.stop.is_set():
            got = self.reader.take(N=64)
            now = time.monotonic()
            with self.lock:
                self.beats += [(now, b.frame_id) for b in got if hasattr(b, "frame_id")]
            time.sleep(0.005)

    def between(self, t0, t1):
        with self.lock:
            return [t for t, _ in self.beats if t0 <= t <= t1]

    def last_frame(self):
        with self.lock:
            return self.beats[-1][1] if self.beats else None

    def count(self):
        with self.lock:
            return len(self.beats)


def wait(what, cond, node, log, cap=600.0):
    end = time.monotonic() + cap
    while not cond():
        assert node.poll() is None, f"the node exited while waiting for {what}\n" + \
            log.read_text()[-3000:]
        assert time.monotonic() < end, f"no {what} within {cap} s (a hung node?)\n" + \
            log.read_text()[-3000:]
        time.sleep(0.02)


def scenario(domain):
    work = Path(tempfile.mkdtemp(prefix="learn-bag-"))
    model_file, bag, log_path = work / "model.json", work / "demo_0.mcap", work / "node.log"
    # The bag a year old; written before the node starts (the figure's clock
    # starts at the call).
    good = work / "good.mcap"
    counts = bagfile.hours_of_joint_states(good, SECONDS,
                                           base_ns=time.time_ns() - 365 * 86400 * 10**9)
    data = good.read_bytes()
    bag.write_bytes(data[:len(data) // 2])  # a recording cut short
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), NO_COLOR="1",
               RUST_LOG="info,rustdds=warn,ros2_client=error")
    log = open(log_path, "w")
    node = subprocess.Popen([str(NODE), "--model-file", str(model_file), "--fresh",
                             "--seed", "7", "--params-file", str(CONFIG), "--ros-args",
                             "-p", f"learn_bag.file:={bag}",
                             # no live joint states here: beat regardless
                             "-p", "heartbeat_input_timeout:=0.0"],
                            stdout=log, stderr=subprocess.STDOUT, env=env)
    try:
        run(node, log, log_path, work, bag, data, counts, domain)
    finally:
        if node.poll() is None:  # a failed check: the node goes too
            node.kill()
            node.wait()


def run(node, log, log_path, work, bag, data, counts, domain):
    from world import ros_types as rt
    from world.trigger import TriggerClient
    model_file = work / "model.json"
    dp = rt.participant(domain)
    models = rt.reader(dp, "/hsmm/model", rt.HsmmModel, rt.latched())
    received = []
    beats = Heartbeats(dp, rt)
    first = TriggerClient(dp, "/operator_node/learn_bag", guid=0x1EA2_0000_0000_0001)
    second = TriggerClient(dp, "/operator_node/learn_bag", guid=0x1EA2_0000_0000_0002)
    wait("heartbeat", lambda: beats.count() > 0, node, log_path)

    # 1. The truncated recording: refused, naming where; nothing published.
    ok, message = first.call_once()
    assert not ok and "truncated at offset" in message and str(bag) in message, message
    print(f"truncated recording: success={ok} {message!r}")

    # 2. The whole recording at the same path, learned while the node beats.
    bag.write_bytes(data)
    answer = {}

    def call():
        t0 = time.monotonic()
        answer["reply"] = first.call_once(timeout=1500)
        answer["t"] = (t0, time.monotonic())

    caller = threading.Thread(target=call)
    caller.start()
    wait("learning to start", lambda: log_path.read_text().count("learning a recording") == 2,
         node, log_path)
    ok2, busy = second.call_once()
    assert not ok2 and "a bag is being learned already" in busy, busy
    print(f"second call meanwhile: success={ok2} {busy!r}")
    caller.join()
    ok, message = answer["reply"]
    t0, t1 = answer["t"]
    assert ok, message
    print(f"learn_bag: {message!r}")
    inside = beats.between(t0, t1)
    gaps = [b - a for a, b in zip([t0] + inside, inside + [t1])]
    print(f"learned in {t1 - t0:.2f} s (call to answer); {len(inside)} heartbeats meanwhile, "
          f"largest gap {max(gaps):.3f} s")
    # The loop was not blocked: beats kept coming through the learning (the
    # rate is 20 Hz; a loop blocked by the learning would show one gap of its
    # whole length).
    assert len(inside) >= 0.25 * (t1 - t0) / 0.05 - 2, (len(inside), t1 - t0)
    assert max(gaps) < max(1.0, 0.25 * (t1 - t0)), gaps

    def take_models():
        received.extend(m for m in models.take(N=16) if hasattr(m, "revision"))
        return received

    wait("model", lambda: take_models(), node, log_path)
    saved = json.loads(model_file.read_text())
    assert [m.revision for m in received] == [saved["revision"]], \
        [m.revision for m in received]
    assert f"revision {saved['revision']}" in message, message
    wait("heartbeat naming the revision",
         lambda: f"/{saved['revision']};" in (beats.last_frame() or ""), node, log_path)

    # 3. The same as `hsmm learn --bag` of the same file, with the same settings.
    out = work / "hsmm.json"
    r = subprocess.run([str(HSMM), "learn", "--bag", str(bag), "--params-file", str(CONFIG),
                        "-p", "seed:=7", "--out", str(out)],
                       capture_output=True, text=True, timeout=1500)
    assert r.returncode == 0, r.stderr
    assert model_file.read_bytes() == out.read_bytes(), (
        f"the node's model differs from hsmm learn --bag's\n{r.stderr}")
    print(f"node == hsmm learn --bag: {len(out.read_bytes())} bytes, "
          f"{len(saved['priors'])} states, revision {saved['revision']}; "
          f"{counts['/robot/joint_states']} joint states, {bag.stat().st_size} bytes; "
          f"{r.stderr.strip()}")

    node.send_signal(2)
    assert node.wait(timeout=120) == 0, log_path.read_text()[-3000:]
    log.close()
    beats.stop.set()
    rt.close(dp)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--domain", type=int, required=True)
    args = parser.parse_args()
    interfaces = [name for _, name in socket.if_nameindex()]
    if interfaces != ["lo"]:
        print(f"refusing to run DDS outside a private namespace (interfaces {interfaces})",
              file=sys.stderr)
        sys.exit(97)
    scenario(args.domain)


if __name__ == "__main__":
    main()
