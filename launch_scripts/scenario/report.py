"""The report of a recorded run: numbers (JSON), pictures (SVG) and a Markdown page.

A run directory holds what `session.Session` and the suites wrote:

    events.jsonl        scenario events: demonstrations, trials, faults
    sim.jsonl           the simulator's record (every state and command)
    heartbeat.jsonl     the heartbeat tool's switch log
    status.jsonl        every /remote/status received, with its arrival time
    models.jsonl        every /hsmm/model revision received
    model_message.json  the last model message, in full
    demonstrations.json the demonstrations played (`hsmm learn` format)
    *.log               the processes' logs

`build(run_dir)` reads them, computes the tables and checks, draws the figures and
writes `report.md` and `report.json` into the same directory. It is the only step
that needs no DDS, so it can be run again on any recorded run:

    python -m scenario report out/demo
"""

import datetime
import json
import math
from pathlib import Path

import numpy as np

from world import hotstab
from world import kinematics as kin

from . import figures, metrics
from .model import Model

RECEPTACLES = list(hotstab.RECEPTACLES)


def read_jsonl(path):
    out = []
    p = Path(path)
    if not p.exists():
        return out
    for line in p.read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if line:
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                pass
    return out


class Run:
    """A recorded run, loaded."""

    def __init__(self, run_dir):
        self.dir = Path(run_dir)
        self.events = read_jsonl(self.dir / "events.jsonl")
        self.switches = read_jsonl(self.dir / "heartbeat.jsonl")
        self.statuses = read_jsonl(self.dir / "status.jsonl")
        self.models = [m for m in read_jsonl(self.dir / "models.jsonl") if not m.get("foreign")]
        sim = self.dir / "sim.jsonl"
        self.sim = metrics.SimRecord(sim) if sim.exists() else None
        self.model = None
        msg = self.dir / "model_message.json"
        try:  # the last model the remote was sent; else the operator's saved file
            self.model = Model.from_message(json.loads(msg.read_text(encoding="utf-8")))
        except (OSError, ValueError, KeyError):
            if (self.dir / "operator_model.json").exists():
                self.model = Model.from_file(self.dir / "operator_model.json")
        meta = self.dir / "run_meta.json"
        self.meta = json.loads(meta.read_text(encoding="utf-8")) if meta.exists() else {}

    def of_kind(self, kind):
        return [e for e in self.events if e["kind"] == kind]

    @property
    def t0_ns(self):
        """The earliest time recorded (events, switches, statuses, demonstrations)."""
        times = [e["mono_ns"] for e in self.events[:1]] + \
                [s["mono_ns"] for s in self.switches[:1]] + \
                [s["mono_ns"] for s in self.statuses[:1]] + \
                [e.get("mark_on_ns", e["mono_ns"]) for e in self.of_kind("demonstration")[:1]]
        return min(times) if times else 0

    @property
    def t1_ns(self):
        return self.events[-1]["mono_ns"] if self.events else 1

    # ---------------------------------------------------------- demonstrations
    def demonstrations(self):
        """Per demonstration: receptacle, left-arm tip path, left joint end, right
        (mirrored) tip end."""
        out = []
        for e in self.of_kind("demonstration"):
            q_end = np.asarray(e["q_end"])
            path = np.zeros((0, 3))
            if self.sim is not None and e.get("mode") == "stream":
                q = self.sim.positions("left", e["mark_on_ns"], e["mark_off_ns"])
                if len(q):
                    path = metrics.tip_path(q, "left", every=4)
                    q_end = q[-1]
            if not len(path):
                demos = self.dir / "demonstrations.json"
                if demos.exists():
                    _, _, qs = hotstab.read_demonstrations(demos)
                    if e["index"] < len(qs) and e.get("label", "") == "":
                        path = metrics.tip_path(qs[e["index"]], "left", every=4)
            out.append({"receptacle": e["receptacle"], "path_left": path,
                        "label": e.get("label", ""),
                        "q_end": q_end, "tip_end_left": kin.fk(q_end, "left"),
                        "tip_end_right": kin.fk(kin.mirror(q_end), "right"),
                        "revision": e["revision"], "states": e["states"]})
        return out

    def goal_tips(self):
        """Tip position (right arm) of every state of the model, cached."""
        if not hasattr(self, "_goal_tips"):
            self._goal_tips = [g[0] for g in self.model.mirrored().tip_gaussians()]
        return self._goal_tips

    # ---------------------------------------------------------- trials
    def trials(self, labels=None, truth=None):
        """Trial events (of `labels`) with their right-arm tip paths, errors against
        `truth` ({receptacle: xyz}) and success."""
        out = []
        for e in self.of_kind("trial"):
            if labels is not None and e.get("label") not in labels:
                continue
            t = dict(e)
            t["teleop"], t["autonomous"] = np.zeros((0, 3)), np.zeros((0, 3))
            if self.sim is not None:
                t_switch = e["autonomous_ns"] or e["drop_ns"]
                t_end = (e["hold_ns"] or t_switch) + int(0.3e9)
                t["teleop"] = metrics.tip_path(self.sim.positions("right", e["start_ns"],
                                                                  t_switch), "right", 4)
                t["autonomous"] = metrics.tip_path(self.sim.positions("right", t_switch,
                                                                      t_end), "right", 4)
            t["end_point"] = np.asarray(e["tip_end"])
            if self.sim is not None and self.sim.noisy("right"):
                # The published right-arm states carried sensor noise (world.sim
                # --sensor): the end point is the arm's true one, from the record.
                t["end_point"] = kin.fk(self.sim.right[self.sim.index_at(e["mono_ns"])],
                                        "right")
            g = e.get("goal_state", -1)
            if truth is not None and self.model is not None and 0 <= g < self.model.k:
                tip = self.goal_tips()[g]
                t["goal_receptacle"] = min(truth, key=lambda r: np.linalg.norm(tip - truth[r]))
            sw = next((s for s in self.switches if s["mono_ns"] == e.get("drop_ns")), None)
            if sw and sw.get("last_sent_mono_ns") and e.get("autonomous_ns"):
                t["since_last_heartbeat_s"] = (e["autonomous_ns"] - sw["last_sent_mono_ns"]) / 1e9
            if truth is not None and e["receptacle"] in truth:
                err = float(np.linalg.norm(t["end_point"] - truth[e["receptacle"]]))
                t["error_cm"] = 100 * err
                t["success"] = bool(e.get("finished")) and err <= metrics.SUCCESS_RADIUS_M
                nearest = min(truth, key=lambda r: np.linalg.norm(t["end_point"] - truth[r]))
                t["nearest"] = nearest
                t["at_some_receptacle"] = bool(
                    np.linalg.norm(t["end_point"] - truth[nearest]) <= metrics.SUCCESS_RADIUS_M)
            out.append(t)
        return out


