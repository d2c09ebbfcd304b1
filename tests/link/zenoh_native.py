"""ros2-client's native Zenoh backend across the link (issue 11, item 3): no DDS at
all, the probe's two roles talking zenoh peer to peer over one TCP connection.

The probe (`tests/link/zenoh_native/`, built by `tests/link/build_zenoh_native.sh`
into a cache outside the clone) runs `operator` in the operator site (20 Hz
`/teleop/heartbeat`, a model-sized `/hsmm/model` revision every few seconds) and
`remote` in the remote site (subscribes, logs arrivals as JSON lines). The remote
site's peer listens on `tcp/10.77.0.2:7447`, the operator site's connects; zenoh's
multicast scouting and gossip are off, and the relay drops every multicast
datagram anyway (`mcast_ports: []`).

    tests/link/build_zenoh_native.sh
    tests/isolated.sh .venv/bin/python -m link.zenoh_native --link dexrov --alive 120 \
        --cuts 4,15 --out out/zenoh_native     # PYTHONPATH=tests

prints a JSON summary (see `summarize`) and leaves the logs in --out.
"""

import argparse
import json
import os
import subprocess
import time
from pathlib import Path

from .netns import Link
from .profiles import PROFILES

HERE = Path(__file__).resolve().parent
BUILD = HERE / "build_zenoh_native.sh"
PORT = 7447
TIMEOUT_S = 0.5  # remote_node's heartbeat_timeout


def probe_binary(build=False):
    """The probe's path if the cache holds a good build (after building it when
    `build`), else None. Building needs the network: not inside isolated.sh."""
    args = [str(BUILD)] + ([] if build else ["--check"])
    r = subprocess.run(args, stdout=subprocess.PIPE, text=True)
    path = r.stdout.strip().splitlines()[-1] if r.returncode == 0 and r.stdout.strip() else ""
    return path if path and os.access(path, os.X_OK) else None


TOPOLOGIES = ("peers", "routers")


def session_config(role, server_addr, topology="peers", site=None, wan="tcp"):
    """The zenoh session of one role (JSON is JSON5). "peers": the two probes are
    peers, the remote's listens on the link. "routers": one zenoh router per site
    (`router` role; the remote site's listens on the link, the operator site's
    connects), each probe a client of its site's router on loopback. `wan`: the
    protocol of the link's zenoh connection, "tcp" or "udp" (zenoh's UDP unicast
    link: no retransmission, so no head-of-line blocking, and no repair either)."""
    scouting = {"multicast": {"enabled": False}, "gossip": {"enabled": False}}
    if topology == "routers":
        local = f"tcp/127.0.0.1:{PORT}"
        if role != "router":
            return {"mode": "client", "connect": {"endpoints": [local]}, "scouting": scouting}
        cfg = {"mode": "router", "scouting": scouting,
               "listen": {"endpoints": [local] + ([f"{wan}/{server_addr}:{PORT}"]
                                                  if site == "rem" else [])}}
        if site == "op":
            cfg["connect"] = {"endpoints": [f"{wan}/{server_addr}:{PORT}"]}
        return cfg
    cfg = {"mode": "peer", "scouting": scouting}
    if role == "remote":
        cfg["listen"] = {"endpoints": [f"{wan}/{server_addr}:{PORT}"]}
    else:
        cfg["connect"] = {"endpoints": [f"{wan}/{server_addr}:{PORT}"]}
        cfg["listen"] = {"endpoints": []}
    return cfg


class Probe:
    """The two roles on a `Link`; `start(role)`, `events(role)` (parsed log lines)."""

    def __init__(self, link, out_dir, binary, extra=(), topology="peers", wan="tcp"):
        self.link, self.out, self.binary, self.extra = link, Path(out_dir), binary, list(extra)
        self.topology, self.wan = topology, wan
        self.procs, self.logs, self.n = {}, {}, 0

    def start(self, role, site=None):
        """Start `role` ("operator", "remote", or "router" in `site`)."""
        self.n += 1
        site = site or ("op" if role == "operator" else "rem")
        name = f"router_{site}" if role == "router" else role
        cfg = self.out / f"zenoh_{name}.json5"
        cfg.write_text(json.dumps(session_config(role, self.link.address("rem"), self.topology,
                                                 site, self.wan), indent=1))
        log = self.out / f"{name}-{self.n}.jsonl"
        args = [self.binary, role, cfg] + (self.extra if role == "operator" else [])
        env = dict(os.environ, RUST_LOG=os.environ.get("ZENOH_NATIVE_LOG", "zenoh=warn"))
        self.procs[name] = self.link.popen(site, args, stdout=open(log, "wb"),
                                           stderr=open(log.with_suffix(".err"), "wb"),
                                           stdin=subprocess.DEVNULL, env=env)
        self.logs.setdefault(name, []).append(log)
        return log

    def stop(self, role):
        p = self.procs.pop(role, None)
        if p is not None and p.poll() is None:
            p.terminate()
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def close(self):
        for role in list(self.procs):
            self.stop(role)

    def events(self, role, which=-1):
        out = []
        for line in self.logs[role][which].read_text().splitlines():
            try:
                out.append(json.loads(line))
            except ValueError:
                pass  # a line cut by a kill
        return out

    def wait_for(self, role, pred, timeout, which=-1):
        deadline = time.time() + timeout
        while time.time() < deadline:
            for e in self.events(role, which):
                if pred(e):
                    return e
            time.sleep(0.05)
        return None


