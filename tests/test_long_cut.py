"""The remote hears the operator again after a cut longer than the DDS
participant lease.

RustDDS announces a participant lease of 50 s (5 x its 10 s SPDP period). The
30-minute chaos campaign (docs/chaos.md, seed 1) saw the remote never hear the
operator's heartbeat again after a ~41 s cut (plus up to 10 s since the last
SPDP before it), while its site carried the heartbeats. Here: two sites over the
emulated DexROV link, the remote in teleop, the link cut both ways for 65 s (the
lease expires on both sides), restored; the remote must be back in teleop with
a fresh heartbeat (`since_heartbeat` < 1 s) before it has published 200 more
statuses (20 s of its own 10 Hz ticks: a slow remote on a loaded machine gets
as many ticks) — a count, not a time. (Not the site monitor's heartbeats: its
Cyclone reader, made before the cut, was deaf too; a reader made after the
restore heard the operator at once.)

Failed before patch 15 of vendor/PATCHES.md (2026-12-25: 2 of 2 runs; the
remote in hold with `since_heartbeat` 137 s while a new reader in its site heard
9.5 heartbeats/s; in the second the remote logged the operator's lease expiry
and its rediscovery 20 s later, then no heartbeat): a side whose lease of the
other expired took it back at its next SPDP but never matched its readers and
writers again. Passes with it (3 of 3 runs, back in teleop 1.9, 6.1 and 2.5 s
after the restore).

About 2 minutes. Inside a private network namespace:

    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_long_cut.py -s
"""

import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path[:0] = [str(HERE), str(REPO / "launch_scripts")]

from link.netns import Link  # noqa: E402
from link.profiles import PROFILES  # noqa: E402
from link.twosite import TELEOP, TwoSites  # noqa: E402

CUT_S = 65.0
STATUSES = 200


@pytest.fixture(scope="module", autouse=True)
def built():
    if [name for _, name in socket.if_nameindex()] != ["lo"]:
        pytest.fail("DDS tests must run in a private network namespace: "
                    "tests/isolated.sh .venv/bin/python -m pytest tests/test_long_cut.py")
    subprocess.run(["cargo", "build", "-q", "-p", "remote_node", "-p", "operator_node",
                    "--bins"], cwd=REPO, check=True)


def test_the_remote_hears_the_operator_after_a_cut_longer_than_the_lease(tmp_path):
    link = Link(tmp_path / "link", seed=21, config=PROFILES["dexrov"]).start()
    sites = TwoSites(link, tmp_path, 72, profile="debug", say=print)
    sites.teleop_timeout = 120.0
    try:
        sites.start()
        assert sites.wait_status(lambda s: s[1] == TELEOP and s[4] < 1.0, 60) is not None
        link.cut("both")
        time.sleep(CUT_S)
        t_restore = link.restore("both")
        st0, _ = sites.rem.counts()
        back = None
        wall_cap = time.monotonic() + 600.0  # a hung monitor
        while back is None and time.monotonic() < wall_cap:
            n_st, n_hb = sites.rem.counts()
            fresh = [s for s in sites.rem.statuses(max(0, n_st - 20))
                     if s[0] > t_restore and s[1] == TELEOP and s[4] < 1.0]
            if fresh:
                back = fresh[0]
            elif n_st - st0 >= STATUSES:
                break
            time.sleep(0.05)
        last = sites.status()
        n_st, _ = sites.rem.counts()
    finally:
        sites.close()
        link.close()
    assert back is not None, (f"after a {CUT_S} s cut the remote heard no heartbeat in its "
                              f"{n_st - st0} statuses since the restore; last status {last}")
    print(f"back in teleop {(back[0] - t_restore) / 1e9:.1f} s after the restore "
          f"({CUT_S} s cut)")
