"""The two sites across the emulated DexROV link through zenoh: one zenoh/ROS 2 DDS
bridge per site (zenoh-plugin-ros2dds 1.10.2, `link.zenoh_bridge`), the bridges
talking over one TCP connection across the link; each site's DDS stays in its
site (the relay drops all multicast, so DDS discovery cannot cross).

As tests/test_two_site.py (plain DDS): one demonstration taught at the operator
site must reach the remote as a model; a cut in both directions must switch the
remote to autonomous within heartbeat_timeout + one control period of the last
heartbeat delivered into the remote site, finish within 1 cm, and return to
teleop after the restore. Then: remote_node restarted must get the latched model
again (TRANSIENT_LOCAL through the bridges' publication cache), and the link must
have carried nothing but the bridges' TCP.

The bridge is built by tests/link/build_zenoh.sh (tests/run.sh runs it before the
tests and sets HSMM_REQUIRE_ZENOH=1: a missing build is then a failure, not a skip).

    tests/link/build_zenoh.sh
    tests/isolated.sh .venv/bin/python -m pytest -q -p no:cacheprovider tests/test_two_site_zenoh.py -s
"""

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "launch_scripts")]

from world import hotstab  # noqa: E402
from world import kinematics as kin  # noqa: E402

from link import Link, PROFILES  # noqa: E402
from link import zenoh_bridge  # noqa: E402
from link.netns import only_loopback  # noqa: E402
from link.twosite import TELEOP, TwoSites  # noqa: E402
from scenario import nodes  # noqa: E402
from scenario.linksuite import restart_remote  # noqa: E402

DOMAIN = 73
HEARTBEAT_TIMEOUT = float(os.environ.get("TWO_SITE_HEARTBEAT_TIMEOUT", "1.5"))
LINK = os.environ.get("TWO_SITE_LINK", "dexrov")
MIN_LEFT = 0.03  # m: the remote must have this far to go on its own after the cut
STATUS_ALLOWANCE = 0.040  # s: /remote/status from the node to the monitor, same site
REQUIRED = os.environ.get("HSMM_REQUIRE_ZENOH") == "1"
BINARY = zenoh_bridge.bridge_binary()

pytestmark = [
    pytest.mark.skipif(not only_loopback() or os.geteuid() != 0,
                       reason="needs root inside tests/isolated.sh"),
    pytest.mark.skipif(bool(nodes.missing_binaries()), reason="nodes not built"),
    pytest.mark.skipif(BINARY is None and not REQUIRED,
                       reason="zenoh bridge not built: run tests/link/build_zenoh.sh "
                              "(tests/run.sh does, and then requires it)"),
]


def test_zenoh_bridge_model_cut_restore_and_latched_model(tmp_path):
    assert BINARY is not None, "HSMM_REQUIRE_ZENOH=1 but tests/link/build_zenoh.sh --check fails"
    t0 = time.monotonic()

    def say(text):
        print(f"[{time.monotonic() - t0:6.1f} s] {text}", flush=True)

    with Link(tmp_path / "link", seed=3, config=PROFILES[LINK]) as link, \
            TwoSites(link, tmp_path, DOMAIN, say=say, transport="zenoh-bridge",
                     remote_params={"heartbeat_timeout": HEARTBEAT_TIMEOUT}) as s:
        assert s.status()[1] == TELEOP  # heartbeats crossed through the bridges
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
            trial_demo = hotstab.make_demonstration(rng, demo.receptacle)
            rec = s.cut_trial(trial_demo, 0.5, target)
            rec["attempt"] = attempt
            say(json.dumps({k: rec[k] for k in ("mode_before_cut", "tip_at_cut_m", "switched",
                                                "latency_s", "since_heartbeat_at_switch",
                                                "error_m", "resume_s")}))
            if rec["mode_before_cut"] == TELEOP and rec["tip_at_cut_m"] > MIN_LEFT:
                break

        # the latched model again, to a remote_node that starts after it was published
        t_restart = time.monotonic_ns()
        restart_remote(s, {"heartbeat_timeout": HEARTBEAT_TIMEOUT})
        relatched = s.wait_status(lambda x: x[2] == learned["model_id"]
                                  and x[3] >= learned["revision"], 30, since_ns=t_restart)
        say(f"restarted remote_node: latched model back after "
            f"{None if relatched is None else (relatched[0] - t_restart) / 1e9} s")
        st = link.stats()
        only_zenoh, detail = zenoh_bridge.only_zenoh_crossed(st)
        say(f"link: up {st['up']['out_bytes']} B delivered, down {st['down']['out_bytes']} B; "
            f"{json.dumps(detail)}")
        (tmp_path / "record.json").write_text(json.dumps({"learned": learned, "trial": rec,
                                                          "link": st}, default=str))

    assert rec["mode_before_cut"] == TELEOP, "the remote was never in teleop at a cut"
    assert rec["tip_at_cut_m"] > MIN_LEFT, "the remote arm was at the target at every cut"
    assert rec["switched"] and rec["mode_after_cut"] == "autonomous"
    bound = s.heartbeat_timeout + s.control_period
    assert rec["latency_s"] <= bound + STATUS_ALLOWANCE, rec
    assert s.heartbeat_timeout <= rec["since_heartbeat_at_switch"] <= bound + 0.002, rec
    assert rec["late_heartbeats"] == 0  # nothing crossed the cut link
    assert rec["goal_explicit"]
    assert rec["finished"], "the autonomous motion did not settle"
    assert rec["error_m"] < 0.01, rec
    assert rec["teleop_ns"] is not None, "teleop did not resume after the link came back"
    assert relatched is not None, "the restarted remote_node never got the latched model"
    assert only_zenoh, detail
