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
DT_NS = 10_000_000  # config/operator_node.yaml


def learner_args():
    """The learner parameters of config/operator_node.yaml as `hsmm learn` flags."""
    with open(REPO / "config" / "operator_node.yaml", encoding="utf-8") as f:
        p = yaml.safe_load(f)["operator_node"]["ros__parameters"]
    args = ["--lambda", str(p["lambda"]), "--gamma", str(p["gamma"])]
    rest = p["rest"]
    if rest["enabled"]:
        args += ["--rest-lambda", str(rest["lambda"]),
                 "--rest-enter-speed", str(rest["enter_speed"]),
                 "--rest-leave-speed", str(rest["leave_speed"]),
                 "--rest-time-constant", str(rest["time_constant"])]
        if rest.get("merge", False):
            args.append("--rest-merge")
        if rest.get("progress_beta", 0) > 0:
            args += ["--rest-progress-beta", str(rest["progress_beta"])]
        if rest.get("distinct_visits", False):
            args.append("--rest-distinct-visits")
        args += ["--rest-window", str(rest.get("window", 0)),
                 "--rest-noise-multiple", str(rest.get("noise_multiple", 0))]
    return args


LAMBDA = yaml.safe_load((REPO / "config" / "operator_node.yaml").read_text())[
    "operator_node"]["ros__parameters"]["lambda"]
ANSI = re.compile(r"\x1b\[[0-9;]*m")

# ------------------------------------------------------------------ the harness


class Tier:
    def __init__(self, only):
        self.only = only
        self.results = []  # (name, ok, why)

    def wants(self, name):
        return not self.only or any(k in name for k in self.only)

    def check(self, name, fn, *args, always=False):
        if self.only and not always and not any(k in name for k in self.only):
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
    """Polls `predicate` until it holds; gives up after `timeout` seconds of the
    fair-share clock (tests/world/waiting.py: wall seconds on an idle machine,
    longer on a loaded one, never shorter), or 10 minutes of wall time."""
    from world.waiting import ShareClock
    clock, start = ShareClock(), time.monotonic()
    while True:
        value = predicate()
        if value:
            return value
        if clock.elapsed() > timeout or time.monotonic() - start > 600:
            raise AssertionError(f"timed out after {timeout} s of a fair share of the machine "
                                 f"({time.monotonic() - start:.0f} s wall) waiting for {what}")
        time.sleep(period)


def ros2(*args, timeout=60, check=True):
    """One `ros2` CLI call; its standard output."""
    p = subprocess.run(["ros2", *map(str, args)], capture_output=True, text=True,
                       timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"ros2 {' '.join(map(str, args))[:120]} exited {p.returncode}: "
                             f"{p.stderr.strip()[-600:]}")
    return p.stdout


def param_set(node, name, value):
    """`ros2 param set`: its verdict line (success on stdout, failure on stderr)."""
    p = subprocess.run(["ros2", "param", "set", node, name, value], capture_output=True,
                       text=True, timeout=60)
    lines = [ln for ln in (p.stdout + p.stderr).splitlines()
             if "Set parameter" in ln or "Setting parameter" in ln]
    assert len(lines) == 1, f"ros2 param set {node} {name} {value}: {p.stdout}{p.stderr[-500:]}"
    return lines[0].strip()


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
        """The node's log lines with `message` (tracing's own, not inside a field),
        as dicts of their key=value fields."""
        out = []
        for line in self.text().splitlines():
            if re.search(r": " + re.escape(message) + r"( |$)", line):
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
    out = subprocess.run([str(BIN / "hsmm"), "learn", "--demos", str(path), *learner_args()],
                         check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


def assert_same_model(got, want, what, tol=0.0):
    """Two hsmm JSON models: every key but the id equal (numbers within tol)."""
    for key in want:
        if key in ("model_id",):
            continue
        a, b = got.get(key), want[key]
        numeric = isinstance(b, (list, float)) and all(
            isinstance(x, (int, float)) for x in flat(b))
        if tol == 0.0 or not numeric:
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
                        ("end_probabilities", model["end_probabilities"]),
                        ("duration_means", model["duration_means"])]:
        got = [float(x) for x in msg[field]]
        assert got == [float(x) for x in want], f"{what}: {field} differs"
    # The transitions travel sparse: the non-zero a_ij, row-major.
    want = [(i, j, float(p)) for i, row in enumerate(model["transitions"])
            for j, p in enumerate(row) if p != 0]
    got = [(int(i), int(j), float(p)) for i, j, p in zip(
        msg["transition_from"], msg["transition_to"], msg["transition_probabilities"])]
    assert len(msg["transition_from"]) == len(msg["transition_to"]) \
        == len(msg["transition_probabilities"]), f"{what}: sparse transition lengths"
    assert got == want, f"{what}: transitions differ"


# ------------------------------------------------------------------- checks


def check_colcon(args):
    log = Path(args.colcon_log).read_text() if Path(args.colcon_log).exists() else ""
    assert args.colcon_rc == 0, f"colcon build exited {args.colcon_rc}: {log[-1500:]}"
    finished = re.findall(r"Finished <<< (\S+)", log)
    assert sorted(finished) == ["baxter_core_msgs", "hsmm_msgs", "hsmm_teleop"], \
        f"colcon built {finished}: {log[-1500:]}"
    print(f"     colcon build of the workspace (hsmm_msgs, hsmm_teleop, baxter_core_msgs): "
          f"{args.colcon_ms / 1000:.1f} s")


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
                 "/remote_node/get_parameters: rcl_interfaces/srv/GetParameters"]:
        assert want in info, f"ros2 node info /remote_node has no {want!r}:\n{info}"
    # The model subscription lives on a hidden node of its own (a DDS participant
    # whose event loop may reassemble a multi-megabyte model without delaying
    # control): listed only when hidden nodes are asked for, with no services.
    assert "/_remote_node_models" not in ros2("node", "list"), "hidden node listed"
    assert "/_remote_node_models" in ros2("node", "list", "-a")
    info = ros2("node", "info", "--include-hidden", "/_remote_node_models")
    assert "/hsmm/model: hsmm_msgs/msg/HsmmModel" in info, \
        f"ros2 node info /_remote_node_models has no /hsmm/model:\n{info}"
    servers = info.split("Service Servers:")[1].split("Service Clients:")[0]
    assert not servers.strip(), f"the hidden node offers services:\n{info}"


def check_topic_info():
    """QoS as the topic table of docs/nodes.md says."""
    out = ros2("topic", "info", "-v", "/hsmm/model")
    pub = out.split("Subscription count")[0]
    assert "Node name: operator_node" in pub, out
    assert "Reliability: RELIABLE" in pub and "Durability: TRANSIENT_LOCAL" in pub, out
    assert re.search(r"History \(Depth\): KEEP_LAST \(1\)", pub), out
    for topic in ("/teleop/heartbeat", "/teleop/command"):
        out = ros2("topic", "info", "-v", topic)
        pub, sub = out.split("Subscription count")
        assert "Node name: operator_node" in pub and "Reliability: RELIABLE" in pub \
            and "Durability: VOLATILE" in pub, out
        # the remote reads the freshness streams best-effort (msgs::qos::freshest)
        remote = sub.split("Node name: remote_node")[1].split("Node name:")[0]
        assert "Reliability: BEST_EFFORT" in remote, out
    out = ros2("topic", "info", "-v", "/robot/limb/right/joint_command")
    assert "Node name: remote_node" in out and "Reliability: RELIABLE" in out, out
    types = ros2("topic", "list", "-t")
    assert "/remote/status [hsmm_msgs/msg/RemoteStatus]" in types, types


