"""The heartbeat peer: rate, stop/resume and flapping, with its switch log."""

import time

import pytest

from world import ros_types as rt
from world.heartbeat import TOPIC, Heartbeat, parse_schedule


def test_parse_schedule():
    assert parse_schedule("on:3, off:2.5,flap:2:4") == [
        ("on", 3.0), ("off", 2.5), ("flap", 2.0, 4.0)]
    with pytest.raises(SystemExit):
        parse_schedule("pause:3")


def test_heartbeat_runs_stops_and_resumes(domain_id, tmp_path):
    dp = rt.participant(domain_id)
    got = rt.Collector(rt.reader(dp, TOPIC, rt.Header))
    log_path = tmp_path / "hb.jsonl"
    with Heartbeat(domain_id, rate_hz=50, frame_id="op7", log_path=log_path) as hb:
        assert got.wait_for(lambda v: len(v) >= 10, 10)
        hb.pause()
        off = hb.switches[-1]
        time.sleep(0.5)
        n_off = len(got.values())
        hb.resume()
        assert got.wait_for(lambda v: len(v) >= n_off + 10, 10)
    got.stop()
    rt.close(dp)

    msgs = got.values()
    assert {m.frame_id for m in msgs} == {"op7"}
    assert abs(rt.stamp_to_sec(msgs[-1].stamp) - time.time()) < 30
    # Nothing was sent (stamped) between the switch off and the resume.
    on = hb.switches[-1]
    assert [s["state"] for s in hb.switches] == ["on", "off", "on"]
    stamps = [m.stamp.sec * 10**9 + m.stamp.nanosec for m in msgs]
    assert not [t for t in stamps if off["wall_ns"] < t < on["wall_ns"]]
    assert [t for t in stamps if t > on["wall_ns"]]
    assert off["last_sent_mono_ns"] <= off["mono_ns"] and off["sent"] >= 10
    assert len(log_path.read_text().splitlines()) == 3


def test_heartbeat_flaps(domain_id):
    dp = rt.participant(domain_id)
    got = rt.Collector(rt.reader(dp, TOPIC, rt.Header))
    with Heartbeat(domain_id, rate_hz=100) as hb:
        assert got.wait_for(lambda v: len(v) >= 5, 10)
        t0 = time.monotonic_ns()
        hb.flap(5.0, 1.0)  # off/on every 0.1 s for 1 s, then on
        hb.wait_flap(timeout=10)
        t1 = time.monotonic_ns()
        assert hb.on
        assert got.wait_for(lambda v: len(v) > 10, 5)
    got.stop()
    rt.close(dp)

    flips = [s for s in hb.switches if t0 <= s["mono_ns"] <= t1]
    states = [s["state"] for s in flips]
    assert states[0] == "off" and states[-1] == "on"
    assert all(a != b for a, b in zip(states, states[1:]))  # alternating
    assert 6 <= len(flips) <= 10
    assert (flips[-1]["mono_ns"] - flips[0]["mono_ns"]) / 1e9 == pytest.approx(0.9, abs=0.4)
    assert hb.sent > 40
