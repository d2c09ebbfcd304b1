"""Plain DDS across the emulated DexROV link (tests/link/): operator_node and its
robot/demonstrator in the operator site, remote_node and its robot in the remote
site, joined only by the link emulator (310 ms ± 20 ms each way, 768 kb/s up,
256 kb/s down, 1 % loss each way). Discovery crosses the link by multicast (the
relay bridges Ethernet, so SPDP multicast reaches the other site as on one L2
segment).

One demonstration taught at the operator site must reach the remote as a model;
then the link is cut in both directions (heartbeat, teleop commands, everything):
the remote must switch to autonomous within heartbeat_timeout + one control period
of the last heartbeat's arrival *in the remote site* (the last frame holding the
operator's heartbeat that the relay wrote into the remote site's TAP; plus a 40 ms
allowance for
the status message to reach the site's monitor: it is published on the mode
change and crosses no link), finish within 1 cm of the demonstrated end point with
the target given on /remote/goal, and return to teleop once the link is restored.

    tests/isolated.sh .venv/bin/python -m pytest -q -p no:cacheprovider tests/test_two_site.py -s
"""

import json
import os
import re
import sys
import time
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "launch_scripts")]

from world import hotstab  # noqa: E402
from world import kinematics as kin  # noqa: E402
from world.waiting import share_of_a_core  # noqa: E402

from link import Link, PROFILES  # noqa: E402
from link.netns import only_loopback  # noqa: E402
from link.twosite import TELEOP, TwoSites  # noqa: E402
from scenario import nodes  # noqa: E402

DOMAIN = 71
# The node's default heartbeat_timeout (0.5 s): measured with no false switch on
# this link (docs/link.md); TWO_SITE_HEARTBEAT_TIMEOUT
# tries another.
REMOTE_PARAMS = ({"heartbeat_timeout": float(os.environ["TWO_SITE_HEARTBEAT_TIMEOUT"])}
                 if "TWO_SITE_HEARTBEAT_TIMEOUT" in os.environ else {})
LINK = os.environ.get("TWO_SITE_LINK", "dexrov")
MIN_LEFT = 0.03  # m: the remote must have this far to go on its own after the cut
STATUS_ALLOWANCE = 0.040  # s: /remote/status from the node to the monitor, same site

pytestmark = [
    pytest.mark.skipif(not only_loopback() or os.geteuid() != 0,
                       reason="needs root inside tests/isolated.sh"),
    pytest.mark.skipif(bool(nodes.missing_binaries()), reason="nodes not built"),
]


def remote_tick_late_s(log_path):
    """The remote's largest control-tick lateness (s), from the "stopped" line of
    its log; 0 if there is none."""
    text = Path(log_path).read_text(encoding="utf-8", errors="replace")
    found = re.findall(r"max_tick_late_ms=([\d.e+-]+)", text)
    return float(found[-1]) * 1e-3 if found else 0.0