OUR_NODES = ("operator_node", "remote_node", "_remote_node_models")


def generated_hash(type_name):
    """The RIHS01 hash rosidl generated for `pkg/msg/Type` (or `pkg/srv/X_Request`):
    colcon's build of hsmm_msgs / baxter_core_msgs, or the ROS 2 install's."""
    from ament_index_python.packages import get_package_share_directory
    pkg, kind, name = type_name.split("/")
    base = re.sub(r"_(Request|Response)$", "", name) if kind == "srv" else name
    path = Path(get_package_share_directory(pkg)) / kind / f"{base}.json"
    for h in json.loads(path.read_text())["type_hashes"]:
        if h["type_name"] == type_name:
            return h["hash_string"]
    raise AssertionError(f"{type_name} not in {path}")


def endpoints(node, topic, no_mangle=False):
    return (node.get_publishers_info_by_topic(topic, no_mangle)
            + node.get_subscriptions_info_by_topic(topic, no_mangle))


def check_type_hashes(peer):
    """Every reader and writer of our nodes announces the type hash rosidl generated for
    its type (topics, services' request/reply, parameter services, /rosout), the same
    as rclpy's endpoints of the type built by colcon."""
    node = peer.node
    ours, compared, bad = 0, 0, []
    topics = node.get_topic_names_and_types()
    for topic, _ in topics:
        infos = endpoints(node, topic)
        theirs = {str(i.topic_type): str(i.topic_type_hash) for i in infos
                  if i.node_name not in OUR_NODES}
        for i in infos:
            if i.node_name not in OUR_NODES:
                continue
            ours += 1
            got, want = str(i.topic_type_hash), generated_hash(str(i.topic_type))
            if got != want:
                bad.append(f"{i.node_name} {topic} {i.topic_type}: {got} != {want}")
            if str(i.topic_type) in theirs:
                compared += 1
                if got != theirs[str(i.topic_type)]:
                    bad.append(f"{i.node_name} {topic}: {got} != rclpy's "
                               f"{theirs[str(i.topic_type)]}")
    # Services: their request and reply endpoints, by DDS topic name.
    services = 0
    for name, types in node.get_service_names_and_types():
        owner = name.split("/")[1] if name.count("/") >= 2 else ""
        if owner not in OUR_NODES:
            continue
        srv = types[0]
        for dds, part in ((f"rq{name}Request", "Request"), (f"rr{name}Reply", "Response")):
            infos = [i for i in endpoints(node, dds, True) if i.node_name in OUR_NODES]
            assert infos, f"no endpoint of {dds}"
            for i in infos:
                services += 1
                want = generated_hash(f"{srv}_{part}")
                if str(i.topic_type_hash) != want:
                    bad.append(f"{i.node_name} {dds}: {i.topic_type_hash} != {want}")
    assert not bad, "\n".join(bad)
    assert ours >= 15 and compared >= 2 and services >= 24, (ours, compared, services)
    print(f"     {ours} topic endpoints ({compared} also against rclpy's) and "
          f"{services} service endpoints announce the generated hash")


TYPE_HASH_WARNING = "Failed to parse type hash"


def check_no_type_hash_warnings():
    """The CLI (without the daemon, so the warnings would be its own) discovers our
    endpoints and warns about none of them."""
    calls = [("topic", "list", "-t", "--no-daemon"), ("node", "list", "--no-daemon"),
             ("node", "info", "/operator_node", "--no-daemon"),
             ("node", "info", "/remote_node", "--no-daemon"),
             ("service", "list", "--no-daemon"), ("topic", "info", "-v", "/hsmm/model")]
    for args in calls:
        p = subprocess.run(["ros2", *args], capture_output=True, text=True, timeout=60)
        out = p.stdout + p.stderr
        assert p.returncode == 0, (args, out[-600:])
        assert TYPE_HASH_WARNING not in out, (args, [
            ln for ln in out.splitlines() if TYPE_HASH_WARNING in ln][:3])
        # The call did see our nodes (so it would have warned).
        assert re.search(r"operator_node|remote_node|/hsmm/model", out), (args, out[-600:])


def publish_demo(q, times=3):
    # -w waits for the match on the CLI's side only; --keep-alive keeps its writer
    # for the repairs a node that matched it later asks for (the default 0.1 s
    # can end before, under load)
    ros2("topic", "pub", "-w", "1", "--keep-alive", "3", "-t", times, "-r", "10",
         "/operator/demonstration", "trajectory_msgs/msg/JointTrajectory", trajectory_yaml(q),
         timeout=60)


def check_pub_demonstrations(op, demos, work, already=0):
    """Demonstrations by `ros2 topic pub` (three copies each) learned exactly like
    `hsmm learn`: one demonstration per message, the model file bit-equal. The first
    `already` of `demos` were published before."""
    for n, d in enumerate(demos, 1):
        if n <= already:
            continue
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


def check_markers(peer, op, demos, work):
    """An rclpy subscriber (latched QoS) receives `/hsmm/markers` of the model in the
    file: one ellipsoid per state at the forward kinematics of its mean (the tests'
    own Python FK, `world.kinematics`, 1e-9 m), in frame `base`, and its labels."""
    from world import kinematics
    path = Path(work) / "model.json"
    if not path.exists():  # run alone (-k markers): learn one demonstration first
        publish_demo(demos[0].q)
        wait_until(lambda: op.lines("demonstration learned"), 30, "a demonstration")
        wait_until(path.exists, 10, "the model file")
    time.sleep(0.5)
    model = json.loads(path.read_text())
    k = len(model["priors"])

    def states(a):
        return [m for m in a.markers if m.ns == "hsmm/states"]

    wait_until(lambda: any(len(states(a)) == k for a in peer.markers()), 30,
               f"a MarkerArray with {k} ellipsoids")
    a = [a for a in peer.markers() if len(states(a)) == k][-1]
    for m in states(a):
        assert m.header.frame_id == "base" and m.type == 2, m
        q = model["means"][m.id]
        want = kinematics.fk(q, "left")
        got = (m.pose.position.x, m.pose.position.y, m.pose.position.z)
        err = max(abs(g - w) for g, w in zip(got, want))
        assert err < 1e-9, (m.id, got, want)
        assert min(m.scale.x, m.scale.y, m.scale.z) > 0, m.scale
    labels = [m for m in a.markers if m.ns == "hsmm/labels"]
    assert len(labels) == k and all(m.text.startswith(f"{m.id} ") for m in labels), labels
    arrows = [m for m in a.markers if m.ns == "hsmm/transitions"]
    print(f"     /hsmm/markers by rclpy: {k} ellipsoids at FK(mean), {len(arrows)} arrows, "
          f"{len(a.markers)} markers")


def check_late_joiner(work):
    """A late `ros2 topic echo --once` gets the latched model: the node's file."""
    model = json.loads((Path(work) / "model.json").read_text())
    msg = echo_once("/hsmm/model", "hsmm_msgs/msg/HsmmModel")
    message_matches_file(msg, model, "late joiner")


