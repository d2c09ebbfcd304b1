"""The two-site suite over the emulated DexROV link (tests/link/): plain DDS.

    PYTHONPATH=tests:launch_scripts tests/isolated.sh .venv/bin/python -m scenario.linksuite \
        [--demos 6] [--alive-minutes 2] [--cuts 20] [--seed 1] [--out out/link]

1. six demonstrations (`--demos`) taught at the operator site: revisions published
   vs. held by the remote, time from a demonstration's end to the remote holding
   its revision, bytes on the link per revision against the budget;
2. the link alive and lossy for `--alive-minutes` with the remote's default
   heartbeat_timeout (0.5 s) and again with `--timeout` (1.5 s): switches to
   autonomy or hold while the link is up (false switches);
3. `--cuts` cuts in both directions at random phases of a teleoperated reach:
   switch latency from the last heartbeat delivered into the remote site, end
   error, time to teleop after the restore.
Writes report.md, report.json and fig_link.svg (link throughput) to `--out`.
"""

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from world import hotstab
from world import kinematics as kin

from link import Link, PROFILES
from link.netns import only_loopback
from link.twosite import AUTONOMOUS, HOLD, TELEOP, TwoSites

from . import svg


def pct(v, q):
    return None if not v else float(np.percentile(v, q))


def false_switches(s, seconds, say):
    """Hold the operator's arm still with the link alive; count the remote's mode
    changes from teleop to autonomous/hold (status log, remote site)."""
    s.wait_status(lambda x: x[1] == TELEOP, 30)
    n0, h0 = s.rem.counts()
    l0, t_start = s.link.stats(), time.monotonic()
    t_end = t_start + seconds
    while time.monotonic() < t_end:
        time.sleep(1.0)
    st = s.rem.statuses(n0)
    l1, elapsed = s.link.stats(), time.monotonic() - t_start
    rate = {d: {"offered_Bps": (l1[d]["in_bytes"] - l0[d]["in_bytes"]) / elapsed,
                "delivered_Bps": (l1[d]["out_bytes"] - l0[d]["out_bytes"]) / elapsed}
            for d in ("up", "down")}
    hb = [t for t, _ in s.rem.heartbeats(h0)]
    gaps = np.diff(hb) / 1e9 if len(hb) > 1 else np.array([])
    modes = [x[1] for x in st]
    switches = sum(1 for a, b in zip(modes, modes[1:]) if a == TELEOP and b in (AUTONOMOUS, HOLD))
    teleop_s = sum((b[0] - a[0]) / 1e9 for a, b in zip(st, st[1:]) if a[1] == TELEOP)
    say(f"alive {seconds:.0f} s with heartbeat_timeout {s.heartbeat_timeout} s: "
        f"{switches} false switches, teleop {100 * teleop_s / max(seconds, 1e-9):.0f} % of the time; "
        f"link delivered up {rate['up']['delivered_Bps']:.0f} B/s, down "
        f"{rate['down']['delivered_Bps']:.0f} B/s; heartbeat gaps at the remote p50 "
        f"{pct(list(gaps), 50)} s, p99 {pct(list(gaps), 99)} s, max "
        f"{float(gaps.max()) if gaps.size else None} s")
    return {"seconds": seconds, "heartbeat_timeout": s.heartbeat_timeout, "switches": switches,
            "teleop_fraction": teleop_s / seconds, "link_rate": rate,
            "heartbeats": len(hb), "heartbeat_gap_s": {
                "p50": pct(list(gaps), 50), "p99": pct(list(gaps), 99),
                "max": float(gaps.max()) if gaps.size else None,
                "over_1s": int((gaps > 1.0).sum())}}


