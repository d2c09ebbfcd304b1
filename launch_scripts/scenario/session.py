"""One scenario session: the world, both nodes and the orchestrator's peers, and the
steps every scenario is made of.

`Session` starts, all on one DDS domain in the current (private) network namespace:

* `world.sim` (child process), recording every state and command;
* `operator_node` and `remote_node` (child processes, `nodes`);
* `world.recorder` (child process): every message of the run's topics to
  `run.mcap` (`ros2 bag record -s mcap`'s layout: ROS 2 CDR, `ros2msg` schemas;
  `hsmm learn --bag run.mcap` teaches from it, Foxglove plays it back);
* in-process peers: the demonstrator (the person at Baxter's left arm), the
  heartbeat (the link: switched off to drop it), the monitor (`peers.Monitor`).

Steps: `learn` (demonstrations played into the left arm between recording marks,
or published as whole trajectories), `engage` (the operator takes over the remote
arm again), `trial` (a teleoperated motion toward a receptacle, the link dropped at a
phase of it, the remote finishing on its own). Every step appends an event to
`events.jsonl`; `close` writes the records the report is made from.
"""

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from world import hotstab
from world import kinematics as kin
from world import ros_types as rt
from world.demonstrator import Demonstrator
from world.heartbeat import Heartbeat

from . import nodes
from .model import Model
from .peers import GoalPublisher, Monitor
from .procs import Proc, ProcessGroup

WAITING, TELEOP, AUTONOMOUS, HOLD = (rt.RemoteStatus.MODE_WAITING, rt.RemoteStatus.MODE_TELEOP,
                                     rt.RemoteStatus.MODE_AUTONOMOUS, rt.RemoteStatus.MODE_HOLD)
REPO = nodes.REPO


class ScenarioError(RuntimeError):
    """A step of the scenario could not be carried out (with what was seen)."""


def reach_bounds(q, tol=1e-12):
    """Indices (first, last) of the moving part of a demonstration (after the
    start dwell, before the end dwell)."""
    q = np.asarray(q)
    moving = np.nonzero(np.any(np.abs(np.diff(q, axis=0)) > tol, axis=1))[0]
    if len(moving) == 0:
        return 0, len(q) - 1
    return int(moving[0]), int(moving[-1] + 1)


class Progress:
    """Progress lines with the time since the start, to stdout."""

    def __init__(self, stream=None, quiet=False):
        self.t0 = time.monotonic()
        self.stream = stream or sys.stdout
        self.quiet = quiet

    def __call__(self, text):
        if not self.quiet:
            self.stream.write(f"[{time.monotonic() - self.t0:6.1f} s] {text}\n")
            self.stream.flush()