def check_param_list_get_describe():
    names = ros2("param", "list", "/operator_node").split()
    for want in ["lambda", "model_publish_rate", "segmentation.enabled", "topics.model",
                 "use_sim_time"]:
        assert want in names, f"ros2 param list /operator_node has no {want}: {names}"
    assert "heartbeat_timeout" in ros2("param", "list", "/remote_node").split()
    got = ros2("param", "get", "/operator_node", "lambda").strip()
    assert got == f"Double value is: {LAMBDA}", got
    got = ros2("param", "get", "/operator_node", "joints").strip()
    assert got.startswith("String values are: ") and "left_w2" in got, got
    got = ros2("param", "get", "/operator_node", "segmentation.enabled").strip()
    assert got == "Boolean value is: False", got  # motion segmentation: chosen, off by default
    d = ros2("param", "describe", "/operator_node", "model_publish_rate", "lambda")
    blocks = d.split("Parameter name:")[1:]
    assert "Read only: true" not in blocks[0] and "Type: double" in blocks[0], d
    assert "dynamic" in blocks[0], d
    assert "Read only: true" in blocks[1], d


def param_get(node, name):
    return ros2("param", "get", node, name).strip()


def check_param_set():
    """Dynamic: applied; read-only or invalid: refused with a reason, unchanged."""
    out = param_set("/operator_node", "model_publish_rate", "5.0")
    assert out == "Set parameter successful", out
    assert param_get("/operator_node", "model_publish_rate") == "Double value is: 5.0"
    out = param_set("/operator_node", "lambda", "0.1")
    assert out.startswith("Setting parameter failed") and "read-only" in out, out
    assert param_get("/operator_node", "lambda") == f"Double value is: {LAMBDA}"
    out = param_set("/operator_node", "model_publish_rate", "-1.0")
    assert out.startswith("Setting parameter failed") and "model_publish_rate" in out, out
    assert param_get("/operator_node", "model_publish_rate") == "Double value is: 5.0"
    out = param_set("/operator_node", "model_publish_rate", "3")
    assert out.startswith("Setting parameter failed") and "integer" in out, out
    out = param_set("/remote_node", "heartbeat_timeout", "0.8")
    assert out == "Set parameter successful", out
    out = param_set("/remote_node", "command_mode", "velocity")
    assert "read-only" in out, out
    assert param_get("/remote_node", "command_mode") == "String value is: position"


def check_param_dump_round_trip(work, procs):
    """`ros2 param dump` → file → restart with --params-file: the same values."""
    dump = ros2("param", "dump", "/remote_node")
    before = yaml.safe_load(dump)["/remote_node"]["ros__parameters"]
    assert before["heartbeat_timeout"] == 0.8, before
    path = Path(work) / "remote_dump.yaml"
    path.write_text(dump)
    old = procs["remote"]
    assert old.stop() == 0, f"remote_node exited {old.proc.returncode}"
    wait_until(lambda: "/remote_node" not in ros2("node", "list", "--no-daemon").split(), 30,
               "the old remote_node to leave")
    procs["remote"] = remote(work, "--ros-args", "--params-file", path, "--log-level", "debug")
    wait_nodes("/remote_node")
    after = yaml.safe_load(ros2("param", "dump", "/remote_node"))["/remote_node"]["ros__parameters"]
    assert after == before, {k: (before.get(k), after.get(k)) for k in after
                             if before.get(k) != after.get(k)}


def check_param_order(work):
    """--params-file and -p in command-line order, the later winning (as rcl)."""
    f = Path(work) / "lambda.yaml"
    f.write_text("operator_node:\n  ros__parameters:\n    lambda: 0.25\n")
    def printed(*ros_args):
        out = subprocess.run([BIN / "operator_node", "--print-parameters", "--ros-args",
                              *map(str, ros_args)], capture_output=True, text=True, check=True)
        return yaml.safe_load(out.stdout)["operator_node"]["ros__parameters"]["lambda"]
    assert printed("-p", "lambda:=0.3", "--params-file", f) == 0.25
    assert printed("--params-file", f, "-p", "lambda:=0.3") == 0.3


def service_call(name, srv="std_srvs/srv/Trigger", request="{}"):
    out = ros2("service", "call", name, srv, request, timeout=60)
    m = re.search(r"success=(True|False), message='([^']*)'", out)
    assert m, f"ros2 service call {name}: {out}"
    return m.group(1) == "True", m.group(2)


def status_mode():
    return int(echo_once("/remote/status", "hsmm_msgs/msg/RemoteStatus")["mode"])


def check_operator_services(op, work):
    ok, msg = service_call("/operator_node/save")
    model = json.loads((Path(work) / "model.json").read_text())
    assert ok and f"saved revision {model['revision']}" in msg, msg
    ok, msg = service_call("/operator_node/stop_recording")
    assert ok, msg


def check_remote_hold_release():
    ok, msg = service_call("/remote_node/hold")
    assert ok and "holding" in msg, msg
    wait_until(lambda: status_mode() == 3, 10, "MODE_HOLD in /remote/status")
    ok, msg = service_call("/remote_node/release")
    assert ok, msg
    # The operator's heartbeat is alive: back to teleop after resume_delay.
    wait_until(lambda: status_mode() == 1, 15, "MODE_TELEOP after release")
    ok, msg = service_call("/remote_node/release")
    assert not ok and "not held" in msg, msg


def check_reset(op, work):
    old = json.loads((Path(work) / "model.json").read_text())
    ok, msg = service_call("/operator_node/reset")
    assert ok and "new model" in msg, msg
    kept = list(Path(work).glob("model.json.prev-*"))
    assert len(kept) == 1, kept
    assert json.loads(kept[0].read_text())["revision"] == old["revision"]
    assert not (Path(work) / "model.json").exists()


def check_rosout(peer):
    logs = peer.rosout()
    ops = [m for m in logs if m.name == "operator_node"]
    assert any("operator_node running" in m.msg and m.level == 20 for m in ops), \
        [m.msg for m in ops][:10]
    assert any("demonstration learned" in m.msg for m in ops)
    assert any(m.name == "remote_node" and m.level == 10 for m in logs), \
        "no debug line of remote_node (started with --log-level debug)"
    assert not any(m.name == "operator_node" and m.level == 10 for m in logs), \
        "debug lines of operator_node at the default level"


def check_remaps(work):
    """-r __node:= / __ns:= / topic remaps: a second operator under another name."""
    other = Path(work) / "other"
    other.mkdir()
    p = operator(other, "--fresh", "--ros-args", "-r", "__node:=op2", "-r", "__ns:=/lab",
                 "-r", "/hsmm/model:=/lab/model", "-p", "use_sim_time:=false")
    try:
        wait_nodes("/lab/op2")
        out = ros2("topic", "info", "/lab/model")
        assert "Publisher count: 1" in out, out
        assert param_get("/lab/op2", "topics.model") == "String value is: /lab/model"
        pubs = ros2("topic", "info", "/hsmm/model")
        assert "Publisher count: 1" in pubs, pubs  # only the first operator
    finally:
        assert p.stop() == 0, p.text()[-1500:]


