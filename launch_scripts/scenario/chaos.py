"""The chaos campaign: two sites over the emulated DexROV link, random faults for
a set time, and a monitor that checks the invariants all along.

    PYTHONPATH=tests:launch_scripts tests/isolated.sh .venv/bin/python -m scenario.chaos \\
        --minutes 30 --seed 1 --out out/chaos        # (launch_scripts/chaos.sh)
    ... -m scenario.chaos --replay out/chaos/replay.json   # the faults of a failed run

Faults, drawn with the seed (one at a time, 1-6 s apart): the link cut both ways
for 0.5-6 s; a loss burst (30-60 % both ways, 2-5 s); `kill -9` of either node
and its restart (the operator resumes from its file); SIGSTOP of either node for
0.5-4 s, then SIGCONT; a demonstration taught at the operator site; a reach
teleoperated toward a receptacle and the link cut half-way (the remote, told the
goal, must finish there, or wait); heartbeats of a foreign operator session and a
foreign model (another id, revision 2^64-1) in the remote's site; the operator's
model directory full (a small tmpfs) or read-only for a few seconds.

Invariants, checked by the monitor 20 times a second and over the simulator's
record at the end:
* no process exits but the ones killed on purpose;
* the remote is never autonomous on a model of another session (a foreign id);
* every revision the remote reports in use is on the operator's disk (its model
  file has that id at that revision or later);
* after every restart of either node and every restore of the link, the remote
  is in teleop with the operator's newest revision within `--teleop-within` s
  (5) of both being up again (reported per event);
* each node's resident memory within 10 MB of what it had 10 s after its start;
* a completion (autonomous, then hold) never ends at a receptacle other than the
  one the remote was told (within 2 cm of another);
* over the record: no command outside Baxter's position or velocity limits, no
  position command that jumps more than a control period at full speed.

A violation stops the run: the seed, the faults so far (`replay.json`, which
`--replay` runs again in the same order) and the invariant are in report.json and
report.md.
"""

import argparse
import bisect
import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from link.netns import Link, only_loopback
from link.profiles import PROFILES
from link.twosite import AUTONOMOUS, TELEOP, TwoSites
from scenario import metrics, nodes
from world import hotstab
from world import kinematics as kin
from world.waiting import ShareClock

# heartbeats (20 Hz) the remote's site received since the remote heard one, for
# "the remote hears the heartbeats its site carries" (20 s of them)
DEAF_HEARTBEATS = 400

FAULTS = {  # kind: weight
    "cut": 4, "loss_burst": 2, "kill_operator": 1, "kill_remote": 1, "stop_operator": 1,
    "stop_remote": 1, "demonstration": 2, "teleop_cut": 3, "foreign_heartbeat": 1,
    "foreign_model": 1, "disk_full": 1, "read_only": 1,
    "reset": 1, "save": 1, "recording": 1, "clock_step": 1,
}


def draw_plan(rng, n):
    """`n` faults: (kind, parameters), seeded."""
    kinds = sorted(FAULTS)
    weights = [FAULTS[k] for k in kinds]
    plan = []
    for _ in range(n):
        kind = rng.choices(kinds, weights)[0]
        p = {"gap_s": round(rng.uniform(1.0, 6.0), 2)}
        if kind == "cut":
            p["seconds"] = round(rng.uniform(0.5, 6.0), 2)
        elif kind == "loss_burst":
            p.update(seconds=round(rng.uniform(2.0, 5.0), 2), loss=round(rng.uniform(0.3, 0.6), 2))
        elif kind.startswith("stop_"):
            p["seconds"] = round(rng.uniform(0.5, 4.0), 2)
        elif kind in ("demonstration", "teleop_cut"):
            p.update(receptacle=rng.choice(sorted(hotstab.RECEPTACLES)), seed=rng.randrange(10**6),
                     phase=round(rng.uniform(0.3, 0.8), 2))
        elif kind in ("foreign_heartbeat", "foreign_model", "disk_full", "read_only",
                      "recording"):
            p["seconds"] = round(rng.uniform(2.0, 6.0), 2)
        elif kind == "clock_step":
            p.update(seconds=round(rng.uniform(2.0, 6.0), 2),
                     step_s=round(rng.choice([-1, 1]) * rng.uniform(1.0, 5.0), 2))
        plan.append((kind, p))
    return plan


