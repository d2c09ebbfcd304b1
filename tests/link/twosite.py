"""Two sites over the emulated link: the scenario's world split in two.

* **operator site** (`op`): `world.sim` (the operator's Baxter; its left arm is the
  one taught and teleoperated), `operator_node` with its **own heartbeat** (20 Hz),
  the demonstrator and a model reader (`agent.OpAgent`);
* **remote site** (`rem`): a second `world.sim` (the robot) on the topics
  `/rov/joint_states`, `/rov/limb/right/joint_command` (`link.sitesim`),
  `remote_node` remapped to them (`topics.joint_states`, `topics.joint_command`),
  a monitor of `/remote/status` and `/teleop/heartbeat`, `/remote/goal`
  (`agent.RemAgent`).

Both sites share one DDS domain; what crosses the link is what DDS sends between
matched endpoints: `/hsmm/model`, `/teleop/heartbeat`, `/teleop/command` up,
their acknowledgements down, and discovery (SPDP multicast, SEDP) both ways. The
robots' topics are distinct per site so that neither robot's 100 Hz joint states
crosses the link (a real deployment would namespace them the same way).

Starts the processes with `scenario.procs.Proc` through `Link.argv` (nsenter),
with the parameters of `scenario.nodes`, like the one-site `scenario.session`.
"""

import os
import sys
import time
from pathlib import Path

import numpy as np

from world import kinematics as kin

from scenario import nodes
from scenario.procs import Proc, ProcessGroup
from scenario.session import reach_bounds

from .agent import CYCLONE_URI, REM_PREFIX, cyclone_uri, start_manager

WAITING, TELEOP, AUTONOMOUS, HOLD = 0, 1, 2, 3
MODE = {0: "waiting", 1: "teleop", 2: "autonomous", 3: "hold"}
REPO = nodes.REPO


class TwoSiteError(RuntimeError):
    pass