def pct(xs, q):
    if not xs:
        return None
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(round(q * (len(xs) - 1))))]


def heartbeat_figures(recv, t0_ns, t1_ns):
    """Gaps and latency of the heartbeats that arrived in [t0, t1] (CLOCK_REALTIME)."""
    hb = [e for e in recv if e["topic"] == "heartbeat" and t0_ns <= e["t_ns"] <= t1_ns]
    ts = [e["t_ns"] for e in hb]
    gaps = [(b - a) / 1e9 for a, b in zip(ts, ts[1:])]
    lat = [(e["t_ns"] - e["src_ns"]) / 1e9 for e in hb if e.get("src_ns")]
    seqs = [e["seq"] for e in hb]
    return {"received": len(hb),
            "expected": None if not seqs else max(seqs) - min(seqs) + 1,
            "gaps_over_timeout": sum(g > TIMEOUT_S for g in gaps),
            "gaps_over_1_5s": sum(g > 1.5 for g in gaps),
            "gap_p50_s": pct(gaps, 0.5), "gap_p99_s": pct(gaps, 0.99),
            "gap_max_s": max(gaps) if gaps else None,
            "latency_p50_s": pct(lat, 0.5), "latency_p99_s": pct(lat, 0.99),
            "latency_max_s": max(lat) if lat else None}


def model_figures(pub, recv, until_ns, since_ns=0):
    """Revisions published in [since_ns, until_ns) and their first arrival."""
    sent = {e["revision"]: e["t_ns"] for e in pub
            if e["topic"] == "model" and since_ns <= e["t_ns"] < until_ns}
    got = {}
    for e in recv:
        if e["topic"] == "model" and e["revision"] not in got:
            got[e["revision"]] = e["t_ns"]
    delays = [(got[r] - t) / 1e9 for r, t in sent.items() if r in got]
    return {"published": len(sent), "received": sum(r in got for r in sent),
            "delivery_p50_s": pct(delays, 0.5), "delivery_max_s": max(delays) if delays else None}


def link_bytes(st, seconds):
    d = {}
    for k in ("up", "down"):
        c = st[k]
        d[k] = {"offered_bytes": c["in_bytes"], "delivered_bytes": c["out_bytes"],
                "delivered_kbps": round(c["out_bytes"] * 8 / seconds / 1000, 1),
                "tail_dropped_frames": c["drop_queue_frames"],
                "lost_frames": c["drop_loss_frames"], "cut_frames": c["drop_cut_frames"],
                "by_port": st["by_port"][k]}
    return d


