"""The three scenarios: the demo, the evaluation (Table I) and the fault suite.

Each runs one `Session` (world + nodes), writes its events, then builds the report
(`report.build`). All randomness is seeded (`--seed`): the demonstrations
(`world.hotstab.generate(seed)`), the trial motions, the drop phases.

* `demo`: six demonstrations (two per receptacle) learned online; then one
  teleoperated motion per receptacle, the link dropped half-way, the remote finishing.
* `evaluate`: the same learning, then `trials` reproductions per receptacle from
  random points along a motion toward it (drop phase uniform in `phases`).
* `faults`: drops at random phases over the whole reach, a flapping heartbeat, the
  operator killed (-9) and restarted (between and during demonstrations), the
  remote killed and restarted mid-task, invalid models from a foreign peer.
"""

import datetime
import json
import shutil
import time
from pathlib import Path

import numpy as np

from world import hotstab
from world import kinematics as kin

from . import figures, metrics, report
from .peers import ModelInjector, invalid_models
from .session import AUTONOMOUS, HOLD, WAITING, Progress, Session, reach_bounds

MODE = {0: "waiting", 1: "teleop", 2: "autonomous", 3: "hold"}


def prepare(out, kind, title, command, seed, extra=None):
    """A fresh run directory with its metadata."""
    out = Path(out)
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    meta = {"kind": kind, "title": title, "command": command, "seed": seed,
            "date": datetime.datetime.now().astimezone().isoformat(timespec="seconds"),
            **(extra or {})}
    (out / "run_meta.json").write_text(json.dumps(meta, indent=1), encoding="utf-8")
    return out


def live_truth(session):
    """Ground truth per receptacle from the demonstrations learned so far (the
    commanded end poses, mirrored): for progress lines only; the report uses the
    simulator's record."""
    ends = {}
    for e in session.events:
        if e["kind"] == "demonstration" and e.get("label", "") == "":
            ends.setdefault(e["receptacle"], []).append(
                kin.fk(kin.mirror(np.asarray(e["q_end"])), "right"))
    return {r: np.mean(v, axis=0) for r, v in ends.items()}


def say_trial(session, rec, truth, n=None, total=None):
    err = 100 * np.linalg.norm(np.asarray(rec["tip_end"]) - truth[rec["receptacle"]])
    lat = "no switch" if rec["latency_s"] is None else f"switched after {1000 * rec['latency_s']:.0f} ms"
    count = f"{n}/{total} " if n is not None else ""
    verdict = "OK" if rec["finished"] and err <= 1.0 else "MISS"
    session.say(f"trial {count}{rec['label']} -> {rec['receptacle']}: link dropped at "
                f"{rec['phase']:.2f} of the reach, {lat}, goal state {rec['goal_state']} "
                f"(p = {rec['goal_probability']:.2f}), end {err:.2f} cm from the "
                f"ground truth [{verdict}]")


def learn_default(session, seed, mode, per_receptacle=2):
    demos = hotstab.generate(seed, per_receptacle)
    hotstab.write_demonstrations(session.out / "demonstrations.json", demos)
    session.say(f"teaching {len(demos)} hot-stab demonstrations ({per_receptacle} per "
                f"receptacle) to operator_node, {'kinesthetically into the left arm' if mode == 'stream' else 'as JointTrajectory messages'}")
    session.learn(demos, mode=mode)
    return demos


def print_table(summary, stream=print):
    if "table" in summary:
        stream("")
        stream(report.table_markdown(summary["table"]))
        stream("")
    lim = summary.get("limits")
    if lim:
        stream(f"joint-limit violations: {lim['violations']} "
               f"({lim['commands_checked']} commands, {lim['states_checked']} states checked)")


# ------------------------------------------------------------------ demo
def explicit_goal(s, truth, r):
    """A `trial(choose_goal=...)` callback: the operator's receptacle `r` as the
    model's end state there whose chain passes nearest to the drop pose."""
    return lambda q: s.end_state_for(truth[r], q)


def goal_choosers(goal, s, truth, r):
    """`(choose_goal, choose_intent)` of a trial for the `goal` mode: "explicit"
    (on /remote/goal), "intent" (on the link, with the heartbeat) or "inferred"
    (neither)."""
    chooser = explicit_goal(s, truth, r)
    return (chooser if goal == "explicit" else None, chooser if goal == "intent" else None)


