"""The orchestrator's own DDS peers (Cyclone, in-process), besides the world's.

* `Monitor`: records what the nodes say — every `/remote/status` and every
  `/hsmm/model` revision, with the monotonic time of arrival — and keeps the latest
  `/robot/joint_states` for live decisions;
* `ModelInjector`: a foreign peer that publishes invalid models on `/hsmm/model`;
* `GoalPublisher`: `/remote/goal` (std_msgs/Int32).

Arrival times are `time.monotonic_ns()` (CLOCK_MONOTONIC), the clock of the
heartbeat tool's switch log and of the simulator's record.
"""

import copy
import dataclasses
import json
import math
import threading
import time

import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.util import duration

from world import ros_types as rt

STATUS_TOPIC = "/remote/status"
MODEL_TOPIC = "/hsmm/model"
STATES_TOPIC = "/robot/joint_states"
GOAL_TOPIC = "/remote/goal"


def model_log_qos(depth=100):
    """Reliable, transient-local like the model's writer, but keeping `depth`
    samples so that no revision is missed by the monitor."""
    return Qos(Policy.Reliability.Reliable(max_blocking_time=duration(seconds=1)),
               Policy.Durability.TransientLocal, Policy.History.KeepLast(depth),
               Policy.DataRepresentation(use_cdrv0_representation=True))


def to_dict(sample):
    """An IdlStruct sample as plain JSON-able data."""
    return dataclasses.asdict(sample)


class Latest:
    """Keeps only the newest sample of a reader (polled in a thread)."""

    def __init__(self, reader, poll_s=0.005):
        self.reader = reader
        self.sample = None
        self.mono_ns = None
        self._stop = threading.Event()
        self._poll = poll_s
        self._thread = threading.Thread(target=self._run, name="latest", daemon=True)
        self._thread.start()

    def _run(self):
        while not self._stop.is_set():
            got = rt.take(self.reader)
            if got:
                self.sample, self.mono_ns = got[-1], time.monotonic_ns()
            self._stop.wait(self._poll)

    def stop(self):
        self._stop.set()
        self._thread.join(timeout=5)


class Monitor:
    """Listens to the nodes; `statuses()` and `models()` return what arrived so far."""

    def __init__(self, domain_id):
        self.domain_id = domain_id
        # (model_id, revision) of models a foreign peer injected: not the operator's
        self.foreign = set()

    def start(self):
        self._dp = rt.participant(self.domain_id)
        self._status = rt.Collector(rt.reader(self._dp, STATUS_TOPIC, rt.RemoteStatus),
                                    poll_s=0.003)
        self._models = rt.Collector(rt.reader(self._dp, MODEL_TOPIC, rt.HsmmModel,
                                              model_log_qos()), poll_s=0.01)
        self._states = Latest(rt.reader(self._dp, STATES_TOPIC, rt.JointState))
        return self

    def stop(self):
        for c in (self._status, self._models, self._states):
            c.stop()
        rt.close(self._dp)

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    # ------------------------------------------------------------ queries
    def statuses(self):
        """`[(mono_ns, RemoteStatus), ...]` in order of arrival."""
        with self._status._lock:
            return list(self._status.samples)

    def models(self, include_foreign=False):
        """`[(mono_ns, HsmmModel), ...]` in order of arrival (the operator's only,
        unless `include_foreign`)."""
        with self._models._lock:
            items = list(self._models.samples)
        if include_foreign:
            return items
        return [(t, m) for t, m in items if (m.model_id, int(m.revision)) not in self.foreign]

    def last_status(self):
        s = self.statuses()
        return s[-1] if s else (None, None)

    def last_model(self):
        m = self.models()
        return m[-1][1] if m else None

    def joints(self, side):
        """The latest joint positions of `side` (by name), or None."""
        msg = self._states.sample
        if msg is None:
            return None
        index = {n: i for i, n in enumerate(msg.name)}
        names = [f"{side}_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
        if not all(n in index for n in names):
            return None
        return np.array([msg.position[index[n]] for n in names])

    def wait_status(self, predicate, timeout, since_ns=0):
        """Wait for a status (arrived after `since_ns`) with `predicate(status)`;
        returns `(mono_ns, status)` or `(None, None)` on timeout."""
        deadline = time.monotonic() + timeout
        seen = 0
        while True:
            items = self.statuses()
            for t, s in items[seen:]:
                if t >= since_ns and predicate(s):
                    return t, s
            seen = len(items)
            if time.monotonic() >= deadline:
                return None, None
            time.sleep(0.005)

    def wait_model(self, predicate, timeout):
        """Wait for a collected model with `predicate(model)`; the model or None."""
        deadline = time.monotonic() + timeout
        while True:
            for _, m in reversed(self.models()):
                if predicate(m):
                    return m
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.02)

    # ------------------------------------------------------------ records
    def write(self, status_path, models_path, full_model_path=None):
        """Write the status log and the model revisions (JSON lines); the newest
        model message in full to `full_model_path`."""
        with open(status_path, "w", encoding="utf-8") as f:
            for t, s in self.statuses():
                f.write(json.dumps({"mono_ns": t, "mode": int(s.mode), "model_id": s.model_id,
                                    "revision": int(s.revision),
                                    "current_state": int(s.current_state),
                                    "since_heartbeat": s.since_heartbeat,
                                    "goal_state": int(s.goal_state),
                                    "goal_probability": s.goal_probability,
                                    "goal_explicit": bool(s.goal_explicit),
                                    "stamp": rt.stamp_to_sec(s.stamp)}) + "\n")
        models = self.models()
        with open(models_path, "w", encoding="utf-8") as f:
            for t, m in self.models(include_foreign=True):
                foreign = (m.model_id, int(m.revision)) in self.foreign
                f.write(json.dumps({"mono_ns": t, "model_id": m.model_id,
                                    "revision": int(m.revision), "states": len(m.priors),
                                    "stamp": rt.stamp_to_sec(m.stamp),
                                    "foreign": foreign}) + "\n")
        if full_model_path and models:
            with open(full_model_path, "w", encoding="utf-8") as f:
                json.dump(to_dict(models[-1][1]), f)


