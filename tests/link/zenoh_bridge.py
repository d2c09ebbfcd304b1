"""The two sites joined by zenoh instead of DDS: one zenoh/ROS 2 DDS bridge per site
(`tests/link/zenoh_bridge/`: zenoh 1.10.2 with zenoh-plugin-ros2dds 1.10.2, the
engine of upstream's `zenoh-bridge-ros2dds`; built by `tests/link/build_zenoh.sh`
into a cache outside the clone).

Each site keeps its own DDS (same domain id in both; the nodes, sims and agents
discover each other by SPDP multicast *inside* the site). The relay drops every
multicast datagram (`mcast_ports: []`), so DDS discovery cannot cross and no DDS
endpoint of one site ever matches one of the other: the only traffic on the link
is the zenoh session between the two bridges, one TCP connection from the operator
site's bridge to `tcp/10.77.0.2:7447` in the remote site (zenoh's own multicast
scouting is off). Each bridge routes only the topics that have to cross
(`allow`: the operator's model, heartbeat and teleop commands up, the remote's
status down); everything else (robot topics, services, parameters, actions) stays
in its site.

The latched `/hsmm/model` (TRANSIENT_LOCAL, reliable) crosses as the plugin does it
for any TRANSIENT_LOCAL writer: the operator site's bridge keeps the last samples
in a zenoh publication cache, the remote site's bridge queries it when a
TRANSIENT_LOCAL reader appears there, and re-offers them from a TRANSIENT_LOCAL
DDS writer of its own.
"""

import json
import os
import subprocess
from pathlib import Path

from scenario.procs import Proc

from .agent import CYCLONE_URI

HERE = Path(__file__).resolve().parent
BUILD = HERE / "build_zenoh.sh"
PORT = 7447
UP_TOPICS = ["/hsmm/model", "/teleop/heartbeat", "/teleop/command"]  # operator → remote
DOWN_TOPICS = ["/remote/status"]  # remote → operator
TRANSPORTS = ("dds", "zenoh-bridge")


def bridge_binary(build=False):
    """The bridge binary's path if the cache holds a good build (after building it
    when `build`), else None. Building needs the network: not inside isolated.sh."""
    args = [str(BUILD)] + ([] if build else ["--check"])
    r = subprocess.run(args, stdout=subprocess.PIPE, text=True)
    path = r.stdout.strip().splitlines()[-1] if r.returncode == 0 and r.stdout.strip() else ""
    return path if path and os.access(path, os.X_OK) else None


def site_config(site, domain_id, server_addr, ros2dds=None):
    """The zenoh + ros2dds plugin configuration of one site's bridge (JSON, which is
    JSON5): the remote site's bridge listens, the operator site's connects.
    `ros2dds`: more settings of the plugin (e.g. `pub_max_frequencies`), both sites;
    from the environment's `HSMM_ZENOH_ROS2DDS` (a JSON object) if None."""
    if ros2dds is None:
        ros2dds = json.loads(os.environ.get("HSMM_ZENOH_ROS2DDS") or "{}")
    if site == "op":
        allow = {"publishers": UP_TOPICS, "subscribers": DOWN_TOPICS}
        endpoints = {"connect": {"endpoints": [f"tcp/{server_addr}:{PORT}"]}}
    else:
        allow = {"publishers": DOWN_TOPICS, "subscribers": UP_TOPICS}
        endpoints = {"listen": {"endpoints": [f"tcp/{server_addr}:{PORT}"]}}
    return {
        "mode": "router",
        **endpoints,
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": False}},
        "plugins": {"ros2dds": {
            "domain": int(domain_id),
            "nodename": f"zenoh_bridge_{site}",
            "allow": allow,
            **ros2dds,
        }},
    }


def start_bridges(link, out_dir, domain_id, group, binary):
    """Start one bridge per site (remote site's first: it listens) as `Proc`s of
    `group`; returns them (op, rem)."""
    out = Path(out_dir)
    env = {"CYCLONEDDS_URI": CYCLONE_URI, "RUST_LOG": os.environ.get("ZENOH_BRIDGE_LOG", "z=info"),
           "ROS_DISTRO": "jazzy"}
    procs = {}
    for site in ("rem", "op"):
        cfg = out / f"zenoh_bridge_{site}.json5"
        cfg.write_text(json.dumps(site_config(site, domain_id, link.address("rem")), indent=1))
        procs[site] = group.add(Proc(f"zenoh_bridge_{site}", link.argv(site, [binary, cfg]),
                                     out / f"zenoh_bridge_{site}.log", env=env))
        procs[site].start()
    return procs["op"], procs["rem"]


def only_zenoh_crossed(stats):
    """From `link.stats()`: (ok, detail). ok when every frame the relay delivered was
    the bridges' TCP: every UDP datagram offered to the link was multicast (DDS
    discovery of a site, SPDP) and the filter dropped them all, no unicast UDP (DDS
    user traffic or unicast discovery) was offered at all, and TCP frames went
    both ways. IGMP ("ip2": the kernel's multicast membership reports when a site's
    DDS joins its groups, a few frames, not DDS) is allowed and reported."""
    detail = {}
    ok = True
    for d in ("up", "down"):
        bp = stats["by_port"][d]
        unicast_udp = {k: v for k, v in bp.items() if k.startswith("u")}
        other = {k: v for k, v in bp.items()
                 if not (k.startswith("m") or k in ("ip6", "ip2"))}
        mcast = sum(v[0] for k, v in bp.items() if k.startswith("m"))
        tcp = bp.get("ip6", [0, 0])
        detail[d] = {"tcp_frames": tcp[0], "tcp_bytes": tcp[1], "multicast_offered": mcast,
                     "drop_filter_frames": stats[d]["drop_filter_frames"],
                     "igmp_frames": bp.get("ip2", [0, 0])[0], "other": other}
        ok = ok and not unicast_udp and not other and tcp[0] > 0 \
            and stats[d]["drop_filter_frames"] == mcast
    return ok, detail