def demo(out, seed=1, domain_id=42, profile=None, learn_mode="stream", phases=(0.5, 0.5, 0.5),
         goal="explicit", command=None, quiet=False):
    """The story in one run; returns the report summary. `goal`: "explicit" (the
    operator's console tells the remote which receptacle the task is about, on
    /remote/goal) or "inferred" (the remote guesses it from the arm's motion)."""
    out = prepare(out, "demo", "hsmm-teleop demo: learning hot-stabbing online, finishing it "
                  "when the link drops", command, seed, {"goal": goal, "phases": list(phases)})
    say = Progress(quiet=quiet)
    rng = np.random.default_rng(seed + 1000)
    with Session(out, domain_id, profile, say) as s:
        learn_default(s, seed, learn_mode)
        truth = live_truth(s)
        for r, phase in zip(report.RECEPTACLES, phases):
            s.say(f"teleoperating toward receptacle {r}; the link will drop at {phase:.2f} of "
                  f"the reach" + (f" (goal {r} sent to the remote)" if goal == "explicit" else ""))
            rec = s.trial(r, rng, phase, label="demo",
                          choose_goal=explicit_goal(s, truth, r) if goal == "explicit" else None)
            say_trial(s, rec, truth)
        s.engage(kin.NEUTRAL)
        s.say("done; writing the report")
    return build_report(out)


def demo_checks(summary):
    checks = []
    if "table" in summary:
        checks.append((f"{summary['successes']}/{summary['trials']} reproductions within 1 cm",
                       summary["successes"] == summary["trials"]))
    if "limits" in summary:
        checks.append(("no joint-limit violations", summary["limits"]["violations"] == 0))
    return checks


def _rewrite(out, summary):
    (Path(out) / "report.json").write_text(json.dumps(summary, indent=1, default=report._default),
                                           encoding="utf-8")
    (Path(out) / "report.md").write_text(report.markdown(summary), encoding="utf-8")


# ------------------------------------------------------------------ evaluation
def evaluate(out, trials=10, seed=1, domain_id=43, profile=None, learn_mode="stream",
             phases=(0.2, 0.8), goal="inferred", command=None, quiet=False,
             operator_params=None, sensors=None):
    """Table I through the nodes: `trials` reproductions per receptacle. `goal`:
    "inferred" (the remote infers where the motion was heading) or "explicit" (the
    operator's intended receptacle is sent on /remote/goal, as the end state of the
    model nearest to it, before each trial). `sensors`: {"left"|"right": (sigma,
    bits)}, the joint-state noise and quantisation the simulator publishes for that
    arm (the operator's is the left, the remote's the right; seeded by `seed`)."""
    sensors = dict(sensors or {})
    out = prepare(out, "evaluate", "Evaluation: Table I through the nodes", command, seed,
                  {"trials_per_receptacle": trials, "phases": list(phases), "goal": goal,
                   "operator_params": operator_params or {},
                   "sensors": {k: {"sigma": float(v[0]), "bits": int(v[1])}
                               for k, v in sensors.items()}})
    say = Progress(quiet=quiet)
    rng = np.random.default_rng(seed + 2000)
    with Session(out, domain_id, profile, say, operator_params=operator_params,
                 sensors=sensors, sensor_seed=seed + 4000) as s:
        learn_default(s, seed, learn_mode)
        truth = live_truth(s)
        order = [r for _ in range(trials) for r in report.RECEPTACLES]
        for n, r in enumerate(order, 1):
            phase = float(rng.uniform(*phases))
            chooser, intent = goal_choosers(goal, s, truth, r)
            rec = s.trial(r, rng, phase, label="evaluation", choose_goal=chooser,
                          choose_intent=intent)
            say_trial(s, rec, truth, n, len(order))
        s.engage(kin.NEUTRAL)
    return build_report(out)


def _evaluate_report(out, meta):
    def phase_section(run, summary, truth, trials):
        figs = summary["figures"]
        figs["phase"] = "fig_phase.svg"
        figures.phase_figure(run.dir / figs["phase"],
                             [t for t in trials if t.get("label") == "evaluation"], truth)
        return {"sections": [{"title": "Error against where the link dropped", "text": (
            "Each reproduction's end-point error against the phase of the reach at "
            "which the heartbeat stopped (log scale). Misses are wrong goals: the "
            "remote finished at another receptacle."),
            "figures": [(figs["phase"], "end-point error against the drop phase")]}]}

    summary = report.build(out, extra_sections=phase_section)
    goal, phases, trials = meta.get("goal", "inferred"), meta["phases"], meta["trials_per_receptacle"]
    operator_params = meta.get("operator_params")
    goal_text = ("the goal is inferred by the remote from the arm's own motion"
                 if goal == "inferred" else
                 "the operator's intended receptacle is sent to the remote on /remote/goal "
                 "before each trial (as the model's end state at that receptacle whose "
                 "chain passes nearest to the drop pose)")
    summary["overview"] = (f"{trials} reproductions per receptacle; the link drops at a phase "
                           f"drawn uniformly in [{phases[0]}, {phases[1]}] of the reach "
                           f"(0 = the arm starts moving, 1 = it arrives); {goal_text}."
                           + (f" Operator parameters changed: {operator_params}."
                              if operator_params else "")
                           + sensor_text(meta.get("sensors")))
    summary["checks"] = demo_checks(summary) + [
        ("RMSE under 1 cm for every receptacle", all(r["rmse_cm"] < 1.0
                                                     for r in summary.get("table", [])))]
    return summary