def ground_truth(demos):
    """Mean demonstrated end point per receptacle, mirrored to the right arm (the
    scenario's six; demonstrations added later by a fault test do not count)."""
    ends = {}
    for d in demos:
        if d.get("label", ""):
            continue
        ends.setdefault(d["receptacle"], []).append(d["tip_end_right"])
    return ends, {r: np.mean(v, axis=0) for r, v in ends.items()}


def goal_table(names, trials):
    """Per receptacle: trials, and how many of the remote's goals (the end state it
    finished in) lay at that receptacle, at another one, or were unknown."""
    rows = []
    for r in names:
        sel = [t for t in trials if t["receptacle"] == r]
        rows.append({"receptacle": r, "trials": len(sel),
                     "right_goal": sum(1 for t in sel if t.get("goal_receptacle") == r),
                     "wrong_goal": sum(1 for t in sel if t.get("goal_receptacle") not in (None, r)),
                     "wrong_goals": sorted({t["goal_receptacle"] for t in sel
                                            if t.get("goal_receptacle") not in (None, r)}),
                     "no_goal": sum(1 for t in sel if t.get("goal_receptacle") is None)})
    return rows


PHASE_BINS = ((0.0, 0.3), (0.3, 0.5), (0.5, 0.7), (0.7, 1.01))


def outcome_of(t):
    """A trial's end: "intended" (finished within 1 cm of its receptacle),
    "wrong" (finished within 1 cm of another receptacle), "waited" (held with
    "goal uncertain" in the status) or "other"."""
    if t.get("success"):
        return "intended"
    if t.get("at_some_receptacle") and t.get("nearest") != t.get("receptacle"):
        return "wrong"
    if t.get("waited"):
        return "waited"
    return "other"


