"""The report's pictures, as SVG (see `svg`), in the spirit of the paper's figures.

* `demonstrations_figure`  Fig. 4a: the demonstrated tip paths (grey) and the learned
  Gaussians at the tip (1-sd ellipses, numbered), top and front views;
* `graph_figure`           Fig. 4b: states, transitions (darker = likelier) and each
  state's duration density;
* `reproductions_figure`   Figs. 4c / 8: on the remote (right) arm, the teleoperated
  part of each trial (grey), where the link dropped (red dot), and the motion the
  remote generated on its own (blue), with the receptacles;
* `endpoints_figure`       the end points around each receptacle with the 1 cm circle;
* `timeline_figure`        the session over time: heartbeat, the remote's mode, model
  revisions;
* `latency_figure`, `phase_figure`: the fault suite's switch latencies and end-point
  error against the phase of the motion at which the link dropped.

Inputs are plain numbers (numpy arrays, lists, dicts), so the figures can be drawn
from any recorded run.
"""

import math
from collections import deque

import numpy as np

from .svg import GREY, LIGHT, PALETTE, Axes, Canvas, padded

VIEWS = (("top view", 0, 1, "x (m)", "y (m)"), ("front view (facing the panel)", 1, 2,
                                                 "y (m)", "z (m)"))
MODE_COLOURS = {0: "#bbbbbb", 1: PALETTE[2], 2: PALETTE[0], 3: PALETTE[4]}
HEARTBEAT = "#444444"
MODE_LABELS = {0: "waiting", 1: "teleop", 2: "autonomous", 3: "hold"}


def receptacle_label(name, names):
    """`A` -> `#1` in the paper's numbering (by the order of `names`)."""
    return f"#{list(names).index(name) + 1}" if name in names else str(name)


def _limits(paths, extra=(), pad=0.08):
    pts = [p for path in paths for p in path] + list(extra)
    arr = np.asarray(pts, dtype=float).reshape(-1, 3)
    return [padded(arr[:, i], pad, 0.02) for i in range(3)]


def _two_views(canvas, lims, top=50, left=70, width=None, height=330, gap=90, titles=True):
    """Two equal-aspect axes side by side: (x, y) and (y, z)."""
    width = width or (canvas.width - left - gap - 30) / 2
    axes = []
    for k, (name, i, j, xl, yl) in enumerate(VIEWS):
        box = (left + k * (width + gap), top, width, height)
        axes.append((Axes(canvas, box, lims[i], lims[j], xl, yl, name if titles else "",
                          equal=True), i, j))
    return axes


# ------------------------------------------------------------------ Fig. 4a
def demonstrations_figure(path, demo_paths, gaussians, receptacles=None, title=None,
                          labels=None):
    """Demonstrated tip paths (list of N x 3) in grey and the model's tip Gaussians
    (`[(mean3, cov3), ...]`), numbered; `receptacles`: {name: xyz} markers."""
    c = Canvas(980, 500, title or "Demonstrations and the learned model (operator arm, tip)")
    means = [g[0] for g in gaussians]
    lims = _limits(demo_paths, means + list((receptacles or {}).values()))
    for ax, i, j in _two_views(c, lims):
        for p in demo_paths:
            p = np.asarray(p)
            ax.line(p[:, i], p[:, j], stroke=GREY, width=1.2)
        for n, (mu, cov) in enumerate(gaussians):
            colour = PALETTE[n % 6]
            ax.cov_ellipse((mu[i], mu[j]), cov[np.ix_([i, j], [i, j])], 1.0, stroke=colour,
                           fill=colour, fill_opacity=0.15, stroke_width=1.3)
            ax.points([mu[i]], [mu[j]], r=2.2, fill=colour)
            ax.text(mu[i], mu[j], str(n), dx=4, dy=-4, size=10, color=colour, weight="bold")
        for name, xyz in (receptacles or {}).items():
            ax.cross(xyz[i], xyz[j], 5, stroke="black")
            ax.text(xyz[i], xyz[j], receptacle_label(name, receptacles), dx=6, dy=13, size=11)
    c.legend(80, 440, [("demonstrations", GREY, "line"),
                       ("state Gaussian (1 sd), mean and number", PALETTE[0], "box"),
                       ("receptacle", "black", "line")])
    if labels:
        c.text(c.width - 20, 440, labels, size=10, anchor="end", color="#555")
    return c.save(path)