def sensor_text(sensors):
    """The overview's sentence on the published joint states' noise (none: '')."""
    if not sensors:
        return ""
    arm = {"left": "the operator's (left) arm", "right": "the remote's (right) arm"}
    parts = [f"{arm[side]} with σ = {1000 * v['sigma']:g} mrad white noise"
             + (f" and {v['bits']}-bit quantisation (2π/2^{v['bits']})" if v["bits"] else "")
             for side, v in sorted(sensors.items())]
    return (" The simulator publishes the joint states of " + "; ".join(parts)
            + " (end points are taken from its true state).")


def build_report(out):
    """(Re)build the report of the run in `out`, as its scenario kind does."""
    meta = json.loads((Path(out) / "run_meta.json").read_text(encoding="utf-8"))
    kind = meta.get("kind")
    if kind == "evaluate":
        summary = _evaluate_report(out, meta)
    elif kind == "faults":
        summary = report.build(out, table_labels=("drop",), extra_sections=fault_sections)
    else:
        summary = report.build(out)
        if meta.get("goal") == "explicit":
            summary["overview"] = (
                "Before each teleoperated motion the operator's console tells the remote "
                "which receptacle the task is about (`/remote/goal`, the model's end state "
                "there); the link drops half-way. `--goal inferred` lets the remote guess "
                "the goal from the arm's motion instead (see evaluate.sh for how well).")
        summary["checks"] = demo_checks(summary)
    _rewrite(out, summary)
    return summary


# ------------------------------------------------------------------ faults
def _statuses_between(session, t0, t1):
    return [(t, s) for t, s in session.monitor.statuses() if t0 <= t <= t1]


def _remote_commands(out, t0, t1):
    """Right-arm commands recorded by the simulator in [t0, t1] (reads the record
    so far; the simulator flushes its file as it goes only at the end, so this is
    for the report)."""
    sim = metrics.SimRecord(Path(out) / "sim.jsonl")
    return [c for c in sim.commands if c["side"] == "right" and t0 <= c["mono_ns"] <= t1]


def flap_trial(s, rng, receptacle, hz, label, start_phase=0.25, end_phase=0.7):
    """A teleoperated motion during which the heartbeat flaps at `hz` from
    `start_phase` to `end_phase` of the reach and then stays off."""
    d = hotstab.make_demonstration(rng, receptacle)
    i0, i1 = reach_bounds(d.q)
    ka, kb = (int(round(i0 + p * (i1 - i0))) for p in (start_phase, end_phase))
    s.engage(d.q[0])
    t_start = time.monotonic_ns()
    s.demonstrator.stream(d.q[:ka + 1], d.dt)
    n_switch0 = len(s.heartbeat.switches)
    s.heartbeat.flap(hz, (kb - ka) * d.dt, end_on=False)
    s.demonstrator.stream(d.q[ka:kb + 1], d.dt)
    s.heartbeat.wait_flap(10)
    t_drop = s.heartbeat.switches[-1]["mono_ns"]
    t_auto, st = s.monitor.wait_status(lambda x: x.mode in (AUTONOMOUS, HOLD),
                                       s.heartbeat_timeout + 5, since_ns=t_drop)
    t_hold, _ = s.monitor.wait_status(lambda x: x.mode == HOLD, 40, since_ns=t_auto or t_drop)
    time.sleep(0.3)
    q_end = s.monitor.joints("right")
    _, last = s.monitor.last_status()
    reason = str(getattr(last, "reason", "")) if last is not None else ""
    sts = _statuses_between(s, t_start, t_drop)
    modes = [int(x.mode) for _, x in sts]
    changes = sum(1 for a, b in zip(modes, modes[1:]) if a != b)
    return s.event("trial", label=label, receptacle=receptacle, phase=end_phase,
                   flap_hz=hz, flap_from_ns=s.heartbeat.switches[n_switch0]["mono_ns"],
                   drop_index=kb, reach=[i0, i1], samples=len(d.q), dt=d.dt, start_ns=t_start,
                   drop_ns=t_drop, autonomous_ns=t_auto, hold_ns=t_hold,
                   switched=t_auto is not None, finished=t_hold is not None,
                   goal_state=int(st.goal_state) if st else -1,
                   goal_probability=float(st.goal_probability) if st else 0.0,
                   q_end=q_end.tolist(), tip_end=kin.fk(q_end, "right").tolist(),
                   latency_s=None if t_auto is None else (t_auto - t_drop) / 1e9,
                   reason=reason, waited=reason.startswith("goal uncertain"),
                   mode_changes_while_flapping=changes,
                   autonomous_while_flapping=AUTONOMOUS in modes,
                   heartbeat_offs=sum(1 for x in s.heartbeat.switches[n_switch0:]
                                      if x["state"] == "off"))


