"""The link emulator (tests/link/) measured from outside: UDP probes between the two
sites' namespaces, one-way delay on the machine's one monotonic clock. Settings and
what is measured are compared with the tolerance the sample size allows (binomial
spread for loss); no timing of our own code is asserted.

Run inside tests/isolated.sh (the emulator refuses to run elsewhere):
    tests/isolated.sh .venv/bin/python -m pytest -q tests/test_link_emulator.py
"""

import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from link import Link, PROFILES  # noqa: E402
from link.probe import FRAME_OVERHEAD  # noqa: E402
from link.shaper import Direction  # noqa: E402
from link.netns import only_loopback  # noqa: E402
from world.waiting import share_of_a_core  # noqa: E402

pytestmark = pytest.mark.skipif(not only_loopback() or os.geteuid() != 0,
                                reason="needs root inside tests/isolated.sh")
ENV = dict(os.environ, PYTHONPATH=str(HERE))
# The relay is a user-space process: on a loaded machine it may be scheduled late.
# Lower bounds (never early) are exact; upper bounds on single frames allow this.
LATE = 0.1  # s
PORTS = iter(range(9100, 9200))


@pytest.fixture(scope="module")
def link(tmp_path_factory):
    with Link(tmp_path_factory.mktemp("link"), seed=7) as L:
        yield L


@pytest.fixture
def clear(link):
    link.profile("clear")
    link.reset()
    return link


def probe(link, src, dst, count, interval, size=64, idle=1.5, wait=30):
    """Send `count` probes from site `src` to site `dst`; [[seq, sent, received]]
    (the receiver gives up `wait` s after the last send time if nothing arrives)."""
    port = next(PORTS)
    rx = link.popen(dst, [sys.executable, "-m", "link.probe", "recv", "--port", port,
                          "--duration", count * interval + wait, "--idle", idle],
                    stdout=subprocess.PIPE, env=ENV)
    time.sleep(0.4)  # bound before the first probe
    link.run(src, [sys.executable, "-m", "link.probe", "send", "--to", link.address(dst),
                   "--port", port, "--count", count, "--interval", interval, "--size", size],
             env=ENV, check=True)
    out, _ = rx.communicate(timeout=count * interval + 40)
    return json.loads(out)["probes"]


def one_way(probes):
    return [(r - s) / 1e9 for _, s, r in probes]


def overhead(link, src, dst):
    """The median one-way time of probes over the link with no delay set, just
    before a measurement: what the probes and the relay (user-space processes)
    add on this machine now. On an idle machine ~0.1 ms; at load 20 on 2 cores,
    several ms. Medians are compared after taking it off, and the tolerance
    grows by as much again (the load may change between the two)."""
    return statistics.median(one_way(probe(link, src, dst, 50, 0.01)))


# ---------------------------------------------------------------- pure (virtual time)
def test_shaper_token_bucket_virtual_time():
    """1000-byte frames at 80 kb/s leave one per 0.1 s once the bucket is empty; the
    queue holds what it can and drops the tail."""
    d = Direction("up", rate=80_000, bucket=2000, queue_bytes=5000, delay=0.05)
    for _ in range(10):
        d.push(b"x" * 1000, 0.0)
    # 2 frames pass on the initial bucket, 5 fit in the queue, 3 are dropped
    assert d.c["drop_queue_frames"] == 3
    assert d.stats()["queue_frames"] == 5
    times = []
    t = 0.0
    for _ in range(100):  # bounded: a stall would show as a failure, not a hang
        if not (d.line or d.queue):
            break
        t = d.next_event(t)
        times += [t] * len(d.due(t))
    assert len(times) == 7
    gaps = [b - a for a, b in zip(times[1:], times[2:])]
    assert all(abs(g - 0.1) < 1e-6 for g in gaps), gaps
    assert abs(times[0] - 0.05) < 1e-9


def test_shaper_fifo_versus_reorder():
    for reorder in (False, True):
        d = Direction("up", seed=3, delay=0.1, jitter=0.09, reorder=reorder)
        for i in range(200):
            d.push(i.to_bytes(2, "big"), i * 0.001)
        order = [int.from_bytes(f, "big") for f in d.due(10.0)]
        assert sorted(order) == list(range(200))
        assert (order == list(range(200))) == (not reorder)


def test_shaper_is_deterministic():
    def run():
        d = Direction("down", seed=11, loss=0.3, jitter=0.01, delay=0.01)
        for i in range(300):
            d.push(bytes([i % 256]), i * 0.01)
        return [f for f in d.due(100.0)]
    assert run() == run()