def outages(s, seconds, period, length, say):
    """The link cut both ways for `length` s every `period` s, for `seconds` s, the
    operator's arm still: per outage, did the remote switch (it must if `length` >
    heartbeat_timeout), and how long after the restore was it in teleop again;
    switches outside an outage (+ the timeout) are false."""
    s.wait_status(lambda x: x[1] == TELEOP, 30)
    n0 = s.rem.counts()[0]
    windows = []
    t_end = time.monotonic() + seconds
    while time.monotonic() + period <= t_end:
        time.sleep(period - length)
        a = s.link.cut("both")
        time.sleep(length)
        b = s.link.restore("both")
        windows.append((a, b))
    time.sleep(3.0)
    st = s.rem.statuses(n0)
    sw = [b[0] for a, b in zip(st, st[1:]) if a[1] == TELEOP and b[1] in (AUTONOMOUS, HOLD)]
    back = [b[0] for a, b in zip(st, st[1:]) if a[1] != TELEOP and b[1] == TELEOP]
    slack = int((s.heartbeat_timeout + 1.0) * 1e9)
    per = []
    for a, b in windows:
        inside = [t for t in sw if a <= t <= b + slack]
        resumed = [t for t in back if t > b]
        per.append({"switched": bool(inside), "resume_s": (resumed[0] - b) / 1e9 if resumed else None})
    false = [t for t in sw if not any(a <= t <= b + slack for a, b in windows)]
    res = {"outages": len(windows), "period_s": period, "length_s": length,
           "heartbeat_timeout": s.heartbeat_timeout,
           "switched": sum(p["switched"] for p in per),
           "resume_s": [p["resume_s"] for p in per], "false_switches": len(false)}
    say(f"{len(windows)} outages of {length} s every {period} s: switched in "
        f"{res['switched']}, false switches outside them {len(false)}, teleop again after "
        f"{[round(x, 2) if x else None for x in res['resume_s']]} s")
    return res


def restart_remote(s, params):
    """remote_node again with other parameters (the model comes back latched)."""
    from scenario import nodes
    from scenario.procs import Proc
    s.remote.stop()
    s.remote_params.update(params)
    s.heartbeat_timeout = float(s.remote_params.get("heartbeat_timeout", 0.5))
    s.remote = s.group.add(Proc(
        "remote_node", s.link.argv("rem", nodes.remote_argv(s.profile, s.remote_params,
                                                             s.config.get("remote_node"))),
        s.out / "remote_node.log", env=nodes.node_env(s.domain_id), cwd=nodes.REPO))
    s.group.procs = [p for p in s.group.procs if p.name != "remote_node" or p is s.remote]
    t = time.monotonic_ns()
    s.remote.start()
    s.wait_status(lambda x: x[1] == TELEOP, 60, since_ns=t)


class RssSampler:
    """Resident memory (VmRSS, kB) of the node processes, once a second."""

    def __init__(self, procs):
        import threading
        self.procs = procs
        self.samples = {p.name: [] for p in procs}
        self._stop = threading.Event()
        self._t = threading.Thread(target=self._run, daemon=True)
        self._t.start()

    def _run(self):
        while not self._stop.wait(1.0):
            for p in self.procs:
                try:
                    with open(f"/proc/{p.pid}/status") as f:
                        kb = next(int(line.split()[1]) for line in f if line.startswith("VmRSS"))
                    self.samples[p.name].append(kb)
                except (OSError, StopIteration, TypeError):
                    pass

    def stop(self):
        self._stop.set()
        self._t.join(5)
        return {n: {"first_kb": v[0], "max_kb": max(v), "last_kb": v[-1]} if v else None
                for n, v in self.samples.items()}