def late_intent_trial(s, rng, receptacle, phase, truth, label="late intent", up_s=1.0):
    """The link drops at `phase` of a reach before the operator declared the goal
    (no intent on the link: the remote waits, or finishes if it is sure), comes
    back for `up_s` carrying the intent (the receptacle's end state), and drops
    again: the remote must finish at the intended receptacle."""
    d = hotstab.make_demonstration(rng, receptacle)
    i0, i1 = reach_bounds(d.q)
    k = int(round(i0 + phase * (i1 - i0)))
    goal = explicit_goal(s, truth, receptacle)(d.q[k])
    s.set_intent(None)
    s.engage(d.q[0])
    t_start = time.monotonic_ns()
    s.demonstrator.stream(d.q[:k + 1], d.dt)
    s.heartbeat.pause()
    t_drop = s.heartbeat.switches[-1]["mono_ns"]
    _, first = s.monitor.wait_status(lambda x: x.mode in (AUTONOMOUS, HOLD),
                                     s.heartbeat_timeout + 5, since_ns=t_drop)
    time.sleep(1.0)
    _, before = s.monitor.last_status()
    first_reason = str(getattr(before, "reason", ""))
    s.set_intent(goal)
    s.heartbeat.resume()
    time.sleep(up_s)
    s.heartbeat.pause()
    t_drop2 = s.heartbeat.switches[-1]["mono_ns"]
    t_auto, st = s.monitor.wait_status(lambda x: x.mode == AUTONOMOUS, s.heartbeat_timeout + 5,
                                       since_ns=t_drop2)
    t_hold, _ = s.monitor.wait_status(lambda x: x.mode == HOLD, 40, since_ns=t_auto or t_drop2)
    time.sleep(0.3)
    q_end = s.monitor.joints("right")
    _, last = s.monitor.last_status()
    reason = str(getattr(last, "reason", "")) if last is not None else ""
    auto_reason = str(getattr(st, "reason", "")) if st is not None else ""
    return s.event("trial", label=label, receptacle=receptacle, phase=phase, drop_index=k,
                   reach=[i0, i1], samples=len(d.q), dt=d.dt, start_ns=t_start,
                   drop_ns=t_drop2, first_drop_ns=t_drop, autonomous_ns=t_auto,
                   hold_ns=t_hold, switched=t_auto is not None, finished=t_hold is not None,
                   goal_state=int(st.goal_state) if st else -1,
                   goal_probability=float(st.goal_probability) if st else 0.0,
                   intent=int(goal), first_reason=first_reason,
                   first_mode=int(first.mode) if first is not None else -1,
                   autonomous_reason=auto_reason, reason=reason,
                   waited=reason.startswith("goal uncertain"),
                   q_end=q_end.tolist(), tip_end=kin.fk(q_end, "right").tolist(),
                   latency_s=None if t_auto is None else (t_auto - t_drop2) / 1e9)


