"""Soak measurement of operator_node: CPU and resident memory under a long,
continuous stream of joint states, and the size of the model message.

Not a test (pytest does not collect `bench_*.py`); a measurement to run by hand,
inside a private network namespace:

    cargo build --release -p operator_node
    tests/isolated.sh .venv/bin/python tests/bench_operator_soak.py --seconds 180
    tests/isolated.sh .venv/bin/python tests/bench_operator_soak.py --seconds 60 --speedup 10

A Cyclone writer publishes `/robot/joint_states` (the whole robot, 15 joints) at
`--rate` Hz of sensor time; the left arm replays the six hot-stab demonstrations
(`world.hotstab`) back to back, forever. The recording gate is on the whole time,
toggled off and on every `--demo-seconds`, so the node learns continuously and also
ends (saves, publishes) a demonstration now and then. With `--speedup N`, N joint
states (stamps 1/rate apart) go out per 1/rate of wall time: N times faster than
real time. Every `--every` seconds the node's VmRSS and CPU time are read from
/proc. Printed: the samples, then a JSON summary (also `--out FILE`).
"""

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(HERE))

from world import hotstab  # noqa: E402
from world import kinematics as kin  # noqa: E402
from world import ros_types as rt  # noqa: E402

CLK_TCK = os.sysconf("SC_CLK_TCK")


