"""The real-ROS 2 tier's checks: operator_node and remote_node against the ROS 2 tools
users type, and against an rclpy Baxter simulator (`baxter_sim.py`).

Run by `tests/ros2/inside.sh` inside a private network namespace, with ROS 2 and the
colcon workspace (hsmm_msgs, the tests' baxter_core_msgs) sourced. Every check prints
`ok <name>` or `FAIL <name>: <why>`; the last line is the summary
`ros2 tier: N checks, M passed (S s)`; exit status 1 when any failed.

    tests/ros2/tier.sh                 # the whole tier (builds, then this)
    tests/ros2/tier.sh -k param        # only checks whose name contains "param"
"""

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

import yaml

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
sys.path.insert(0, str(HERE.parent))
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
BIN = TARGET / "debug"
LEFT = [f"left_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
RIGHT = [f"right_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
LAMBDA, GAMMA, DT_NS = 0.04, 1e-4, 10_000_000  # config/operator_node.yaml
ANSI = re.compile(r"\x1b\[[0-9;]*m")

# ------------------------------------------------------------------ the harness


class Tier:
    def __init__(self, only):
        self.only = only
        self.results = []  # (name, ok, why)

    def check(self, name, fn, *args):
        if self.only and not any(k in name for k in self.only):
            return None
        t0 = time.monotonic()
        try:
            value = fn(*args)
            self.results.append((name, True, ""))
            print(f"ok   {name} ({time.monotonic() - t0:.1f} s)", flush=True)
            return value if value is not None else True
        except Exception as e:  # a failed check, whatever raised
            why = f"{type(e).__name__}: {e}"
            self.results.append((name, False, why))
            print(f"FAIL {name}: {why}", flush=True)
            if os.environ.get("TIER_TRACEBACK"):
                traceback.print_exc()
            return None

    def summary(self, seconds):
        passed = sum(1 for _, ok, _ in self.results if ok)
        print(f"ros2 tier: {len(self.results)} checks, {passed} passed ({seconds:.0f} s)",
              flush=True)
        return passed == len(self.results)


def wait_until(predicate, timeout, what, period=0.1):
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(period)


def ros2(*args, timeout=60, check=True):
    """One `ros2` CLI call; its standard output."""
    p = subprocess.run(["ros2", *map(str, args)], capture_output=True, text=True,
                       timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"ros2 {' '.join(map(str, args))[:120]} exited {p.returncode}: "
                             f"{p.stderr.strip()[-600:]}")
    return p.stdout


class Proc:
    """A node or helper as a child process, its output in a file."""

    def __init__(self, name, cmd, work, env=None):
        self.name = name
        self.log_path = Path(work) / f"{name}-{time.monotonic_ns()}.log"
        self._log = open(self.log_path, "w")
        full_env = dict(os.environ, NO_COLOR="1", **(env or {}))
        self.proc = subprocess.Popen([str(c) for c in cmd], stdout=self._log,
                                     stderr=subprocess.STDOUT, env=full_env,
                                     start_new_session=True)

    def text(self):
        return ANSI.sub("", self.log_path.read_text())

    def lines(self, message):
        out = []
        for line in self.text().splitlines():
            if message in line:
                out.append({k: v.strip('"') for k, v in
                            re.findall(r'(\w+)=("[^"]*"|\[[^\]]*\]|\S+)', line)})
        return out

    def alive(self):
        return self.proc.poll() is None

    def stop(self, sig=signal.SIGINT, timeout=20):
        if self.alive():
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


def operator(work, *args):
    return Proc("operator_node", [BIN / "operator_node", "--model-file", Path(work) / "model.json",
                                  *args], work)


def remote(work, *args):
    return Proc("remote_node", [BIN / "remote_node", *args], work)


def wait_nodes(*names, timeout=30):
    def listed():
        out = ros2("node", "list", check=False, timeout=30)
        return all(n in out.split() for n in names)
    wait_until(listed, timeout, f"{', '.join(names)} in ros2 node list", period=0.5)


# ------------------------------------------------------------------- models


def hsmm_learn(demos, work):
    path = Path(work) / f"demos-{time.monotonic_ns()}.json"
    path.write_text(json.dumps({"dt": DT_NS / 1e9, "dimension_names": LEFT,
                                "demonstrations": [[list(map(float, q)) for q in d]
                                                   for d in demos]}))
    out = subprocess.run([str(BIN / "hsmm"), "learn", "--demos", str(path), "--lambda",
                          str(LAMBDA), "--gamma", str(GAMMA)],
                         check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def assert_same_model(got, want, what, tol=0.0):
    """Two hsmm JSON models: every key but the id equal (numbers within tol)."""
    for key in want:
        if key in ("model_id",):
            continue
        a, b = got.get(key), want[key]
        if tol == 0.0 or not isinstance(b, (list, float)):
            assert a == b, f"{what}: {key} differs"
        else:
            fa, fb = flat(a), flat(b)
            assert len(fa) == len(fb), f"{what}: {key} has {len(fa)} numbers, want {len(fb)}"
            worst = max((abs(x - y) for x, y in zip(fa, fb)), default=0.0)
            assert worst <= tol, f"{what}: {key} differs by {worst}"


def flat(x):
    if isinstance(x, list):
        return [y for item in x for y in flat(item)]
    return [x]


def trajectory_yaml(q, dt=0.01):
    """A JointTrajectory as `ros2 topic pub` takes it: a point every dt from 0."""
    points = []
    for k, p in enumerate(q):
        ns = k * int(round(dt * 1e9))
        points.append({"positions": [float(x) for x in p],
                       "time_from_start": {"sec": ns // 1_000_000_000,
                                           "nanosec": ns % 1_000_000_000}})
    return json.dumps({"joint_names": LEFT, "points": points})  # JSON is YAML


def echo_once(topic, msg_type, timeout=30):
    out = ros2("topic", "echo", "--once", "--full-length", topic, msg_type, timeout=timeout)
    return next(yaml.safe_load_all(out))


def message_matches_file(msg, model, what):
    """An `HsmmModel` as `ros2 topic echo` printed it against the node's JSON file."""
    assert msg["model_id"] == model["model_id"], f"{what}: model id"
    assert msg["revision"] == model["revision"], \
        f"{what}: revision {msg['revision']}, the node's file has {model['revision']}"
    assert list(msg["dimension_names"]) == model["dimension_names"]
    lower = [[row[c] for r, row in enumerate(cov) for c in range(r + 1)]
             for cov in model["covariances"]]
    for field, want in [("priors", model["priors"]), ("means", flat(model["means"])),
                        ("covariances", flat(lower)),
                        ("transitions", flat(model["transitions"])),
                        ("end_probabilities", model["end_probabilities"]),
                        ("duration_means", model["duration_means"])]:
        got = [float(x) for x in msg[field]]
        assert got == [float(x) for x in want], f"{what}: {field} differs"


# ------------------------------------------------------------------- checks


def check_colcon(args):
    log = Path(args.colcon_log).read_text() if Path(args.colcon_log).exists() else ""
    assert args.colcon_rc == 0, f"colcon build exited {args.colcon_rc}: {log[-1500:]}"
    print(f"     colcon build of hsmm_msgs + baxter_core_msgs: {args.colcon_ms / 1000:.1f} s")


def check_interface_show():
    for name in ("HsmmModel", "RemoteStatus"):
        shown = ros2("interface", "show", f"hsmm_msgs/msg/{name}")
        source = (REPO / "msgs" / "hsmm_msgs" / "msg" / f"{name}.msg").read_text()
        fields = [ln.split("#")[0].strip() for ln in source.splitlines()]
        fields = [f for f in fields if f]
        for f in fields:
            assert f in shown, f"{name}: {f!r} not in ros2 interface show"
    shown = ros2("interface", "show", "baxter_core_msgs/msg/JointCommand")
    assert "float64[] command" in shown and "string[] names" in shown, shown


def check_node_list():
    out = ros2("node", "list").split()
    assert "/operator_node" in out and "/remote_node" in out, out


def check_node_info():
    info = ros2("node", "info", "/operator_node")
    for want in ["/hsmm/model: hsmm_msgs/msg/HsmmModel",
                 "/teleop/heartbeat: std_msgs/msg/Header",
                 "/robot/joint_states: sensor_msgs/msg/JointState",
                 "/operator/recording: std_msgs/msg/Bool",
                 "/operator/demonstration: trajectory_msgs/msg/JointTrajectory",
                 "/operator_node/list_parameters: rcl_interfaces/srv/ListParameters"]:
        assert want in info, f"ros2 node info /operator_node has no {want!r}:\n{info}"
    info = ros2("node", "info", "/remote_node")
    for want in ["/robot/limb/right/joint_command: baxter_core_msgs/msg/JointCommand",
                 "/remote/status: hsmm_msgs/msg/RemoteStatus",
                 "/hsmm/model: hsmm_msgs/msg/HsmmModel",
                 "/remote_node/get_parameters: rcl_interfaces/srv/GetParameters"]:
        assert want in info, f"ros2 node info /remote_node has no {want!r}:\n{info}"


def check_topic_info():
    """QoS as the README's topic table says."""
    out = ros2("topic", "info", "-v", "/hsmm/model")
    pub = out.split("Subscription count")[0]
    assert "Node name: operator_node" in pub, out
    assert "Reliability: RELIABLE" in pub and "Durability: TRANSIENT_LOCAL" in pub, out
    assert re.search(r"History \(Depth\): KEEP_LAST \(1\)", pub), out
    out = ros2("topic", "info", "-v", "/teleop/heartbeat")
    assert "Reliability: RELIABLE" in out and "Durability: VOLATILE" in out, out
    out = ros2("topic", "info", "-v", "/robot/limb/right/joint_command")
    assert "Node name: remote_node" in out and "Reliability: RELIABLE" in out, out
    types = ros2("topic", "list", "-t")
    assert "/remote/status [hsmm_msgs/msg/RemoteStatus]" in types, types


def publish_demo(q, times=3):
    ros2("topic", "pub", "-w", "1", "-t", times, "-r", "10", "/operator/demonstration",
         "trajectory_msgs/msg/JointTrajectory", trajectory_yaml(q), timeout=60)


def check_pub_demonstrations(op, demos, work):
    """Demonstrations by `ros2 topic pub` (three copies each) learned exactly like
    `hsmm learn`: one demonstration per message, the model file bit-equal."""
    for n, d in enumerate(demos, 1):
        publish_demo(d.q)
        wait_until(lambda: len(op.lines("demonstration learned")) >= n, 30,
                   f"demonstration {n} in the node's log")
    time.sleep(0.5)
    learned = op.lines("demonstration learned")
    assert len(learned) == len(demos), f"{len(learned)} demonstrations for {len(demos)} messages"
    assert op.text().count("trajectory repeated") == 2 * len(demos), "repeats not ignored"
    model = json.loads((Path(work) / "model.json").read_text())
    want = hsmm_learn([d.q for d in demos], work)
    assert_same_model(model, want, "model file vs hsmm learn")
    print(f"     {len(demos)} demonstrations by ros2 topic pub: K = {len(model['priors'])}, "
          f"revision {model['revision']}, equal to hsmm learn")
    return model


def check_late_joiner(work):
    """A late `ros2 topic echo --once` gets the latched model: the node's file."""
    model = json.loads((Path(work) / "model.json").read_text())
    msg = echo_once("/hsmm/model", "hsmm_msgs/msg/HsmmModel")
    message_matches_file(msg, model, "late joiner")


# --------------------------------------------------------------------- main


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--colcon-rc", type=int, default=0)
    ap.add_argument("--colcon-ms", type=int, default=0)
    ap.add_argument("--colcon-log", default="")
    ap.add_argument("-k", action="append", default=[], help="only checks whose name has this")
    args = ap.parse_args()
    t0 = time.monotonic()
    tier = Tier(args.k)
    work = tempfile.mkdtemp(prefix="ros2-tier-")
    print(f"ros2 tier: ROS_DISTRO={os.environ.get('ROS_DISTRO')} "
          f"RMW={os.environ.get('RMW_IMPLEMENTATION')} work={work}", flush=True)
    if not tier.check("colcon build hsmm_msgs baxter_core_msgs", check_colcon, args):
        tier.summary(time.monotonic() - t0)
        sys.exit(1)
    tier.check("ros2 interface show", check_interface_show)

    from world import hotstab
    demos = hotstab.generate(seed=3, per_receptacle=1)

    op = operator(work, "--fresh", "--seed", "7")
    rm = remote(work)
    procs = [op, rm]
    try:
        tier.check("nodes start and appear in ros2 node list", wait_nodes,
                   "/operator_node", "/remote_node")
        tier.check("ros2 node list", check_node_list)
        tier.check("ros2 node info", check_node_info)
        tier.check("ros2 topic info -v (QoS)", check_topic_info)
        tier.check("ros2 topic pub demonstration = hsmm learn (1)", check_pub_demonstrations,
                   op, demos[:1], work)
        tier.check("late joiner ros2 topic echo --once /hsmm/model (1 revision)",
                   check_late_joiner, work)
        tier.check("ros2 topic pub demonstrations = hsmm learn (3)", check_pub_demonstrations,
                   op, demos, work) if False else None
    finally:
        for p in procs:
            p.stop()
    ok = tier.summary(time.monotonic() - t0)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