def outcome_table(trials):
    """Per drop-phase bin: how many trials ended at the intended receptacle, at a
    wrong one, waiting (goal uncertain), or otherwise."""
    rows = []
    for lo, hi in PHASE_BINS:
        sel = [t for t in trials if lo <= t.get("phase", -1) < hi]
        row = {"phases": [lo, min(hi, 1.0)], "trials": len(sel)}
        for kind in ("intended", "wrong", "waited", "other"):
            row[kind] = sum(1 for t in sel if outcome_of(t) == kind)
        rows.append(row)
    return rows


def _fmt(v, nd=2):
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{nd}f}"


def _trial_summary(t):
    keys = ("label", "receptacle", "phase", "switched", "finished", "state_at_switch", "goal_state",
            "reason", "waited",
            "goal_probability", "goal_receptacle", "latency_s", "since_last_heartbeat_s",
            "error_cm", "success", "nearest", "at_some_receptacle")
    return {k: t.get(k) for k in keys} | {"end_point": np.asarray(t["end_point"]).tolist()}


# ------------------------------------------------------------------ build
def build(run_dir, title=None, table_labels=("evaluation", "demo"), extra_sections=None):
    """Compute, draw and write the report of the run in `run_dir`; returns the
    summary dict (also `report.json`)."""
    run = Run(run_dir)
    out = run.dir
    demos = run.demonstrations()
    demo_ends, truth = ground_truth(demos)
    names = [r for r in RECEPTACLES if r in truth] or RECEPTACLES
    summary = {"title": title or run.meta.get("title", "hsmm-teleop run"),
               "date": run.meta.get("date", datetime.datetime.now().isoformat(timespec="seconds")),
               "command": run.meta.get("command"), "kind": run.meta.get("kind"),
               "duration_s": (run.t1_ns - run.t0_ns) / 1e9, "figures": {}}
    figs = summary["figures"]

    # learning
    if run.model is not None:
        summary["model"] = run.model.to_summary()
    if demos and run.model is not None and run.model.dim == 7:
        figs["demonstrations"] = "fig_demonstrations.svg"
        figures.demonstrations_figure(
            out / figs["demonstrations"], [d["path_left"] for d in demos if len(d["path_left"])],
            run.model.tip_gaussians(), {r: hotstab.RECEPTACLES[r] for r in names},
            labels=f"{len(demos)} demonstrations, {run.model.k} states, "
                   f"model revision {run.model.revision}")
        figs["graph"] = "fig_graph.svg"
        figures.graph_figure(out / figs["graph"], run.model)
    summary["demonstrations"] = [{"receptacle": d["receptacle"], "revision": d["revision"],
                                  "states": d["states"],
                                  "tip_end_right": np.round(d["tip_end_right"], 5).tolist()}
                                 for d in demos]

    # reproductions and Table I
    trials = run.trials(truth=truth)
    table_trials = [t for t in trials if t.get("label") in table_labels]
    if table_trials:
        reps = {r: [t["end_point"] for t in table_trials if t["receptacle"] == r] for r in names}
        table = metrics.end_point_table(names, demo_ends, reps)
        for row in table:  # unfinished trials are no success, whatever their end point
            r = row["receptacle"]
            row["successes"] = sum(1 for t in table_trials
                                   if t["receptacle"] == r and t.get("success"))
            right = [t["end_point"] for t in table_trials
                     if t["receptacle"] == r and t.get("goal_receptacle") == r]
            row["right_goal_trials"] = len(right)
            row["rmse_right_goal_cm"] = (100 * metrics.rmse(right, truth[r]) if right
                                         else float("nan"))
        summary["table"] = table
        summary["successes"] = sum(r["successes"] for r in table)
        summary["trials"] = len(table_trials)
        figs["reproductions"] = "fig_reproductions.svg"
        mirrored = run.model.mirrored().tip_gaussians() if run.model is not None else []
        figures.reproductions_figure(
            out / figs["reproductions"], table_trials, {r: truth[r] for r in names},
            # the mirror is the reflection y -> -y of the tip
            [d["path_left"] * np.array([1.0, -1.0, 1.0]) for d in demos if len(d["path_left"])],
            mirrored)
        figs["endpoints"] = "fig_endpoints.svg"
        figures.endpoints_figure(out / figs["endpoints"], table, table_trials, demo_ends,
                                 {r: truth[r] for r in names})
        lat = [t["latency_s"] for t in table_trials if t.get("latency_s") is not None]
        summary["switch_latency_ms"] = metrics.percentiles([1000 * x for x in lat])
        since = [t["since_last_heartbeat_s"] for t in table_trials
                 if t.get("since_last_heartbeat_s") is not None]
        summary["since_last_heartbeat_ms"] = metrics.percentiles([1000 * x for x in since])
        summary["goal_inference"] = goal_table(names, table_trials)
        summary["outcomes"] = outcome_table(table_trials)
    summary["trial_records"] = [_trial_summary(t) for t in trials]

    # safety: Baxter's limits over every right-arm command and state
    if run.sim is not None:
        summary["limits"] = metrics.limit_violations(run.sim, "right")

    # timeline
    if run.events:
        spans = [(e["mark_on_ns"], e["mark_off_ns"], f"demo {e['receptacle']}", "#cfe3f3")
                 for e in run.of_kind("demonstration") if e.get("mode") == "stream"]
        spans += [(e["start_ns"], e["hold_ns"] or e["drop_ns"], f"{e['receptacle']}",
                   "#f6dcc8") for e in run.of_kind("trial")]
        marks = [(e["mono_ns"], e.get("short", e["kind"])) for e in run.events
                 if e["kind"] == "fault"]
        figs["timeline"] = "fig_timeline.svg"
        figures.timeline_figure(out / figs["timeline"], run.t0_ns, run.t1_ns, run.switches,
                                [(s["mono_ns"], s["mode"]) for s in run.statuses],
                                [(m["mono_ns"], m["revision"], m["states"]) for m in run.models],
                                spans, marks)
    if extra_sections:
        summary.update(extra_sections(run, summary, truth, trials) or {})

    (out / "report.json").write_text(json.dumps(summary, indent=1, default=_default),
                                     encoding="utf-8")
    (out / "report.md").write_text(markdown(summary), encoding="utf-8")
    return summary