class Peer:
    """An rclpy node in this process: /rosout and /remote/status readers, left-arm
    commands for the simulator."""

    def __init__(self):
        import threading
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
        from rcl_interfaces.msg import Log
        from hsmm_msgs.msg import RemoteStatus
        from baxter_core_msgs.msg import JointCommand
        # The tests' Cyclone DDS Python simulator (launch with_sim:=true) announces no
        # type hash: keep this process's output readable. Our nodes' hashes are
        # checked through the CLI (check_no_type_hash_warnings).
        rclpy.init(args=["--ros-args", "--log-level", "rmw_cyclonedds_cpp:=error"])
        self.rclpy = rclpy
        self.node = rclpy.create_node("tier_peer")
        self.lock = threading.Lock()
        self.logs, self.statuses = [], []
        latched = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.VOLATILE)
        self.node.create_subscription(Log, "/rosout", self._log, latched)
        self.node.create_subscription(RemoteStatus, "/remote/status", self._status, reliable)
        from visualization_msgs.msg import MarkerArray
        self.marker_arrays = []
        latest = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.node.create_subscription(MarkerArray, "/hsmm/markers", self._markers, latest)
        self.left = self.node.create_publisher(JointCommand, "/robot/limb/left/joint_command",
                                               reliable)
        self.JointCommand = JointCommand
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def _log(self, m):
        with self.lock:
            self.logs.append(m)

    def _status(self, m):
        with self.lock:
            self.statuses.append((time.monotonic(), m))

    def _markers(self, m):
        with self.lock:
            self.marker_arrays.append(m)

    def markers(self):
        with self.lock:
            return list(self.marker_arrays)

    def rosout(self):
        with self.lock:
            return list(self.logs)

    def status_since(self, t):
        with self.lock:
            return [m for at, m in self.statuses if at >= t]

    def state_left(self, q):
        """The operator arm's joint state, as a Baxter would publish it (for an
        operator_node without a simulator)."""
        if not hasattr(self, "left_states"):
            from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
            from sensor_msgs.msg import JointState
            reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                                  durability=DurabilityPolicy.VOLATILE)
            self.JointState = JointState
            self.left_states = self.node.create_publisher(JointState, "/robot/joint_states",
                                                          reliable)
        m = self.JointState()
        m.header.stamp = self.node.get_clock().now().to_msg()
        m.name = LEFT
        m.position = [float(x) for x in q]
        self.left_states.publish(m)

    def command_left(self, q):
        m = self.JointCommand()
        m.mode = 1
        m.names = LEFT
        m.command = [float(x) for x in q]
        self.left.publish(m)

    def close(self):
        self.executor.shutdown()
        self.thread.join(timeout=5)
        self.node.destroy_node()
        self.rclpy.try_shutdown()


# ---------------------------------------------------- the demo story, rclpy sim


def resample(times, values, first_ns, samples):
    """operator_node's rule at its dt (`world.resample`)."""
    from world.resample import resample as grid
    return grid(times, values, first_ns, samples, DT_NS)


def sim_record(path):
    rows = [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]
    return rows


def play(peer, q, rate=100.0):
    """The operator's hand: left-arm position commands at `rate`, one per sample."""
    period = 1.0 / rate
    t = time.monotonic()
    for p in q:
        peer.command_left(p)
        t += period
        time.sleep(max(0.0, t - time.monotonic()))


def move_to(peer, q, seconds=1.5):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        peer.command_left(q)
        time.sleep(0.02)


def gate(on, how):
    if how == "topic":
        ros2("topic", "pub", "-w", "1", "-t", "3", "-r", "10", "/operator/recording",
             "std_msgs/msg/Bool", "{data: %s}" % ("true" if on else "false"))
    else:
        ok, msg = service_call("/operator_node/" + ("start_recording" if on else "stop_recording"))
        assert ok, msg


def check_story_learning(story, demos):
    """Kinesthetic demonstrations into the rclpy simulator's left arm, delimited by
    the recording gate (`ros2 topic pub std_msgs/Bool`, then the Trigger services):
    learned exactly like `hsmm learn` on the simulator's joint states."""
    peer, op, work = story["peer"], story["op"], story["work"]
    for n, (d, how) in enumerate(zip(demos, ["topic", "service", "topic"]), 1):
        move_to(peer, d.q[0])
        gate(True, how)
        play(peer, d.q)
        time.sleep(0.3)
        gate(False, how)
        wait_until(lambda: len(op.lines("demonstration learned")) >= n, 20,
                   f"demonstration {n} in the node's log")
    learned = op.lines("demonstration learned")
    assert len(learned) == len(demos), learned
    assert all(d["source"] == "gate" for d in learned), learned
    rows = sim_record(story["record"])
    times = [r["stamp_ns"] for r in rows]
    values = [r["left"] for r in rows]
    samples = [resample(times, values, int(d["first_ns"]), int(d["samples"])) for d in learned]
    want = hsmm_learn(samples, work)
    got = json.loads((Path(work) / "model.json").read_text())
    assert_same_model(got, want, "gate demonstrations vs hsmm learn", tol=1e-9)
    story["model"] = got
    print(f"     {len(demos)} gate demonstrations: K = {len(got['priors'])}, "
          f"revision {got['revision']}, equal to hsmm learn (1e-9)")


def check_story_link_drop(story, demo, drop_at=0.8):
    """Teleoperate a new motion, the right arm following the mirrored left arm;
    the operator's console has declared the goal (`ros2 topic pub /operator/goal`,
    the end state nearest the motion's receptacle), which operator_node sends on
    as the intent in its heartbeat; the operator dies at 80 % of the reach:
    remote_node finishes autonomously at that goal and holds at the receptacle."""
    import numpy as np
    from world import kinematics as kin
    peer, op = story["peer"], story["op"]
    wait_until(lambda: any(m.revision == story["model"]["revision"]
                           for m in peer.status_since(0)), 20, "the remote to use the model")
    model = story["model"]
    end_tip = kin.fk(np.array(demo.q[-1]), "left")
    ends = [g for g, tau in enumerate(model["end_probabilities"]) if tau > 0]
    goal = min(ends, key=lambda g: float(np.linalg.norm(
        kin.fk(np.array(model["means"][g]), "left") - end_tip)))
    ros2("topic", "pub", "-w", "1", "--keep-alive", "3", "-t", "3", "-r", "10", "/operator/goal",
         "std_msgs/msg/Int32", "{data: %d}" % goal)
    wait_until(lambda: "operator goal declared" in op.text(), 10, "the operator to take the goal")
    move_to(peer, demo.q[0], seconds=2.0)
    t0 = time.monotonic()
    play(peer, demo.q[: int(len(demo.q) * drop_at)])
    modes = [m.mode for m in peer.status_since(t0)]
    assert 1 in modes and 2 not in modes, f"not in teleop while teleoperated: {set(modes)}"
    op.stop(signal.SIGKILL)  # the link fails: no heartbeat, no teleop command
    t_drop = time.monotonic()
    wait_until(lambda: any(m.mode == 2 for m in peer.status_since(t_drop)), 5,
               "MODE_AUTONOMOUS after the heartbeat stopped")
    wait_until(lambda: any(m.mode == 3 for m in peer.status_since(t_drop)), 40,
               "MODE_HOLD: the autonomous motion settled")
    reasons = [m.reason for m in peer.status_since(t_drop) if m.mode in (2, 3)]
    assert any("operator's intent" in r for r in reasons), reasons[-3:]
    right = np.array(sim_record(story["record"])[-1]["right"])
    target = kin.fk(kin.mirror(np.array(demo.q[-1])), "right")
    tip = kin.fk(right, "right")
    miss = float(np.linalg.norm(np.asarray(tip)[:3] - np.asarray(target)[:3]))
    print(f"     link dropped at {drop_at:.0%} of the reach: right gripper tip "
          f"{miss * 100:.2f} cm from the mirrored end of the operator's motion")
    assert miss < 0.02, f"{miss * 100:.2f} cm off"


