"""Site agents: the orchestrator's Cyclone DDS peers, run *inside* a site's network
namespace, driven from the orchestrator (which stays in the parent namespace) by
method calls.

Cyclone DDS keeps one domain instance (sockets, threads) per domain id per process,
so one process cannot have peers in two sites of the same domain. Each site's
peers therefore live in a process of their own: a `multiprocessing` manager server
(spawned, not forked: the orchestrator has DDS threads) whose initializer enters
the site's namespace with setns(2) before any DDS object exists; the threads it
starts later inherit the namespace. Calls go over a Unix socket in the file system,
which crosses network namespaces. Return values are plain data (lists, dicts,
numbers), never DDS samples.

* `OpAgent` (operator site): the demonstrator (the person at the operator's arm),
  the operator's Trigger services (`trigger`: `~/reset`, `~/save`, recording),
  the model as published (`/hsmm/model`, read in the operator site: no link cost),
  the goal end state for a target (`scenario.session.Session.end_state_for`).
* `RemAgent` (remote site): every `/remote/status` and every `/teleop/heartbeat`
  with its arrival time in the remote site, the right arm's joints (the remote
  site's robot topic), `/remote/goal`.
"""

import ctypes
import multiprocessing as mp
import os
import signal
import sys
from multiprocessing.managers import BaseManager

REM_PREFIX = "/rov"  # the remote site's robot topics: /rov/joint_states, /rov/limb/...
# Cyclone DDS peers in a site: multicast for participant discovery (SPDP) only. With
# Cyclone's default (multicast for data as well) every sample a local reader wants
# is sent to the multicast group, which routes over the link: the operator site's
# 100 Hz joint states alone took ~800 kb/s of a 768 kb/s link.
CYCLONE_URI = ("<CycloneDDS><Domain id=\"any\"><General><AllowMulticast>spdp"
               "</AllowMulticast></General></Domain></CycloneDDS>")


def cyclone_uri(peer=None):
    """`CYCLONE_URI`, and with `peer` (an address) Cyclone's unicast discovery of
    that host as well (its "initial peers"), for a link that carries no multicast:
    SPDP to the well-known ports of participant indices 0..11 there, and this
    participant at a well-known port of its own (`ParticipantIndex` auto) so that
    the other site's static peers reach it."""
    if peer is None:
        return CYCLONE_URI
    return ("<CycloneDDS><Domain id=\"any\"><General><AllowMulticast>spdp</AllowMulticast>"
            f"</General><Discovery><Peers><Peer address=\"{peer}\"/></Peers>"
            "<ParticipantIndex>auto</ParticipantIndex>"
            "<MaxAutoParticipantIndex>11</MaxAutoParticipantIndex></Discovery>"
            "</Domain></CycloneDDS>")


def _enter(ns_path, paths, uri=CYCLONE_URI):
    os.environ["CYCLONEDDS_URI"] = uri
    for p in reversed(paths):
        if p not in sys.path:
            sys.path.insert(0, p)
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    from .relay import setns
    fd = os.open(ns_path, os.O_RDONLY)
    try:
        setns(fd)
    finally:
        os.close(fd)


class OpAgent:
    def __init__(self, domain_id):
        import numpy as np  # noqa: F401  (imported in the agent process only)
        from world import ros_types as rt
        from world.demonstrator import Demonstrator
        from scenario.peers import model_log_qos
        self.rt = rt
        self.demo = Demonstrator(domain_id).start()
        self._dp = rt.participant(domain_id)
        self._models = rt.Collector(rt.reader(self._dp, "/hsmm/model", rt.HsmmModel,
                                              model_log_qos()), poll_s=0.01)
        self._triggers = {}

    def move_to(self, q, duration_s=1.5, dt=0.01):
        self.demo.move_to(q, duration_s, dt)

    def stream(self, q, dt):
        self.demo.stream(q, dt)

    def play(self, q, dt):
        """A demonstration between recording marks; (mark_on_ns, mark_off_ns)."""
        self.demo.play(q, dt)
        return self.demo.marks[-2][0], self.demo.marks[-1][0]

    def trigger(self, service, timeout=300.0):
        """Calls the std_srvs/Trigger service `service` ("/operator_node/reset"):
        [success, message]."""
        from world.trigger import TriggerClient
        if service not in self._triggers:
            self._triggers[service] = TriggerClient(self._dp, service)
        ok, message = self._triggers[service].call(timeout)
        return [ok, message]

    def current(self):
        q = self.demo.current()
        return None if q is None else [float(v) for v in q]

    def models(self):
        """[(arrival mono_ns, model_id, revision, states, stamp_s)] of /hsmm/model."""
        with self._models._lock:
            items = list(self._models.samples)
        return [(t, m.model_id, int(m.revision), len(m.priors), self.rt.stamp_to_sec(m.stamp))
                for t, m in items]

    def latest_model(self):
        with self._models._lock:
            return self._models.samples[-1][1] if self._models.samples else None

    def model_bytes(self):
        """Size of the newest model message, CDR with its encapsulation header."""
        m = self.latest_model()
        return None if m is None else len(m.serialize(use_version_2=False))

    def end_state_for(self, point, q_from=None, radius=0.02):
        import numpy as np
        from scenario.session import Session
        return int(Session.end_state_for(self, np.asarray(point),
                                         None if q_from is None else np.asarray(q_from),
                                         radius))

    def close(self):
        self._models.stop()
        self.demo.stop()
        self.rt.close(self._dp)


