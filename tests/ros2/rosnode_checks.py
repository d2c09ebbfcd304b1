"""The real-ROS 2 tier's checks of how the nodes behave as ROS 2 nodes (issue 22):
discovery ranges, `/rosout` history, `/parameter_events` QoS, `ros2 param list`
time, one log line per parameter call, named logger levels, `/clock`, shutdown
time. Called from checks.py (the helpers `ros2`, `Proc`, ... are its own, passed
in as `t`); each function raises AssertionError with the reason when it fails.
Figures (times, packet counts) are printed as `  <what>: <figure>` lines and go
to docs/ros2.md.
"""

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent


def figure(text):
    print(f"  {text}", flush=True)


# ------------------------------------------------------------------ discovery


def probe(bin_dir, node_env, peer_env, wait=8.0, alone=5.0):
    """discovery_probe.py in a namespace of its own with a veth d0 besides lo."""
    cmd = [str(HERE / "discovery_ns.sh"), "python3", str(HERE / "discovery_probe.py"),
           "--bin", str(bin_dir), "--wait", str(wait), "--alone", str(alone)]
    for e in node_env:
        cmd += ["--node-env", e]
    for e in peer_env:
        cmd += ["--peer-env", e]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    assert p.returncode == 0 and lines, \
        f"probe {node_env} / {peer_env} exited {p.returncode}: {p.stderr[-800:]}"
    r = json.loads(lines[-1])
    assert not r["errors"], f"ERROR lines of the nodes: {r['errors']}"
    assert all(v == 0 for v in r["exits"].values()), f"exit status {r['exits']}"
    return r


def check_discovery_localhost(bin_dir):
    """LOCALHOST (and ROS_LOCALHOST_ONLY=1): no packet leaves through d0, while an
    rclpy peer on the host, LOCALHOST or SUBNET, discovers both nodes."""
    r = probe(bin_dir, ["ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"],
              ["ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"])
    figure(f"LOCALHOST nodes + LOCALHOST rclpy peer: {r['d0_tx_packets_nodes_alone']} packets "
           f"out of d0 in {r['alone_s']:.0f} s alone, {r['d0_tx_packets']} in all; "
           f"discovered after {r['after_s']}")
    assert r["d0_tx_packets_nodes_alone"] == 0 and r["d0_tx_packets"] == 0, r
    assert r["discovered"], f"the LOCALHOST peer did not discover the nodes: {r['seen']}"
    r = probe(bin_dir, ["ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"],
              ["ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET"])
    figure(f"LOCALHOST nodes + SUBNET rclpy peer: {r['d0_tx_packets_nodes_alone']} packets "
           f"out of d0 in {r['alone_s']:.0f} s alone (the peer's own multicast "
           f"after: {r['d0_tx_packets']} in all)")
    assert r["d0_tx_packets_nodes_alone"] == 0, r
    assert r["discovered"], f"the SUBNET peer did not discover the nodes: {r['seen']}"
    r = probe(bin_dir, ["ROS_LOCALHOST_ONLY=1"], ["ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST"])
    figure(f"ROS_LOCALHOST_ONLY=1: {r['d0_tx_packets']} packets out of d0")
    assert r["d0_tx_packets"] == 0 and r["discovered"], r
    warned = [w for w in r["warnings"] if "ROS_LOCALHOST_ONLY is deprecated" in w]
    assert len(warned) == 2, f"one deprecation warning per node: {r['warnings']}"


def check_discovery_off(bin_dir):
    """OFF: an rclpy peer on the host (SUBNET or LOCALHOST) never discovers the
    nodes (8 s), and the nodes send nothing out of d0."""
    for peer in ("SUBNET", "LOCALHOST"):
        r = probe(bin_dir, ["ROS_AUTOMATIC_DISCOVERY_RANGE=OFF",
                            "ROS_STATIC_PEERS=10.77.0.2"],
                  [f"ROS_AUTOMATIC_DISCOVERY_RANGE={peer}"])
        figure(f"OFF nodes + {peer} rclpy peer: seen {r['seen']} in {r['seconds']:.1f} s, "
               f"{r['d0_tx_packets_nodes_alone']} packets out of d0 alone")
        assert not r["discovered"] and not set(r["seen"]) & {"operator_node", "remote_node"}, \
            f"a {peer} peer discovered an OFF node: {r['seen']}"
        assert r["d0_tx_packets_nodes_alone"] == 0, r
        # ROS_STATIC_PEERS with OFF: ignored with rcl's note, once per node.
        assert len([w for w in r["warnings"] if "ROS_STATIC_PEERS will be ignored" in w]) == 2, \
            r["warnings"]


