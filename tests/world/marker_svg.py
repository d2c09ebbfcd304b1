"""Draw `visualization_msgs/MarkerArray`s to an SVG, without RViz: the model's
ellipsoids over the arm (`/hsmm/markers`) and the remote's plan
(`/remote/markers`), taken from a recording (`world.recorder`'s `run.mcap`, or
any `ros2 bag record -s mcap` file), in two orthographic views of the base
frame: from above (x right, y up) and from the side (x right, z up).

    python -m world.marker_svg out/demo/run.mcap --out docs/figures/markers.svg

What is drawn, per marker type (RViz's meaning):
- `SPHERE` with scale `(dx, dy, dz)` and orientation `R`: the ellipsoid
  `{p : (p−c)ᵀ (R diag(d/2)² Rᵀ)⁻¹ (p−c) ≤ 1}` projected onto the view: the
  ellipse of the 2×2 block of `R diag(d/2)² Rᵀ` for the view's axes (the exact
  outline of a projected ellipsoid);
- `ARROW` with two points: a line from the first to the second with a head;
- `LINE_STRIP`: the polyline of its points;
- `TEXT_VIEW_FACING`: the text at its position (top view only);
- `DELETEALL` / `DELETE`: applied in order, so the array drawn is what RViz
  would show after every array of the topic up to the chosen one.

The `/remote/markers` array drawn is the one whose path has the most points
(the fullest plan); `/hsmm/markers` is the last one.
"""

import argparse
import math
from pathlib import Path

import numpy as np

ADD, DELETE, DELETEALL = 0, 2, 3
ARROW, SPHERE, LINE_STRIP, TEXT = 0, 2, 4, 9


def quat_matrix(q):
    """Rotation matrix of a unit quaternion (x, y, z, w)."""
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def projected_ellipse(marker, axes):
    """(centre (2,), half-axes (2,), angle in degrees) of a SPHERE marker seen
    along the axis not in `axes` (indices into x, y, z)."""
    p = marker.pose.position
    c = np.array([p.x, p.y, p.z])[list(axes)]
    r = quat_matrix(marker.pose.orientation)
    d = np.array([marker.scale.x, marker.scale.y, marker.scale.z]) / 2
    shape = r @ np.diag(d * d) @ r.T
    block = shape[np.ix_(axes, axes)]
    w, v = np.linalg.eigh(block)
    w = np.sqrt(np.clip(w, 0, None))
    angle = math.degrees(math.atan2(v[1, 1], v[0, 1]))
    return c, (w[1], w[0]), angle


def visible(arrays):
    """The markers RViz shows after `arrays` in order: {(ns, id): marker}."""
    shown = {}
    for array in arrays:
        for m in array.markers:
            if m.action == DELETEALL:
                shown.clear()
            elif m.action == DELETE:
                shown.pop((m.ns, m.id), None)
            else:
                shown[(m.ns, m.id)] = m
    return shown