# ------------------------------------------------------------------ Fig. 4b
def _layers(model):
    """Column of each state: breadth-first depth from the initial states."""
    k = model.k
    depth = [None] * k
    queue = deque(i for i in range(k) if model.initial[i] > 0)
    for i in queue:
        depth[i] = 0
    while queue:
        i = queue.popleft()
        for j in model.successors(i):
            if depth[j] is None:
                depth[j] = depth[i] + 1
                queue.append(j)
    top = max([d for d in depth if d is not None] or [0])
    return [top + 1 if d is None else d for d in depth]


def graph_figure(path, model, title=None):
    """States as circles in columns of their depth from the start; arrows for the
    non-zero transitions (opacity and width grow with a_ij); under each state its
    duration density N(mu_D, sigma_D^2) in seconds; end states in orange."""
    depth = _layers(model)
    ncol = max(depth) + 1
    columns = [[i for i in range(model.k) if depth[i] == d] for d in range(ncol)]
    # Order each column by the mean row of its predecessors (fewer crossings).
    row = {}
    for d, col in enumerate(columns):
        def key(i):
            preds = [row[p] for p in range(model.k) if model.transitions[p, i] > 0 and p in row]
            return (sum(preds) / len(preds)) if preds else i
        col.sort(key=key)
        for r, i in enumerate(col):
            row[i] = r - (len(col) - 1) / 2
    nrow = max(len(col) for col in columns)
    cw, rh = 165, 112
    width = max(560, 90 + ncol * cw)
    height = 110 + nrow * rh
    c = Canvas(width, height, title or f"Transitions and state durations ({model.k} states)")
    cy0 = 60 + nrow * rh / 2
    pos = {i: (70 + depth[i] * cw, cy0 + row[i] * rh - 16) for i in range(model.k)}
    radius = 15
    ends = set(model.end_states())
    for i in range(model.k):
        for j in model.successors(i):
            p = float(model.transitions[i, j])
            (x1, y1), (x2, y2) = pos[i], pos[j]
            dx, dy = x2 - x1, y2 - y1
            dist = math.hypot(dx, dy) or 1.0
            ux, uy = dx / dist, dy / dist
            c.arrow(x1 + ux * radius, y1 + uy * radius, x2 - ux * (radius + 2),
                    y2 - uy * (radius + 2), color="#333333", width=0.8 + 2.2 * p,
                    opacity=0.25 + 0.75 * p)
            if p < 0.995:  # a certain transition needs no label
                c.text((x1 + x2) / 2 + 4 * uy, (y1 + y2) / 2 - 4 * ux - 2, f"{p:.2f}", size=9,
                       anchor="middle", color="#555")
    dmax_s = max(1.0, float(np.max(model.duration_means + 3 * np.sqrt(
        np.maximum(model.duration_variances, 1.0)))) * model.dt)
    for i in range(model.k):
        x, y = pos[i]
        fill = PALETTE[4] if i in ends else "#ffffff"
        c.circle(x, y, radius, fill=fill, stroke="#222", stroke_width=1.5)
        if model.initial[i] > 0:
            c.circle(x, y, radius + 3.5, fill="none", stroke=PALETTE[2], stroke_width=2)
        c.text(x, y + 4, str(i), size=12, anchor="middle", weight="bold")
        # duration density under the node
        bw, bh = 110, 30
        bx, by = x - bw / 2, y + radius + 8
        c.rect(bx, by, bw, bh, fill="#fafafa", stroke="#ccc", stroke_width=0.7)
        steps = np.linspace(0, dmax_s / model.dt, 80)
        pdf = model.duration_pdf(i, steps)
        if pdf.max() > 0:
            pts = [(bx + s * model.dt / dmax_s * bw, by + bh - 1 - p / pdf.max() * (bh - 4))
                   for s, p in zip(steps, pdf)]
            c.polygon([(bx, by + bh - 1)] + pts + [(bx + bw, by + bh - 1)], fill=PALETTE[0],
                      fill_opacity=0.35, stroke=PALETTE[0], stroke_width=1)
        mu = model.duration_means[i] * model.dt
        sd = math.sqrt(max(model.duration_variances[i], 0.0)) * model.dt
        c.text(x, by + bh + 11, f"{mu:.2f} ± {sd:.2f} s", size=9, anchor="middle", color="#444")
    c.legend(20, height - 30, [("start state", PALETTE[2], "line"),
                               ("end state (goal)", PALETTE[4], "dot")])
    c.text(width - 20, height - 12, f"duration axes: 0 to {dmax_s:.1f} s; arrows: a_ij",
           size=10, anchor="end", color="#555")
    return c.save(path)