def run(link_name, out, binary, alive_s=120.0, cuts=(4.0, 15.0), seed=1, extra=(),
        restart_remote=True, settle_s=20.0, topology="peers", wan="tcp", say=print):
    """The measurement: start both roles, `alive_s` of undisturbed link, then each cut
    (both directions, `cuts` seconds each, `settle_s` after each restore), then a
    restarted remote (does it get the last model before the next revision?). Returns
    the summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    config = {k: dict(v, mcast_ports=[]) for k, v in PROFILES[link_name].items()}
    res = {"link": link_name, "alive_s": alive_s, "seed": seed, "topology": topology, "wan": wan,
           "operator_args": list(extra)}
    with Link(out / "link", seed=seed, config=config) as link:
        probe = Probe(link, out, binary, extra, topology, wan)
        try:
            t_start = time.time_ns()
            if topology == "routers":
                probe.start("router", "rem")
                time.sleep(0.3)
                probe.start("router", "op")
            probe.start("remote")
            time.sleep(0.3)  # it listens; the operator connects
            probe.start("operator")
            first = probe.wait_for("remote", lambda e: e.get("ev") == "recv", 60)
            res["first_heartbeat_s"] = None if first is None else (first["t_ns"] - t_start) / 1e9
            say(f"first heartbeat at the remote after {res['first_heartbeat_s']} s")
            if first is None:
                return res
            link.reset()
            t0 = time.time_ns()
            time.sleep(alive_s)
            t1 = time.time_ns()
            st = link.stats()
            recv = [e for e in probe.events("remote") if e.get("ev") == "recv"]
            res["alive"] = heartbeat_figures(recv, t0, t1)
            res["alive_link"] = link_bytes(st, (t1 - t0) / 1e9)
            pub = [e for e in probe.events("operator") if e.get("ev") == "pub"]
            res["alive_model"] = model_figures(pub, recv, t1 - 2_000_000_000, t0)
            say(json.dumps(res["alive"]))
            res["cuts"] = []
            for d in cuts:
                t_cut = time.time_ns()
                link.cut()
                time.sleep(d)
                link.restore()
                t_restore = time.time_ns()
                back = probe.wait_for("remote", lambda e: e.get("ev") == "recv"
                                      and e["topic"] == "heartbeat"
                                      and e["t_ns"] > t_restore, 60)
                fresh = probe.wait_for("remote", lambda e: e.get("ev") == "recv"
                                       and e["topic"] == "heartbeat" and e["t_ns"] > t_restore
                                       and e["src_ns"] > t_restore, 60)
                time.sleep(max(0.0, settle_s - (time.time_ns() - t_restore) / 1e9))
                ev = probe.events("remote")
                recv = [e for e in ev if e.get("ev") == "recv"]
                stale = [e for e in recv if e["topic"] == "heartbeat" and e["t_ns"] > t_restore
                         and t_cut < e["src_ns"] < t_restore]
                models_in_cut = [e["revision"] for e in probe.events("operator")
                                 if e.get("topic") == "model" and e.get("ev") == "pub"
                                 and t_cut < e["t_ns"] < t_restore]
                matched = [(round((e["t_ns"] - t_cut) / 1e9, 2), e["count"]) for e in ev
                           if e.get("ev") == "matched" and e["t_ns"] > t_cut]
                c = {"cut_s": d,
                     "first_after_restore_s": None if back is None
                     else (back["t_ns"] - t_restore) / 1e9,
                     "first_fresh_after_restore_s": None if fresh is None
                     else (fresh["t_ns"] - t_restore) / 1e9,
                     "stale_heartbeats_delivered_after_restore": len(stale),
                     "models_published_in_cut": models_in_cut,
                     "of_them_received": sorted({e["revision"] for e in recv
                                                 if e["topic"] == "model"
                                                 and e["revision"] in models_in_cut}),
                     "remote_matched_publishers_changes_s": matched}
                res["cuts"].append(c)
                say(json.dumps(c))
            t_stop = time.time_ns()
            if restart_remote:
                probe.stop("remote")
                last_model = [e for e in probe.events("operator")
                              if e.get("topic") == "model" and e.get("ev") == "pub"][-1]
                t_r = time.time_ns()
                probe.start("remote")
                got = probe.wait_for("remote", lambda e: e.get("ev") == "recv"
                                     and e["topic"] == "model", 30)
                res["restarted_remote"] = {
                    "last_revision_before_restart": last_model["revision"],
                    "first_model_received": None if got is None else got["revision"],
                    "after_s": None if got is None else (got["t_ns"] - t_r) / 1e9,
                    "latched": got is not None and got["revision"] == last_model["revision"]}
                say(json.dumps(res["restarted_remote"]))
            t_end = time.time_ns()
            res["whole_run_link"] = link_bytes(link.stats(), (t_end - t0) / 1e9)
            pub = [e for e in probe.events("operator", 0) if e.get("ev") == "pub"]
            recv = [e for e in probe.events("remote", 0) if e.get("ev") == "recv"]
            res["model"] = model_figures(pub, recv, t_stop)
            res["model"]["bytes_values"] = next((e["values"] * 8 for e in pub
                                                 if e["topic"] == "model"), None)
            res["model"]["publish_failures"] = sum(not e["ok"] for e in pub)
            res["operator_exited"] = probe.procs["operator"].poll()
        finally:
            probe.close()
    (out / "summary.json").write_text(json.dumps(res, indent=1))
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--link", default="dexrov", choices=sorted(PROFILES))
    ap.add_argument("--alive", type=float, default=120.0, help="seconds of undisturbed link")
    ap.add_argument("--cuts", default="4,15", help="cut durations, seconds, comma separated")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", default="out/zenoh_native")
    ap.add_argument("--no-restart", action="store_true")
    ap.add_argument("--topology", default="peers", choices=TOPOLOGIES)
    ap.add_argument("--wan", default="tcp", choices=("tcp", "udp"))
    ap.add_argument("--probe-arg", action="append", default=[],
                    help="passed to the operator role, e.g. --probe-arg=--heartbeat-rate "
                         "--probe-arg=10")
    a = ap.parse_args(argv)
    binary = probe_binary()
    if binary is None:
        raise SystemExit("probe not built: run tests/link/build_zenoh_native.sh")
    cuts = [float(x) for x in a.cuts.split(",") if x]
    t0 = time.monotonic()
    res = run(a.link, a.out, binary, a.alive, cuts, a.seed, a.probe_arg,
              restart_remote=not a.no_restart, topology=a.topology, wan=a.wan,
              say=lambda s: print(f"[{time.monotonic() - t0:6.1f} s] {s}", flush=True))
    print(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()