class Session:
    """The running scenario; use as a context manager."""

    def __init__(self, out_dir, domain_id=42, profile=None, progress=None, sim_rate=100.0,
                 heartbeat_rate=20.0, operator_params=None, remote_params=None,
                 with_remote=True, record=True, sensors=None, sensor_seed=0):
        self.out = Path(out_dir)
        self.out.mkdir(parents=True, exist_ok=True)
        self.domain_id = domain_id
        self.profile = profile
        self.say = progress or Progress()
        self.sim_rate = sim_rate
        self.heartbeat_rate = heartbeat_rate
        # Demonstrations are delimited by the recording gate (or come whole), so
        # the operator's automatic segmentation is off: it must not learn the
        # scenario's teleoperated motions.
        self.operator_params = {"segmentation.enabled": False, **(operator_params or {})}
        self.remote_params = dict(remote_params or {})
        self.config = nodes.snapshot_config(self.out / "config")
        remote_yaml = self.config.get("remote_node")
        self.heartbeat_timeout = float(self.remote_params.get(
            "heartbeat_timeout", nodes.yaml_scalar(remote_yaml, "heartbeat_timeout", 0.5)))
        self.resume_delay = float(self.remote_params.get(
            "resume_delay", nodes.yaml_scalar(remote_yaml, "resume_delay", 0.5)))
        self.model_file = self.out / "operator_model.json"
        self.with_remote = with_remote
        self.recording = self.out / "run.mcap" if record else None
        # {"left"|"right": (sigma rad, bits)}: what the simulator's published joint
        # states of that arm carry (world.sim --sensor); its record stays true.
        self.sensors = dict(sensors or {})
        self.sensor_seed = int(sensor_seed)
        self.group = ProcessGroup()
        self.events = []
        self._events_file = open(self.out / "events.jsonl", "w", encoding="utf-8")

    # ------------------------------------------------------------ lifetime
    def __enter__(self):
        try:
            return self.start()
        except BaseException:
            self.close()
            raise

    def __exit__(self, *exc):
        self.close()

    def start(self):
        missing = [n for n in nodes.missing_binaries(self.profile)
                   if self.with_remote or n != "remote_node"]
        if missing:
            raise ScenarioError(f"not built: {', '.join(missing)} (run cargo build --release "
                                f"-p operator_node -p remote_node)")
        env = {"PYTHONPATH": os.pathsep.join([str(REPO / "tests"), str(REPO / "launch_scripts")])}
        if self.recording is not None:
            # First in, last out (stop_all goes in reverse): it hears every
            # message of the run, the nodes' last ones included.
            self.recorder = self.group.add(Proc(
                "recorder", [sys.executable, "-m", "world.recorder", "--domain", self.domain_id,
                             "--out", self.recording],
                self.out / "recorder.log", env=env, cwd=REPO))
            self.recorder.start()
            log = self.out / "recorder.log"
            self._wait(lambda: "recording " in log.read_text(encoding="utf-8", errors="replace"),
                       30, "the recorder's readers", check=("recorder",))
        sensor_argv = [a for side, (sigma, bits) in sorted(self.sensors.items())
                       for a in ("--sensor", side, sigma, bits)]
        if sensor_argv:
            sensor_argv += ["--sensor-seed", self.sensor_seed]
        self.sim = self.group.add(Proc("sim", [sys.executable, "-m", "world.sim", "--domain",
                                               self.domain_id, "--rate", self.sim_rate,
                                               "--record", self.out / "sim.jsonl"]
                                       + sensor_argv,
                                       self.out / "sim.log", env=env, cwd=REPO))
        self.operator = self.group.add(Proc(
            "operator_node", nodes.operator_argv(self.model_file, fresh=True,
                                                 profile=self.profile,
                                                 extra=self.operator_params,
                                                 params=self.config.get("operator_node")),
            self.out / "operator_node.log", env=nodes.node_env(self.domain_id), cwd=REPO))
        self.remote = self.group.add(Proc(
            "remote_node", nodes.remote_argv(self.profile, self.remote_params,
                                             self.config.get("remote_node")),
            self.out / "remote_node.log", env=nodes.node_env(self.domain_id), cwd=REPO))
        self.sim.start()
        self.monitor = Monitor(self.domain_id).start()
        self.demonstrator = Demonstrator(self.domain_id).start()
        self.goals = GoalPublisher(self.domain_id).start()
        self.heartbeat = Heartbeat(self.domain_id, self.heartbeat_rate, "operator",
                                   log_path=self.out / "heartbeat.jsonl").start(on=True)
        self.operator.start()
        if self.with_remote:
            self.remote.start()
        self.event("start", domain_id=self.domain_id,
                   recording=None if self.recording is None else str(self.recording),
                   binaries={n: str(nodes.binary(n, self.profile)) for n in nodes.NODES},
                   operator_argv=self.operator.argv, remote_argv=self.remote.argv)
        self._wait(lambda: self.monitor.joints("right") is not None, 15, "simulator joint states")
        if self.with_remote:
            self._wait(lambda: self.monitor.last_status()[1] is not None, 20,
                       "a /remote/status from remote_node")
        self.say(f"world and nodes up on DDS domain {self.domain_id} "
                 f"(remote mode {self.mode_name()})")
        return self

    def close(self):
        """Stop everything and write the records."""
        for name in ("heartbeat", "demonstrator", "goals"):
            peer = getattr(self, name, None)
            if peer is not None:
                try:
                    peer.stop()
                except Exception as e:  # keep closing the rest
                    print(f"closing {name}: {e}", file=sys.stderr)
        codes = self.group.stop_all()
        mon = getattr(self, "monitor", None)
        if mon is not None:
            mon.write(self.out / "status.jsonl", self.out / "models.jsonl",
                      self.out / "model_message.json")
            mon.stop()
            self.monitor = None
        if not self._events_file.closed:
            self.event("stop", exit_codes=codes)
            self._events_file.close()

    # ------------------------------------------------------------ helpers
    def event(self, kind, **data):
        """Record an event (with the monotonic time) in events.jsonl."""
        e = {"kind": kind, "mono_ns": time.monotonic_ns(), **data}
        self.events.append(e)
        self._events_file.write(json.dumps(e, default=_json_default) + "\n")
        self._events_file.flush()
        return e

    def _wait(self, predicate, timeout, what,
              check=("sim", "operator_node", "remote_node", "recorder")):
        deadline = time.monotonic() + timeout
        while not predicate():
            self.group.check([c for c in check if self._running(c)])
            if time.monotonic() > deadline:
                raise ScenarioError(f"timed out after {timeout} s waiting for {what}")
            time.sleep(0.02)

    def _running(self, name):
        p = next((p for p in self.group.procs if p.name == name), None)
        return p is not None and p.popen is not None

    def mode(self):
        _, s = self.monitor.last_status()
        return None if s is None else int(s.mode)

    def mode_name(self):
        return {0: "waiting", 1: "teleop", 2: "autonomous", 3: "hold"}.get(self.mode(), "?")

    def remote_revision(self):
        _, s = self.monitor.last_status()
        return None if s is None else (s.model_id, int(s.revision))

    def latest_model(self):
        m = self.monitor.last_model()
        return None if m is None else m

    def set_intent(self, goal):
        """The operator's intent on the link: the heartbeat (the link's peer, which
        stands for operator_node's) carries `goal` (an end state of the latest
        model; None: no intent) for the latest revision, probability 1, as
        operator_node does for a goal declared on /operator/goal
        (`<session>/<revision>,<state>,<probability>`)."""
        if goal is None:
            self.heartbeat.frame_id = "operator"
        else:
            rev = int(self.latest_model().revision)
            self.heartbeat.frame_id = f"operator/{rev},{int(goal)},1"
        self.event("intent", goal=None if goal is None else int(goal))

    def set_goal(self, goal):
        """Publish `/remote/goal` (an end state; -1: let the remote infer it). The
        remote shows it in its status from its next teleop tick on."""
        self.goals.publish(goal)
        self.event("goal", goal=int(goal))

    def end_state_for(self, point, q_from=None, radius=0.02):
        """The end state of the latest model for the goal at `point` (right-arm tip):
        among the end states within `radius` of it (a receptacle may have several,
        one per demonstrated chain), the one whose chain — the states it can be
        reached from — passes nearest to `q_from` (left-arm joints), else the end
        state nearest to `point`."""
        m = Model.from_message(self.latest_model()).mirrored()
        tips = m.tip_gaussians()
        ends = m.end_states()
        near = [e for e in ends if np.linalg.norm(tips[e][0] - point) <= radius]
        if q_from is None or not near:
            return min(ends, key=lambda i: float(np.linalg.norm(tips[i][0] - point)))
        q = kin.mirror(q_from)

        def chain(goal):  # states from which `goal` is reachable
            seen, todo = {goal}, [goal]
            while todo:
                j = todo.pop()
                for i in range(m.k):
                    if m.transitions[i, j] > 0 and i not in seen:
                        seen.add(i)
                        todo.append(i)
            return seen

        return min(near, key=lambda e: min(float(np.linalg.norm(m.means[i] - q))
                                           for i in chain(e)))

    # ------------------------------------------------------------ learning
    def learn(self, demos, mode="stream", pause=0.5, label=""):
        """Teach `demos` (`hotstab.Demonstration`s) one after the other and wait for
        each to be published as a new model revision. `mode`: "stream" (kinesthetic,
        between recording marks) or "topic" (one JointTrajectory each)."""
        for i, d in enumerate(demos):
            before = self.latest_model()
            rev0 = -1 if before is None else int(before.revision)
            if mode == "stream":
                self.demonstrator.move_to(d.q[0], 1.2, d.dt)
                time.sleep(pause)
                t0 = time.monotonic_ns()
                self.demonstrator.play(d.q, d.dt)
                on_ns, off_ns = self.demonstrator.marks[-2][0], self.demonstrator.marks[-1][0]
            else:
                t0 = on_ns = time.monotonic_ns()
                self.demonstrator.publish_trajectory(d.q, d.dt, repeat=1, linger=0.3)
                off_ns = time.monotonic_ns()
            m = self.monitor.wait_model(lambda m: int(m.revision) > rev0, 15)
            if m is None:
                self.group.check()
                raise ScenarioError(f"demonstration {i + 1} ({d.receptacle}) produced no new "
                                    f"model revision on /hsmm/model within 15 s")
            # the last revision of this demonstration: wait until publications stop
            time.sleep(0.3)
            m = self.latest_model()
            self.event("demonstration", index=i, label=label, receptacle=d.receptacle,
                       mode=mode, start_ns=t0, mark_on_ns=on_ns, mark_off_ns=off_ns,
                       end_ns=time.monotonic_ns(), samples=len(d.q), dt=d.dt,
                       q_end=d.q[-1].tolist(), revision=int(m.revision),
                       states=len(m.priors), model_id=m.model_id)
            self.say(f"learned demonstration {i + 1}/{len(demos)} (receptacle {d.receptacle}, "
                     f"{len(d.q) * d.dt:.1f} s): model revision {m.revision}, "
                     f"{len(m.priors)} states")
        if self.with_remote:
            self._wait(lambda: self.remote_revision() is not None
                       and self.remote_revision()[1] == int(self.latest_model().revision), 10,
                       "remote_node to use the latest model")

    # ------------------------------------------------------------ teleoperation
    def engage(self, q_start, move_s=1.5):
        """The operator takes the remote arm over and brings it to `q_start` (left-arm
        joints): first the left arm is matched to the (mirrored) remote arm, then the
        heartbeat is switched on, then both move to the start."""
        if not self.heartbeat.on:
            qr = self.monitor.joints("right")
            self.demonstrator.move_to(kin.mirror(qr), 1.0)
            t = time.monotonic_ns()
            self.heartbeat.resume()
            got, _ = self.monitor.wait_status(lambda s: s.mode == TELEOP,
                                              self.resume_delay + 5, since_ns=t)
            if got is None:
                raise ScenarioError(f"remote did not return to teleop within "
                                    f"{self.resume_delay + 5:.1f} s of the heartbeat "
                                    f"(mode {self.mode_name()})")
        self.demonstrator.move_to(q_start, move_s)
        target = kin.mirror(q_start)
        deadline = time.monotonic() + 4
        while time.monotonic() < deadline:
            qr = self.monitor.joints("right")
            if qr is not None and np.max(np.abs(qr - target)) < 0.01:
                break
            time.sleep(0.02)
        time.sleep(0.2)

    def trial(self, receptacle, rng, phase, label="trial", finish_timeout=40.0,
              during_autonomous=None, finish_modes=(HOLD,), choose_goal=None,
              choose_intent=None):
        """One reproduction: a new demonstration-like motion toward `receptacle` is
        teleoperated; at `phase` of its reach (0: start, 1: end) the heartbeat
        stops; the remote finishes alone. `during_autonomous(session, t_auto_ns)` is
        called once the remote is autonomous (fault injection). Returns the trial's
        record (also an event)."""
        d = hotstab.make_demonstration(rng, receptacle)
        i0, i1 = reach_bounds(d.q)
        k = int(round(i0 + phase * (i1 - i0)))
        if choose_goal is not None:
            self.set_goal(choose_goal(d.q[k]))
        self.set_intent(None if choose_intent is None else choose_intent(d.q[k]))
        self.engage(d.q[0])
        t_start = time.monotonic_ns()
        self.demonstrator.stream(d.q[:k + 1], d.dt)
        self.heartbeat.pause()
        t_drop = self.heartbeat.switches[-1]["mono_ns"]
        t_auto, st = self.monitor.wait_status(lambda s: s.mode in (AUTONOMOUS, HOLD),
                                              self.heartbeat_timeout + 5, since_ns=t_drop)
        auto = st is not None and st.mode == AUTONOMOUS
        goal = (int(st.goal_state), float(st.goal_probability)) if st is not None else (-1, 0.0)
        state_at_switch = int(st.current_state) if st is not None else -1
        goal_explicit = bool(st.goal_explicit) if st is not None else False
        if auto and during_autonomous is not None:
            during_autonomous(self, t_auto)
        t_hold, _ = (self.monitor.wait_status(lambda s: s.mode in finish_modes, finish_timeout,
                                              since_ns=t_auto) if auto else (None, None))
        time.sleep(0.3)
        q_end = self.monitor.joints("right")
        _, last = self.monitor.last_status()
        reason = str(getattr(last, "reason", "")) if last is not None else ""
        # Held at once at the switch (goal uncertain, holding where the arm is):
        # it waited, and that is its end.
        if not auto and st is not None and st.mode == HOLD:
            reason = str(getattr(st, "reason", "")) or reason
        rec = self.event(
            "trial", label=label, receptacle=receptacle, phase=phase,
            drop_index=k, reach=[i0, i1], samples=len(d.q), dt=d.dt, start_ns=t_start,
            drop_ns=t_drop, autonomous_ns=t_auto, hold_ns=t_hold,
            switched=bool(auto), finished=t_hold is not None, goal_state=goal[0],
            goal_probability=goal[1], goal_explicit=goal_explicit,
            state_at_switch=state_at_switch, reason=reason,
            waited=reason.startswith("goal uncertain"),
            q_drop=d.q[k].tolist(), q_end=q_end.tolist(),
            tip_end=kin.fk(q_end, "right").tolist(),
            latency_s=None if t_auto is None else (t_auto - t_drop) / 1e9)
        return rec

    def wait_settled(self, side="right", tol=1e-4, timeout=5.0):
        """Wait until the arm stops moving (max joint change over 0.1 s < tol)."""
        deadline = time.monotonic() + timeout
        prev = self.monitor.joints(side)
        while time.monotonic() < deadline:
            time.sleep(0.1)
            q = self.monitor.joints(side)
            if prev is not None and q is not None and np.max(np.abs(q - prev)) < tol:
                return q
            prev = q
        return prev


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON: {type(o)}")
