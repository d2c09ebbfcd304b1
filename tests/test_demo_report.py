"""The demo's report generator on a small synthetic run (no DDS, no nodes: fast).

A run directory is made by hand in the format the scenario writes (events, the
simulator's record, the heartbeat log, statuses, models, the model), then
`scenario.report.build` must compute Table I correctly and draw readable SVGs.
"""

import json
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "launch_scripts"))

from scenario import figures, metrics, report, svg  # noqa: E402
from scenario.model import Model  # noqa: E402
from world import hotstab  # noqa: E402
from world import kinematics as kin  # noqa: E402

MS = 1_000_000


def _model_dict(demos):
    """A small hand-made model along the demonstrations: start, middle, end states."""
    means, ends = [], []
    for d in demos[:3]:
        means += [d.q[len(d.q) // 2]]
        ends += [d.q[-1]]
    start = np.mean([d.q[0] for d in demos], axis=0)
    mu = [start] + means + ends          # 0: start, 1-3: via, 4-6: end states
    k = len(mu)
    trans = np.zeros((k, k))
    trans[0, 1:4] = 1 / 3
    for i in range(3):
        trans[1 + i, 4 + i] = 1.0
    cov = [(np.eye(7) * 1e-3).tolist()] * k
    return {"format": "hsmm-model/1", "model_id": "test", "revision": 42,
            "dimension_names": kin.joint_names("left"), "dt": 0.01, "lambda": 0.1,
            "gamma": 1e-4, "priors": [1 / k] * k, "initial": [1.0] + [0.0] * (k - 1),
            "means": [m.tolist() for m in mu], "covariances": cov,
            "transitions": trans.tolist(),
            "end_probabilities": [0.0] * 4 + [1.0] * 3,
            "duration_counts": [6, 2, 2, 2, 2, 2, 2],
            "duration_means": [60, 150, 150, 150, 120, 120, 120],
            "duration_variances": [100, 200, 200, 200, 300, 300, 300]}


def _write_jsonl(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """Six demonstrations, then three trials whose autonomous part ends at the
    mirrored demonstration end (A, B) or 3 cm off (C)."""
    out = tmp_path_factory.mktemp("run")
    demos = hotstab.generate(3)
    dt, t, step = 0.01, 10**12, 0
    states, events, statuses = [], [], []
    right = kin.mirror(kin.NEUTRAL)

    def record(left, right):
        nonlocal t, step
        t += 10 * MS
        step += 1
        states.append({"kind": "state", "step": step, "t": step * dt, "wall": 0, "mono_ns": t,
                       "left": {"position": list(left), "velocity": [0.0] * 7},
                       "right": {"position": list(right), "velocity": [0.0] * 7}})

    for i, d in enumerate(demos):
        on = t + 5 * MS
        for q in d.q[::5]:
            record(q, right)
        events.append({"kind": "demonstration", "mono_ns": t, "index": i, "label": "",
                       "receptacle": d.receptacle, "mode": "stream", "start_ns": on,
                       "mark_on_ns": on, "mark_off_ns": t, "end_ns": t,
                       "q_end": d.q[-1].tolist(), "revision": 100 * (i + 1), "states": 7})
    for n, r in enumerate("ABC"):
        d = next(x for x in demos if x.receptacle == r)
        target = kin.mirror(d.q[-1])
        if r == "C":   # 3 cm off: move the tip by IK
            tip = kin.fk(target, "right") + np.array([0.0, 0.0, 0.03])
            target, _ = kin.ik(tip, seed=target, side="right")
        start_ns = t
        for q in kin.mirror(d.q[: len(d.q) // 2 : 5]):
            record(d.q[0], q)
        drop = t
        statuses.append({"mono_ns": drop + 510 * MS, "mode": 2, "revision": 600})
        for a in np.linspace(0, 1, 40):
            record(d.q[0], (1 - a) * kin.mirror(d.q[len(d.q) // 2]) + a * target)
        statuses.append({"mono_ns": t, "mode": 3, "revision": 600})
        events.append({"kind": "trial", "mono_ns": t, "label": "demo", "receptacle": r,
                       "phase": 0.5, "start_ns": start_ns, "drop_ns": drop,
                       "autonomous_ns": drop + 510 * MS, "hold_ns": t, "switched": True,
                       "finished": True, "goal_state": 4 + n, "goal_probability": 0.9,
                       "q_end": target.tolist(), "tip_end": kin.fk(target, "right").tolist(),
                       "latency_s": 0.51})
    meta = {"kind": "meta", "rate_hz": 100, "dt": dt,
            "joints": {"left": kin.joint_names("left"), "right": kin.joint_names("right")}}
    _write_jsonl(out / "sim.jsonl", [meta] + states + [
        {"kind": "command", "mono_ns": states[-1]["mono_ns"], "side": "right", "mode": 1,
         "names": kin.joint_names("right"), "command": states[-1]["right"]["position"],
         "accepted": True, "reason": ""},
        {"kind": "command", "mono_ns": states[-1]["mono_ns"], "side": "right", "mode": 1,
         "names": ["right_s0"], "command": [5.0], "accepted": True, "reason": ""}])
    _write_jsonl(out / "events.jsonl", events)
    _write_jsonl(out / "status.jsonl", statuses)
    _write_jsonl(out / "heartbeat.jsonl", [{"state": "on", "mono_ns": 10**12}] + [
        {"state": "off", "mono_ns": e["drop_ns"]} for e in events if e["kind"] == "trial"])
    _write_jsonl(out / "models.jsonl", [{"mono_ns": e["mono_ns"], "revision": e["revision"],
                                         "states": 7} for e in events
                                        if e["kind"] == "demonstration"])
    (out / "operator_model.json").write_text(json.dumps(_model_dict(demos)), encoding="utf-8")
    return out


def test_table_and_checks(run_dir):
    s = report.build(run_dir, title="synthetic")
    rows = {r["receptacle"]: r for r in s["table"]}
    assert set(rows) == {"A", "B", "C"}
    # A, B end exactly at one demonstration's end: error = half the distance between
    # the two demonstrations' ends; C is 3 cm above it.
    assert rows["A"]["successes"] == 1 and rows["B"]["successes"] == 1
    assert rows["C"]["successes"] == 0
    assert 2.5 < rows["C"]["rmse_cm"] < 3.5
    assert rows["A"]["rmse_cm"] == pytest.approx(rows["A"]["demo_spread_cm"], rel=1e-6)
    assert s["successes"] == 2 and s["trials"] == 3
    # the 5 rad command of right_s0 is beyond its limit (1.70168)
    assert s["limits"]["violations"] == 1
    assert s["switch_latency_ms"]["p50"] == pytest.approx(510)
    md = (run_dir / "report.md").read_text(encoding="utf-8")
    assert "2/3 successes" in md and "fig_reproductions.svg" in md


def test_figures_are_valid_svg(run_dir):
    report.build(run_dir)
    names = ["fig_demonstrations.svg", "fig_graph.svg", "fig_reproductions.svg",
             "fig_endpoints.svg", "fig_timeline.svg"]
    for name in names:
        root = ET.parse(run_dir / name).getroot()
        assert root.tag.endswith("svg")
        shapes = [e for e in root.iter() if e.tag.split("}")[1] in ("polyline", "ellipse", "rect",
                                                                    "circle")]
        assert len(shapes) >= 3, name
        texts = [e.text for e in root.iter() if e.tag.endswith("text")]
        assert any(texts), name


def test_tip_gaussians_follow_fk():
    demos = hotstab.generate(3)
    m = Model.from_json(_model_dict(demos))
    g = m.tip_gaussians()
    assert np.allclose(g[4][0], kin.fk(m.means[4], "left"))
    # mirroring the model mirrors the tip (y -> -y) and keeps covariances PSD
    gm = m.mirrored().tip_gaussians()
    assert np.allclose(gm[4][0], g[4][0] * [1, -1, 1], atol=1e-9)
    assert np.all(np.linalg.eigvalsh(gm[4][1]) > -1e-12)


def test_model_from_message_unpacks_lower_triangles():
    d, k = 3, 2
    covs = [np.array([[2.0, 0.5, 0.1], [0.5, 3.0, 0.2], [0.1, 0.2, 4.0]]) * (i + 1)
            for i in range(k)]
    packed = [c[i, j] for c in covs for i in range(d) for j in range(i + 1)]
    msg = {"model_id": "m", "revision": 3, "dt": 0.01, "dimension_names": ["a", "b", "c"],
           "distance_threshold": 0.1, "covariance_regularizer": 1e-4, "priors": [0.5, 0.5],
           "initial": [1.0, 0.0], "means": [0.0] * 6, "covariances": packed,
           "transition_from": [0], "transition_to": [1], "transition_probabilities": [1.0],
           "end_probabilities": [0, 1],
           "duration_counts": [1, 1], "duration_means": [5, 5], "duration_variances": [1, 1]}
    m = Model.from_message(msg)
    assert np.allclose(m.covs[0], covs[0]) and np.allclose(m.covs[1], covs[1])
    assert m.end_states() == [1]


def test_metrics():
    assert metrics.rmse([[0, 0, 0.01], [0, 0, -0.01]], [0, 0, 0]) == pytest.approx(0.01)
    assert metrics.spread([[1, 0, 0], [3, 0, 0]]) == pytest.approx(1.0)
    p = metrics.percentiles([1, 2, 3, 4, 100])
    assert p["p50"] == 3 and p["max"] == 100 and p["n"] == 5
    lat = metrics.switch_latencies(
        [{"state": "off", "mono_ns": 0}, {"state": "on", "mono_ns": 10}],
        [(5, 1), (400_000_000, 2)])
    assert lat == [0.4]


def test_svg_writer_escapes_and_scales(tmp_path):
    c = svg.Canvas(200, 100, title="a < b & c")
    ax = svg.Axes(c, (30, 20, 150, 60), (0, 1), (0, 1), equal=True)
    ax.cov_ellipse((0.5, 0.5), [[0.01, 0], [0, 0.04]], stroke="red")
    path = c.save(tmp_path / "x.svg")
    root = ET.parse(path).getroot()
    ell = [e for e in root.iter() if e.tag.endswith("ellipse")][0]
    sx, sy = ax.scale()
    # the major axis (sd 0.2 along y) is vertical: rotated by ±90 degrees
    assert float(ell.get("rx")) == pytest.approx(0.2 * sy)
    assert abs(abs(float(ell.get("transform").split("(")[1].split()[0])) - 90) < 1e-6
    assert "a &lt; b &amp; c" in path.read_text()
    assert figures.receptacle_label("B", ["A", "B", "C"]) == "#2"