def rss_kb(pid):
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


class ModelDir:
    """The operator's model directory on a small tmpfs of its own (mounted here,
    unmounted at the end), so that it can be filled up or made read-only."""

    def __init__(self, path, size="4m"):
        self.path = Path(path)
        self.path.mkdir(parents=True, exist_ok=True)
        subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(self.path)],
                       check=True)
        self.mounted = True

    def fill(self):
        filler = self.path / "filler"
        with open(filler, "wb") as f:
            try:
                while True:
                    f.write(b"\0" * 65536)
                    f.flush()
            except OSError:
                pass

    def unfill(self):
        try:
            (self.path / "filler").unlink()
        except FileNotFoundError:
            pass

    def read_only(self, on):
        subprocess.run(["mount", "-o", "remount," + ("ro" if on else "rw"), str(self.path)],
                       check=True)

    def close(self):
        if self.mounted:
            subprocess.run(["umount", "-l", str(self.path)], check=False)
            self.mounted = False


class ShareTimeline:
    """The fair-share clock (`world.waiting.ShareClock`) sampled against the
    monotonic clock, so that the share-seconds between two monotonic instants
    (a restore and the status that showed teleop) can be read afterwards."""

    def __init__(self):
        self.clock = ShareClock()
        self.mono = [time.monotonic_ns()]
        self.shares = [0.0]
        self.lock = threading.Lock()

    def sample(self):
        with self.lock:
            self.shares.append(self.clock.elapsed())
            self.mono.append(time.monotonic_ns())

    def at(self, mono_ns):
        """Share-seconds at `mono_ns` (interpolated between samples)."""
        with self.lock:
            return float(np.interp(mono_ns, self.mono, self.shares))

    def between(self, t0_ns, t1_ns):
        """Share-seconds from `t0_ns` to `t1_ns` (monotonic ns)."""
        self.sample()
        return max(0.0, self.at(t1_ns) - self.at(t0_ns))