# Warnings about the machine, not the input: a control tick more than five
# periods late (the scheduler; the switch's plan is made off the loop:
# docs/hostile-input.md). Printed, not failed.
MACHINE_WARNINGS = ("control tick late",)


def check_clean_logs(*procs):
    """No WARN or ERROR line in a run without bad input (but a late tick)."""
    for p in procs:
        bad = [ln for ln in p.text().splitlines() if " WARN " in ln or " ERROR " in ln]
        late = [ln for ln in bad if any(w in ln for w in MACHINE_WARNINGS)]
        for ln in late:
            print(f"     ({p.name}, the machine: {ln[-90:]})")
        bad = [ln for ln in bad if ln not in late]
        assert not bad, f"{p.name}: {bad[:5]}"


def story(tier, work):
    from world import hotstab
    demos = hotstab.generate(seed=5, per_receptacle=1)
    new = hotstab.generate(seed=11, per_receptacle=1)[0]
    swork = Path(work) / "story"
    swork.mkdir()
    record = swork / "sim.jsonl"
    sim = Proc("baxter_sim", ["python3", HERE / "baxter_sim.py", "--record", record], swork)
    op = operator(swork, "--fresh", "--ros-args", "-p", "segmentation.enabled:=false")
    rm = remote(swork, "--ros-args", "-p", "generation:=deterministic")
    peer = tier.peer
    st = {"peer": peer, "op": op, "work": swork, "record": record}
    try:
        tier.check("story: simulator and nodes up", wait_nodes, "/baxter_sim", "/operator_node",
                   "/remote_node")
        tier.check("story: gate demonstrations (ros2 topic pub Bool, services) = hsmm learn",
                   check_story_learning, st, demos)
        if "model" in st:
            tier.check("story: link drop at 80 %, remote finishes at the receptacle",
                       check_story_link_drop, st, new)
    finally:
        rm.stop()
        sim.stop()
        op.stop()
    tier.check("story: no WARN or ERROR in the nodes' logs", check_clean_logs, op, rm)


# ------------------------------------------- ros2_control arms (command_interface)

# The ros2_control simulator's arm: the model's s0 … w2 under names of its own, the
# controller's `joints` in another order, /joint_states in a third with an extra
# (gripper) joint.
RC_JOINTS = [f"a{i}" for i in range(1, 8)]
RC_CONTROLLER = {"forward_position": ["a4", "a1", "a7", "a2", "a6", "a3", "a5"],
                 "joint_trajectory": list(reversed(RC_JOINTS))}
RC_HARDWARE = ["a7", "gripper", "a3", "a1", "a5", "a2", "a6", "a4"]
RC_TOPIC = {"forward_position": "/forward_position_controller/commands",
            "joint_trajectory": "/joint_trajectory_controller/joint_trajectory"}


def ros2_control_remote(work, kind, goal, *extra):
    return remote(work, "--ros-args", "-p", f"command_interface:={kind}",
                  "-p", f"joint_names:=[{', '.join(RC_JOINTS)}]",
                  "-p", f"controller_joints:=[{', '.join(RC_CONTROLLER[kind])}]",
                  "-p", "topics.joint_states:=/joint_states",
                  "-p", f"topics.joint_command:={RC_TOPIC[kind]}",
                  "-p", f"goal:={goal}", "-p", "generation:=deterministic", *extra)


def check_ros2_control(peer, work, kind, shared, drop_at=0.7):
    """remote_node with `command_interface: <kind>` drives the rclpy ros2_control
    simulator (its joint names, the controller's joint order another than the
    model's, /joint_states in a third order with an extra joint): teleop through
    operator_node (the operator's hand published as its joint states), the
    operator killed at 70 % of the reach, the remote finishes at the explicit goal
    (`-p goal:=`): the settled tip within 1 cm of the goal state's mirrored mean."""
    import numpy as np
    from world import hotstab
    from world import kinematics as kin
    if "model" not in shared:
        shared["model"] = hsmm_learn([d.q for d in hotstab.generate(seed=5, per_receptacle=1)],
                                     work)
    model = shared["model"]
    demo = hotstab.generate(seed=11, per_receptacle=1)[0]
    end_tip = kin.fk(np.array(demo.q[-1]), "left")
    ends = [g for g, tau in enumerate(model["end_probabilities"]) if tau > 0]
    goal = min(ends, key=lambda g: float(np.linalg.norm(
        kin.fk(np.array(model["means"][g]), "left") - end_tip)))
    rwork = Path(work) / f"ros2_control-{kind}"
    rwork.mkdir()
    (rwork / "model.json").write_text(json.dumps(model))
    record = rwork / "sim.jsonl"
    sim = Proc("ros2_control_sim", ["python3", HERE / "ros2_control_sim.py", "--controller", kind,
                                    "--joints", ",".join(RC_JOINTS),
                                    "--controller-joints", ",".join(RC_CONTROLLER[kind]),
                                    "--hardware-joints", ",".join(RC_HARDWARE),
                                    "--record", record], rwork)
    # The model file resumed and published at start; the heartbeat beats from
    # the start (no arm publishes before the hand moves).
    op = operator(rwork, "--ros-args", "-p", "segmentation.enabled:=false",
                  "-p", "heartbeat_input_timeout:=0.0")
    rm = ros2_control_remote(rwork, kind, goal)
    procs = [rm, op, sim]
    try:
        wait_nodes("/ros2_control_sim", "/operator_node", "/remote_node")
        wait_until(lambda: any(m.revision == model["revision"] and m.mode == 1
                               for m in peer.status_since(0) if m.model_id == model["model_id"]),
                   30, "the remote in teleop with the model")
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            peer.state_left(demo.q[0])
            time.sleep(0.02)
        t0 = time.monotonic()
        cut = int(len(demo.q) * drop_at)
        period, t = 0.01, time.monotonic()
        for q in demo.q[:cut]:
            peer.state_left(q)
            t += period
            time.sleep(max(0.0, t - time.monotonic()))
        modes = {m.mode for m in peer.status_since(t0)}
        assert 1 in modes and 2 not in modes, f"not in teleop while teleoperated: {modes}"
        # Teleop went through the controller's joint order: the arm is near the
        # mirrored operator (a wrong order sends values to other joints).
        time.sleep(0.3)
        arm = np.array(sim_record(record)[-1]["arm"])
        gap = float(np.linalg.norm(kin.fk(arm, "right")[:3]
                                   - kin.fk(kin.mirror(np.array(demo.q[cut - 1])), "right")[:3]))
        op.stop(signal.SIGKILL)
        t_drop = time.monotonic()
        assert gap < 0.05, f"teleop: the tip {gap * 100:.1f} cm from the mirrored operator"
        wait_until(lambda: any(m.mode == 2 for m in peer.status_since(t_drop)), 10,
                   "MODE_AUTONOMOUS after the heartbeat stopped")
        wait_until(lambda: any(m.mode == 3 for m in peer.status_since(t_drop)), 60,
                   "MODE_HOLD: the autonomous motion settled")
        time.sleep(0.5)
        rows = sim_record(record)
        arm = np.array(rows[-1]["arm"])
        tip = kin.fk(arm, "right")[:3]
        want = kin.fk(kin.mirror(np.array(model["means"][goal])), "right")[:3]
        miss = float(np.linalg.norm(tip - want))
        to_end = float(np.linalg.norm(tip - kin.fk(kin.mirror(np.array(demo.q[-1])), "right")[:3]))
        print(f"     {kind}: teleop gap at the drop {gap * 100:.2f} cm; settled tip "
              f"{miss * 100:.2f} cm from goal state {goal}'s mirrored mean "
              f"({to_end * 100:.2f} cm from the mirrored end of the operator's motion); "
              f"commands refused by the controller: {rows[-1]['refused']}")
        assert rows[-1]["refused"] == 0, f"the controller refused {rows[-1]['refused']} commands"
        assert miss < 0.01, f"{miss * 100:.2f} cm from the goal"
        assert "ignored a joint state" not in rm.text(), rm.text()[-1500:]
        if kind == "forward_position":
            # Joint states without one of the arm's joints: the warning names it.
            bad = remote(rwork, "--ros-args", "-r", "__node:=remote_missing",
                         "-p", "command_interface:=forward_position",
                         "-p", f"joint_names:=[{', '.join(RC_JOINTS[:6])}, wrist]",
                         "-p", "topics.joint_states:=/joint_states",
                         "-p", "topics.joint_command:=/unused/commands",
                         "-p", "topics.status:=/remote_missing/status")
            procs.append(bad)
            wait_until(lambda: "joint wrist is missing (the message names 8 joints)"
                       in bad.text(), 30, "the missing-joint warning")
    finally:
        for p in procs:
            p.stop()