def operator_restart(s, between=True, rng=None):
    """Kill operator_node with SIGKILL and start it again (resuming from its model
    file). `between`: while idle; else in the middle of a demonstration. Returns
    the fault event (revisions before, saved, after; remote's)."""
    last = s.latest_model()
    rev_published = int(last.revision)
    info = {}
    if between:
        t_kill = time.monotonic_ns()
        s.operator.kill9()
    else:
        d = hotstab.make_demonstration(rng, "B")
        s.demonstrator.move_to(d.q[0], 1.2)
        s.demonstrator.mark(True)
        half = len(d.q) // 2
        s.demonstrator.stream(d.q[:half], d.dt)
        time.sleep(0.6)  # let a mid-demonstration revision go out
        rev_published = int(s.latest_model().revision)
        t_kill = time.monotonic_ns()
        s.operator.kill9()
        s.demonstrator.stream(d.q[half:], d.dt)
        s.demonstrator.mark(False)
        info["demonstration"] = "killed half-way through a demonstration of B"
    saved = None
    try:
        saved = int(json.loads(s.model_file.read_text(encoding="utf-8"))["revision"])
    except (OSError, ValueError, KeyError):
        pass
    remote_before = s.remote_revision()
    s.event("fault", short="operator -9", what="operator killed", between=between)
    time.sleep(1.0)
    n_models = len(s.monitor.models())
    t_restart = time.monotonic_ns()
    s.operator.argv = [("fresh:=false" if a == "fresh:=true" else a) for a in s.operator.argv]
    s.operator.start()
    s.event("fault", short="operator up", what="operator restarted")
    got = None
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        if not s.operator.alive():
            info["restart_error"] = s.operator.log_tail(3)
            s.say(f"operator did not come back: {info['restart_error']}")
            break
        new = s.monitor.models()[n_models:]
        if new:
            got = new[-1]
            break
        time.sleep(0.02)
    rev_after = int(got[1].revision) if got else None
    time.sleep(0.5)
    remote_after = s.remote_revision()
    ev = s.event("operator_restart", between=between, kill_ns=t_kill, restart_ns=t_restart,
                 republished_ns=got[0] if got else None, revision_published=rev_published,
                 revision_saved=saved, revision_after_restart=rev_after,
                 model_id_same=bool(got and got[1].model_id == last.model_id),
                 remote_before=list(remote_before or []), remote_after=list(remote_after or []),
                 lost_revisions=None if rev_after is None else max(0, rev_published - rev_after),
                 **info)
    s.say(f"operator killed ({'idle' if between else 'mid-demonstration'}) at revision "
          f"{rev_published}, file had {saved}; restarted: republished revision {rev_after} "
          f"after {(got[0] - t_restart) / 1e9 if got else float('nan'):.2f} s; remote uses "
          f"{remote_after[1] if remote_after else None}")
    return ev


def remote_restart_during(s, delay=0.3):
    """A `during_autonomous` hook: kill -9 the remote `delay` s into its autonomous
    motion, start it again, and record what it does."""
    def hook(session, t_auto):
        time.sleep(delay)
        q_before = session.monitor.joints("right")
        t_kill = time.monotonic_ns()
        session.remote.kill9()
        session.event("fault", short="remote -9", what="remote killed mid-task")
        time.sleep(0.5)
        t_start = time.monotonic_ns()
        session.remote.start()
        session.event("fault", short="remote up", what="remote restarted")
        latest = int(session.latest_model().revision)
        t_model, st = session.monitor.wait_status(
            lambda x: int(x.revision) == latest and x.model_id != "", 15, since_ns=t_start)
        t_first, first = session.monitor.wait_status(lambda x: True, 15, since_ns=t_start)
        session.event("remote_restart", kill_ns=t_kill, start_ns=t_start,
                      first_status_ns=t_first, first_mode=None if first is None else int(first.mode),
                      model_ns=t_model, model_after_s=None if t_model is None else (t_model - t_start) / 1e9,
                      revision=latest, q_before=q_before.tolist())
        session.say(f"remote killed {delay:.1f} s into its autonomous motion and restarted: "
                    f"first status mode {MODE.get(None if first is None else int(first.mode))}, "
                    f"model revision {latest} in use after "
                    f"{'never' if t_model is None else f'{(t_model - t_start) / 1e9:.2f} s'}")
    return hook


def inject_invalid(s):
    """A foreign peer publishes invalid models; the remote must keep its model."""
    valid = s.latest_model()
    before = s.remote_revision()
    inj = ModelInjector(s.domain_id, s.monitor).start()
    kept = []
    try:
        for name, msg in invalid_models(valid):
            t = time.monotonic_ns()
            inj.publish(name, msg)
            time.sleep(0.4)
            now = s.remote_revision()
            kept.append({"model": name, "sent_ns": t, "remote": list(now or []),
                         "kept": now == before})
        s.event("fault", short="invalid models", what="invalid models injected")
    finally:
        inj.stop()
    time.sleep(0.3)
    log = Path(s.remote.log_path).read_text(encoding="utf-8", errors="replace")
    ev = s.event("injection", results=kept, remote_before=list(before or []),
                 remote_after=list(s.remote_revision() or []),
                 log_rejections=sum(1 for line in log.splitlines()
                                    if "reject" in line.lower() or "refus" in line.lower()))
    s.say(f"{len(kept)} invalid models injected: remote kept its model "
          f"{sum(k['kept'] for k in kept)}/{len(kept)} times")
    return ev