class TwoSites:
    """Everything of a two-site run on `link` (a started `link.Link`)."""

    def __init__(self, link, out_dir, domain_id, profile=None, say=print,
                 operator_params=None, remote_params=None, transport="dds",
                 static_peers=False, operator_model=None, sim_op_extra=()):
        self.link = link
        # "dds": the sites' DDS meets across the link (discovery by multicast);
        # "zenoh-bridge": a zenoh/DDS bridge per site, only zenoh crosses
        # (link.zenoh_bridge)
        self.transport = transport
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.domain_id = domain_id
        self.profile = profile
        self.say = say
        self.operator_params = {"segmentation.enabled": False, "heartbeat_rate": 20.0,
                                **(operator_params or {})}
        self.remote_params = {"topics.joint_states": f"{REM_PREFIX}/joint_states",
                              "topics.joint_command": f"{REM_PREFIX}/limb/right/joint_command",
                              **(remote_params or {})}
        self.config = nodes.snapshot_config(self.out / "config")
        ry = self.config.get("remote_node")
        self.heartbeat_timeout = float(self.remote_params.get(
            "heartbeat_timeout", nodes.yaml_scalar(ry, "heartbeat_timeout", 0.5)))
        self.control_period = 1.0 / float(self.remote_params.get(
            "control_rate", nodes.yaml_scalar(ry, "control_rate", 100.0)))
        self.resume_delay = float(self.remote_params.get(
            "resume_delay", nodes.yaml_scalar(ry, "resume_delay", 0.5)))
        self.group = ProcessGroup()
        self.managers = []
        self.op = self.rem = None
        self.teleop_timeout = 60.0
        # Unicast discovery of the other site (for a link without multicast): the
        # nodes get ROS_STATIC_PEERS, the sites' Cyclone monitors the same as peers.
        self.static_peers = static_peers
        # the operator's model file (its first start is fresh)
        self.operator_model = Path(operator_model or self.out / "operator_model.json")
        # statuses from a reliable reader (False: best-effort, `agent.RemAgent`)
        self.status_reliable = True
        # more arguments of the operator site's `world.sim` (`--stamp-offset-file`)
        self.sim_op_extra = list(sim_op_extra)

    def __enter__(self):
        try:
            return self.start()
        except BaseException:
            self.close()
            raise

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------ lifetime
    def start(self):
        missing = nodes.missing_binaries(self.profile)
        if missing:
            raise TwoSiteError(f"not built: {', '.join(missing)}")
        env = {"PYTHONPATH": os.pathsep.join([str(REPO / "tests"), str(REPO / "launch_scripts")]),
               "CYCLONEDDS_URI": CYCLONE_URI}
        L, d = self.link, self.domain_id
        peer = {"op": L.address("rem"), "rem": L.address("op")} if self.static_peers else {}

        def node_env(site):
            env = nodes.node_env(d)
            if site in peer:
                env["ROS_STATIC_PEERS"] = peer[site]
            return env

        if self.transport == "zenoh-bridge":
            from . import zenoh_bridge
            binary = zenoh_bridge.bridge_binary()
            if binary is None:
                raise TwoSiteError("the zenoh bridge is not built (tests/link/build_zenoh.sh)")
            L.set("both", mcast_ports=[])  # no DDS discovery across: sites apart
            self.bridges = zenoh_bridge.start_bridges(L, self.out, d, self.group, binary)
        elif self.transport != "dds":
            raise TwoSiteError(f"unknown transport {self.transport!r}")
        self.sim_op = self.group.add(Proc(
            "sim_op", L.argv("op", [sys.executable, "-m", "world.sim", "--domain", d,
                                    "--rate", 100, "--record", self.out / "sim_op.jsonl"]
                           + self.sim_op_extra),
            self.out / "sim_op.log", env=env, cwd=REPO))
        self.sim_rem = self.group.add(Proc(
            "sim_rem", L.argv("rem", [sys.executable, "-m", "link.sitesim", "--prefix",
                                      REM_PREFIX, "--domain", d, "--rate", 100,
                                      "--record", self.out / "sim_rem.jsonl"]),
            self.out / "sim_rem.log", env=env, cwd=REPO))
        self.operator = self.group.add(Proc(
            "operator_node", L.argv("op", nodes.operator_argv(
                self.operator_model, fresh=True, profile=self.profile,
                heartbeat=True, extra=self.operator_params,
                params=self.config.get("operator_node"))),
            self.out / "operator_node.log", env=node_env("op"), cwd=REPO))
        self.remote = self.group.add(Proc(
            "remote_node", L.argv("rem", nodes.remote_argv(self.profile, self.remote_params,
                                                           self.config.get("remote_node"))),
            self.out / "remote_node.log", env=node_env("rem"), cwd=REPO))
        self.sim_op.start()
        self.sim_rem.start()
        m_op = start_manager(L.ns_path("op"), cyclone_uri(peer.get("op")))
        m_rem = start_manager(L.ns_path("rem"), cyclone_uri(peer.get("rem")))
        self.managers = [m_op, m_rem]
        self.op = m_op.OpAgent(d)
        self.rem = m_rem.RemAgent(d, REM_PREFIX, self.status_reliable)
        self.operator.start()
        self.remote.start()
        self.wait(lambda: self.rem.joints() is not None, 20, "the remote site's joint states")
        self.wait(lambda: self.op.current() is not None, 20, "the operator site's joint states")
        t0 = time.monotonic()
        self.wait(lambda: self.status() is not None and self.status()[1] == TELEOP,
                  self.teleop_timeout,
                  "remote_node in teleop (heartbeats across the link)")
        self.say(f"two sites up on domain {d}: remote in teleop {time.monotonic() - t0:.1f} s "
                 f"after its first joint state")
        return self

    def close(self):
        for a in (self.op, self.rem):
            if a is not None:
                try:
                    a.close()
                except Exception as e:  # keep closing the rest
                    print(f"closing an agent: {e}", file=sys.stderr)
        self.op = self.rem = None
        self.group.stop_all()
        for m in self.managers:
            try:
                m.shutdown()
            except Exception:
                pass
        self.managers = []

    # ------------------------------------------------------------ helpers
    def wait(self, predicate, timeout, what):
        deadline = time.monotonic() + timeout
        while not predicate():
            self.group.check()
            if time.monotonic() > deadline:
                st = self.status()
                raise TwoSiteError(f"timed out after {timeout} s waiting for {what} "
                                   f"(remote status {st})")
            time.sleep(0.02)

    def status(self):
        n, _ = self.rem.counts()
        s = self.rem.statuses(max(0, n - 1))
        return s[-1] if s else None

    def wait_status(self, predicate, timeout, since_ns=0):
        """First status arrived after `since_ns` with `predicate(status tuple)`."""
        deadline = time.monotonic() + timeout
        seen = 0
        while True:
            n, _ = self.rem.counts()
            for s in self.rem.statuses(seen):
                if s[0] >= since_ns and predicate(s):
                    return s
            seen = n
            if time.monotonic() > deadline:
                return None
            time.sleep(0.01)

    def latest_revision(self):
        m = self.op.models()
        return None if not m else m[-1]

    # ------------------------------------------------------------ steps
    def learn(self, demo, timeout=30.0):
        """Teach one demonstration at the operator site; wait for the remote to hold
        its last revision. Returns a record with the times."""
        before = self.latest_revision()
        id0, rev0 = ("", -1) if before is None else (before[1], before[2])
        self.op.move_to(d_list(demo.q[0]), 1.2, demo.dt)
        time.sleep(0.5)
        on_ns, off_ns = self.op.play(d_list(demo.q), demo.dt)

        def learned():
            # published since the demonstration began, and newer: a later revision
            # of the same model, or another model id (after a `~/reset` the
            # revisions start again from 0)
            m = self.latest_revision()
            return m is not None and m[0] > on_ns and (m[1] != id0 or m[2] > rev0)

        self.wait(learned, 15, "a new model revision at the operator site")
        time.sleep(0.6)  # the end-of-demonstration revision
        rev = self.latest_revision()
        held = self.wait_status(lambda s: s[2] == rev[1] and s[3] >= rev[2], timeout,
                                since_ns=off_ns)
        return {"receptacle": demo.receptacle, "mark_on_ns": on_ns, "mark_off_ns": off_ns,
                "revision": rev[2], "model_id": rev[1], "states": rev[3],
                "published_ns": rev[0], "held_ns": None if held is None else held[0],
                "delivery_s": None if held is None else (held[0] - off_ns) / 1e9}

    def engage(self, q_start, move_s=1.5, tol=0.01, timeout=15.0):
        """Operator arm to `q_start`; wait until the remote arm (mirrored, over the
        link's delay) is there (True), or `timeout` s (False: it lags the operator)."""
        self.op.move_to(d_list(q_start), move_s)
        target = kin.mirror(np.asarray(q_start))
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            q = self.rem.joints()
            if q is not None and np.max(np.abs(np.asarray(q) - target)) < tol:
                return True
            time.sleep(0.02)
        return False

    def cut_trial(self, demo, phase, target, finish_timeout=40.0, restore=True,
                  resume_timeout=60.0):
        """Teleoperate a motion like `demo` up to `phase` of its reach, then cut the
        link both ways; the remote, told the goal for `target` (right-arm tip), must
        switch and finish. Then restore the link and wait for teleop."""
        i0, i1 = reach_bounds(demo.q)
        k = int(round(i0 + phase * (i1 - i0)))
        goal = self.op.end_state_for(d_list(target), d_list(demo.q[k]))
        self.wait_status(lambda s: s[1] == TELEOP, 20)
        model_id = (self.latest_revision() or (0, ""))[1]
        # the operator's heartbeat frame_id is "<session>;<model id>" (msgs::HeartbeatFrame):
        # the last frame the relay delivered into the remote site with it in
        self.link.ctl.watch("hb", b";" + model_id.encode() + b"\0", "up")
        self.rem.set_goal(goal)
        engaged = self.engage(demo.q[0])
        self.op.stream(d_list(demo.q[:k + 1]), demo.dt)
        n_hb0 = self.rem.counts()[1]
        before_cut = self.status()
        q_cut = self.rem.joints()
        t_cut = self.link.cut("both")
        st = self.wait_status(lambda s: s[1] in (AUTONOMOUS, HOLD), self.heartbeat_timeout + 5,
                              since_ns=t_cut)
        hbs = self.rem.heartbeats(max(0, n_hb0 - 50))
        w = self.link.ctl.watched()["hb"]
        last_hb_link = w["last_ns"]
        before = [t for t, _ in hbs if st is None or t <= st[0]]
        last_hb_monitor = max(before) if before else None
        last_hb = last_hb_link
        auto = st is not None and st[1] == AUTONOMOUS
        done = (self.wait_status(lambda s: s[1] == HOLD, finish_timeout, since_ns=st[0])
                if auto else None)
        time.sleep(0.3)
        q_end = np.asarray(self.rem.joints())
        tip = kin.fk(q_end, "right")
        rec = {"phase": phase, "goal": goal, "engaged": engaged, "cut_ns": t_cut,
               "mode_before_cut": None if before_cut is None else before_cut[1],
               "tip_at_cut_m": None if q_cut is None else float(np.linalg.norm(
                   kin.fk(np.asarray(q_cut), "right") - target)),
               "last_heartbeat_ns": last_hb, "last_heartbeat_monitor_ns": last_hb_monitor,
               "heartbeat_frames_watched": w["count"], "switch_ns": None if st is None else st[0],
               "switched": auto, "mode_after_cut": None if st is None else MODE[st[1]],
               "since_heartbeat_at_switch": None if st is None else st[4],
               "goal_explicit": None if st is None else st[6],
               "latency_s": None if (st is None or last_hb is None) else (st[0] - last_hb) / 1e9,
               "finished": done is not None, "hold_ns": None if done is None else done[0],
               "tip_end": tip.tolist(), "error_m": float(np.linalg.norm(tip - target)),
               "late_heartbeats": sum(1 for t, _ in hbs if st is not None and t > st[0])}
        if restore:
            t_restore = self.link.restore("both")
            back = self.wait_status(lambda s: s[1] == TELEOP, resume_timeout, since_ns=t_restore)
            rec.update(restore_ns=t_restore, teleop_ns=None if back is None else back[0],
                       resume_s=None if back is None else (back[0] - t_restore) / 1e9)
        return rec


def d_list(q):
    """numpy → nested lists (plain data for the agents)."""
    return np.asarray(q, dtype=float).tolist()