def figure(path, series, cuts, bin_s, rate_up, rate_down):
    bins = series
    if not bins:
        return
    t0 = bins[0][0]
    k = max(1, int(round(1.0 / bin_s)))  # 1-s means
    groups = [bins[i:i + k] for i in range(0, len(bins), k)]
    xs = [(g[0][0] - t0) / 1e9 for g in groups]
    up = [sum(b[1] for b in g) * 8 / (len(g) * bin_s) / 1000 for g in groups]
    down = [sum(b[2] for b in g) * 8 / (len(g) * bin_s) / 1000 for g in groups]
    c = svg.Canvas(760, 360, "Link throughput, two sites over the DexROV link (1-s mean)")
    top = max(max(up), max(down), rate_up / 1000) * 1.1
    ax = svg.Axes(c, (70, 45, 640, 250), (0, xs[-1]), (0, top), "time (s)",
                  "delivered (kb/s)")
    ax.line(xs, up, stroke="#1f77b4")
    ax.line(xs, down, stroke="#d62728")
    for r, colour in ((rate_up, "#1f77b4"), (rate_down, "#d62728")):
        ax.line([0, xs[-1]], [r / 1000, r / 1000], stroke=colour, width=0.8,
                stroke_dasharray="4 3")
    for cut in cuts:
        x = (cut - t0) / 1e9
        if 0 <= x <= xs[-1]:
            ax.line([x, x], [0, top], stroke="#888", width=0.8)
    c.legend(90, 60, [("operator → remote (up)", "#1f77b4", "line"),
                      ("remote → operator (down)", "#d62728", "line"),
                      ("link rate (dashed)", "#555", "dash"), ("cut", "#888", "line")])
    c.save(path)


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m scenario.linksuite", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="out/link")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--domain", type=int, default=50)
    p.add_argument("--profile", choices=["release", "debug"])
    p.add_argument("--link", default="dexrov", choices=sorted(PROFILES))
    p.add_argument("--demos", type=int, default=6)
    p.add_argument("--alive-minutes", type=float, default=2.0)
    p.add_argument("--cuts", type=int, default=20)
    p.add_argument("--timeout", type=float, default=1.5,
                   help="the remote's heartbeat_timeout for the cuts (and the 2nd alive run)")
    p.add_argument("--outage-minutes", type=float, default=0.0,
                   help="minutes of 2 s outages every 20 s (at --timeout), 0: none")
    p.add_argument("--operator-param", action="append", default=[], metavar="NAME:=VALUE",
                   help="an operator_node parameter for the link, e.g. teleop_rate:=10.0")
    p.add_argument("--start-timeout", type=float, default=60.0,
                   help="seconds to wait for the remote's first teleop")
    p.add_argument("--transport", default="dds", choices=["dds", "zenoh-bridge"],
                   help="dds: the sites' DDS across the link; zenoh-bridge: a zenoh/DDS "
                        "bridge per site, only zenoh crosses (tests/link/zenoh_bridge.py)")
    p.add_argument("--static-peers", action="store_true",
                   help="dds: the link carries no multicast and the nodes get the other "
                        "site in ROS_STATIC_PEERS (a WAN without multicast)")
    p.add_argument("--report", metavar="DIR", help="only rebuild the report of a run")
    args = p.parse_args(argv)
    if args.report:
        out = Path(args.report)
        res = json.loads((out / "report.json").read_text())
        ser = json.loads((out / "series.json").read_text())
        figure(out / "fig_link.svg", ser["bins"], [c["cut_ns"] for c in res["cuts"]],
               ser["bin_s"], res["settings"]["up"].get("rate", 0),
               res["settings"]["down"].get("rate", 0))
        write_report(out, res)
        return 0
    if not only_loopback():
        print("linksuite: run inside tests/isolated.sh", file=sys.stderr)
        return 97
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()

    def say(text):
        print(f"[{time.monotonic() - t0:6.1f} s] {text}", flush=True)

    rng = np.random.default_rng(args.seed + 5000)
    res = {"command": " ".join(["launch_scripts/link.sh"] + sys.argv[1:]), "link": args.link,
           "settings": PROFILES[args.link], "seed": args.seed,
           "transport": args.transport, "static_peers": args.static_peers}
    ops = {}
    for a in args.operator_param:
        k, v = a.split(":=", 1)
        ops[k] = float(v) if v.replace(".", "", 1).isdigit() else v
    res["operator_params"] = ops
    cfg = PROFILES[args.link]
    if args.static_peers:
        cfg = {d: {**cfg[d], "mcast_ports": []} for d in ("up", "down")}
    res["settings"] = cfg
    link = Link(out / "link", seed=args.seed, config=cfg).start()
    s = TwoSites(link, out, args.domain, profile=args.profile, say=say, operator_params=ops,
                 transport=args.transport, static_peers=args.static_peers)
    s.teleop_timeout = args.start_timeout
    try:
        s.start()
    except Exception as e:
        st = link.stats()
        s.close()
        link.close()
        res.update(error=str(e), link_stats=st)
        (out / "report.json").write_text(json.dumps(res, indent=1, default=str))
        print(f"linksuite: {e}\nlink counters: " + json.dumps(
            {d: {k: st[d][k] for k in ("in_bytes", "out_bytes", "drop_queue_frames",
                                       "queue_max_bytes")} for d in ("up", "down")}))
        return 1
    try:
        rss = RssSampler([s.operator, s.remote] + list(getattr(s, "bridges", ())))
        demos = hotstab.generate(args.seed)[:args.demos]
        learned = []
        for d in demos:
            b0 = link.stats()["up"]["out_bytes"]
            rec = s.learn(d, timeout=60)
            rec["link_up_bytes"] = link.stats()["up"]["out_bytes"] - b0
            rec["message_bytes"] = s.op.model_bytes()
            learned.append(rec)
            say(f"demonstration {d.receptacle}: revision {rec['revision']} ({rec['states']} "
                f"states, {rec['message_bytes']} B) held by the remote after "
                f"{rec['delivery_s']} s")
        published = sorted({m[2] for m in s.op.models()})
        held = sorted({x[3] for x in s.rem.statuses(0) if x[3] > 0})
        res["learning"] = {"demonstrations": learned, "published": published, "held": held,
                           "delivery_s": [r["delivery_s"] for r in learned]}
        alive = [false_switches(s, args.alive_minutes * 60, say)]
        restart_remote(s, {"heartbeat_timeout": args.timeout})
        alive.append(false_switches(s, args.alive_minutes * 60, say))
        res["alive"] = alive
        if args.outage_minutes > 0:
            res["outages"] = outages(s, args.outage_minutes * 60, 20.0, 2.0, say)
        truth = {}
        for d in demos:
            truth.setdefault(d.receptacle, []).append(kin.fk(kin.mirror(d.q[-1]), "right"))
        cuts = []
        for n in range(args.cuts):
            r = "ABC"[n % 3] if "ABC"[n % 3] in truth else demos[0].receptacle
            d = hotstab.make_demonstration(rng, r)
            rec = s.cut_trial(d, float(rng.uniform(0.1, 0.9)), np.mean(truth[r], axis=0))
            rec["receptacle"] = r
            cuts.append(rec)
            say(f"cut {n + 1}/{args.cuts} ({r}, phase {rec['phase']:.2f}, before: "
                f"{rec['mode_before_cut']}): switched {rec['switched']} after "
                f"{rec['latency_s']} s, end {100 * rec['error_m']:.2f} cm, teleop again "
                f"{rec.get('resume_s')} s after the restore")
        res["cuts"] = cuts
        st = link.stats()
        res["link_stats"] = st
        res["rss"] = rss.stop()
        ser = link.ctl.series(0)
        (out / "series.json").write_text(json.dumps(ser))
        res["bin_s"] = ser["bin_s"]
        res["heartbeat_timeout_cuts"] = s.heartbeat_timeout
        res["control_period"] = s.control_period
    finally:
        s.close()
        link.close()
    (out / "report.json").write_text(json.dumps(res, indent=1, default=str))
    figure(out / "fig_link.svg", ser["bins"], [c["cut_ns"] for c in cuts], ser["bin_s"],
           PROFILES[args.link]["up"].get("rate", 0), PROFILES[args.link]["down"].get("rate", 0))
    write_report(out, res)
    print(f"report: {out}/report.md")
    return 0