def ros2_control(tier, work):
    names = {kind: f"ros2_control: remote drives a {kind} controller sim through a "
             "heartbeat drop (1 cm)" for kind in RC_TOPIC}
    if not any(tier.wants(n) for n in names.values()):
        return
    shared = {}
    for kind, name in names.items():
        tier.check(name, check_ros2_control, tier.peer, work, kind, shared)


# ------------------------------------------------- the hsmm_teleop ROS 2 package


def pkg_prefix():
    return Path(ros2("pkg", "prefix", "hsmm_teleop").strip())


def check_pkg_prefix():
    """`ros2 pkg prefix hsmm_teleop` is the colcon install; its executables, launch
    file and config are where ROS 2 users look for them."""
    prefix = pkg_prefix()
    assert prefix == REPO / "target" / "ros2_ws" / "install" / "hsmm_teleop", prefix
    exes = ros2("pkg", "executables", "hsmm_teleop").split()
    assert exes == ["hsmm_teleop", "hsmm", "hsmm_teleop", "operator_node", "hsmm_teleop",
                    "remote_node"], exes
    share = prefix / "share" / "hsmm_teleop"
    for f in ("launch/teleop.launch.py", "config/operator_node.yaml",
              "config/remote_node.yaml", "package.xml"):
        assert (share / f).is_file(), f"{share / f} not installed"
    for name in ("operator_node", "remote_node"):
        assert (share / "config" / f"{name}.yaml").read_text() == \
            (REPO / "config" / f"{name}.yaml").read_text(), f"{name}.yaml differs"
    print(f"     ros2 pkg prefix hsmm_teleop: {prefix}")


def stop_group(p, sig=signal.SIGINT, timeout=20):
    """Stops a `ros2 run`/`ros2 launch` and what it started (its process group)."""
    if p.alive():
        try:
            os.killpg(p.proc.pid, sig)
            p.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.proc.pid, signal.SIGKILL)
            p.proc.wait()
        except ProcessLookupError:
            pass
    p._log.close()
    return p.proc.returncode


def reaches_teleop(peer, t0, what, timeout=30):
    wait_until(lambda: any(m.mode == 1 for m in peer.status_since(t0)), timeout,
               f"/remote/status MODE_TELEOP ({what})")


def check_ros2_run(peer, work):
    """`ros2 run hsmm_teleop operator_node --ros-args …` and `ros2 run hsmm_teleop
    remote_node`: both up, the remote in teleop on the operator's heartbeat."""
    rwork = Path(work) / "ros2_run"
    rwork.mkdir()
    t0 = time.monotonic()
    op = Proc("ros2_run_operator", ["ros2", "run", "hsmm_teleop", "operator_node", "--ros-args",
                                    "-p", f"model_file:={rwork / 'model.json'}",
                                    "-p", "heartbeat_input_timeout:=0.0"], rwork)
    rm = Proc("ros2_run_remote", ["ros2", "run", "hsmm_teleop", "remote_node", "--ros-args",
                                  "-p", "heartbeat_timeout:=0.7"], rwork)
    try:
        wait_nodes("/operator_node", "/remote_node")
        reaches_teleop(peer, t0, "ros2 run")
        assert param_get("/remote_node", "heartbeat_timeout") == "Double value is: 0.7"
    finally:
        codes = [stop_group(p) for p in (rm, op)]
    assert codes == [0, 0], f"exit codes {codes}: {op.text()[-800:]}{rm.text()[-800:]}"


def check_pkg_launch(peer, work):
    """`ros2 launch hsmm_teleop teleop.launch.py`: its defaults are the package's
    (binaries in lib/hsmm_teleop, parameter files in share/hsmm_teleop/config),
    both nodes up with them, the remote in teleop; Ctrl-C stops both cleanly."""
    prefix = pkg_prefix()
    shown = ros2("launch", "hsmm_teleop", "teleop.launch.py", "--show-args")
    share = prefix / "share" / "hsmm_teleop"
    for want in (f"(default: '{share / 'config' / 'remote_node.yaml'}')",
                 f"(default: '{share / 'config' / 'operator_node.yaml'}')",
                 f"(default: '{prefix / 'lib' / 'hsmm_teleop'}')"):
        assert want in shown, f"{want} not in:\n{shown}"
    lwork = Path(work) / "pkg_launch"
    lwork.mkdir()
    params = yaml.safe_load((share / "config" / "operator_node.yaml").read_text())
    p = params["operator_node"]["ros__parameters"]
    p["model_file"] = str(lwork / "model.json")
    p["heartbeat_input_timeout"] = 0.0
    (lwork / "operator.yaml").write_text(yaml.safe_dump(params))
    t0 = time.monotonic()
    launch = Proc("pkg_launch", ["ros2", "launch", "hsmm_teleop", "teleop.launch.py",
                                 f"operator_params:={lwork / 'operator.yaml'}"], lwork)
    try:
        wait_nodes("/operator_node", "/remote_node")
        reaches_teleop(peer, t0, "ros2 launch hsmm_teleop")
        # The remote's parameter file is the package's (its default).
        assert param_get("/remote_node", "command_interface") == "String value is: baxter"
    finally:
        rc = stop_group(launch)
    text = launch.text()
    assert rc == 0, f"ros2 launch exited {rc}: {text[-1500:]}"
    for name in ("operator_node", "remote_node"):
        assert re.search(rf"\[{name}-\d+\]: process has finished cleanly", text), \
            f"{name} did not finish cleanly:\n{text[-1500:]}"