def test_bad_settings_are_refused(clear):
    for bad in ({"loss": 1.5}, {"delay": -1}, {"rate": "fast"}, {"colour": 1},
                {"ge": {"p": 0.1}}, {"queue_bytes": 0}):
        with pytest.raises(RuntimeError, match=next(iter(bad)) if "ge" not in bad else "ge"):
            clear.set("up", **bad)
    assert clear.ctl.get()["up"]["loss"] == 0.0


# ---------------------------------------------------------------- through the namespaces
def test_sites_are_isolated_and_joined_only_by_the_link(clear):
    out = clear.run("op", ["ip", "-o", "link", "show"], capture_output=True, text=True).stdout
    names = sorted(line.split(":")[1].strip().split("@")[0] for line in out.splitlines())
    assert names == ["lo", "tap0"]
    probes = probe(clear, "op", "rem", 20, 0.01)
    assert len(probes) == 20
    st = clear.stats()
    assert st["up"]["out_frames"] >= 20


def test_delay_and_jitter_each_direction(clear):
    base = overhead(clear, "rem", "op")
    clear.set("up", delay=0.15, jitter=0.02)
    clear.set("down", delay=0.05, jitter=0.0)
    up = one_way(probe(clear, "op", "rem", 150, 0.01))
    down = one_way(probe(clear, "rem", "op", 100, 0.01))
    assert len(up) == 150 and len(down) == 100
    assert min(down) >= 0.05
    assert abs(statistics.median(down) - base - 0.05) < 0.05 * 0.05 + 0.002 + base, base
    assert min(up) >= 0.15 - 0.02
    assert sorted(up)[int(0.9 * len(up))] < 0.15 + 0.02 + 0.01
    assert max(up) < 0.15 + 0.02 + LATE
    # FIFO keeps later frames behind earlier ones: the median sits slightly above 0.15
    assert abs(statistics.median(up) - 0.15) < 0.15 * 0.05
    assert statistics.pstdev(up) > 0.004  # the jitter is there


def test_fifo_order_kept_under_jitter(clear):
    clear.set("up", delay=0.05, jitter=0.04)
    got = probe(clear, "op", "rem", 200, 0.002)
    seqs = [s for s, _, _ in got]
    assert seqs == sorted(seqs) and len(seqs) == 200
    clear.set("up", reorder=True)
    got = probe(clear, "op", "rem", 200, 0.002)
    seqs = [s for s, _, _ in got]
    assert len(seqs) == 200 and seqs != sorted(seqs)


def test_bernoulli_loss_rate(clear):
    clear.set("up", loss=0.2)
    n = 2000
    got = probe(clear, "op", "rem", n, 0.001)
    lost = 1 - len(got) / n
    assert abs(lost - 0.2) < 3 * (0.2 * 0.8 / n) ** 0.5  # 3 sd of a binomial: 0.027
    st = clear.stats()["up"]
    assert st["in_frames"] >= n - n // 100  # a loaded kernel may drop a few before the relay
    assert abs(st["drop_loss_frames"] / st["in_frames"] - 0.2) < 3 * (0.2 * 0.8 / n) ** 0.5
    # every probe the emulator dropped is missing at the receiver; on a loaded
    # machine the kernel may drop a few more (TAP queue, socket), never fewer
    assert 0 <= (n - len(got)) - st["drop_loss_frames"] <= n // 100


def bursts(received, n):
    have = set(s for s, _, _ in received)
    runs, cur = [], 0
    for i in range(n):
        if i in have:
            if cur:
                runs.append(cur)
            cur = 0
        else:
            cur += 1
    if cur:
        runs.append(cur)
    return runs


def test_gilbert_elliott_loss_is_bursty(clear):
    """p = 0.02, r = 0.25: mean loss 0.02 / 0.27 = 7.4 %, mean burst 4 frames;
    Bernoulli at the same rate has bursts of 1.08 frames on average."""
    n = 3000
    clear.set("up", ge={"p": 0.02, "r": 0.25})
    ge = probe(clear, "op", "rem", n, 0.0007)
    clear.set("up", ge=None, loss=0.074)
    be = probe(clear, "op", "rem", n, 0.0007)
    ge_loss, be_loss = 1 - len(ge) / n, 1 - len(be) / n
    ge_runs, be_runs = bursts(ge, n), bursts(be, n)
    assert abs(ge_loss - 0.074) < 0.03  # bursts make its spread wider than binomial
    assert abs(be_loss - 0.074) < 0.015
    assert statistics.mean(ge_runs) > 2.5
    assert statistics.mean(be_runs) < 1.5