def read(path):
    """(/hsmm/markers arrays, /remote/markers arrays) of a recording, in order."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    model, plan = [], []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(
                topics=["/hsmm/markers", "/remote/markers"]):
            (model if channel.topic == "/hsmm/markers" else plan).append(msg)
    return model, plan


def _colour(c, alpha_floor=0.0):
    return (f"rgb({int(255 * c.r)},{int(255 * c.g)},{int(255 * c.b)})",
            max(alpha_floor, float(c.a)))


def _bounds(markers):
    pts = []
    for m in markers:
        p = m.pose.position
        if m.kind_is(SPHERE) or m.kind_is(TEXT):
            pts.append([p.x, p.y, p.z])
        pts.extend([q.x, q.y, q.z] for q in m.points)
    pts = np.array(pts) if pts else np.zeros((1, 3))
    return pts.min(axis=0) - 0.08, pts.max(axis=0) + 0.08


def render(rows, title="", width=980, row_height=420):
    """An SVG (text): one row per `(label, markers)` of `rows`, each in the two
    views at one scale (metres are metres in both), bounds of its own."""
    pad, top = 30, 44
    height = top + len(rows) * (row_height + pad)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}" font-family="sans-serif">',
           '<defs><marker id="head" markerWidth="8" markerHeight="8" refX="7" refY="4" '
           'orient="auto"><path d="M0,0 L8,4 L0,8 z" fill="#bbb"/></marker></defs>',
           f'<rect width="{width}" height="{height}" fill="#20242a"/>',
           f'<text x="{pad}" y="28" fill="#eee" font-size="16">{_esc(title)}</text>']
    panel_w = (width - 3 * pad) / 2
    for r, (row_label, markers) in enumerate(rows):
        markers = list(markers)
        lo, hi = _bounds(markers)
        y_top = top + r * (row_height + pad) + 20
        panel_h = row_height - 20
        out.append(f'<text x="{pad}" y="{y_top - 6}" fill="#ddd" font-size="14">'
                   f'{_esc(row_label)}</text>')
        views = [((0, 1), "from above: x →, y ↑"), ((0, 2), "from the side: x →, z ↑")]
        scale = min(min(panel_w / (hi[a[0]] - lo[a[0]]), panel_h / (hi[a[1]] - lo[a[1]]))
                    for a, _ in views)
        for k, (axes, label) in enumerate(views):
            x0 = pad + k * (panel_w + pad)
            # Centred in the panel.
            cx0 = x0 + (panel_w - (hi[axes[0]] - lo[axes[0]]) * scale) / 2
            cy0 = y_top + panel_h - (panel_h - (hi[axes[1]] - lo[axes[1]]) * scale) / 2

            def xy(p, axes=axes, cx0=cx0, cy0=cy0):
                return (cx0 + (p[0] - lo[axes[0]]) * scale, cy0 - (p[1] - lo[axes[1]]) * scale)

            out.append(f'<rect x="{x0:.1f}" y="{y_top}" width="{panel_w:.1f}" '
                       f'height="{panel_h}" fill="none" stroke="#555"/>')
            out.append(f'<text x="{x0 + 6:.1f}" y="{y_top + 16}" fill="#aaa" font-size="12">'
                       f'{label} (base frame), 10 cm grid</text>')
            for g in np.arange(math.ceil(lo[axes[0]] * 10) / 10, hi[axes[0]], 0.1):
                a, _ = xy((g, 0.0))
                out.append(f'<line x1="{a:.1f}" y1="{y_top}" x2="{a:.1f}" '
                           f'y2="{y_top + panel_h}" stroke="#333"/>')
            for g in np.arange(math.ceil(lo[axes[1]] * 10) / 10, hi[axes[1]], 0.1):
                _, b = xy((0.0, g))
                out.append(f'<line x1="{x0:.1f}" y1="{b:.1f}" x2="{x0 + panel_w:.1f}" '
                           f'y2="{b:.1f}" stroke="#333"/>')
            # Ellipsoids first, then arrows and paths over them, labels last.
            for m in markers:
                if m.kind_is(SPHERE):
                    c, (ra, rb), angle = projected_ellipse(m, list(axes))
                    ex, ey = xy(c)
                    fill, alpha = _colour(m.color)
                    out.append(f'<ellipse cx="{ex:.1f}" cy="{ey:.1f}" '
                               f'rx="{max(ra * scale, 1):.1f}" ry="{max(rb * scale, 1):.1f}" '
                               f'transform="rotate({-angle:.1f} {ex:.1f} {ey:.1f})" '
                               f'fill="{fill}" fill-opacity="{alpha:.2f}" stroke="{fill}" '
                               f'stroke-opacity="0.9"/>')
            for m in markers:
                pts = [xy(np.array([q.x, q.y, q.z])[list(axes)]) for q in m.points]
                if m.kind_is(ARROW) and len(pts) == 2:
                    stroke, alpha = _colour(m.color, 0.3)
                    out.append(f'<line x1="{pts[0][0]:.1f}" y1="{pts[0][1]:.1f}" '
                               f'x2="{pts[1][0]:.1f}" y2="{pts[1][1]:.1f}" stroke="{stroke}" '
                               f'stroke-opacity="{alpha:.2f}" stroke-width="1.5" '
                               f'marker-end="url(#head)"/>')
                elif m.kind_is(LINE_STRIP) and len(pts) >= 2:
                    stroke, _ = _colour(m.color)
                    path = " ".join(f"{a:.1f},{b:.1f}" for a, b in pts)
                    out.append(f'<polyline points="{path}" fill="none" stroke="{stroke}" '
                               f'stroke-width="3" stroke-linejoin="round"/>')
            if k == 0:
                for m in markers:
                    if m.kind_is(TEXT):
                        p = m.pose.position
                        tx, ty = xy(np.array([p.x, p.y, p.z])[list(axes)])
                        out.append(f'<text x="{tx + 6:.1f}" y="{ty:.1f}" fill="#fff" '
                                   f'font-size="11">{_esc(m.text)}</text>')
    out.append("</svg>")
    return "\n".join(out) + "\n"


def _esc(text):
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


class _M:
    """A decoded marker with `kind_is` (decoders name the field `type`)."""

    def __init__(self, m):
        self._m = m

    def __getattr__(self, name):
        return getattr(self._m, name)

    def kind_is(self, kind):
        return self._m.type == kind


def pick(model_arrays, plan_arrays):
    """What to draw: the model as RViz shows it at the end, and the fullest plan
    (as shown when it arrived); and the plan's path length."""
    model = [_M(m) for m in visible(model_arrays).values()]
    best, best_n = None, -1
    for i, a in enumerate(plan_arrays):
        n = max((len(m.points) for m in a.markers if m.ns == "remote/path"), default=-1)
        if n > best_n:
            best, best_n = i, n
    plan = []
    if best is not None and best_n >= 2:
        plan = [_M(m) for m in visible(plan_arrays[:best + 1]).values()]
    return model, plan, best_n


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m world.marker_svg", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("recording", help="an MCAP file with /hsmm/markers, /remote/markers")
    parser.add_argument("--out", required=True, help="the SVG to write")
    parser.add_argument("--title", default="")
    args = parser.parse_args(argv)
    model, plan = read(args.recording)
    if not model:
        raise SystemExit(f"{args.recording}: no /hsmm/markers messages")
    model_markers, plan_markers, points = pick(model, plan)
    states = sum(1 for m in model_markers if m.ns == "hsmm/states")
    rows = [(f"/hsmm/markers: the operator's model over the left arm ({states} states: "
             f"2σ ellipsoids of the tip, blue start, amber motion, green rest; arrows a_ij)",
             model_markers)]
    if plan_markers:
        rows.append((f"/remote/markers: the remote's plan over the right arm (reference path, "
                     f"{points} points; current state; goal)", plan_markers))
    title = args.title or f"Markers of {Path(args.recording).name}, drawn without RViz"
    Path(args.out).write_text(render(rows, title), encoding="utf-8")
    print(f"{args.out}: {len(model_markers)} model markers ({states} states), "
          f"{len(plan_markers)} plan markers (path {points} points)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