# ------------------------------------------------------------------ Figs. 4c / 8
def reproductions_figure(path, trials, receptacles, demo_paths=(), gaussians=(), title=None):
    """`trials`: dicts with `teleop` (N x 3 tip path before the drop), `autonomous`
    (tip path after it), `receptacle`, `success`. Right arm; `receptacles` are the
    ground-truth end points {name: xyz}."""
    c = Canvas(980, 510, title or "Reproductions on the remote arm after the link dropped")
    paths = [t["teleop"] for t in trials if len(t["teleop"])] + \
            [t["autonomous"] for t in trials if len(t["autonomous"])] + list(demo_paths)
    lims = _limits(paths, list(receptacles.values()))
    for ax, i, j in _two_views(c, lims):
        for mu, cov in gaussians:
            ax.cov_ellipse((mu[i], mu[j]), cov[np.ix_([i, j], [i, j])], 1.0, stroke=LIGHT,
                           fill=LIGHT, fill_opacity=0.25, stroke_width=0.8)
        for p in demo_paths:
            p = np.asarray(p)
            ax.line(p[:, i], p[:, j], stroke="#c8c8c8", width=1.0, stroke_dasharray="3 3")
        for t in sorted(trials, key=lambda t: bool(t.get("success", True)), reverse=True):
            tp, au = np.asarray(t["teleop"]), np.asarray(t["autonomous"])
            if len(tp) > 1:
                ax.line(tp[:, i], tp[:, j], stroke="#8a8a8a", width=1.0, stroke_opacity=0.7)
            if len(au) > 1:
                ok = t.get("success", True)  # misses last, on top, thicker
                ax.line(au[:, i], au[:, j], stroke=PALETTE[0] if ok else PALETTE[3],
                        width=1.4 if ok else 2.0, stroke_opacity=0.85)
            if len(au):
                ax.points([au[0][i]], [au[0][j]], r=2.8, fill=PALETTE[1])
        for name, xyz in receptacles.items():
            ax.circle(xyz[i], xyz[j], 0.01, stroke="black", stroke_width=1)
            ax.text(xyz[i], xyz[j], receptacle_label(name, receptacles), dx=8, dy=-8,
                    size=12, weight="bold")
    entries = [("teleoperated (following the operator)", "#777777", "line"),
               ("link dropped here", PALETTE[1], "dot"),
               ("generated by the remote (success)", PALETTE[0], "line"),
               ("generated, missed", PALETTE[3], "line")]
    if demo_paths:
        entries.append(("demonstrations, mirrored", "#c8c8c8", "dash"))
    c.legend(80, 440, entries[:3])
    c.legend(520, 440, entries[3:] + [("receptacle, 1 cm circle", "black", "line")])
    return c.save(path)


def endpoints_figure(path, table, trials, demo_ends, receptacles, title=None):
    """Per receptacle (columns), the end points in mm about the ground truth: front
    view (Δy, Δz: lateral alignment) and side view (Δx, Δz: depth along the
    insertion axis), with the demonstrations' ends and the 1 cm circle. All panels
    share one scale; points beyond it are drawn at the edge and counted."""
    names = list(receptacles)
    views = (("front", 1, 2, "Δy (mm)"), ("side", 0, 2, "Δx (mm, + = deeper)"))
    pts = {n: ([1000 * (np.asarray(t["end_point"]) - receptacles[n]) for t in trials
                if t["receptacle"] == n and t.get("end_point") is not None],
               [1000 * (np.asarray(d) - receptacles[n]) for d in demo_ends.get(n, [])])
           for n in names}
    inside = [abs(float(v)) for n in names for e in pts[n][0] + pts[n][1] for v in e
              if np.linalg.norm(e) <= 25.0]
    span = min(25.0, max([15.0] + [v * 1.2 for v in inside]))
    c = Canvas(300 * len(names) + 40, 690, title or "End points about the ground truth")
    for k, name in enumerate(names):
        x0 = 60 + k * 300
        reps, dems = pts[name]
        flags = [t.get("success") for t in trials if t["receptacle"] == name
                 and t.get("end_point") is not None]
        for row, (view, i, j, xl) in enumerate(views):
            top = 55 + row * 290
            ax = Axes(c, (x0, top, 230, 230), (-span, span), (-span, span), xl,
                      "Δz (mm)" if k == 0 else "",
                      f"{receptacle_label(name, names)} ({name}), {view} view", equal=True)
            ax.circle(0, 0, 10, stroke=PALETTE[2], stroke_width=1.5, stroke_dasharray="5 3")
            ax.cross(0, 0, 5, stroke="black")
            for e in dems:
                ax.points([e[i]], [e[j]], r=4, fill="none", stroke=GREY, stroke_width=1.5)
            off = []
            for e, ok in zip(reps, flags):
                if np.linalg.norm(e) > span:  # far off (in 3-D): counted, not drawn
                    off.append(float(np.linalg.norm(e)))
                    continue
                ax.points([e[i]], [e[j]], r=3, fill=PALETTE[0] if ok else PALETTE[3],
                          fill_opacity=0.8)
            if off:
                c.text(x0 + 115, top + 15, f"{len(off)} more {min(off) / 10:.1f}–"
                       f"{max(off) / 10:.1f} cm away, not shown", size=9, anchor="middle",
                       color=PALETTE[3])
        row = next((r for r in table if r["receptacle"] == name), None)
        if row:
            c.text(x0 + 115, 636, f"RMSE {row['rmse_cm']:.2f} cm, "
                   f"{row['successes']}/{row['trials']} within 1 cm", size=11, anchor="middle")
            c.text(x0 + 115, 652, f"demonstrations' spread {row['demo_spread_cm']:.2f} cm",
                   size=10, anchor="middle", color="#555")
    c.legend(60, 678, [("reproduction end point (missed: pink)", PALETTE[0], "dot")])
    c.legend(420, 678, [("1 cm success radius", PALETTE[2], "dash")])
    c.legend(640, 678, [("demonstration end point", GREY, "dot")])
    return c.save(path)