class Campaign:
    def __init__(self, args, say):
        self.args = args
        self.say = say
        self.out = Path(args.out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.counts = {k: 0 for k in FAULTS}
        self.checks = {k: 0 for k in ("exits", "foreign_autonomy", "revision_on_disk",
                                      "pre_reset_autonomy", "services", "hears_heartbeats",
                                      "teleop_after_restart", "memory", "receptacle",
                                      "limits", "jumps")}
        self.events = []       # restart/restore events and how long teleop took
        self.completions = []
        self.done_faults = []
        self.violation = None
        self.expected_down = set()  # names of processes killed on purpose
        self.foreign_ids = {"intruder-model"}
        # model ids of before a reset; superseded once the remote uses the new one
        self.resets = []       # [(the new model id, {ids of before})]
        self.superseded = set()
        self.hb_arrivals = []  # arrival mono_ns of every heartbeat in the remote's site
        self.saved = {}        # model id -> highest revision seen in the model file
        self.rss0 = {}
        self.rss_growth = {}   # process name -> largest growth over its baseline, kB
        self.share = ShareTimeline()
        self.loads = []        # the 1-minute load average, every 10 s
        self.lock = threading.Lock()
        self.stop_monitor = threading.Event()

    # ----------------------------------------------------------- set-up
    def start(self):
        a = self.args
        cfg = PROFILES[a.link]
        self.link = Link(self.out / "link", seed=a.seed, config=cfg).start()
        if os.environ.get("HSMM_CHAOS_CAPTURE") == "1":
            # every frame each way, for `python -m link.rtps` (large: a debugging aid)
            for d in ("up", "down"):
                self.link.ctl.capture(self.out / "link" / f"{d}.pcap", d)
        self.model_dir = ModelDir(self.out / "modeldir")
        self.model_file = self.model_dir.path / "model.json"
        self.stamp_offset = self.out / "stamp_offset"
        self.stamp_offset.write_text("0\n")
        self.sites = TwoSites(self.link, self.out, a.domain, profile=a.profile, say=self.say,
                              operator_model=self.model_file,
                              # a restarted remote runs on its kept model as soon as
                              # the heartbeat pairs (remote_node/README.md, "Pairing")
                              remote_params={"model_file": str(self.out / "remote_model.json")},
                              sim_op_extra=["--stamp-offset-file", self.stamp_offset])
        self.sites.status_reliable = False  # see link.agent.RemAgent
        self.sites.teleop_timeout = 120.0
        self.sites.start()
        # a restart resumes from the file (the first start was fresh)
        self.sites.operator.argv = [str(x) for x in self.link.argv("op", nodes.operator_argv(
            self.model_file, fresh=False, profile=a.profile, heartbeat=True,
            extra=self.sites.operator_params,
            params=self.sites.config.get("operator_node")))]
        self.rss_baseline(self.sites.operator)
        self.rss_baseline(self.sites.remote)
        self.demos = {r: [] for r in hotstab.RECEPTACLES}
        for d in hotstab.generate(a.seed):
            self.demos[d.receptacle].append(d)
        for r in sorted(self.demos):
            rec = self.sites.learn(self.demos[r][0], timeout=60)
            self.say(f"learned a demonstration of {r}: revision {rec['revision']}, "
                     f"{rec['states']} states")
        self.monitor = threading.Thread(target=self.watch, name="chaos-monitor", daemon=True)
        self.monitor.start()

    def rss_baseline(self, proc):
        # what the process holds once it has settled (10 s after its start)
        self.rss0[proc.name] = (time.monotonic() + 10.0, None)

    def close(self):
        self.stop_monitor.set()
        for sig_proc in (self.sites.operator, self.sites.remote):
            if sig_proc.alive():
                os.kill(sig_proc.pid, signal.SIGCONT)
        self.sites.close()
        self.link.close()
        self.model_dir.close()

    # ----------------------------------------------------------- monitor
    def fail(self, invariant, detail):
        with self.lock:
            if self.violation is None:
                self.violation = {"invariant": invariant, "detail": detail,
                                  "after_faults": len(self.done_faults)}
                try:  # what the sites saw last, for the diagnosis
                    n, _ = self.sites.rem.counts()
                    self.violation["last_statuses"] = self.sites.rem.statuses(max(0, n - 40))
                    self.violation["last_models"] = self.sites.op.models()[-5:]
                except Exception as e:
                    self.violation["last_statuses"] = f"unavailable: {e}"

    def disk_revision(self, model_id):
        try:
            m = json.loads(self.model_file.read_text())
        except (OSError, ValueError):
            return self.saved.get(model_id, -1)
        self.saved[m["model_id"]] = max(self.saved.get(m["model_id"], -1), int(m["revision"]))
        return self.saved.get(model_id, -1)

    def check_status(self, st):
        """The invariants on one status of the remote (a tuple of
        `RemAgent.statuses`): sessions, resets, revisions on disk."""
        t, mode, model_id, revision = st[0], st[1], st[2], st[3]
        # The remote hears the heartbeats its own site carries: since the last one
        # it heard (its status's since_heartbeat), the site's monitor has not
        # received DEAF_HEARTBEATS of them. A count of messages delivered beside
        # it, not a time: a slow remote on a loaded machine still takes the newest
        # (keep-last 1) at its next tick; a SIGSTOP of 4 s misses 80.
        if st[4] > 0 and self.hb_arrivals:
            self.checks["hears_heartbeats"] += 1
            heard_ns = t - st[4] * 1e9  # may be -inf: none heard yet
            # the site's heartbeats between the remote's last and this status (the
            # monitor may read a status late, after more heartbeats)
            missed = bisect.bisect_right(self.hb_arrivals, t) - \
                bisect.bisect_right(self.hb_arrivals, heard_ns)
            if missed >= DEAF_HEARTBEATS:
                self.fail("the remote hears the heartbeats its site carries",
                          f"status {st[:5]}: no heartbeat for {st[4]:.1f} s while "
                          f"{missed} reached the remote's site")
        if mode == AUTONOMOUS:
            self.checks["foreign_autonomy"] += 1
            if model_id in self.foreign_ids:
                self.fail("never autonomous on a model of another session",
                          f"status {st}")
        for new_id, before in self.resets:
            if model_id == new_id:
                self.superseded |= before
        if self.superseded and mode == AUTONOMOUS:
            self.checks["pre_reset_autonomy"] += 1
            if model_id in self.superseded:
                self.fail("never autonomous on a model from before a reset",
                          f"status {st}: the remote used the new model "
                          f"already, this one is from before a reset")
        if model_id and revision > 0:
            self.checks["revision_on_disk"] += 1
            if revision > self.saved.get(model_id, -1) and \
                    revision > self.disk_revision(model_id):
                self.fail("every revision the remote used is on disk",
                          f"remote uses {model_id[:12]}… revision {revision}; the file "
                          f"has {self.saved.get(model_id, -1)}")

    def watch(self):
        seen = seen_hb = 0
        while not self.stop_monitor.wait(0.05):
            self.share.sample()
            if len(self.share.mono) % 200 == 0:
                self.loads.append(round(os.getloadavg()[0], 1))
            s = self.sites
            for p in (s.operator, s.remote, s.sim_op, s.sim_rem):
                self.checks["exits"] += 1
                if p.popen is not None and not p.alive() and p.name not in self.expected_down:
                    self.fail("no exit but the injected ones",
                              f"{p.name} exited with {p.returncode()}: {p.log_tail(5)}")
            try:
                n, n_hb = s.rem.counts()
                beats = s.rem.heartbeats(seen_hb)
                statuses = s.rem.statuses(seen)
            except Exception:  # the agent is busy being closed
                continue
            seen_hb += len(beats)
            self.hb_arrivals.extend(b[0] for b in beats)
            seen = n
            for st in statuses:
                self.check_status(st)
            now = time.monotonic()
            for p in (s.operator, s.remote):
                due, base = self.rss0.get(p.name, (None, None))
                if due is None or not p.alive():
                    continue
                kb = rss_kb(p.pid)
                if kb is None:
                    continue
                if base is None:
                    if now >= due:
                        self.rss0[p.name] = (due, kb)
                    continue
                self.checks["memory"] += 1
                self.rss_growth[p.name] = max(self.rss_growth.get(p.name, 0), kb - base)
                if kb - base > 10 * 1024:
                    self.fail("memory within 10 MB of the start",
                              f"{p.name}: {base / 1024:.1f} MB -> {kb / 1024:.1f} MB")

    # ----------------------------------------------------------- faults
    def wait_teleop_newest(self, what, since_ns):
        """Teleop with the operator's newest revision after `since_ns`: seconds of
        the fair-share clock (`world.waiting`), the bound `--teleop-within`.

        The bound is on the fair-share clock, not the wall: at a load of 10 on 2
        cores the nodes get a fifth of a core each, and a restore that takes 2 s
        alone takes 10 s of wall time (control ticks 50-600 ms late were seen at
        load 22). A share-second is a wall second on an idle machine, so the
        bound is the same there and never stricter anywhere. Both clocks are in
        the event."""
        s = self.sites
        limit = max(self.args.teleop_within * 6, 60)
        clock = ShareClock()
        wall_cap = time.monotonic() + 600.0  # a hung node
        st = newest = None
        while clock.elapsed() < limit and time.monotonic() < wall_cap:
            self.share.sample()
            newest = s.latest_revision()
            st = s.status()
            if st is not None and st[0] >= since_ns and st[1] == TELEOP and newest is not None \
                    and st[2] == newest[1] and st[3] >= newest[2]:
                wall = (st[0] - since_ns) / 1e9
                took = self.share.between(since_ns, st[0])
                self.events.append({"event": what, "teleop_s": round(took, 2),
                                    "wall_s": round(wall, 2), "since_ns": since_ns,
                                    # what the reliable status reader heard meanwhile
                                    "reliable_heard": s.rem.reliable_after(since_ns)})
                self.checks["teleop_after_restart"] += 1
                if took > self.args.teleop_within:
                    self.fail(f"teleop with the newest model within {self.args.teleop_within} s",
                              f"after {what}: {took:.1f} s of a fair share ({wall:.1f} s wall)")
                return took
            time.sleep(0.05)
        self.events.append({"event": what, "teleop_s": None})
        self.fail(f"teleop with the newest model within {self.args.teleop_within} s",
                  f"after {what}: not within {limit:.0f} s of a fair share "
                  f"({(time.monotonic_ns() - since_ns) / 1e9:.0f} s wall; last status: mode "
                  f"{None if st is None else st[1]}, model {None if st is None else st[2][:12]} "
                  f"revision {None if st is None else st[3]}; the operator's newest: "
                  f"{None if newest is None else (newest[1][:12], newest[2])})")
        return None

    def run_fault(self, kind, p):
        s, L = self.sites, self.link
        if kind == "cut":
            L.cut("both")
            time.sleep(p["seconds"])
            self.wait_teleop_newest("link restored", L.restore("both"))
        elif kind == "loss_burst":
            base = PROFILES[self.args.link]
            L.set("both", loss=p["loss"])
            time.sleep(p["seconds"])
            L.set("up", loss=base["up"].get("loss", 0.0))
            L.set("down", loss=base["down"].get("loss", 0.0))
        elif kind in ("kill_operator", "kill_remote"):
            proc = s.operator if kind == "kill_operator" else s.remote
            self.expected_down.add(proc.name)
            proc.kill9()
            time.sleep(0.5)
            proc.start()
            self.expected_down.discard(proc.name)
            self.rss_baseline(proc)
            self.wait_teleop_newest(f"{proc.name} restarted", proc.starts[-1])
        elif kind in ("stop_operator", "stop_remote"):
            proc = s.operator if kind == "stop_operator" else s.remote
            os.kill(proc.pid, signal.SIGSTOP)
            time.sleep(p["seconds"])
            os.kill(proc.pid, signal.SIGCONT)
            self.wait_teleop_newest(f"{proc.name} continued", time.monotonic_ns())
        elif kind == "demonstration":
            demo = self.pick_demo(p)
            s.learn(demo, timeout=60)
        elif kind == "teleop_cut":
            self.teleop_cut(p)
        elif kind == "foreign_heartbeat":
            self.intruder(["--heartbeat", "--seconds", p["seconds"]])
        elif kind == "foreign_model":
            model = self.out / "foreign_model.json"
            if not model.exists():
                model.write_text(self.model_file.read_text())
            self.intruder(["--model", model, "--model-id", "intruder-model",
                           "--seconds", p["seconds"]])
        elif kind == "disk_full":
            self.model_dir.fill()
            time.sleep(p["seconds"])
            self.model_dir.unfill()
        elif kind == "read_only":
            self.model_dir.read_only(True)
            time.sleep(p["seconds"])
            self.model_dir.read_only(False)
        elif kind == "save":
            self.service("save")
        elif kind == "recording":
            self.service("start_recording")
            time.sleep(p["seconds"])
            self.service("stop_recording")
        elif kind == "reset":
            self.reset()
        elif kind == "clock_step":
            self.clock_step(p)

    def service(self, name):
        """Calls the operator's `~/<name>` (std_srvs/Trigger, from the operator
        site); a refusal is a violation (faults run one at a time: no
        demonstration is running, the disk is writable)."""
        ok, message = self.sites.op.trigger(f"/operator_node/{name}")
        self.checks["services"] += 1
        self.say(f"  ~/{name}: {ok} {message}")
        if not ok:
            self.fail("the operator's services succeed", f"~/{name}: {message}")
        return message

    def reset(self):
        """`~/reset`, then one demonstration per receptacle taught again (the
        operator starts over); the ids of before may not be used autonomously
        once the remote has the new one."""
        before = {m[1] for m in self.sites.op.models()}
        message = self.service("reset")
        words = message.split()
        if len(words) < 3 or words[0] != "new" or words[1] != "model":
            self.fail("the operator's services succeed", f"~/reset answered {message!r}")
            return
        new_id = words[2].rstrip(";")
        self.resets.append((new_id, before))
        for f in self.model_dir.path.glob(self.model_file.name + ".prev-*"):
            f.unlink()  # the 4 MiB directory holds the current file only
        for r in sorted(self.demos):
            self.sites.learn(self.demos[r][0], timeout=60)
        self.wait_teleop_newest("reset and taught again", time.monotonic_ns())

    def clock_step(self, p):
        """The operator simulator's joint-state stamps `step_s` off for `seconds`
        while the operator's arm moves a little and back (teleop goes on)."""
        self.stamp_offset.write_text(f"{p['step_s']}\n")
        q = self.sites.op.current()
        if q is not None:
            moved = list(q)
            moved[3] += 0.05
            self.sites.op.move_to(moved, min(1.5, p["seconds"] / 2))
            self.sites.op.move_to(list(q), min(1.5, p["seconds"] / 2))
        time.sleep(p["seconds"])
        self.stamp_offset.write_text("0\n")
        self.wait_teleop_newest("clock step ended", time.monotonic_ns())

    def pick_demo(self, p):
        rng = np.random.default_rng(p["seed"])
        return hotstab.make_demonstration(rng, p["receptacle"])

    def intruder(self, extra):
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [str(nodes.REPO / "tests"), str(nodes.REPO / "launch_scripts")]))
        argv = self.link.argv("rem", [sys.executable, "-m", "link.intruder",
                                      "--domain", self.args.domain] + extra)
        subprocess.run([str(a) for a in argv], env=env, check=True, timeout=60,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def teleop_cut(self, p):
        s = self.sites
        demo = self.pick_demo(p)
        truth = {r: kin.fk(kin.mirror(np.asarray(d[0].q[-1])), "right")
                 for r, d in self.demos.items() if d}
        rec = s.cut_trial(demo, p["phase"], truth[p["receptacle"]], finish_timeout=40.0,
                          restore=True, resume_timeout=60.0)
        others = [t for r, t in truth.items() if r != p["receptacle"]]
        wrong = any(np.linalg.norm(np.asarray(rec["tip_end"]) - o) < 0.02 for o in others)
        self.checks["receptacle"] += 1
        self.completions.append({"receptacle": p["receptacle"], "phase": p["phase"],
                                 "finished": rec["finished"], "error_m": rec["error_m"],
                                 "wrong": wrong})
        if wrong:
            self.fail("no completion at a wrong receptacle", json.dumps(self.completions[-1]))
        if rec.get("restore_ns") is not None:
            self.wait_teleop_newest("link restored after a teleop cut", rec["restore_ns"])

    # ----------------------------------------------------------- the run
    def run(self, plan, seconds):
        t_end = time.monotonic() + seconds
        for kind, p in plan:
            if time.monotonic() >= t_end or self.violation is not None:
                break
            self.say(f"fault {len(self.done_faults) + 1}: {kind} {p}")
            self.run_fault(kind, p)
            self.counts[kind] += 1
            self.done_faults.append([kind, p])
            time.sleep(p["gap_s"])

    def final_checks(self):
        rec = metrics.SimRecord(self.out / "sim_rem.jsonl")
        lim = metrics.limit_violations(rec, "right")
        self.checks["limits"] = lim["commands_checked"] + lim["states_checked"]
        if lim["violations"]:
            self.fail("no joint-limit or velocity violation", json.dumps(lim["examples"][:3]))
        jumps = command_jumps(rec, "right", self.sites.control_period)
        self.checks["jumps"] = jumps["pairs_checked"]
        lim["jumps"] = jumps
        if jumps["jumps"]:
            self.fail("no command jump", json.dumps(jumps["examples"][:3]))
        return lim


def command_jumps(record, side, period, late_s=0.1):
    """Position commands that jump: that move a joint further than its velocity
    limit allows over the time since the command before plus `late_s` (the
    commands carry no stamp, so a tick that ran late on a loaded machine, or
    commands delivered in a burst, must not count), or, after more than 10
    periods without a command (a restart, a stop), further than that from
    where the arm was."""
    names = kin.joint_names(side)
    index = {n: i for i, n in enumerate(names)}
    pos = record.right if side == "right" else record.left
    prev_t, prev = None, None
    pairs, bad = 0, []
    for c in record.commands:
        if c.get("side") != side or c.get("mode") == 2 or not c.get("accepted", True):
            continue
        q = np.full(len(names), np.nan)
        for n, v in zip(c["names"], c["command"]):
            if n in index and v is not None:
                q[index[n]] = v
        t = c["mono_ns"] / 1e9
        if prev is None or t - prev_t > 10 * period:
            ref = pos[record.index_at(c["mono_ns"])] if len(pos) else q
            dt = period
        else:
            ref, dt = prev, max(t - prev_t, period)
        step = np.abs(q - ref)
        allowed = kin.VEL_MAX * (dt + late_s) + 1e-6
        pairs += 1
        if np.any(step > allowed):
            j = int(np.nanargmax(step - allowed))
            bad.append({"mono_ns": c["mono_ns"], "joint": names[j],
                        "step_rad": float(step[j]), "allowed_rad": float(allowed[j])})
        prev_t, prev = t, q
    return {"jumps": len(bad), "pairs_checked": pairs, "examples": bad[:20]}


def write_report(out, res):
    lines = [f"# Chaos campaign, seed {res['seed']}", "",
             f"`{res['command']}` — {res['date']}, {res['minutes']:.1f} min of faults, "
             f"link `{res['link']}`.", "",
             "**Result: " + ("0 violations" if res["violation"] is None else
                             f"violation of \"{res['violation']['invariant']}\"") + "**", "",
             "| fault | injected |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in sorted(res["faults"].items())]
    lines += ["", "| invariant | checks |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in sorted(res["checks"].items())]
    lines += ["", "| process | memory growth over its baseline (max) |", "|---|---|"]
    lines += [f"| {k} | {v:.2f} MB |" for k, v in sorted(res["memory_growth_mb"].items())]
    teleop = [e["teleop_s"] for e in res["events"] if e["teleop_s"] is not None]
    wall = [e["wall_s"] for e in res["events"] if e.get("wall_s") is not None]
    if teleop:
        lines += ["", f"Teleop with the newest model after a restart or restore: "
                      f"p50 {np.percentile(teleop, 50):.1f} s, max {max(teleop):.1f} s of a "
                      f"fair share (wall p50 {np.percentile(wall, 50):.1f} s, max "
                      f"{max(wall):.1f} s; {len(teleop)} events)."]
    deaf = [e for e in res["events"] if e.get("reliable_heard") == 0]
    lines += [f"A reliable reader of /remote/status beside the monitor's best-effort one heard "
              f"nothing after {len(deaf)} of {len(teleop)} restarts/restores."]
    if res["load_avg"]:
        lines += [f"Load average (1 min) during the run: {min(res['load_avg'])}-"
                  f"{max(res['load_avg'])} on {os.cpu_count()} cores."]
    if res["completions"]:
        fin = [c for c in res["completions"] if c["finished"]]
        lines += [f"Teleop cuts: {len(res['completions'])}, finished {len(fin)}, "
                  f"at a wrong receptacle {sum(c['wrong'] for c in res['completions'])}."]
    if res["violation"] is not None:
        v = res["violation"]
        lines += ["", f"Violation after {v['after_faults']} faults: {v['detail']}", "",
                  f"Replay: `launch_scripts/chaos.sh --replay {out}/replay.json`"]
    (out / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(argv=None):
    p = argparse.ArgumentParser(prog="python -m scenario.chaos", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default="out/chaos")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--minutes", type=float, default=30.0)
    p.add_argument("--domain", type=int, default=60)
    p.add_argument("--profile", choices=["release", "debug"])
    p.add_argument("--link", default="dexrov", choices=sorted(PROFILES))
    p.add_argument("--teleop-within", type=float, default=5.0,
                   help="seconds to teleop with the newest model after a restart or restore")
    p.add_argument("--replay", metavar="FILE", help="run the faults of a replay.json in order")
    args = p.parse_args(argv)
    if not only_loopback():
        print("chaos: run inside tests/isolated.sh", file=sys.stderr)
        return 97
    if args.replay:
        rep = json.loads(Path(args.replay).read_text())
        args.seed, plan = rep["seed"], [tuple(f) for f in rep["faults"]]
        args.minutes = 24 * 60.0
    else:
        plan = draw_plan(random.Random(args.seed), 100000)
    t0 = time.monotonic()

    def say(text):
        print(f"[{time.monotonic() - t0:7.1f} s] {text}", flush=True)

    c = Campaign(args, say)
    res = {"command": " ".join(["launch_scripts/chaos.sh"] + sys.argv[1:]), "seed": args.seed,
           "link": args.link, "date": time.strftime("%Y-%m-%d", time.gmtime())}
    status = 0
    try:
        c.start()
        t_faults = time.monotonic()
        try:
            c.run(plan, args.minutes * 60.0)
        except Exception as e:  # a fault that could not be carried out is a failure too
            c.fail("faults carried out", f"{type(e).__name__}: {e}")
        res["minutes"] = (time.monotonic() - t_faults) / 60.0
        c.stop_monitor.set()
        time.sleep(0.2)
    finally:
        try:
            c.close()
        except Exception as e:
            print(f"chaos: closing: {e}", file=sys.stderr)
    res.setdefault("minutes", 0.0)
    try:
        res["limits"] = c.final_checks()
    except (OSError, ValueError) as e:
        c.fail("the simulator's record is readable", str(e))
    res.update(faults=c.counts, checks=c.checks, events=c.events, completions=c.completions,
               violation=c.violation,
               memory_growth_mb={k: round(v / 1024, 2) for k, v in c.rss_growth.items()},
               load_avg=c.loads)
    out = Path(args.out)
    (out / "replay.json").write_text(json.dumps({"seed": args.seed, "faults": c.done_faults},
                                                indent=1))
    (out / "report.json").write_text(json.dumps(res, indent=1, default=str))
    write_report(out, res)
    say(f"report: {out}/report.md")
    if c.violation is not None:
        print(f"chaos: VIOLATION of \"{c.violation['invariant']}\" after "
              f"{c.violation['after_faults']} faults (seed {args.seed}): {c.violation['detail']}\n"
              f"replay: launch_scripts/chaos.sh --replay {out}/replay.json", flush=True)
        status = 1
    else:
        print(f"chaos: 0 violations in {res['minutes']:.1f} min, "
              f"{sum(c.counts.values())} faults, {sum(c.checks.values())} checks", flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