def package(tier, work):
    tier.check("hsmm_teleop package: ros2 pkg prefix, executables, share", check_pkg_prefix)
    tier.check("hsmm_teleop package: ros2 run operator_node --ros-args … and remote_node "
               "reach teleop", check_ros2_run, tier.peer, work)
    tier.check("hsmm_teleop package: ros2 launch hsmm_teleop teleop.launch.py reaches teleop "
               "(Ctrl-C)", check_pkg_launch, tier.peer, work)


# ------------------------------------------------------------------ ros2 launch


def publisher_count(topic):
    """`ros2 topic info TOPIC`'s publisher count (0 when it names none)."""
    found = re.search(r"Publisher count: (\d+)", ros2("topic", "info", topic, check=False))
    return int(found.group(1)) if found else 0


def check_launch(work):
    """`ros2 launch launch_scripts/hsmm_teleop.launch.py`: both nodes, parameter
    files, log_level; Ctrl-C stops everything."""
    lwork = Path(work) / "launch"
    lwork.mkdir()
    params = yaml.safe_load((REPO / "config" / "operator_node.yaml").read_text())
    params["operator_node"]["ros__parameters"]["model_file"] = str(lwork / "model.json")
    params["operator_node"]["ros__parameters"]["model_publish_rate"] = 4.0
    op_params = lwork / "operator.yaml"
    op_params.write_text(yaml.safe_dump(params))
    # with_sim:=true starts the Cyclone world's simulator (tests/setup_world.sh made
    # its venv before this tier in tests/run.sh).
    with_sim = (REPO / ".venv" / "bin" / "python").exists()
    # The tier's own rclpy peer may publish /robot/joint_states already (an
    # earlier check made it play the operator's arm): the simulator is one more.
    before = publisher_count("/robot/joint_states")
    launch = Proc("launch", ["ros2", "launch", REPO / "launch_scripts" / "hsmm_teleop.launch.py",
                             f"bin_dir:={BIN}", f"operator_params:={op_params}",
                             "log_level:=debug", f"with_sim:={str(with_sim).lower()}"], lwork)
    try:
        wait_nodes("/operator_node", "/remote_node")
        if with_sim:
            # 60 s of a fair share: at load 10-16 the CLI's graph did not show the
            # Python simulator within 20 s wall once (it had published for 19 s).
            wait_until(lambda: publisher_count("/robot/joint_states") > before,
                       60, f"the launched simulator's /robot/joint_states (beside {before} "
                       "publisher(s) of before)")
        assert param_get("/operator_node", "model_publish_rate") == "Double value is: 4.0"
        assert param_get("/operator_node", "model_file") == f"String value is: {lwork / 'model.json'}"
        t = time.monotonic()
        launch.proc.send_signal(signal.SIGINT)
        rc = launch.proc.wait(30)
        took = time.monotonic() - t
        assert rc == 0, f"ros2 launch exited {rc}: {launch.text()[-1500:]}"
        text = launch.text()
        assert "DEBUG" in text, "log_level:=debug did not reach the nodes"
        for name in ("operator_node", "remote_node"):
            assert re.search(rf"\[{name}-\d+\]: process has finished cleanly", text), \
                f"{name} did not finish cleanly:\n{text[-1500:]}"
        print(f"     ros2 launch (with_sim:={str(with_sim).lower()}) stopped by Ctrl-C "
              f"in {took:.1f} s")
    finally:
        launch.stop()


def check_launch_sim_needs_venv(work):
    """with_sim:=true without the venv stops with a line saying what to run."""
    import shutil
    fake = Path(work) / "fake_repo"
    (fake / "launch_scripts").mkdir(parents=True)
    (fake / "ros2" / "hsmm_teleop" / "launch").mkdir(parents=True)
    shutil.copy(REPO / "launch_scripts" / "hsmm_teleop.launch.py", fake / "launch_scripts")
    shutil.copy(REPO / "ros2" / "hsmm_teleop" / "launch" / "teleop.launch.py",
                fake / "ros2" / "hsmm_teleop" / "launch")
    p = subprocess.run(["ros2", "launch", fake / "launch_scripts" / "hsmm_teleop.launch.py",
                        f"bin_dir:={BIN}", "with_sim:=true"], capture_output=True, text=True,
                       timeout=60)
    out = p.stdout + p.stderr
    assert p.returncode != 0, out[-1000:]
    assert "needs the test world's Python venv" in out and "setup_world.sh" in out, out[-1000:]


# --------------------------------------------------------------------- main