# ------------------------------------------------------------------ timelines
def timeline_figure(path, t0_ns, t1_ns, heartbeat=(), statuses=(), revisions=(),
                    spans=(), marks=(), title=None, width=980):
    """Rows over time (s since `t0_ns`): heartbeat on/off (`heartbeat`: switch log),
    remote mode (`statuses`: [(mono_ns, mode)]), model states per revision
    (`revisions`: [(mono_ns, revision, states)]), labelled `spans`
    [(t0_ns, t1_ns, label, colour)] and vertical `marks` [(mono_ns, label)]."""
    c = Canvas(width, 360, title or "Session timeline")
    sec = lambda t: (t - t0_ns) / 1e9  # noqa: E731
    T = max(sec(t1_ns), 1e-3)
    ax = Axes(c, (110, 70, width - 140, 200), (0, T), (0, 4), "time (s)", "", grid=False,
              yticks=[])
    rows = {"activity": 3.5, "heartbeat": 2.5, "remote mode": 1.5, "model states": 0.5}
    for name, y in rows.items():
        c.text(ax.x - 8, ax.py(y) + 4, name, size=11, anchor="end")
        ax.hline(y - 0.5, stroke="#e5e5e5")
    for a, b, label, colour in spans:
        ax.hbar(sec(a), sec(b), 3.5, 22, colour, fill_opacity=0.6)
        if (sec(b) - sec(a)) / T * ax.w > 6 * len(label):
            ax.text((sec(a) + sec(b)) / 2, 3.5, label, dy=4, size=9, anchor="middle")
    on = None
    for s in heartbeat:
        if s["state"] == "on" and on is None:
            on = s["mono_ns"]
        elif s["state"] == "off" and on is not None:
            ax.hbar(sec(on), sec(s["mono_ns"]), 2.5, 16, HEARTBEAT)
            on = None
    if on is not None:
        ax.hbar(sec(on), T, 2.5, 16, HEARTBEAT)
    st = list(statuses)
    runs = []  # [start, end, mode]: equal modes merged; a gap > 1 s (remote down) ends a run
    for k, (t, m) in enumerate(st):
        nxt = st[k + 1][0] if k + 1 < len(st) else t1_ns
        end = nxt if nxt - t <= 1e9 else t + int(0.1e9)
        if runs and runs[-1][2] == m and runs[-1][1] >= t:
            runs[-1][1] = end
        else:
            runs.append([t, end, m])
    for a, b, m in runs:
        ax.hbar(sec(a), sec(b), 1.5, 16, MODE_COLOURS.get(m, "#000"))
    revs = list(revisions)
    if revs:
        kmax = max(r[2] for r in revs) or 1
        xs = [sec(r[0]) for r in revs] + [T]
        ys = [0.1 + 0.8 * r[2] / kmax for r in revs]
        ax.step(xs, ys + [ys[-1]], stroke=PALETTE[3], width=1.5)
        ax.text(T, ys[-1], f"K = {revs[-1][2]} (rev {revs[-1][1]})", dx=-4, dy=-4,
                size=9, anchor="end", color=PALETTE[3])
    for n, (t, label) in enumerate(marks):  # labels staggered upwards so they don't collide
        ax.vline(sec(t), stroke=PALETTE[1], width=1, stroke_dasharray="3 2")
        ax.text(sec(t), 4.0, label, dx=2, dy=-3 - 10 * (n % 4), size=9, color=PALETTE[1],
                anchor="end" if sec(t) > 0.8 * T else "start")
    c.legend(110, 315, [("heartbeat on", HEARTBEAT, "box"), ("teleop", MODE_COLOURS[1], "box"),
                        ("autonomous", MODE_COLOURS[2], "box")])
    c.legend(420, 315, [("hold", MODE_COLOURS[3], "box"), ("waiting", MODE_COLOURS[0], "box"),
                        ("model states K", PALETTE[3], "line")])
    return c.save(path)


