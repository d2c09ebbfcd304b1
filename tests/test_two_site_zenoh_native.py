"""ros2-client's native Zenoh backend across the emulated DexROV link, no DDS at all
(issue 11, item 3): the probe of `tests/link/zenoh_native/` (built by
`tests/link/build_zenoh_native.sh`, not by tests/run.sh), its operator role in the
operator site publishing a 20 Hz `/teleop/heartbeat` and a model-sized message every
5 s, its remote role in the remote site subscribing, the two zenoh peers on one TCP
connection across the link (`link.zenoh_native`).

It checks that the heartbeats and the models cross, that after a cut in both
directions the heartbeats come back, and that nothing but that TCP connection was
on the link. It does not check the latching of the model: the backend does not
latch (docs/link.md); the run reports it.

    tests/link/build_zenoh_native.sh
    tests/isolated.sh .venv/bin/python -m pytest -q -p no:cacheprovider tests/test_two_site_zenoh_native.py -s
"""

import json
import os
import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE)]

from link import zenoh_native  # noqa: E402
from link.netns import only_loopback  # noqa: E402

BINARY = zenoh_native.probe_binary()

pytestmark = [
    pytest.mark.skipif(not only_loopback() or os.geteuid() != 0,
                       reason="needs root inside tests/isolated.sh"),
    pytest.mark.skipif(BINARY is None,
                       reason="native zenoh probe not built: run "
                              "tests/link/build_zenoh_native.sh (tests/run.sh does not)"),
]


def test_native_zenoh_heartbeat_model_cut_restore(tmp_path):
    res = zenoh_native.run("dexrov", tmp_path, BINARY, alive_s=20.0, cuts=(3.0,),
                           settle_s=8.0, restart_remote=True, say=lambda s: print(s, flush=True))
    print(json.dumps(res, indent=1))
    assert res["first_heartbeat_s"] is not None, "no heartbeat crossed the link"
    alive = res["alive"]
    assert alive["received"] >= 0.9 * alive["expected"], alive
    assert alive["latency_p50_s"] < 0.6, alive  # 310 ms ± 20 ms one way, 1 % loss
    assert res["model"]["received"] >= 2, res["model"]
    (cut,) = res["cuts"]
    assert cut["first_fresh_after_restore_s"] is not None, "heartbeats did not come back"
    for d in ("up", "down"):
        ports = res["whole_run_link"][d]["by_port"]
        assert set(ports) <= {"ip6"}, ports  # only TCP (IP protocol 6) was offered
    assert res["operator_exited"] is None