class RemAgent:
    """`status_reliable=False`: the statuses come from a best-effort reader (the
    chaos monitor's: a reliable Cyclone reader of the remote's status was seen
    to hear nothing more after a SIGSTOP of the remote at load 20-28, while a
    new reader heard it at once, docs/chaos.md); a reliable reader is kept
    beside it, `reliable_after` counts what it still hears."""

    def __init__(self, domain_id, prefix=REM_PREFIX, status_reliable=True):
        from cyclonedds.core import Policy
        from cyclonedds.qos import Qos
        from world import ros_types as rt
        from scenario.peers import Latest
        self.rt = rt
        self._dp = rt.participant(domain_id)
        self._status_rel = rt.Collector(rt.reader(self._dp, "/remote/status", rt.RemoteStatus),
                                        poll_s=0.002)
        if status_reliable:
            self._status = self._status_rel
        else:
            be = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile,
                     Policy.History.KeepLast(10), rt._XCDR1)
            # a participant of its own: one topic has one QoS per participant
            self._dp_be = rt.participant(domain_id)
            self._status = rt.Collector(
                rt.reader(self._dp_be, "/remote/status", rt.RemoteStatus, be), poll_s=0.002)
        self._hb = rt.Collector(rt.reader(self._dp, "/teleop/heartbeat", rt.Header, rt.freshest()),
                                poll_s=0.002)
        self._states = Latest(rt.reader(self._dp, f"{prefix}/joint_states", rt.JointState))
        self._goal = rt.writer(self._dp, "/remote/goal", rt.Int32)

    def statuses(self, since=0):
        """[(arrival mono_ns, mode, model_id, revision, since_heartbeat, goal_state,
        goal_explicit)] from index `since`."""
        with self._status._lock:
            items = self._status.samples[since:]
        return [(t, int(s.mode), s.model_id, int(s.revision), float(s.since_heartbeat),
                 int(s.goal_state), bool(s.goal_explicit)) for t, s in items]

    def reliable_after(self, t_ns):
        """How many statuses the reliable reader received after monotonic `t_ns`."""
        with self._status_rel._lock:
            return sum(1 for t, _ in self._status_rel.samples if t > t_ns)

    def heartbeats(self, since=0):
        """[(arrival mono_ns, stamp_s)] of /teleop/heartbeat from index `since`."""
        with self._hb._lock:
            items = self._hb.samples[since:]
        return [(t, self.rt.stamp_to_sec(h.stamp)) for t, h in items]

    def counts(self):
        with self._status._lock, self._hb._lock:
            return len(self._status.samples), len(self._hb.samples)

    def joints(self, side="right"):
        msg = self._states.sample
        if msg is None:
            return None
        index = {n: i for i, n in enumerate(msg.name)}
        names = [f"{side}_{j}" for j in ("s0", "s1", "e0", "e1", "w0", "w1", "w2")]
        if not all(n in index for n in names):
            return None
        return [float(msg.position[index[n]]) for n in names]

    def set_goal(self, goal):
        self._goal.write(self.rt.Int32(data=int(goal)))

    def close(self):
        self._status.stop()
        if self._status_rel is not self._status:
            self._status_rel.stop()
            self.rt.close(self._dp_be)
        self._hb.stop()
        self._states.stop()
        self.rt.close(self._dp)


class SiteManager(BaseManager):
    pass


SiteManager.register("OpAgent", OpAgent)
SiteManager.register("RemAgent", RemAgent)


def start_manager(ns_path, uri=CYCLONE_URI):
    """A manager server inside the namespace `ns_path` (its Cyclone DDS configured by
    `uri`); call `.OpAgent(domain)` / `.RemAgent(domain)` on it, `.shutdown()` at the
    end."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))  # tests/
    repo = os.path.dirname(here)
    paths = [here, os.path.join(repo, "launch_scripts")]
    m = SiteManager(ctx=mp.get_context("spawn"))
    m.start(initializer=_enter, initargs=(ns_path, paths, uri))
    return m
