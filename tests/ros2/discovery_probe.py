"""One discovery-range probe, run by checks.py inside a network namespace of its own
that holds loopback and a dummy interface `d0` (10.77.0.1/24, multicast, the
multicast route): the nodes started with one ROS_AUTOMATIC_DISCOVERY_RANGE (or
ROS_LOCALHOST_ONLY), an rclpy peer with another, and what happened printed as one
JSON line:

    {"discovered": true, "after_s": 1.2, "d0_tx_packets": 0, ...}

`d0_tx_packets_nodes_alone` counts the packets that left through `d0` in the
first `--alone` seconds, the nodes running and no peer yet; `d0_tx_packets` all of
them until the nodes stopped, the peer's included.

    python3 discovery_probe.py --bin target/debug --node-env ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
        --peer-env ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST --wait 8
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def tx_packets(dev):
    """Packets sent through `dev` (/proc/net/dev is this network namespace's;
    /sys/class/net shows the namespace sysfs was mounted in)."""
    for line in Path("/proc/net/dev").read_text().splitlines():
        name, _, counters = line.partition(":")
        if name.strip() == dev:
            return int(counters.split()[9])
    raise RuntimeError(f"no interface {dev} in /proc/net/dev")


def env_pairs(items):
    out = {}
    for item in items:
        k, _, v = item.partition("=")
        out[k] = v
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", required=True)
    ap.add_argument("--node-env", action="append", default=[])
    ap.add_argument("--peer-env", action="append", default=[])
    ap.add_argument("--nodes", default="operator_node,remote_node")
    ap.add_argument("--wait", type=float, default=8.0,
                    help="seconds the peer looks for the nodes")
    ap.add_argument("--dev", default="d0")
    ap.add_argument("--alone", type=float, default=5.0,
                    help="seconds the nodes run before the peer starts")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="discovery-probe-"))
    for var in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS"):
        os.environ.pop(var, None)
    node_env = dict(os.environ, NO_COLOR="1", **env_pairs(args.node_env))
    before = tx_packets(args.dev)
    procs = []
    names = args.nodes.split(",")
    for name in names:
        cmd = [str(Path(args.bin) / name)]
        if name == "operator_node":
            cmd += ["--fresh", "--model-file", str(work / "model.json"), "--ros-args",
                    "-p", "heartbeat_input_timeout:=0.0"]
        log = open(work / f"{name}.log", "w")
        procs.append((name, subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                             env=node_env, start_new_session=True), log))
    # The nodes alone first: what they send out of d0 in `--alone` seconds.
    time.sleep(args.alone)
    alone_tx = tx_packets(args.dev) - before
    # The peer: rclpy in this process, with its own range.
    os.environ.update(env_pairs(args.peer_env))
    import rclpy
    rclpy.init(args=["--ros-args", "--log-level", "rmw_cyclonedds_cpp:=error"])
    peer = rclpy.create_node("discovery_peer")
    t0 = time.monotonic()
    discovered, after = False, None
    seen = set()
    while time.monotonic() - t0 < args.wait:
        rclpy.spin_once(peer, timeout_sec=0.1)
        seen = {n for n, _ in peer.get_node_names_and_namespaces()}
        if all(n in seen for n in names):
            discovered, after = True, time.monotonic() - t0
            break
    peer.destroy_node()
    rclpy.try_shutdown()
    exits = {}
    for name, p, log in procs:
        p.send_signal(signal.SIGINT)
        try:
            exits[name] = p.wait(20)
        except subprocess.TimeoutExpired:
            p.kill()
            exits[name] = "killed"
        log.close()
    after_tx = tx_packets(args.dev)
    errors, warnings = [], []
    for name, _, _ in procs:
        text = (work / f"{name}.log").read_text()
        errors += [f"{name}: {ln}" for ln in text.splitlines() if " ERROR " in ln][:3]
        warnings += [f"{name}: {ln}" for ln in text.splitlines() if " WARN " in ln][:5]
    print(json.dumps({
        "discovered": discovered, "after_s": after, "seen": sorted(seen),
        "d0_tx_packets": after_tx - before, "d0_tx_packets_nodes_alone": alone_tx,
        "alone_s": args.alone, "exits": exits, "errors": errors, "warnings": warnings,
        "seconds": time.monotonic() - t0,
    }), flush=True)
    sys.stdout.flush()
    os._exit(0)


if __name__ == "__main__":
    main()
