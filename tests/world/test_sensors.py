"""world.sensors and world.valve: what the benchmark of issue 19 feeds the learner."""

import numpy as np

from world import sensors, valve


def test_quantisation_is_to_14_bit_counts():
    step = 2 * np.pi / 2 ** 14
    q = np.array([[0.1234567, -1.0], [step * 10.4, step * -3.6]])
    out = sensors.quantise(q)
    assert np.allclose(out / step, np.round(out / step))
    assert np.all(np.abs(out - q) <= step / 2 + 1e-15)
    assert np.allclose(out[1], [10 * step, -4 * step])


def test_noise_has_the_asked_sigma_and_zero_is_exact():
    rng = np.random.default_rng(1)
    q = np.zeros((20000, 7))
    assert np.array_equal(sensors.observe(q, rng, 0.0), q)
    noisy = sensors.observe(q, rng, 1e-3)
    assert abs(noisy.std() / 1e-3 - 1) < 0.02


def test_time_scale_keeps_the_ends_and_changes_the_length():
    q = np.linspace(0, 1, 101)[:, None] * np.ones((1, 2))
    fast = sensors.time_scale(q, 2.0)
    slow = sensors.time_scale(q, 0.5)
    assert len(fast) == 51 and len(slow) == 201
    for x in (fast, slow):
        assert np.allclose(x[0], q[0]) and np.allclose(x[-1], q[-1])


def test_jittered_repeated_stamps_resample_onto_the_grid():
    rng = np.random.default_rng(2)
    t = sensors.stamps(500, 0.02, rng, jitter=0.3, repeat=0.05)
    assert all(b >= a for a, b in zip(t, t[1:]))
    assert sum(b == a for a, b in zip(t, t[1:])) > 5
    q = np.linspace(0, 1, 500)[:, None] * np.ones((1, 3))
    grid = sensors.resample_stamped(t, q, 0.01)
    assert len(grid) == (t[-1] - t[0]) // 10_000_000 + 1
    assert np.all(np.diff(grid[:, 0]) >= -1e-12)


def test_the_valve_turn_comes_back_to_where_it_began():
    for d in valve.generate(1, per_receptacle=1):
        turn = d.q[d.turn]
        assert np.array_equal(turn[0], turn[-1])
        assert np.array_equal(d.q[-1], turn[0])
        arc = valve.arc_length(d.tip_path(d.turn))
        assert 0.3 < arc < 0.8, arc
        # The turn is a loop, not a standstill: half way it is far from the start.
        mid = d.tip_path(slice(d.turn.start + (d.turn.stop - d.turn.start) // 2, None))[0]
        assert np.linalg.norm(mid - d.tip_path(d.turn)[0]) > 0.1
