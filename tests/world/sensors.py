"""What real joint sensors do to the generators' clean demonstrations (issue 19).

The generators (`world.hotstab`, `world.reachturn`, `world.valve`) produce exact
joint paths. A real arm reports them with

* white noise on every joint (`noise`, σ in rad; Baxter's series-elastic joints
  and `ros2 topic pub` of recorded data: 0.1-3 mrad);
* encoder quantisation (`quantise`, 14 bits per turn: one count is
  2π/2¹⁴ = 0.38 mrad, so a resting joint may flicker between two counts);
* a sampling rate of its own (the generators take `dt`: 50 Hz is `dt = 0.02`);
* jittered and repeated stamps (`stamps`), which the operator resamples onto
  its grid (`resample_stamped`, the rule of `world.resample`);
* operators slower or faster than the generator's (`time_scale`).

Every function is deterministic given its `rng` (a `numpy.random.Generator`).

    from world import hotstab, sensors
    demos = hotstab.generate(1, dt=0.02)
    q = sensors.observe(demos[0].q, rng, sigma=1e-3, bits=14)
"""

import numpy as np

from . import resample as rs

COUNTS_14_BIT = 2 ** 14


def noise(q, rng, sigma):
    """`q` (N x D) plus white Gaussian noise of σ = `sigma` rad on every value."""
    q = np.asarray(q, dtype=float)
    if sigma <= 0:
        return q.copy()
    return q + rng.normal(0.0, sigma, q.shape)


def quantise(q, bits=14):
    """`q` rounded to the encoder's counts, 2π/2^bits rad each."""
    step = 2 * np.pi / 2 ** bits
    return np.round(np.asarray(q, dtype=float) / step) * step


def observe(q, rng, sigma=0.0, bits=None):
    """What the joint-state topic reports of the true path `q`: noise of σ
    `sigma` rad, then (if `bits`) quantisation of the noisy reading (the encoder
    counts what the joint is, the noise being the joint's own jitter)."""
    out = noise(q, rng, sigma)
    return quantise(out, bits) if bits else out


def time_scale(q, factor):
    """The same path performed `factor` times as fast (`> 1`: a faster
    operator), sampled at the same period: linear interpolation of `q` at
    sample times `k·factor`. The first and last samples are kept."""
    q = np.asarray(q, dtype=float)
    n = len(q)
    m = max(2, int(round((n - 1) / factor)) + 1)
    t = np.linspace(0.0, n - 1, m)
    idx = np.arange(n)
    return np.stack([np.interp(t, idx, q[:, j]) for j in range(q.shape[1])], axis=1)


def stamps(n, dt, rng, jitter=0.0, repeat=0.0):
    """`n` sensor stamps (integer ns) of a nominal period `dt`: each offset by
    uniform ±`jitter`·dt (kept increasing), and with probability `repeat` a
    sample carries the stamp of the one before (a repeated stamp, as from a
    driver that did not update it; the operator keeps the first)."""
    dt_ns = int(round(dt * 1e9))
    t = np.arange(n) * dt_ns
    if jitter > 0:
        t = t + np.round(rng.uniform(-jitter, jitter, n) * dt_ns).astype(np.int64)
        t = np.maximum.accumulate(t)
    out = [int(t[0])]
    for k in range(1, n):
        if repeat > 0 and rng.random() < repeat:
            out.append(out[-1])
        else:
            out.append(max(int(t[k]), out[-1] + 1))
    return out


def resample_stamped(times, q, dt):
    """The operator's grid (every `dt` from the first stamp) from samples `q`
    stamped `times` (ns, non-decreasing): a repeated stamp keeps its first
    sample, as the operator does (a later one with the same stamp is dropped)."""
    keep_t, keep_q = [], []
    for t, x in zip(times, q):
        if keep_t and t <= keep_t[-1]:
            continue
        keep_t.append(t)
        keep_q.append(x)
    dt_ns = int(round(dt * 1e9))
    samples = (keep_t[-1] - keep_t[0]) // dt_ns + 1
    return np.array(rs.resample(keep_t, keep_q, keep_t[0], samples, dt_ns))