def write_report(out, res):
    L = res["learning"]
    dl = [x for x in L["delivery_s"] if x is not None]
    valid = [c for c in res["cuts"] if c["mode_before_cut"] == TELEOP]
    bound = res["heartbeat_timeout_cuts"] + res["control_period"]
    lat = [c["latency_s"] for c in valid if c["latency_s"] is not None]
    err = [100 * c["error_m"] for c in valid]
    resume = [c["resume_s"] for c in res["cuts"] if c.get("resume_s") is not None]
    up = res["settings"]["up"]
    budget = up.get("rate", 0) / 8 / 2.0  # bytes per revision at 2 Hz publication
    lines = [
        "# Two sites over the emulated link (" + {"dds": "plain DDS", "zenoh-bridge":
                                                  "zenoh bridges"}[res.get("transport", "dds")]
        + ")", "",
        f"Command: `{res['command']}`; link `{res['link']}`: {json.dumps(res['settings'])}.", "",
        "## Model delivery", "",
        f"- revisions published (operator site): {len(L['published'])}; held by the remote "
        f"(its status): {len(L['held'])}; the last of each demonstration held: "
        f"{sum(1 for r in L['demonstrations'] if r['held_ns'] is not None)}/"
        f"{len(L['demonstrations'])}",
        f"- end of demonstration → remote holds its revision: p50 {pct(dl, 50):.2f} s, "
        f"max {max(dl):.2f} s" if dl else "- no revision delivered",
        "- model message (CDR) per revision: " + ", ".join(
            f"{r['message_bytes']} B" for r in L["demonstrations"]) +
        f"; up-link bytes delivered while learning each demonstration (all traffic): " +
        ", ".join(f"{r['link_up_bytes'] / 1000:.0f} kB" for r in L["demonstrations"]) +
        f"; budget at 2 Hz publication: {budget / 1000:.0f} kB per revision", "",
        "## False switches on an alive link", "",
        "| heartbeat_timeout | minutes | false switches | teleop share | link delivered up / down "
        "(B/s) | heartbeat gap at the remote p50 / p99 / max (s) |", "|---|---|---|---|---|---|"]
    for a in res["alive"]:
        r, g = a.get("link_rate"), a.get("heartbeat_gap_s") or {}
        lines.append(f"| {a['heartbeat_timeout']} s | {a['seconds'] / 60:.1f} | {a['switches']} | "
                     f"{100 * a['teleop_fraction']:.0f} % | "
                     + (f"{r['up']['delivered_Bps']:.0f} / {r['down']['delivered_Bps']:.0f}"
                        if r else "") + " | "
                     + " / ".join("-" if g.get(k) is None else f"{g[k]:.3f}"
                                  for k in ("p50", "p99", "max")) + " |")
    lines += [
        "", "## Outages" if res.get("outages") else "",
        (f"- {res['outages']['outages']} outages of {res['outages']['length_s']} s every "
         f"{res['outages']['period_s']} s (heartbeat_timeout {res['outages']['heartbeat_timeout']}"
         f" s): switched in {res['outages']['switched']}, false switches outside them "
         f"{res['outages']['false_switches']}, teleop again after the restore: "
         f"{res['outages']['resume_s']} s") if res.get("outages") else "",
        "", "## Cuts in both directions", "",
        f"- {len(res['cuts'])} cuts, {len(valid)} with the remote in teleop at the cut "
        f"(heartbeat_timeout {res['heartbeat_timeout_cuts']} s)",
        f"- switched to autonomous: {sum(1 for c in valid if c['switched'])}/{len(valid)}; "
        f"within timeout + one period ({bound:.2f} s) of the last heartbeat delivered into "
        f"the remote site (+40 ms status allowance): "
        f"{sum(1 for x in lat if x <= bound + 0.04)}/{len(valid)}",
        f"- switch latency p50 {pct(lat, 50):.3f} s, max {max(lat):.3f} s" if lat else "",
        f"- finished within 1 cm: {sum(1 for e in err if e < 1)}/{len(valid)} "
        f"(end error p50 {pct(err, 50):.2f} cm, max {max(err):.2f} cm)" if err else "",
        f"- teleop again after the restore: {len(resume)}/{len(res['cuts'])}, "
        f"p50 {pct(resume, 50):.2f} s, max {max(resume):.2f} s" if resume else "",
        "", "![link throughput](fig_link.svg)", "",
        "Resident memory (kB, first / max / last sample, once a second): " + "; ".join(
            f"{n} {v['first_kb']} / {v['max_kb']} / {v['last_kb']}"
            for n, v in (res.get("rss") or {}).items() if v)
        + "; the link's queues at most " + ", ".join(
            f"{d} {res['link_stats'][d].get('queue_max_bytes')} B"
            for d in ("up", "down")) + " (their bound: the profile's `queue_bytes`)", "",
        "## Link counters", "", "```", json.dumps({d: {k: v for k, v in res["link_stats"][d].items()
                                                      if not isinstance(v, dict)}
                                                  for d in ("up", "down")}, indent=1), "```"]
    (out / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


if __name__ == "__main__":
    raise SystemExit(main())
