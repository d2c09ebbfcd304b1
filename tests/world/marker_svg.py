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


def render(markers, title="", size=(980, 520)):
    """An SVG (text) of `markers` (an iterable of Marker) in the two views."""
    markers = list(markers)
    pts = []
    for m in markers:
        p = m.pose.position
        if m.kind_is(SPHERE) or m.kind_is(TEXT):
            pts.append([p.x, p.y, p.z])
        pts.extend([q.x, q.y, q.z] for q in m.points)
    pts = np.array(pts) if pts else np.zeros((1, 3))
    lo, hi = pts.min(axis=0) - 0.12, pts.max(axis=0) + 0.12
    width, height = size
    pad, top = 30, 50
    views = [((0, 1), "top view (x →, y ↑)"), ((0, 2), "side view (x →, z ↑)")]
    panel_w = (width - 3 * pad) / 2
    panel_h = height - top - pad
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" '
           f'viewBox="0 0 {width} {height}" font-family="sans-serif">',
           f'<rect width="{width}" height="{height}" fill="#20242a"/>',
           f'<text x="{pad}" y="28" fill="#eee" font-size="16">{_esc(title)}</text>']
    for k, (axes, label) in enumerate(views):
        x0 = pad + k * (panel_w + pad)
        span = max(hi[axes[0]] - lo[axes[0]], hi[axes[1]] - lo[axes[1]])
        scale = min(panel_w, panel_h) / span

        def xy(p, axes=axes, x0=x0, scale=scale):
            return (x0 + (p[0] - lo[axes[0]]) * scale,
                    top + panel_h - (p[1] - lo[axes[1]]) * scale)

        out.append(f'<rect x="{x0:.1f}" y="{top}" width="{panel_w:.1f}" height="{panel_h}" '
                   f'fill="none" stroke="#555"/>')
        out.append(f'<text x="{x0 + 6:.1f}" y="{top + 16}" fill="#aaa" font-size="12">'
                   f'{label}, 10 cm grid</text>')
        # A 10 cm grid.
        for g in np.arange(math.ceil(lo[axes[0]] * 10) / 10, hi[axes[0]], 0.1):
            a, _ = xy((g, lo[axes[1]]))
            if a <= x0 + panel_w:
                out.append(f'<line x1="{a:.1f}" y1="{top}" x2="{a:.1f}" y2="{top + panel_h}" '
                           f'stroke="#333"/>')
        for g in np.arange(math.ceil(lo[axes[1]] * 10) / 10, hi[axes[1]], 0.1):
            _, b = xy((lo[axes[0]], g))
            if b >= top:
                out.append(f'<line x1="{x0:.1f}" y1="{b:.1f}" x2="{x0 + panel_w:.1f}" '
                           f'y2="{b:.1f}" stroke="#333"/>')
        # Ellipsoids first, then arrows and paths over them, labels last.
        for m in markers:
            if m.kind_is(SPHERE):
                c, (ra, rb), angle = projected_ellipse(m, list(axes))
                cx, cy = xy(c)
                fill, alpha = _colour(m.color)
                out.append(f'<ellipse cx="{cx:.1f}" cy="{cy:.1f}" rx="{max(ra * scale, 1):.1f}" '
                           f'ry="{max(rb * scale, 1):.1f}" transform="rotate({-angle:.1f} '
                           f'{cx:.1f} {cy:.1f})" fill="{fill}" fill-opacity="{alpha:.2f}" '
                           f'stroke="{fill}" stroke-opacity="0.9"/>')
        for m in markers:
            if m.kind_is(ARROW) and len(m.points) == 2:
                (ax, ay), (bx, by) = (xy(np.array([q.x, q.y, q.z])[list(axes)]) for q in m.points)
                stroke, alpha = _colour(m.color, 0.3)
                out.append(f'<line x1="{ax:.1f}" y1="{ay:.1f}" x2="{bx:.1f}" y2="{by:.1f}" '
                           f'stroke="{stroke}" stroke-opacity="{alpha:.2f}" stroke-width="1.5" '
                           f'marker-end="url(#head)"/>')
            elif m.kind_is(LINE_STRIP) and len(m.points) >= 2:
                path = " ".join("{:.1f},{:.1f}".format(*xy(np.array([q.x, q.y, q.z])[list(axes)]))
                                for q in m.points)
                stroke, _ = _colour(m.color)
                out.append(f'<polyline points="{path}" fill="none" stroke="{stroke}" '
                           f'stroke-width="3" stroke-linejoin="round"/>')
        if k == 0:
            for m in markers:
                if m.kind_is(TEXT) and m.ns.startswith("remote/"):
                    p = m.pose.position
                    tx, ty = xy(np.array([p.x, p.y, p.z])[list(axes)])
                    out.append(f'<text x="{tx + 6:.1f}" y="{ty:.1f}" fill="#fff" '
                               f'font-size="12">{_esc(m.text)}</text>')
    out.insert(1, '<defs><marker id="head" markerWidth="8" markerHeight="8" refX="7" refY="4" '
                  'orient="auto"><path d="M0,0 L8,4 L0,8 z" fill="#bbb"/></marker></defs>')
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
    """What to draw: the model as RViz shows it at the end, and the fullest plan."""
    shown = list(visible(model_arrays).values())
    best, best_n = None, -1
    for i, a in enumerate(plan_arrays):
        n = max((len(m.points) for m in a.markers if m.ns == "remote/path"), default=-1)
        if n > best_n:
            best, best_n = i, n
    if best is not None and best_n >= 2:
        shown += list(visible(plan_arrays[:best + 1]).values())
    return [_M(m) for m in shown], best_n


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
    markers, points = pick(model, plan)
    states = sum(1 for m in markers if m.ns == "hsmm/states")
    title = args.title or (f"/hsmm/markers ({states} states) and /remote/markers "
                           f"(plan of {max(points, 0)} path points)")
    Path(args.out).write_text(render(markers, title), encoding="utf-8")
    print(f"{args.out}: {len(markers)} markers ({states} states, plan path {points} points)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
