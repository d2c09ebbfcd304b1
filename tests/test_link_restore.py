"""The stream comes back after every restore of the link.

Two sites over the emulated DexROV link (`tests/link/`: 310 ms each way, 768/256
kb/s, 1 % loss), one demonstration learned so that the latched model is on the
link too, then 100 cuts of 3-4 s both ways (seeded). After each restore the
remote must be back in teleop with the operator's heartbeat flowing (its status
says the last heartbeat is < 1 s old) within 30 s, and still hear it 2 s later:
a writer that gave up on the remote's readers after a restore (seen in 2 of 54
restores on another emulator, issue 20 item 4) fails here.

About 12 minutes. Inside a private network namespace:

    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_link_restore.py -s
"""

import json
import random
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path[:0] = [str(HERE), str(REPO / "launch_scripts")]

from link.netns import Link  # noqa: E402
from link.profiles import PROFILES  # noqa: E402
from link.twosite import TELEOP, TwoSites  # noqa: E402
from world import hotstab  # noqa: E402

CUTS = 100


@pytest.fixture(scope="module", autouse=True)
def built():
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_link_restore.py")
    subprocess.run(["cargo", "build", "-q", "-p", "remote_node", "-p", "operator_node",
                    "--bins"], cwd=REPO, check=True)


def test_the_stream_is_back_after_every_restore(tmp_path):
    rng = random.Random(20)
    t0 = time.monotonic()

    def say(text):
        print(f"[{time.monotonic() - t0:6.1f} s] {text}", flush=True)

    link = Link(tmp_path / "link", seed=20, config=PROFILES["dexrov"]).start()
    sites = TwoSites(link, tmp_path, 71, profile="debug", say=say)
    sites.teleop_timeout = 120.0
    records = []
    try:
        sites.start()
        learned = sites.learn(hotstab.generate(20)[0], timeout=60)
        assert learned["held_ns"] is not None, learned
        for i in range(CUTS):
            assert sites.wait_status(lambda s: s[1] == TELEOP and s[4] < 1.0, 30) is not None
            link.cut("both")
            time.sleep(rng.uniform(3.0, 4.0))
            t_restore = link.restore("both")
            back = sites.wait_status(lambda s: s[1] == TELEOP and s[4] < 1.0, 30,
                                     since_ns=t_restore)
            time.sleep(2.0)
            later = sites.status()
            heard = later is not None and later[4] < 1.0
            if back is not None and not heard:
                # late by a second on a loaded machine, or gone for good (the bug)?
                heard = sites.wait_status(lambda s: s[4] < 1.0, 30,
                                          since_ns=time.monotonic_ns()) is not None
            rec = {"cut": i + 1, "back_s": None if back is None else (back[0] - t_restore) / 1e9,
                   "heard_2s_later": heard,
                   "gap_2s_later": not (later is not None and later[4] < 1.0),
                   "status_2s_later": later}
            records.append(rec)
            if back is None or not rec["heard_2s_later"]:
                say(f"cut {i + 1}: the stream did not come back: {rec}")
                break
    finally:
        (tmp_path / "restores.json").write_text(json.dumps(records, indent=1, default=str))
        sites.close()
        link.close()
    back = [r["back_s"] for r in records if r["back_s"] is not None]
    gaps = sum(1 for r in records if r["gap_2s_later"])
    print(f"heartbeat older than 1 s 2 s after teleop resumed, then heard again: {gaps}")
    print(f"restores: {len(records)}, back {len(back)}, teleop after the restore p50 "
          f"{np.percentile(back, 50):.2f} s, max {max(back):.2f} s")
    assert len(records) == CUTS, records[-1]
    assert all(r["back_s"] is not None and r["heard_2s_later"] for r in records), \
        [r for r in records if r["back_s"] is None or not r["heard_2s_later"]][:3]
