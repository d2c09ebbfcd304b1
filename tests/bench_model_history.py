"""Resident memory of operator_node over many model revisions, what a late joiner
of `/hsmm/model` receives afterwards (issue 10 item 7), and the longest pause of
its heartbeat while it learns, saves and publishes them (issue 13).

Not a test (pytest does not collect `bench_*.py`); a measurement to run by hand,
inside a private network namespace:

    cargo build -p operator_node
    tests/isolated.sh .venv/bin/python tests/bench_model_history.py --revisions 1000
    # another build, e.g. one without vendor/rustdds's patch, to compare:
    tests/isolated.sh .venv/bin/python tests/bench_model_history.py --binary /tmp/operator_node

The node learns `--revisions` trajectory demonstrations (the hot-stab ones, seed 4,
round robin, each a new stamp), published from one Cyclone writer with the Jazzy
`ros2 topic pub` QoS and paced by the node's log ("demonstration learned"); every
demonstration is a new model revision, saved then published before the next
demonstration goes out (paced by the model file), on the latched topic with no
reader of it (`--with-reader`: a depth-1 reader all along). VmRSS is read from /proc
every `--every` revisions. Then a late reader asking for 10 samples of history
reports the revisions it got (`NODE_RUST_LOG` sets the node's RUST_LOG, `--log` keeps its
output). Heartbeats (`/teleop/heartbeat`, nominally every
50 ms) are timed on arrival from the first demonstration to the last one learned:
the longest gap and the 99th percentile. Printed: the samples, then a JSON summary.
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
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from cyclonedds.core import Policy  # noqa: E402
from cyclonedds.qos import Qos  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

from world import hotstab  # noqa: E402
from world import ros_types as rt  # noqa: E402
from world.demonstrator import trajectory_message  # noqa: E402


def rss_kb(pid):
    status = Path(f"/proc/{pid}/status").read_text()
    return int(re.search(r"VmRSS:\s+(\d+)", status).group(1))


def saved_revision(work):
    try:
        return json.loads(Path(f"{work}/model.json").read_text())["revision"]
    except FileNotFoundError:
        return None


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--binary", default=str(REPO / "target" / "debug" / "operator_node"))
    parser.add_argument("--revisions", type=int, default=1000)
    parser.add_argument("--every", type=int, default=100)
    parser.add_argument("--lambda", dest="lam", type=float, default=0.01,
                        help="DP-means threshold (smaller: more states, larger messages)")
    parser.add_argument("--domain", type=int, default=150)
    parser.add_argument("--with-reader", action="store_true")
    parser.add_argument("--log", help="write the node's output to this file")
    args = parser.parse_args()
    if [n for _, n in socket.if_nameindex()] != ["lo"]:
        sys.exit("run inside tests/isolated.sh (a private network namespace)")

    demos = hotstab.generate(seed=4, per_receptacle=2)
    work = tempfile.mkdtemp(prefix="model-history-")
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), NO_COLOR="1",
               RUST_LOG=os.environ.get("NODE_RUST_LOG", "info,rustdds=error,ros2_client=error"))
    proc = subprocess.Popen([args.binary, "--fresh", "--model-file", f"{work}/model.json",
                             "--lambda", str(args.lam), "--ros-args",
                             "-p", "segmentation.enabled:=false"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    learned = []
    log = []

    def read():
        for line in proc.stdout:
            log.append(line.rstrip())
            if "demonstration learned" in line:
                learned.append(line)

    threading.Thread(target=read, daemon=True).start()
    dp = rt.participant(args.domain)
    writer = rt.writer(dp, "/operator/demonstration", rt.JointTrajectory, rt.jazzy_topic_pub())
    beats = rt.Collector(rt.reader(dp, "/teleop/heartbeat", rt.Header))
    early = (rt.Collector(rt.reader(dp, "/hsmm/model", rt.HsmmModel, rt.latched()))
             if args.with_reader else None)
    while not writer.get_matched_subscriptions():
        time.sleep(0.05)
    time.sleep(0.5)
    samples = []
    sizes = []
    t0 = time.monotonic()
    t0_ns = time.monotonic_ns()
    try:
        for n in range(1, args.revisions + 1):
            demo = demos[n % len(demos)]
            writer.write(trajectory_message(demo.q, demo.dt))
            deadline = time.monotonic() + 30
            while len(learned) < n:
                if proc.poll() is not None or time.monotonic() > deadline:
                    sys.exit("node stopped learning:\n" + "\n".join(log[-30:]))
                time.sleep(0.002)
            # Each revision saved (then published at once, the end of a demonstration
            # is always published) before the next demonstration: 1 revision = 1
            # publication.
            revision = int(re.search(r"revision=(\d+)", learned[n - 1]).group(1))
            while saved_revision(work) != revision:
                if proc.poll() is not None or time.monotonic() > deadline:
                    sys.exit(f"revision {revision} not saved:\n" + "\n".join(log[-30:]))
                time.sleep(0.002)
            if n == 1 or n % args.every == 0:
                samples.append({"revisions": n, "rss_kb": rss_kb(proc.pid),
                                "s": round(time.monotonic() - t0, 1)})
                print(samples[-1], flush=True)
        t1_ns = time.monotonic_ns()
        # The last revision is saved, then published (rate-limited): wait for the
        # file to hold it, then for the publication, before the late joiner comes.
        time.sleep(1.0)
        arrivals = [at for at, _ in list(beats.samples) if t0_ns <= at <= t1_ns]
        gaps = sorted((b - a) / 1e6 for a, b in zip(arrivals, arrivals[1:]))
        model = json.loads(Path(f"{work}/model.json").read_text())
        late_dp = rt.participant(args.domain)
        qos = Qos(Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
                  Policy.Durability.TransientLocal, Policy.History.KeepLast(10),
                  Policy.DataRepresentation(use_cdrv0_representation=True))
        late = rt.Collector(rt.reader(late_dp, "/hsmm/model", rt.HsmmModel, qos))
        late.wait_for(lambda v: len(v) >= 1, 15)
        time.sleep(2.0)
        got = late.values()
        sizes = sorted({len(m.serialize()) for m in got})
        late.stop()
        rt.close(late_dp)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=30)
        beats.stop()
        if early is not None:
            early.stop()
        rt.close(dp)
    summary = {
        "binary": args.binary, "revisions": args.revisions, "with_reader": args.with_reader,
        "states": len(model["priors"]), "model_message_bytes": sizes,
        "rss_kb_first": samples[0]["rss_kb"], "rss_kb_last": samples[-1]["rss_kb"],
        "rss_growth_kb": samples[-1]["rss_kb"] - samples[0]["rss_kb"],
        "late_joiner_revisions": [m.revision for m in got],
        "newest_revision": model["revision"],
        "heartbeats": len(arrivals),
        "heartbeat_gap_ms_max": round(gaps[-1], 1) if gaps else None,
        "heartbeat_gap_ms_p99": round(gaps[int(0.99 * (len(gaps) - 1))], 1) if gaps else None,
        "seconds": round((t1_ns - t0_ns) / 1e9, 1),
    }
    if args.log:
        Path(args.log).write_text("\n".join(log) + "\n")
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