def test_rate_limit_and_bounded_queue(clear):
    """1 Mb/s, probes offered at ~2 Mb/s: what arrives comes at the set rate, the
    queue never holds more than its limit, the excess is tail-dropped, and no probe
    waits longer than a full queue takes to drain."""
    rate, qbytes, size = 1_000_000, 20_000, 1000
    frame = size + FRAME_OVERHEAD
    clear.set("up", rate=rate, bucket=3028, queue_bytes=qbytes)
    n, interval = 500, frame * 8 / (2 * rate)
    got = probe(clear, "op", "rem", n, interval, size=size)
    st = clear.stats()["up"]
    recv = sorted(r for _, _, r in got)
    # steady state: the middle 80 % of arrivals
    a, b = len(recv) // 10, len(recv) * 9 // 10
    measured = (b - a) * frame * 8 / ((recv[b] - recv[a]) / 1e9)
    # Never above the rate; below it only by what a starved relay (a user-space
    # process: at load 15 on 2 cores it delivered 3.7 % less) cannot keep up.
    assert measured < rate * 1.03, measured
    assert measured > rate * (0.97 if share_of_a_core() >= 0.5 else 0.85), measured
    assert st["drop_queue_frames"] > n // 4  # half the offered load cannot pass
    assert st["queue_max_bytes"] <= qbytes
    assert st["queue_max_bytes"] > qbytes - 2 * frame  # and it did fill
    assert max(one_way(got)) < qbytes * 8 / rate + LATE
    assert len(got) + st["drop_queue_frames"] == n


def test_cut_and_restore(clear):
    """Probes every 10 ms for 3 s; the link is cut 1 s in for 1 s: nothing sent
    during the cut arrives (nor anything in flight at the cut), all the rest does."""
    clear.set("both", delay=0.05)
    port = next(PORTS)
    rx = clear.popen("rem", [sys.executable, "-m", "link.probe", "recv", "--port", port,
                             "--duration", 10, "--idle", 1.5], stdout=subprocess.PIPE, env=ENV)
    time.sleep(0.4)
    tx = clear.popen("op", [sys.executable, "-m", "link.probe", "send", "--to",
                            clear.address("rem"), "--port", port, "--count", 300,
                            "--interval", 0.01], env=ENV)
    time.sleep(1.2)
    t_cut = clear.cut("both")
    time.sleep(1.0)
    t_restore = clear.restore("both")
    tx.wait(10)
    got = json.loads(rx.communicate(timeout=20)[0])["probes"]
    sent_at = [s for _, s, _ in got]
    # A frame is judged when the relay reads it from the TAP, which is a little after
    # the probe stamped it (the host's scheduling; milliseconds on a loaded 2-core
    # machine): one stamped just before the restore may be read just after it.
    edge = 0.02e9
    assert not any(t_cut - 0.05e9 < s < t_restore - edge for s in sent_at)  # in flight at the cut: lost
    assert any(s < t_cut for s in sent_at) and any(s > t_restore for s in sent_at)
    st = clear.stats()["up"]
    assert st["drop_cut_frames"] >= 95
    assert all(r < t_cut or r > t_restore for _, _, r in got)


def test_cut_one_direction_only(clear):
    clear.cut("down")
    assert len(probe(clear, "op", "rem", 20, 0.01)) == 20
    assert len(probe(clear, "rem", "op", 20, 0.01, idle=0.5, wait=2.5)) == 0
    clear.restore("down")
    assert len(probe(clear, "rem", "op", 20, 0.01)) == 20


def test_dexrov_profile_in_one_go(clear):
    """The DexROV settings as the scenario uses them: 310 ms ± 20 ms, 1 % loss."""
    base = overhead(clear, "rem", "op")
    clear.profile("dexrov")
    assert clear.ctl.get()["down"]["rate"] == PROFILES["dexrov"]["down"]["rate"]
    got = probe(clear, "rem", "op", 300, 0.01, idle=1.0)
    d = one_way(got)
    assert 0.29 <= min(d) and max(d) < 0.33 + LATE
    assert sorted(d)[int(0.9 * len(d))] < 0.34 + base, base
    assert abs(statistics.median(d) - base - 0.31) < 0.31 * 0.03 + base, base
    assert len(got) >= 300 * (1 - 0.01 - 3 * (0.01 / 300) ** 0.5)