def latency_figure(path, latencies_ms, title=None, timeout_ms=None):
    """Histogram of switch latencies (ms) with p50, p99 and max marked."""
    v = np.asarray([x for x in latencies_ms if x is not None], dtype=float)
    c = Canvas(640, 340, title or "Link drop -> autonomous: switch latency")
    if len(v) == 0:
        c.text(320, 170, "no switches recorded", anchor="middle")
        return c.save(path)
    lo, hi = min(v.min(), timeout_ms or v.min()), v.max()
    lo, hi = math.floor(lo / 10) * 10, math.ceil((hi + 1) / 10) * 10
    bins = np.linspace(lo, hi, min(30, max(8, len(v) // 2)) + 1)
    counts, _ = np.histogram(v, bins)
    top = max(counts) * 1.3 + 0.5
    ax = Axes(c, (70, 45, 530, 220), (lo, hi), (0, top),
              "latency: heartbeat stopped -> remote status autonomous (ms)", "trials",
              yticks=[t for t in range(0, int(top) + 1, max(1, int(top) // 5))])
    wbin = bins[1] - bins[0]
    for n, x0 in zip(counts, bins[:-1]):
        if n:
            ax.vbar(x0 + wbin / 2, wbin * 0.92, 0, n, PALETTE[0], fill_opacity=0.8)
    p50, p99 = np.percentile(v, 50), np.percentile(v, 99)
    for n, (x, label, colour) in enumerate(((p50, "p50", PALETTE[2]), (p99, "p99", PALETTE[1]),
                                            (v.max(), "max", "#000"))):
        ax.vline(x, stroke=colour, width=1.5, stroke_dasharray="4 3")
        ax.text(x, ax.ylim[1], f"{label} {x:.0f}", dx=3, dy=12 + 13 * n, size=10, color=colour)
    if timeout_ms:
        ax.vline(timeout_ms, stroke=GREY, width=1.2)
        ax.text(timeout_ms, ax.ylim[1], "timeout", dx=-3, dy=12, size=9, anchor="end",
                color="#666")
    c.text(320, 320, f"{len(v)} switches", size=10, anchor="middle", color="#555")
    return c.save(path)


def phase_figure(path, trials, receptacles, title=None):
    """End-point error (cm, log scale) against the phase of the motion at which the
    link dropped (0 = start of the reach, 1 = its end), one colour per receptacle."""
    c = Canvas(640, 340, title or "End-point error against where the link dropped")
    lo, hi = -2.0, 2.0  # log10 cm: 0.1 mm .. 1 m
    ax = Axes(c, (70, 45, 420, 230), (0, 1), (lo, hi), "phase of the reach at the drop",
              "error (cm, log scale)", yticks=[-2, -1, 0, 1, 2],
              ytick_format=lambda v: f"{10 ** v:g}")
    ax.hline(0.0, stroke=PALETTE[2], width=1.2, stroke_dasharray="5 3")
    ax.text(1.0, 0.0, "1 cm", dx=-3, dy=-4, size=9, anchor="end", color=PALETTE[2])
    names = list(receptacles)
    for t in trials:
        if t.get("error_cm") is None or t.get("phase") is None:
            continue
        colour = PALETTE[names.index(t["receptacle"]) % 6] if t["receptacle"] in names else "#000"
        y = math.log10(max(t["error_cm"], 10 ** lo))
        ax.points([t["phase"]], [y], r=3.2, fill=colour, fill_opacity=0.8)
    c.legend(510, 70, [(f"{receptacle_label(n, names)} ({n})", PALETTE[k % 6], "dot")
                       for k, n in enumerate(names)])
    return c.save(path)
