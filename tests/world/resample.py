"""operator_node's resampling rule (operator_node/src/resample.rs), written again
for the tests that check learning against `hsmm learn`: grid times
g = first + k·dt; between the inputs a ≤ g ≤ b, q = (1 − w)·q_a + w·q_b with
w = (g − t_a)/(t_b − t_a) from integer nanoseconds."""

import bisect

import numpy as np


def resample(times, values, first_ns, samples, dt_ns):
    """`samples` grid points from `first_ns` every `dt_ns` of the joint states
    `values` received at sensor times `times` (sorted, ns)."""
    out = []
    for k in range(samples):
        g = first_ns + k * dt_ns
        b = bisect.bisect_left(times, g)
        assert b < len(times), f"grid time {g} after the last joint state"
        if times[b] == g:
            out.append(np.array(values[b]))
            continue
        a = b - 1
        assert a >= 0, f"grid time {g} before the first joint state"
        w = float(g - times[a]) / float(times[b] - times[a])
        out.append((1.0 - w) * np.array(values[a]) + w * np.array(values[b]))
    return out