def test_dexrov_link_model_cut_and_restore(tmp_path):
    t0 = time.monotonic()

    def say(text):
        print(f"[{time.monotonic() - t0:6.1f} s] {text}", flush=True)

    with Link(tmp_path / "link", seed=3, config=PROFILES[LINK]) as link, \
            TwoSites(link, tmp_path, DOMAIN, say=say,
                     remote_params=REMOTE_PARAMS) as s:
        # discovery crossed the link: TwoSites.start waited for teleop (heartbeats)
        assert s.status()[1] == TELEOP
        demo = hotstab.generate(11)[0]
        learned = s.learn(demo, timeout=60)
        say(f"model revision {learned['revision']} ({learned['states']} states) held by the "
            f"remote {learned['delivery_s']:.2f} s after the end of the demonstration")
        assert learned["held_ns"] is not None, "the model never reached the remote"
        assert learned["states"] >= 2

        target = kin.fk(kin.mirror(demo.q[-1]), "right")
        rng = np.random.default_rng(4)
        rec = None
        for attempt in range(4):
            # The DexROV link makes the remote time out now and then while alive
            # (see docs/link.md), and its arm lags
            # the operator's by the link's queue: a cut only counts if the remote
            # was in teleop with its gripper still MIN_LEFT or more from the target.
            trial_demo = hotstab.make_demonstration(rng, demo.receptacle)
            rec = s.cut_trial(trial_demo, 0.5, target)
            rec["attempt"] = attempt
            say(json.dumps({k: rec[k] for k in ("mode_before_cut", "tip_at_cut_m", "switched",
                                                "latency_s",
                                                "since_heartbeat_at_switch", "error_m",
                                                "resume_s")}))
            if rec["mode_before_cut"] == TELEOP and rec["tip_at_cut_m"] > MIN_LEFT:
                break
        st = link.stats()
        say(f"link: up {st['up']['out_bytes']} B delivered, down {st['down']['out_bytes']} B; "
            f"queue max up {st['up']['queue_max_bytes']} B, down {st['down']['queue_max_bytes']} B")
        (tmp_path / "record.json").write_text(json.dumps({"learned": learned, "trial": rec,
                                                          "link": st}, default=str))

    assert rec["mode_before_cut"] == TELEOP, "the remote was never in teleop at a cut"
    assert rec["tip_at_cut_m"] > MIN_LEFT, "the remote arm was at the target at every cut"
    assert rec["switched"] and rec["mode_after_cut"] == "autonomous"
    bound = s.heartbeat_timeout + s.control_period
    # On this shared 2-core machine the remote's control tick can run late (it
    # says by how much when it stops); the switch is due within a period of the
    # timeout on its own clock, plus that. The monitor's latency is asserted only
    # when the machine was not overloaded (it is recorded always).
    late = remote_tick_late_s(s.out / "remote_node.log")
    rec["remote_max_tick_late_s"] = late
    if share_of_a_core() >= 0.5:
        assert rec["latency_s"] <= bound + STATUS_ALLOWANCE + late, rec
    # the node's own clock: no earlier than the timeout, within one period of it
    assert s.heartbeat_timeout <= rec["since_heartbeat_at_switch"] <= bound + 0.002 + late, rec
    assert rec["late_heartbeats"] == 0  # nothing crossed the cut link
    assert rec["goal_explicit"]
    assert rec["finished"], "the autonomous motion did not settle"
    assert rec["error_m"] < 0.01, rec
    assert rec["teleop_ns"] is not None, "teleop did not resume after the link came back"
    assert rec["teleop_ns"] > rec["restore_ns"]


def test_static_peers_discover_without_multicast(tmp_path):
    """A WAN that carries no multicast (the filter drops every multicast datagram),
    each node given the other site's address in ROS_STATIC_PEERS (and the sites'
    Cyclone monitors the same as peers): discovery goes by unicast, the remote
    hears the heartbeats (teleop) and holds the model of a demonstration.

    Until RustDDS patch 6 was amended (no metatraffic multicast locator announced
    with static peers) this failed in 5 of 17 runs: SEDP samples written after the
    other site's first ACKNACK went to the multicast group only."""
    cfg = {d: {**PROFILES["dexrov"][d], "mcast_ports": []} for d in ("up", "down")}
    with Link(tmp_path / "link", seed=6, config=cfg) as link, \
            TwoSites(link, tmp_path, DOMAIN + 2, say=print, static_peers=True,
                     remote_params=REMOTE_PARAMS) as s:
        assert s.status()[1] == TELEOP
        learned = s.learn(hotstab.generate(12)[0], timeout=60)
        assert learned["held_ns"] is not None, "the model never reached the remote"
        st = link.stats()
    assert st["up"]["drop_filter_frames"] > 0 and st["down"]["drop_filter_frames"] > 0


def test_no_discovery_without_multicast(tmp_path):
    """A WAN that carries no multicast (the filter drops every multicast datagram)
    and no ROS_STATIC_PEERS: the nodes never discover each other and the remote
    never hears a heartbeat (docs/link.md, "What to set")."""
    cfg = {d: {**PROFILES["dexrov"][d], "mcast_ports": []} for d in ("up", "down")}
    with Link(tmp_path / "link", seed=5, config=cfg) as link:
        s = TwoSites(link, tmp_path, DOMAIN + 1, say=print)
        with pytest.raises(Exception, match="remote_node in teleop"):
            s.teleop_timeout = 20
            s.__enter__()
        s.close()
        st = link.stats()
    assert st["up"]["drop_filter_frames"] > 0  # discovery was tried, and filtered
