"""The seeded hot-stabbing demonstration generator."""

import itertools
import json

import numpy as np

from world import hotstab
from world import kinematics as kin


def test_same_seed_same_demonstrations():
    a, b = hotstab.generate(7), hotstab.generate(7)
    assert len(a) == len(b) == 6
    for x, y in zip(a, b):
        assert x.receptacle == y.receptacle
        np.testing.assert_array_equal(x.q, y.q)
    c = hotstab.generate(8)
    assert any(x.q.shape != z.q.shape or not np.array_equal(x.q, z.q) for x, z in zip(a, c))


def test_two_per_receptacle_within_limits():
    demos = hotstab.generate(3)
    assert sorted(d.receptacle for d in demos) == ["A", "A", "B", "B", "C", "C"]
    for d in demos:
        assert d.q.shape[1] == 7 and d.dt == 0.01
        assert np.all(d.q >= kin.LOWER) and np.all(d.q <= kin.UPPER)
        speed = np.abs(np.diff(d.q, axis=0)) / d.dt
        assert np.all(speed <= kin.VEL_MAX)
        assert np.max(np.abs(d.q[0] - kin.NEUTRAL)) <= 0.08 + 1e-12


def test_ends_within_a_few_mm_of_the_receptacle():
    for seed in range(3):
        for d in hotstab.generate(seed):
            assert np.linalg.norm(d.end_point - d.target) < 0.009  # 5 mm per axis at most
            assert np.linalg.norm(kin.fk(d.q[0]) - d.target) > 0.05  # it really moves


def test_dwells_at_start_and_longer_at_end():
    for d in hotstab.generate(4):
        moving = np.any(np.abs(np.diff(d.q, axis=0)) > 1e-12, axis=1)
        first, last = np.argmax(moving), len(moving) - np.argmax(moving[::-1])
        start_dwell, end_dwell = first * d.dt, (len(d.q) - 1 - last) * d.dt
        assert 0.3 <= start_dwell <= 0.9
        assert end_dwell >= 0.9 and end_dwell > start_dwell
        assert 2.0 <= d.duration <= 8.0


def test_demonstrations_vary():
    demos = hotstab.generate(5)
    durations = {len(d.q) for d in demos}
    assert len(durations) > 1
    ends_a = [d.end_point for d in demos if d.receptacle == "A"]
    assert 1e-4 < np.linalg.norm(ends_a[0] - ends_a[1]) < 0.015


def test_receptacles_are_10_to_20_cm_apart_on_a_vertical_panel():
    pts = list(hotstab.RECEPTACLES.values())
    for p, q in itertools.combinations(pts, 2):
        assert 0.10 <= np.linalg.norm(p - q) <= 0.20
    assert len({p[0] for p in pts}) == 1  # one plane x = const
    for p in pts:
        _, err = kin.ik(p)
        assert err < 1e-5


def test_file_format(tmp_path):
    out = tmp_path / "demos.json"
    assert hotstab.main(["--seed", "2", "--out", str(out),
                         "--info", str(tmp_path / "info.json")]) == 0
    data = json.loads(out.read_text())
    assert set(data) == {"dt", "dimension_names", "demonstrations"}
    assert data["dt"] == 0.01
    assert data["dimension_names"] == [f"left_{j}" for j in kin.JOINTS]
    assert len(data["demonstrations"]) == 6
    assert all(len(row) == 7 for demo in data["demonstrations"] for row in demo)
    dt, names, demos = hotstab.read_demonstrations(out)
    np.testing.assert_array_equal(demos[0], hotstab.generate(2)[0].q)
    info = json.loads((tmp_path / "info.json").read_text())
    assert [d["receptacle"] for d in info["demonstrations"]] == list("ABCABC")