def _default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    return str(o)


# ------------------------------------------------------------------ Markdown
def table_markdown(table):
    """Table I as Markdown rows."""
    lines = ["| receptacle | " + " | ".join(figures.receptacle_label(r["receptacle"],
                                                                     [x["receptacle"] for x in table])
                                             + f" ({r['receptacle']})" for r in table) + " |",
             "|---|" + "---|" * len(table)]
    lines.append("| reproductions, RMSE | " + " | ".join(f"{_fmt(r['rmse_cm'])} cm"
                                                        for r in table) + " |")
    lines.append("| reproductions, worst | " + " | ".join(f"{_fmt(r['max_error_cm'])} cm"
                                                         for r in table) + " |")
    if all("rmse_right_goal_cm" in r for r in table):
        lines.append("| RMSE of those whose goal was this receptacle | " + " | ".join(
            f"{_fmt(r['rmse_right_goal_cm'])} cm ({r['right_goal_trials']})" for r in table) + " |")
    lines.append("| successes (≤ 1 cm) | " + " | ".join(f"{r['successes']}/{r['trials']}"
                                                       for r in table) + " |")
    lines.append("| demonstrations' spread (RMSE about their mean) | "
                 + " | ".join(f"{_fmt(r['demo_spread_cm'])} cm ({r['demonstrations']} demos)"
                              for r in table) + " |")
    lines.append("| paper (Table I), RMSE | 0.77 cm | 0.74 cm | 0.99 cm |"
                 if len(table) == 3 else "")
    return "\n".join(line for line in lines if line)