# ------------------------------------------------------------------ injection
def invalid_models(valid):
    """Invalid variants of the `HsmmModel` sample `valid`: `[(name, message)]`. Each
    has a higher revision than `valid` (so a careless reader would take it) and
    breaks one rule a reader must check."""
    def variant(name, change):
        m = copy.deepcopy(valid)
        m.revision = int(valid.revision) + 1000
        change(m)
        return name, m

    k, d = len(valid.priors), len(valid.dimension_names)
    tri = d * (d + 1) // 2

    def nan_mean(m):
        m.means = list(m.means)
        m.means[0] = math.nan

    def not_spd(m):
        cov = list(m.covariances)
        for i in range(tri):  # state 0: all entries -1 (negative diagonal)
            cov[i] = -1.0
        m.covariances = cov

    def self_loop(m):
        m.transition_from = list(range(k))
        m.transition_to = list(range(k))
        m.transition_probabilities = [1.0] * k

    def bad_rows(m):
        m.transition_probabilities = [0.5 * p for p in m.transition_probabilities]

    def bad_index(m):
        m.transition_to = list(m.transition_to)
        m.transition_to[0] = k

    def unsorted(m):
        m.transition_from = list(reversed(m.transition_from))
        m.transition_to = list(reversed(m.transition_to))
        m.transition_probabilities = list(reversed(m.transition_probabilities))

    def wrong_names(m):
        m.dimension_names = [f"other_j{i}" for i in range(d)]

    def short(m):
        m.means = list(m.means)[:-1]

    def zero_dt(m):
        m.dt = 0.0

    def negative_prior(m):
        p = list(m.priors)
        p[0] = -0.5
        m.priors = p

    def empty(m):
        for f in ("priors", "initial", "means", "covariances", "transition_from",
                  "transition_to", "transition_probabilities", "end_probabilities", "duration_counts", "duration_means",
                  "duration_variances"):
            setattr(m, f, [])

    return [variant(*v) for v in (
        ("NaN in a mean", nan_mean), ("covariance not positive definite", not_spd),
        ("self-transitions", self_loop), ("transition rows that do not sum to 1", bad_rows),
        ("a transition index >= K", bad_index), ("transitions not sorted", unsorted),
        ("unknown joint names", wrong_names), ("means of the wrong length", short),
        ("dt = 0", zero_dt), ("negative prior", negative_prior), ("no states", empty))]


class ModelInjector:
    """A foreign peer writing models on `/hsmm/model` (latched QoS, as the operator)."""

    def __init__(self, domain_id, monitor=None):
        self.domain_id = domain_id
        self.monitor = monitor  # told which models are foreign
        self.sent = []  # (mono_ns, name, revision)

    def start(self):
        self._dp = rt.participant(self.domain_id)
        self._w = rt.writer(self._dp, MODEL_TOPIC, rt.HsmmModel, rt.latched())
        return self

    def publish(self, name, msg):
        if self.monitor is not None:
            self.monitor.foreign.add((msg.model_id, int(msg.revision)))
        msg.stamp = rt.now_stamp()
        self._w.write(msg)
        self.sent.append((time.monotonic_ns(), name, int(msg.revision)))

    def stop(self):
        """Leave the domain (the injected sample goes with the writer)."""
        rt.close(self._dp)


class GoalPublisher:
    """`/remote/goal`: the end state the remote should finish in (-1: infer)."""

    def __init__(self, domain_id):
        self.domain_id = domain_id

    def start(self):
        self._dp = rt.participant(self.domain_id)
        self._w = rt.writer(self._dp, GOAL_TOPIC, rt.Int32)
        return self

    def publish(self, goal):
        self._w.write(rt.Int32(data=int(goal)))

    def stop(self):
        rt.close(self._dp)