def check_discovery_subnet(bin_dir):
    """SUBNET (the default): the peer discovers the nodes; they multicast on d0
    (the counter counts what LOCALHOST must not send)."""
    r = probe(bin_dir, ["ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET"], [])
    figure(f"SUBNET nodes: {r['d0_tx_packets_nodes_alone']} packets out of d0 in "
           f"{r['alone_s']:.0f} s alone; discovered after {r['after_s']}")
    assert r["discovered"], r["seen"]
    assert r["d0_tx_packets_nodes_alone"] > 0, "SUBNET nodes sent nothing out of d0"


def check_discovery_bad_value(bin_dir, work):
    """An unknown ROS_AUTOMATIC_DISCOVERY_RANGE stops the node with a line naming it."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="localhost")
    p = subprocess.run([str(Path(bin_dir) / "operator_node"), "--fresh", "--model-file",
                        str(Path(work) / "bad-range.json")], capture_output=True, text=True,
                       timeout=60, env=env)
    assert p.returncode == 1, f"exit {p.returncode}: {p.stderr[-500:]}"
    assert 'ROS_AUTOMATIC_DISCOVERY_RANGE="localhost"' in p.stderr, p.stderr[-500:]


# ------------------------------------------------------- with the nodes running


def timed_ros2(*args):
    t0 = time.monotonic()
    p = subprocess.run(["ros2", *map(str, args)], capture_output=True, text=True, timeout=90)
    return time.monotonic() - t0, p


def check_param_list_time(t):
    """`ros2 param list` (every node) answers for each node of both processes, no
    service time-out (it took 6.5-9.4 s and timed out on a remote_node_models
    that was listed but offered no parameter services; the model node is hidden
    now, and `ros2 param list` skips hidden nodes). Timed next to `ros2 node list` (the
    CLI's own start-up, seconds on a loaded machine): the figures printed, the
    bound generous."""
    base, _ = timed_ros2("node", "list")
    took, p = timed_ros2("param", "list")
    load = os.getloadavg()[0]
    figure(f"ros2 param list: {took:.2f} s (ros2 node list {base:.2f} s; load {load:.1f})")
    out = p.stdout + p.stderr
    assert "timed out" not in out.lower(), out[-600:]
    for node in ("/operator_node:", "/remote_node:"):
        assert node in p.stdout, f"{node} not listed: {p.stdout[-600:]}"
    assert "_remote_node_models" not in out, f"a hidden node asked: {out[-600:]}"
    assert took < base + 4.0, f"ros2 param list took {took:.1f} s, node list {base:.1f} s"
    return took


def new_lines(proc, before, pattern):
    return [ln for ln in proc.text().splitlines()[before:] if re.search(pattern, ln)]


def check_param_load_one_line(t, op):
    """`ros2 param load` of config/operator_node.yaml: one log line, not one per
    parameter (it was 38 lines of ~800 characters)."""
    before = len(op.text().splitlines())
    t.ros2("param", "load", "/operator_node", REPO / "config" / "operator_node.yaml",
           timeout=60)
    pattern = r"parameters? (set|refused)|parameter changes? refused"
    t.wait_until(lambda: new_lines(op, before, pattern), 10, "the param load's log line")
    time.sleep(1.0)  # a second line would be written at once
    lines = new_lines(op, before, pattern)
    figure(f"ros2 param load: {len(lines)} log line(s), longest {max(map(len, lines))} chars")
    assert len(lines) == 1, lines
    assert len(lines[0]) < 600, lines[0]


def rosout_echo(seconds):
    """`ros2 topic echo /rosout --csv` started now, for `seconds`: (start, rows)
    with rows (stamp, level, name, msg)."""
    start = time.time()
    p = subprocess.run(["timeout", "-s", "INT", str(seconds), "ros2", "topic", "echo",
                        "/rosout", "rcl_interfaces/msg/Log", "--csv"],
                       capture_output=True, text=True, timeout=seconds + 30)
    rows = []
    for line in p.stdout.splitlines():
        parts = line.split(",", 4)
        if len(parts) == 5 and parts[0].isdigit():
            rows.append((int(parts[0]) + int(parts[1]) * 1e-9, int(parts[2]), parts[3],
                         parts[4]))
    return start, rows, p.stderr


def check_rosout_late_reader(t, op, op_started):
    """A late `ros2 topic echo /rosout` gets the lines of the last 10 s (rcl's
    lifespan) and none older, from a node up for longer."""
    age = time.monotonic() - op_started
    assert age > 15, f"the operator is up only {age:.0f} s: nothing would be old"
    # A fresh line to find.
    t.param_set("/operator_node", "model_publish_rate", "5.0")
    start, rows, err = rosout_echo(6)
    ours = [r for r in rows if r[2] in ("operator_node", "remote_node")]
    oldest = min((start - r[0] for r in ours), default=None)
    figure(f"late /rosout reader: {len(ours)} lines of the nodes, the oldest "
           f"{oldest if oldest is None else round(oldest, 1)} s old (node up {age:.0f} s)")
    assert any("parameter set: model_publish_rate" in r[3] for r in ours), \
        f"the fresh line is missing: {[r[3][:60] for r in ours][:10]} {err[-300:]}"
    # 10 s lifespan, plus the time the echo took to match (it started at `start`).
    too_old = [r for r in ours if start - r[0] > 12.0]
    assert not too_old, f"{len(too_old)} lines older than 10 s: {too_old[:3]}"
    assert not any("operator_node running" in r[3] for r in ours), "the start-up line came"


def check_parameter_events_qos(t):
    """`ros2 topic echo /parameter_events` with the nodes up: no QoS fallback
    warning (ros2-client's writer was transient-local, rclpy's volatile)."""
    info = t.ros2("topic", "info", "-v", "/parameter_events")
    p = subprocess.run(["timeout", "-s", "INT", "5", "ros2", "topic", "echo",
                        "/parameter_events"], capture_output=True, text=True, timeout=40)
    out = p.stdout + p.stderr
    assert "falling back" not in out.lower() and "but not all" not in out.lower(), out[-600:]
    ours = [b for b in info.split("\n\n") if "operator_node" in b or "remote_node" in b]
    assert ours, info[-800:]
    for b in ours:
        if "PUBLISHER" in b:
            assert "Durability: VOLATILE" in b and "Reliability: RELIABLE" in b, b


def check_no_unknown_node_endpoints(t):
    """No endpoint of ours is listed under `_NODE_NAME_UNKNOWN_` (ros2-client's
    spinner had a /clock reader outside every node)."""
    for topic in ("/clock", "/hsmm/model", "/rosout", "/parameter_events"):
        p = subprocess.run(["ros2", "topic", "info", "-v", topic], capture_output=True,
                           text=True, timeout=60)
        assert "_NODE_NAME_UNKNOWN_" not in p.stdout, f"{topic}: {p.stdout[-800:]}"


def check_named_log_level(t, work):
    """`--log-level other:=debug` leaves the node at info; `--log-level
    <node>:=debug` makes it log debug (rcl's named loggers)."""
    other = Path(work) / "loglevel"
    other.mkdir(exist_ok=True)

    def debug_lines(level_arg):
        p = t.Proc("op_loglevel", [t.BIN / "operator_node", "--fresh", "--model-file",
                                   other / "m.json", "--ros-args", "-r", "__node:=op_levels",
                                   "--log-level", level_arg], other)
        try:
            t.wait_until(lambda: "running" in p.text(), 30, "op_levels running")
        finally:
            assert p.stop() == 0, p.text()[-800:]
        return [ln for ln in p.text().splitlines() if " DEBUG " in ln]

    assert not debug_lines("other:=debug"), "another logger's level changed the node's"
    assert debug_lines("op_levels:=debug"), "no debug line with the node's own logger at debug"


def check_shutdown_time(nodes):
    """SIGINT to exit of both nodes after the long session (> 1 min), each; the
    figures printed (it was 1.6-2.1 s after a long session)."""
    took = {}
    for name, p in nodes.items():
        assert p.alive(), f"{name} is not running"
        t0 = time.monotonic()
        p.proc.send_signal(signal.SIGINT)
        rc = p.proc.wait(30)
        took[name] = time.monotonic() - t0
        assert rc == 0, f"{name} exited {rc}"
    figure("shutdown after the session: " +
           ", ".join(f"{n} {s * 1000:.0f} ms" for n, s in took.items()))
    # Generous (a loaded scheduler): the figure is what docs/ros2.md reports.
    assert all(s < 1.5 for s in took.values()), took
    return took