def faults(out, drops=30, seed=1, domain_id=44, profile=None, learn_mode="stream",
           command=None, quiet=False):
    """The fault-injection suite; returns the report summary."""
    out = prepare(out, "faults", "Fault-injection suite", command, seed, {"drops": drops})
    say = Progress(quiet=quiet)
    rng = np.random.default_rng(seed + 3000)
    with Session(out, domain_id, profile, say) as s:
        learn_default(s, seed, learn_mode)
        truth = live_truth(s)

        def drops_section():
            for n in range(drops):
                r = report.RECEPTACLES[n % 3]
                rec = s.trial(r, rng, float(rng.uniform(0.0, 1.0)), label="drop")
                say_trial(s, rec, truth, n + 1, drops)

        def flap_section():
            for hz, r in ((5.0, "A"), (1.0, "B"), (0.5, "C")):
                rec = flap_trial(s, rng, r, hz, f"flap {hz:g} Hz")
                say_trial(s, rec, truth)
                s.say(f"   while flapping at {hz:g} Hz ({rec['heartbeat_offs']} offs): "
                      f"{rec['mode_changes_while_flapping']} mode changes, autonomous "
                      f"{'yes' if rec['autonomous_while_flapping'] else 'no'}")

        def late_intent_section():
            for r, phase in (("A", 0.3), ("B", 0.5), ("C", 0.4)):
                rec = late_intent_trial(s, rng, r, phase, truth)
                say_trial(s, rec, truth)
                s.say(f"   before the intent: {rec['first_reason'] or 'autonomous'}; after: "
                      f"{rec['autonomous_reason']}")
            s.set_intent(None)

        def operator_section():
            operator_restart(s, between=True)
            rec = s.trial("A", rng, 0.8, label="after operator restart")
            say_trial(s, rec, truth)
            s.engage(kin.NEUTRAL)
            operator_restart(s, between=False, rng=rng)
            extra = hotstab.make_demonstration(rng, "C")
            s.learn([extra], label="extra")
            s.say(f"remote uses revision {s.remote_revision()[1]} after one more "
                  f"demonstration (operator published {s.latest_model().revision})")
            s.event("revision_check", label="after extra demonstration",
                    operator=int(s.latest_model().revision), remote=list(s.remote_revision()))

        def remote_section():
            rec = s.trial("B", rng, 0.8, label="remote restart",
                          during_autonomous=remote_restart_during(s),
                          finish_modes=(HOLD, WAITING))
            say_trial(s, rec, truth)

        def injection_section():
            inject_invalid(s)
            rec = s.trial("C", rng, 0.8, label="after injection")
            say_trial(s, rec, truth)
            s.engage(kin.NEUTRAL)

        for title, fn in (("link drops at random phases of the reach", drops_section),
                          ("flapping heartbeat", flap_section),
                          ("late intent: the link returns for 1 s with it", late_intent_section),
                          ("operator killed and restarted", operator_section),
                          ("remote killed and restarted mid-task", remote_section),
                          ("invalid models from a foreign peer", injection_section)):
            s.say(f"-- {title}")
            run_section(s, title, fn)
        s.event("revision_check", label="end", operator=int(s.latest_model().revision),
                remote=list(s.remote_revision() or []))
    return build_report(out)


def run_section(s, title, fn):
    """Run one part of the fault suite; a failure is recorded (event `section_error`
    with the traceback), dead nodes are started again, and the suite goes on."""
    import traceback
    try:
        fn()
    except Exception as e:  # the suite reports every part, even after one fails
        s.event("section_error", section=title, error=str(e), traceback=traceback.format_exc())
        s.say(f"!! {title} failed: {e}")
        for p in (s.operator, s.remote):
            if not p.alive():
                p.argv = [("fresh:=false" if a == "fresh:=true" else a) for a in p.argv]
                p.start()
        time.sleep(2.0)