def check_security(work):
    """DDS Security: the nodes secured with a keystore of launch_scripts/keystore.sh
    (enclaves of their own); a secured rclpy arm of the same keystore feeds the
    operator and hears its heartbeat; a secured `ros2 topic echo` (its own enclave)
    gets `/remote/status` with the operator's model; an unsecured one hears nothing.
    Returns the status and the remote's log, for check_security_teleop."""
    ks = Path(work) / f"keystore-{time.monotonic_ns()}"
    keystore = REPO / "launch_scripts" / "keystore.sh"
    subprocess.run([str(keystore), "create", str(ks)], check=True, capture_output=True)
    for enclave in ("/hsmm/operator_node", "/hsmm/remote_node", "/hsmm/arm", "/hsmm/cli"):
        subprocess.run([str(keystore), "enclave", str(ks), enclave], check=True,
                       capture_output=True)
    from world import hotstab
    sec_work = Path(work) / f"secured-{time.monotonic_ns()}"
    sec_work.mkdir()
    model = hsmm_learn([d.q for d in hotstab.generate(seed=5, per_receptacle=1)], sec_work)
    model["model_id"] = "secured"
    (sec_work / "model.json").write_text(json.dumps(model))
    sec = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce",
           "ROS_SECURITY_KEYSTORE": str(ks)}
    env = {k: v for k, v in os.environ.items() if not k.startswith("ROS_SECURITY")}
    op = Proc("operator_node", [BIN / "operator_node", "--model-file", sec_work / "model.json",
                                "--ros-args", "--enclave", "/hsmm/operator_node"], sec_work, sec)
    rm = Proc("remote_node", [BIN / "remote_node", "--ros-args", "--enclave",
                              "/hsmm/remote_node"], sec_work, sec)
    arm = subprocess.Popen([sys.executable, str(HERE / "secure_peer.py"), "--seconds", "45",
                            "--ros-args", "--enclave", "/hsmm/arm"], env=dict(env, **sec),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(4.0)
        t = time.monotonic()
        echo = ["ros2", "topic", "echo", "--once", "/remote/status", "hsmm_msgs/msg/RemoteStatus"]
        secured = subprocess.run(echo, capture_output=True, text=True, timeout=40, env=dict(
            env, **sec, ROS_SECURITY_ENCLAVE_OVERRIDE="/hsmm/cli"))
        echo_s = time.monotonic() - t
        status = next(yaml.safe_load_all(secured.stdout))
        try:
            plain = subprocess.run(echo, capture_output=True, text=True, timeout=8, env=env)
            heard_unsecured = plain.stdout.strip()
        except subprocess.TimeoutExpired as e:
            heard_unsecured = (e.stdout or b"").strip() if isinstance(e.stdout, bytes) else \
                (e.stdout or "").strip()
        arm_out, arm_err = arm.communicate(timeout=60)
    finally:
        if arm.poll() is None:
            arm.kill()
        rm.stop()
        op.stop()
    peer = json.loads(arm_out.strip().splitlines()[-1])
    print(f"     security: status via secured echo after {echo_s:.1f} s; arm heard "
          f"{peer['heartbeats']} heartbeats, first after {peer['first_heartbeat_s']} s",
          flush=True)
    assert status["model_id"] == "secured", status
    assert status["revision"] == model["revision"], status
    assert peer["heartbeats"] > 50 and peer["frame_id"].endswith(";secured"), (
        peer, arm_err[-1500:], "operator log:", op.text()[-3000:])
    assert not heard_unsecured, f"an unsecured ros2 topic echo heard: {heard_unsecured[:200]}"
    stopped = rm.lines("stopped")[-1]
    print(f"     security: remote commands={stopped['commands']}", flush=True)
    assert int(stopped["models_accepted"]) == 1 and int(stopped["commands"]) > 0, stopped
    return {"status": status, "remote_log": rm.text()}


def check_security_teleop(result):
    """The secured operator's heartbeat reaches the secured remote: it pairs with
    the operator's session and goes to teleop (its status may say autonomous by the
    time the CLI prints it: the arm's input, hence the heartbeat, ends after 45 s)."""
    assert result is not None, "no result (the security check failed)"
    log = result["remote_log"]
    assert "paired with the operator session" in log and "mode waiting -> teleop" in log, \
        f"the remote never paired; status {result['status']}"
    assert result["status"]["since_heartbeat"] >= 0.0, result["status"]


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
    if not tier.check("colcon build of the workspace (hsmm_msgs, hsmm_teleop, baxter_core_msgs)",
                      check_colcon, args, always=True):
        tier.summary(time.monotonic() - t0)
        sys.exit(1)
    tier.check("ros2 interface show", check_interface_show)

    from world import hotstab
    demos = hotstab.generate(seed=3, per_receptacle=1)

    peer = Peer()
    # No arm publishes joint states in this part, so the operator's heartbeat
    # would be withheld (heartbeat_input_timeout); 0 keeps it beating regardless.
    op = operator(work, "--fresh", "--seed", "7", "--ros-args", "-p",
                  "heartbeat_input_timeout:=0.0")
    op_started = time.monotonic()
    import rosnode_checks as rn
    this = sys.modules[__name__]
    nodes = {"operator": op, "remote": remote(work)}
    try:
        tier.check("nodes start and appear in ros2 node list", wait_nodes,
                   "/operator_node", "/remote_node")
        tier.check("ros2 node list", check_node_list)
        tier.check("ros2 node info", check_node_info)
        tier.check("ros2 topic info -v (QoS)", check_topic_info)
        tier.check("type hashes announced = colcon's (topics, services)", check_type_hashes,
                   peer)
        tier.check("no 'Failed to parse type hash' from the CLI", check_no_type_hash_warnings)
        tier.check("ros2 topic pub demonstration = hsmm learn (1)", check_pub_demonstrations,
                   op, demos[:1], work)
        tier.check("late joiner ros2 topic echo --once /hsmm/model (1 revision)",
                   check_late_joiner, work)
        tier.check("ros2 topic pub demonstrations = hsmm learn (3)", check_pub_demonstrations,
                   op, demos, work, 1)
        tier.check("late joiner ros2 topic echo --once /hsmm/model (newest of 3 revisions)",
                   check_late_joiner, work)
        tier.check("rclpy receives /hsmm/markers (ellipsoids at FK of the means)",
                   check_markers, peer, op, demos, work)
        tier.check("ros2 param list/get/describe", check_param_list_get_describe)
        tier.check("ros2 param set: dynamic applied, read-only and invalid refused",
                   check_param_set)
        tier.check("ros2 param list of every node answers (timed)", rn.check_param_list_time,
                   this)
        tier.check("ros2 param load: one log line", rn.check_param_load_one_line, this, op)
        tier.check("/parameter_events: rcl's QoS, no fallback warning from ros2 topic echo",
                   rn.check_parameter_events_qos, this)
        tier.check("no endpoint under _NODE_NAME_UNKNOWN_ (/clock)",
                   rn.check_no_unknown_node_endpoints, this)
        tier.check("--params-file and -p in command-line order", check_param_order, work)
        tier.check("ros2 service call operator save/stop_recording", check_operator_services,
                   op, work)
        tier.check("ros2 service call remote hold/release", check_remote_hold_release)
        tier.check("ros2 param dump -> --params-file round trip (remote restarted)",
                   check_param_dump_round_trip, work, nodes)
        tier.check("remaps: -r __node:= __ns:= and a topic", check_remaps, work)
        time.sleep(1.0)
        tier.check("/rosout: node name, level, --log-level", check_rosout, peer)
        tier.check("/rosout: a late ros2 topic echo gets nothing older than 10 s",
                   rn.check_rosout_late_reader, this, op, op_started)
        tier.check("ros2 service call operator reset", check_reset, op, work)
        tier.check("shutdown within 0.5 s after a long session (timed)",
                   rn.check_shutdown_time, nodes)
    finally:
        for p in nodes.values():
            p.stop()
    tier.peer = peer
    try:
        story(tier, work)
        ros2_control(tier, work)
        package(tier, work)
        tier.check("ros2 launch hsmm_teleop.launch.py (Ctrl-C)", check_launch, work)
        tier.check("ros2 launch with_sim:=true without the venv says so",
                   check_launch_sim_needs_venv, work)
        secured = tier.check("DDS Security: secured rclpy and ros2 CLI of the keystore, "
                             "unsecured not heard", check_security, work)
        tier.check("DDS Security: secured operator -> secured remote heartbeat (teleop)",
                   check_security_teleop, secured if isinstance(secured, dict) else None)
        tier.check("discovery LOCALHOST: no packet out of a non-loopback interface, "
                   "rclpy discovers", rn.check_discovery_localhost, BIN)
        tier.check("discovery OFF: an rclpy peer does not discover the nodes",
                   rn.check_discovery_off, BIN)
        tier.check("discovery SUBNET: an rclpy peer discovers the nodes",
                   rn.check_discovery_subnet, BIN)
        tier.check("discovery: an unknown ROS_AUTOMATIC_DISCOVERY_RANGE is an error naming it",
                   rn.check_discovery_bad_value, BIN, work)
        tier.check("--log-level name:=level: a named logger's level", rn.check_named_log_level,
                   this, work)
    finally:
        peer.close()
    ok = tier.summary(time.monotonic() - t0)
    # Straight out: a daemon thread still inside rclpy at interpreter teardown can
    # make the C++ runtime abort ("terminate called without an active exception").
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0 if ok else 1)


if __name__ == "__main__":
    main()