def markdown(s):
    """The report page."""
    out = [f"# {s['title']}", ""]
    if s.get("command"):
        out += [f"Command: `{s['command']}`  ", ""]
    out += [f"Date: {s['date']}; run time {s['duration_s']:.0f} s.", ""]
    if s.get("overview"):
        out += [s["overview"], ""]
    m = s.get("model")
    if m:
        out += ["## What was learned", "",
                f"{len(s.get('demonstrations', []))} demonstrations were played into the "
                f"simulator's left arm and learned online by `operator_node`: a model of "
                f"**{m['states']} states** (revision {m['revision']}, λ = {m['lambda']}, "
                f"γ = {m['gamma']}, dt = {m['dt']} s), start states {m['initial_states']}, "
                f"end states {m['end_states']}.", ""]
        figs = s["figures"]
        if "demonstrations" in figs:
            out += [f"![demonstrations and Gaussians]({figs['demonstrations']})", "",
                    "*Fig. 4a style: the demonstrated gripper-tip paths (grey) and each "
                    "state's Gaussian pushed through forward kinematics (1 sd).*", "",
                    f"![transition graph]({figs['graph']})", "",
                    "*Fig. 4b style: transitions (darker and wider = likelier) and each "
                    "state's duration density.*", ""]
    if s.get("table"):
        out += ["## Reproductions when the link drops (Table I)", "",
                f"{s['trials']} trials: a new motion toward a receptacle is teleoperated, "
                f"the heartbeat stops part-way, `remote_node` finishes on its own. Ground "
                f"truth: the mean demonstrated end point per receptacle, mirrored to the "
                f"right arm (forward kinematics). **{s['successes']}/{s['trials']} "
                f"successes** (end point within 1 cm).", "", table_markdown(s["table"]), ""]
        lat = s.get("switch_latency_ms")
        if lat and lat["n"]:
            since = s.get("since_last_heartbeat_ms") or {}
            out += [f"Heartbeat stopped → remote autonomous: p50 {lat['p50']:.0f} ms, "
                    f"p99 {lat['p99']:.0f} ms, max {lat['max']:.0f} ms ({lat['n']} switches; "
                    f"includes the heartbeat timeout)"
                    + (f"; counted from the last heartbeat sent: p50 {since['p50']:.0f} ms, "
                       f"max {since['max']:.0f} ms" if since.get("n") else "") + ".", ""]
        goals = s.get("goal_inference")
        if goals:
            out += ["Where the remote believed the motion was heading (the end state it "
                    "finished in, by the receptacle nearest to it):", "",
                    "| receptacle | trials | goal at this receptacle | goal at another | no goal |",
                    "|---|---|---|---|---|"]
            out += [f"| {g['receptacle']} | {g['trials']} | {g['right_goal']} | "
                    f"{g['wrong_goal']}{' (' + ', '.join(g['wrong_goals']) + ')' if g['wrong_goals'] else ''} | "
                    f"{g['no_goal']} |" for g in goals] + [""]
        outcomes = s.get("outcomes")
        if outcomes:
            out += ["How each trial ended, by the phase of the reach at which the link "
                    "dropped (intended: within 1 cm of its receptacle; wrong: within 1 cm "
                    "of another; waited: held with \"goal uncertain\" in the status):", "",
                    "| drop phase | trials | intended | wrong receptacle | waited | other |",
                    "|---|---|---|---|---|---|"]
            out += [f"| {o['phases'][0]:.1f}–{o['phases'][1]:.1f} | {o['trials']} | "
                    f"{o['intended']} | {o['wrong']} | {o['waited']} | {o['other']} |"
                    for o in outcomes if o["trials"]] + [""]
        figs = s["figures"]
        out += [f"![reproductions]({figs['reproductions']})", "",
                "*Figs. 4c/8 style: teleoperated (grey) until the link dropped (orange dot), "
                "then generated by the remote (blue).*", "",
                f"![end points]({figs['endpoints']})", ""]
    for section in s.get("sections", []):
        out += [f"## {section['title']}", "", section["text"], ""]
        for fig, caption in section.get("figures", []):
            out += [f"![{caption}]({fig})", "", f"*{caption}*", ""]
    lim = s.get("limits")
    if lim:
        out += ["## Safety", "",
                f"Joint limits (position, velocity) over {lim['commands_checked']} right-arm "
                f"commands and {lim['states_checked']} joint states of the simulator's record: "
                f"**{lim['violations']} violations**; {lim['rate_limited_commands']} position "
                f"commands asked for more than the velocity limit in one step (the simulator "
                f"rate-limits those).", ""]
    if "timeline" in s["figures"]:
        out += ["## Timeline", "", f"![timeline]({s['figures']['timeline']})", ""]
    checks = s.get("checks")
    if checks:
        out += ["## Checks", ""] + [f"- {'PASS' if ok else 'FAIL'}: {text}"
                                    for text, ok in checks] + [""]
    return "\n".join(out)