def fault_sections(run, summary, truth, trials):
    """The fault suite's sections, figures and checks (a `report.build` hook)."""
    out = run.dir
    sections, checks = [], []
    figs = summary["figures"]

    drops = [t for t in trials if t.get("label") == "drop"]
    lat = [1000 * t["latency_s"] for t in drops if t.get("latency_s") is not None]
    timeout_ms = None
    for e in run.of_kind("start"):
        for a in e.get("remote_argv", []):
            if a.startswith("heartbeat_timeout:="):
                timeout_ms = 1000 * float(a.split(":=")[1])
    from . import nodes
    timeout_ms = timeout_ms or 1000 * float(nodes.remote_setting("heartbeat_timeout", 0.5))
    figs["latency"] = "fig_latency.svg"
    figures.latency_figure(out / figs["latency"], lat, timeout_ms=timeout_ms)
    figs["phase"] = "fig_phase.svg"
    figures.phase_figure(out / figs["phase"], drops, {r: truth[r] for r in truth})
    pct = metrics.percentiles(lat)
    ok = [t for t in drops if t.get("success")]
    some = [t for t in drops if t.get("at_some_receptacle") and t.get("finished")]
    wrong = [t for t in drops if report.outcome_of(t) == "wrong"]
    waited = [t for t in drops if report.outcome_of(t) == "waited"]
    by_phase = []
    for lo, hi in ((0.0, 0.2), (0.2, 0.4), (0.4, 0.6), (0.6, 0.8), (0.8, 1.01)):
        sel = [t for t in drops if lo <= t["phase"] < hi]
        by_phase.append({"phases": [lo, min(hi, 1.0)], "trials": len(sel),
                         "successes": sum(1 for t in sel if t.get("success"))})
    summary["drops"] = {"trials": len(drops), "successes": len(ok),
                        "at_some_receptacle": len(some), "switch_latency_ms": pct,
                        "heartbeat_timeout_ms": timeout_ms, "by_phase": by_phase}
    rows = " | ".join(f"{b['phases'][0]:.1f}–{b['phases'][1]:.1f}: {b['successes']}/{b['trials']}"
                      for b in by_phase)
    sections.append({"title": "Link drops at random phases", "text": (
        f"{len(drops)} drops, phase uniform over the whole reach. **{len(ok)}/{len(drops)}** "
        f"ended within 1 cm of the receptacle the motion was heading for, "
        f"**{len(wrong)} at another receptacle**, {len(waited)} waited with the goal "
        f"uncertain (the goal is inferred; no intent on the link). By phase: {rows}.\n\n"
        f"Switch latency (heartbeat tool's switch log → first `/remote/status` in mode "
        f"autonomous, both CLOCK_MONOTONIC; the heartbeat timeout is {timeout_ms:.0f} ms): "
        f"p50 **{pct['p50']:.0f} ms**, p99 **{pct['p99']:.0f} ms**, max **{pct['max']:.0f} ms** "
        f"({pct['n']} switches)."),
        "figures": [(figs["latency"], "switch latency distribution"),
                    (figs["phase"], "end-point error against the drop phase")]})
    checks.append((f"every drop switched to autonomous", pct["n"] == len(drops)))
    checks.append(("no drop finished at a wrong receptacle", not wrong))

    flaps = [t for t in trials if str(t.get("label", "")).startswith("flap")]
    if flaps:
        lines = []
        for t in flaps:
            lines.append(f"- {t['label']}: {t.get('heartbeat_offs')} heartbeat offs, "
                         f"{t.get('mode_changes_while_flapping')} mode changes while "
                         f"flapping, then {'finished' if t.get('finished') else 'did NOT finish'}"
                         f" {_num(t.get('error_cm'))} cm from the receptacle "
                         f"({'success' if t.get('success') else 'miss'}).")
        t0 = min(t["start_ns"] for t in flaps)
        t1 = max((t["hold_ns"] or t["drop_ns"]) for t in flaps) + int(1e9)
        figs["flap"] = "fig_flap.svg"
        figures.timeline_figure(out / figs["flap"], t0, t1,
                                [x for x in run.switches if t0 <= x["mono_ns"] <= t1] or [],
                                [(x["mono_ns"], x["mode"]) for x in run.statuses
                                 if t0 <= x["mono_ns"] <= t1], [],
                                [(t["start_ns"], t["hold_ns"] or t["drop_ns"], t["label"], "#f6dcc8")
                                 for t in flaps], [], title="Flapping heartbeat: link and remote mode")
        sections.append({"title": "Flapping heartbeat", "text": "\n".join(lines),
                         "figures": [(figs["flap"], "heartbeat (dark) and the remote's mode while flapping")]})
        checks.append(("every flapping trial finished at its receptacle or waited "
                       "(goal uncertain), none at another",
                       all(report.outcome_of(t) in ("intended", "waited") for t in flaps)))

    lates = [t for t in trials if t.get("label") == "late intent"]
    if lates:
        lines = [f"- {t['receptacle']}, link dropped at {t['phase']:.1f} of the reach with no "
                 f"intent: {t.get('first_reason') or 'autonomous'}; back for 1 s with the "
                 f"intent (end state {t.get('intent')}), dropped again: "
                 f"{t.get('autonomous_reason')}; finished {_num(t.get('error_cm'))} cm from "
                 f"the receptacle" for t in lates]
        sections.append({"title": "Late intent", "text": "\n".join(lines)})
        checks.append(("late intent: every trial finished at the intended receptacle",
                       all(t.get("success") for t in lates)))

    restarts = run.of_kind("operator_restart")
    if restarts:
        lines = []
        for e in restarts:
            where = "idle" if e["between"] else "mid-demonstration"
            lines.append(f"- killed -9 while {where}: last published revision "
                         f"{e['revision_published']}, saved revision {e['revision_saved']}, "
                         f"republished after restart {e['revision_after_restart']} "
                         f"(same model id: {e['model_id_same']}); lost revisions "
                         f"**{e['lost_revisions']}**; the remote used {e['remote_before']} before "
                         f"and {e['remote_after']} after.")
        for e in run.of_kind("revision_check"):
            lines.append(f"- {e['label']}: operator published revision {e['operator']}, remote "
                         f"uses {e['remote'][1] if e['remote'] else None}.")
        sections.append({"title": "Operator killed and restarted", "text": "\n".join(lines)})
        for between, where in ((True, "idle"), (False, "mid-demonstration")):
            sel = [e for e in restarts if e["between"] == between]
            if sel:
                checks.append((f"operator killed while {where}: no lost revisions",
                               all(e["lost_revisions"] == 0 for e in sel)))
        checks.append(("remote ends on the operator's latest revision",
                       all(e["remote"] and e["remote"][1] == e["operator"]
                           for e in run.of_kind("revision_check"))))
        summary["operator_restarts"] = restarts

    rr = run.of_kind("remote_restart")
    if rr:
        e = rr[0]
        t = next((t for t in trials if t.get("label") == "remote restart"), None)
        jump = _first_command_jump(run, e)
        summary["remote_restart"] = {**e, "first_command_jump_rad": jump,
                                     "trial_success": t.get("success") if t else None}
        sections.append({"title": "Remote killed and restarted mid-task", "text": (
            f"Killed -9 during its autonomous motion; after the restart its first status "
            f"was mode **{MODE.get(e['first_mode'])}**, it used the latched model revision "
            f"{e['revision']} after {_num(e['model_after_s'])} s; its first command was "
            f"{_num(jump, 4)} rad (largest joint) from where the arm was. The trial "
            f"{'ended at the receptacle' if t and t.get('success') else 'did not end at the receptacle'}"
            f" ({_num(t.get('error_cm') if t else None)} cm).")})
        checks.append(("restarted remote gets the latched model", e["model_ns"] is not None))
        checks.append(("restarted remote does not jump (first command within 0.05 rad)",
                       jump is not None and jump < 0.05))

    inj = run.of_kind("injection")
    if inj:
        e = inj[0]
        kept = sum(1 for r in e["results"] if r["kept"])
        t = next((t for t in trials if t.get("label") == "after injection"), None)
        summary["injection"] = {"models": len(e["results"]), "kept": kept,
                                "log_rejections": e["log_rejections"],
                                "results": e["results"],
                                "trial_after_success": t.get("success") if t else None}
        sections.append({"title": "Invalid models from a foreign peer", "text": (
            f"{len(e['results'])} invalid models ({', '.join(r['model'] for r in e['results'])}) "
            f"were published on `/hsmm/model` with higher revisions. The remote kept its "
            f"model {kept}/{len(e['results'])} times ({e['log_rejections']} rejections in its "
            f"log); the next reproduction "
            f"{'succeeded' if t and t.get('success') else 'failed'} ({_num(t.get('error_cm') if t else None)} cm).")})
        checks.append(("invalid models all rejected", kept == len(e["results"])))

    errors = run.of_kind("section_error")
    if errors:
        sections.append({"title": "Parts that failed to run", "text": "\n".join(
            f"- {e['section']}: {e['error']}" for e in errors)})
    checks.append(("every part of the suite ran", not errors))
    lim = summary.get("limits", {})
    checks.append(("no joint-limit violations", lim.get("violations", 1) == 0))
    summary["checks"] = checks
    return {"sections": sections}


def _num(v, nd=2):
    return "–" if v is None else f"{v:.{nd}f}"


def _first_command_jump(run, e):
    """Largest joint distance between the restarted remote's first command and the
    arm's position at that moment."""
    if run.sim is None:
        return None
    names = kin.joint_names("right")
    for c in run.sim.commands:
        if c["side"] == "right" and c["mono_ns"] >= e["start_ns"] and c.get("accepted"):
            q = run.sim.right[run.sim.index_at(c["mono_ns"])]
            idx = {n: i for i, n in enumerate(names)}
            return max(abs(v - q[idx[n]]) for n, v in zip(c["names"], c["command"])
                       if n in idx and v is not None)
    return None