def proc_sample(pid):
    """(rss kB, hwm kB, cpu seconds) of a process."""
    status = Path(f"/proc/{pid}/status").read_text()
    fields = dict(line.split(":", 1) for line in status.splitlines() if ":" in line)
    rss = int(fields["VmRSS"].split()[0])
    hwm = int(fields["VmHWM"].split()[0])
    stat = Path(f"/proc/{pid}/stat").read_text()
    after = stat[stat.rindex(")") + 2:].split()
    utime, stime = int(after[11]), int(after[12])
    return rss, hwm, (utime + stime) / CLK_TCK


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=180.0, help="wall-clock length")
    p.add_argument("--rate", type=float, default=100.0, help="joint states per second of sensor time")
    p.add_argument("--speedup", type=int, default=1, help="sensor seconds per wall second")
    p.add_argument("--demo-seconds", type=float, default=30.0,
                   help="toggle the recording gate this often (sensor time)")
    p.add_argument("--every", type=float, default=5.0, help="seconds between /proc samples")
    p.add_argument("--warmup", type=float, default=10.0, help="seconds before the first baseline")
    p.add_argument("--binary", default=str(REPO / "target" / "release" / "operator_node"))
    p.add_argument("--domain", type=int, default=90)
    p.add_argument("--out", help="write the JSON summary here too")
    args = p.parse_args()
    if [n for _, n in socket.if_nameindex()] != ["lo"]:
        sys.exit("refusing to run DDS outside a private namespace: use tests/isolated.sh")

    work = Path(tempfile.mkdtemp(prefix="operator-soak-"))
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain), NO_COLOR="1",
               RUST_LOG="warn,operator_node=info")
    log = open(work / "node.log", "w")
    node = subprocess.Popen([args.binary, "--fresh", "--model-file", str(work / "model.json"),
                             "--ros-args", "-p", "segmentation.enabled:=false"],
                            stdout=log, stderr=subprocess.STDOUT, env=env)
    dp = rt.participant(args.domain)
    states = rt.writer(dp, "/robot/joint_states", rt.JointState)
    gate = rt.writer(dp, "/operator/recording", rt.Bool)
    models = rt.Collector(rt.reader(dp, "/hsmm/model", rt.HsmmModel, rt.latched()))
    deadline = time.monotonic() + 20
    while not (states.get_matched_subscriptions() and gate.get_matched_subscriptions()):
        if time.monotonic() > deadline or node.poll() is not None:
            sys.exit(f"the node did not subscribe; see {work / 'node.log'}")
        time.sleep(0.05)

    path = [row for d in hotstab.generate(seed=1) for row in d.q]
    names = kin.joint_names("left") + kin.joint_names("right") + ["head_pan"]
    right = list(kin.neutral("right"))
    period = 1.0 / args.rate
    demo_steps = int(args.demo_seconds * args.rate)
    t_sensor = time.time_ns()
    step_ns = int(round(period * 1e9))
    gate.write(rt.Bool(data=True))

    samples = []
    start = time.monotonic()
    next_sample = start + args.warmup
    k = 0
    tick = start
    print(f"{'t [s]':>7} {'rss [kB]':>9} {'hwm [kB]':>9} {'cpu [%]':>8} {'states in':>10} "
          f"{'models':>7}", flush=True)
    last_cpu = None
    while time.monotonic() - start < args.seconds:
        for _ in range(args.speedup):
            q = path[k % len(path)]
            states.write(rt.JointState(
                header=rt.Header(stamp=rt.stamp_from_ns(t_sensor + k * step_ns)), name=names,
                position=[float(x) for x in q] + right + [0.0],
                velocity=[0.0] * len(names), effort=[]))
            k += 1
            if k % demo_steps == 0:
                gate.write(rt.Bool(data=False))
                gate.write(rt.Bool(data=True))
        tick += period
        now = time.monotonic()
        if now >= next_sample:
            rss, hwm, cpu = proc_sample(node.pid)
            pct = None if last_cpu is None else 100 * (cpu - last_cpu[1]) / (now - last_cpu[0])
            last_cpu = (now, cpu)
            samples.append({"t": now - start, "rss_kb": rss, "hwm_kb": hwm, "cpu_s": cpu,
                            "cpu_pct": pct, "joint_states": k, "models": len(models.samples)})
            print(f"{now - start:7.1f} {rss:9d} {hwm:9d} "
                  f"{'' if pct is None else f'{pct:8.1f}':>8} {k:10d} {len(models.samples):7d}",
                  flush=True)
            next_sample += args.every
        delay = tick - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        elif delay < -1.0:
            tick = time.monotonic()  # far behind: do not burst
    gate.write(rt.Bool(data=False))
    time.sleep(1.0)
    node.send_signal(signal.SIGTERM)
    code = node.wait(timeout=30)
    log.close()
    models.stop()
    got = models.values()
    rt.close(dp)

    wall = samples[-1]["t"] - samples[0]["t"]
    cpu = samples[-1]["cpu_s"] - samples[0]["cpu_s"]
    rss = [s["rss_kb"] for s in samples]
    half = len(rss) // 2
    summary = {
        "binary": args.binary,
        "wall_seconds": round(time.monotonic() - start, 1),
        "rate_hz": args.rate,
        "speedup": args.speedup,
        "joint_states_sent": k,
        "sensor_seconds": k / args.rate,
        "cpu_percent_mean": round(100 * cpu / wall, 1),
        "rss_kb_first": rss[0],
        "rss_kb_last": rss[-1],
        "rss_kb_max": max(rss),
        "rss_kb_first_half_max": max(rss[:half] or rss),
        "rss_kb_second_half_max": max(rss[half:]),
        # Flat memory: the second half of the run needs no more than the first.
        "rss_growth_kb_second_half_vs_first": max(rss[half:]) - max(rss[:half] or rss),
        "models_received": len(got),
        "model_states": len(got[-1].priors) if got else None,
        "model_message_bytes": len(got[-1].serialize()) if got else None,
        "model_file_bytes": (work / "model.json").stat().st_size,
        "node_exit": code,
        "node_stopped_line": next((l for l in (work / "node.log").read_text().splitlines()
                                   if " stopped " in l), None),
    }
    print(json.dumps(summary, indent=1))
    if args.out:
        Path(args.out).write_text(json.dumps({"summary": summary, "samples": samples}, indent=1))


if __name__ == "__main__":
    main()
