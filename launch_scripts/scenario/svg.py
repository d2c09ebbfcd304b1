"""A small SVG writer: a canvas of shapes and text, and plot axes on it.

No plotting library: figures of the report are drawn with this. A `Canvas` collects
SVG elements in pixel coordinates (y down); an `Axes` is a rectangle of the canvas
with a data -> pixel mapping (y up), ticks, labels and optional equal aspect, and
draws lines, markers, ellipses and text in data coordinates.

    c = Canvas(640, 400, title="demo")
    ax = Axes(c, (60, 20, 560, 340), xlim=(0, 1), ylim=(0, 1), xlabel="x", ylabel="y")
    ax.line([0, 1], [0, 1], stroke=PALETTE[0])
    c.save("out.svg")
"""

import math
from xml.sax.saxutils import escape

# Colour-blind-safe palette (Okabe & Ito).
PALETTE = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9",
           "#F0E442", "#000000"]
GREY = "#9a9a9a"
LIGHT = "#d9d9d9"
FONT = "DejaVu Sans, Helvetica, Arial, sans-serif"


def _fmt(v):
    """A number as short SVG text."""
    if isinstance(v, float):
        if not math.isfinite(v):
            return "0"
        text = f"{v:.2f}".rstrip("0").rstrip(".")
        return text if text not in ("-0", "") else "0"
    return str(v)


def _attrs(attrs):
    out = []
    for key, value in attrs.items():
        if value is None:
            continue
        out.append(f'{key.rstrip("_").replace("_", "-")}="{escape(_fmt(value), {chr(34): "&quot;"})}"')
    return " ".join(out)


class Canvas:
    """An SVG document of `width` x `height` pixels, white background."""

    def __init__(self, width, height, title=None):
        self.width = width
        self.height = height
        self.items = []
        self.defs = []
        self._markers = set()
        self.rect(0, 0, width, height, fill="white", stroke="none")
        if title:
            self.text(width / 2, 22, title, size=15, anchor="middle", weight="bold")

    def add(self, tag, content=None, **attrs):
        """Append one element `<tag attrs>content</tag>` (content is escaped)."""
        body = "" if content is None else escape(str(content))
        a = _attrs(attrs)
        self.items.append(f"<{tag} {a}>{body}</{tag}>" if content is not None
                          else f"<{tag} {a}/>")

    def raw(self, text):
        """Append SVG text as is (for groups)."""
        self.items.append(text)

    def rect(self, x, y, w, h, **attrs):
        self.add("rect", x=x, y=y, width=w, height=h, **attrs)

    def line(self, x1, y1, x2, y2, stroke="black", width=1.0, **attrs):
        self.add("line", x1=x1, y1=y1, x2=x2, y2=y2, stroke=stroke, stroke_width=width,
                 **attrs)

    def polyline(self, points, stroke="black", width=1.5, fill="none", **attrs):
        kept = []
        for x, y in points:  # drop points within half a pixel of the last one kept
            if kept and abs(x - kept[-1][0]) < 0.5 and abs(y - kept[-1][1]) < 0.5:
                continue
            kept.append((x, y))
        if len(kept) == 1 and len(points) > 1:
            kept.append(points[-1])
        points = kept
        if len(points) < 2:
            return
        pts = " ".join(f"{_fmt(float(x))},{_fmt(float(y))}" for x, y in points)
        self.add("polyline", points=pts, stroke=stroke, stroke_width=width, fill=fill,
                 stroke_linejoin="round", stroke_linecap="round", **attrs)

    def polygon(self, points, fill="black", **attrs):
        pts = " ".join(f"{_fmt(float(x))},{_fmt(float(y))}" for x, y in points)
        self.add("polygon", points=pts, fill=fill, **attrs)

    def circle(self, cx, cy, r, fill="black", **attrs):
        self.add("circle", cx=cx, cy=cy, r=r, fill=fill, **attrs)

    def ellipse(self, cx, cy, rx, ry, angle_deg=0.0, fill="none", stroke="black", **attrs):
        self.add("ellipse", cx=cx, cy=cy, rx=max(rx, 0.3), ry=max(ry, 0.3), fill=fill,
                 stroke=stroke,
                 transform=f"rotate({_fmt(float(angle_deg))} {_fmt(float(cx))} {_fmt(float(cy))})",
                 **attrs)

    def text(self, x, y, text, size=11, anchor="start", color="#222", weight=None,
             rotate=None, **attrs):
        transform = None if rotate is None else (
            f"rotate({_fmt(float(rotate))} {_fmt(float(x))} {_fmt(float(y))})")
        self.add("text", text, x=x, y=y, font_size=size, text_anchor=anchor, fill=color,
                 font_family=FONT, font_weight=weight, transform=transform, **attrs)

    def arrow_marker(self, color):
        """The id of an arrow-head marker of `color` (defined once)."""
        mid = "arrow-" + color.lstrip("#")
        if mid not in self._markers:
            self._markers.add(mid)
            self.defs.append(
                f'<marker id="{mid}" viewBox="0 0 10 10" refX="9" refY="5" '
                f'markerWidth="7" markerHeight="7" orient="auto-start-reverse">'
                f'<path d="M 0 0 L 10 5 L 0 10 z" fill="{color}"/></marker>')
        return mid

    def arrow(self, x1, y1, x2, y2, color="black", width=1.2, opacity=1.0):
        mid = self.arrow_marker(color)
        self.add("line", x1=x1, y1=y1, x2=x2, y2=y2, stroke=color, stroke_width=width,
                 stroke_opacity=opacity, marker_end=f"url(#{mid})")

    def legend(self, x, y, entries, size=11):
        """Entries `(label, colour, kind)` with kind 'line', 'dash', 'dot' or 'box',
        stacked downwards from (x, y)."""
        for i, (label, color, kind) in enumerate(entries):
            yy = y + i * (size + 6)
            if kind == "dot":
                self.circle(x + 9, yy - size / 3, 4, fill=color)
            elif kind == "box":
                self.rect(x + 2, yy - size + 2, 14, size - 2, fill=color, stroke="none",
                          fill_opacity=0.9)
            else:
                self.line(x, yy - size / 3, x + 18, yy - size / 3, stroke=color, width=2.5,
                          stroke_dasharray="4 3" if kind == "dash" else None)
            self.text(x + 24, yy, label, size=size)

    def svg(self):
        """The document as text."""
        defs = f"<defs>{''.join(self.defs)}</defs>" if self.defs else ""
        return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{self.width}" '
                f'height="{self.height}" viewBox="0 0 {self.width} {self.height}">'
                f"{defs}\n" + "\n".join(self.items) + "\n</svg>\n")

    def save(self, path):
        with open(path, "w", encoding="utf-8") as f:
            f.write(self.svg())
        return path


def nice_ticks(lo, hi, count=5):
    """About `count` round tick values covering [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo]
    raw = (hi - lo) / max(count, 1)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 2.5, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    ticks = []
    v = first
    while v <= hi + 1e-9 * step:
        ticks.append(round(v, 10))
        v += step
    return ticks


def padded(values, frac=0.06, minimum=1e-6):
    """(lo, hi) of `values` widened by `frac` of the span on both sides."""
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not vals:
        return (0.0, 1.0)
    lo, hi = min(vals), max(vals)
    span = max(hi - lo, minimum)
    return (lo - frac * span, hi + frac * span)


class Axes:
    """A plot area `box = (x, y, w, h)` of `canvas` mapping data limits to pixels.

    `equal=True` widens one of the limits so one data unit has the same length on
    both axes (for positions in metres)."""

    def __init__(self, canvas, box, xlim, ylim, xlabel="", ylabel="", title="",
                 equal=False, grid=True, xticks=None, yticks=None, tick_format=None,
                 ytick_format=None):
        self.c = canvas
        self.x, self.y, self.w, self.h = box
        xlim, ylim = list(xlim), list(ylim)
        if equal:
            sx = (xlim[1] - xlim[0]) / self.w
            sy = (ylim[1] - ylim[0]) / self.h
            if sx > sy:
                mid, half = sum(ylim) / 2, sx * self.h / 2
                ylim = [mid - half, mid + half]
            else:
                mid, half = sum(xlim) / 2, sy * self.w / 2
                xlim = [mid - half, mid + half]
        self.xlim, self.ylim = xlim, ylim
        fmt = tick_format or (lambda v: f"{v:g}")
        yfmt = ytick_format or fmt
        canvas.rect(self.x, self.y, self.w, self.h, fill="white", stroke="#444",
                    stroke_width=1)
        for v in (xticks if xticks is not None else nice_ticks(*xlim, count=max(3, int(self.w / 80)))):
            px = self.px(v)
            if grid:
                canvas.line(px, self.y, px, self.y + self.h, stroke="#eeeeee")
            canvas.line(px, self.y + self.h, px, self.y + self.h + 4, stroke="#444")
            canvas.text(px, self.y + self.h + 16, fmt(v), size=10, anchor="middle")
        for v in (yticks if yticks is not None else nice_ticks(*ylim, count=max(3, int(self.h / 60)))):
            py = self.py(v)
            if grid:
                canvas.line(self.x, py, self.x + self.w, py, stroke="#eeeeee")
            canvas.line(self.x - 4, py, self.x, py, stroke="#444")
            canvas.text(self.x - 7, py + 3.5, yfmt(v), size=10, anchor="end")
        if xlabel:
            canvas.text(self.x + self.w / 2, self.y + self.h + 32, xlabel, size=11,
                        anchor="middle")
        if ylabel:
            canvas.text(self.x - 42, self.y + self.h / 2, ylabel, size=11, anchor="middle",
                        rotate=-90)
        if title:
            canvas.text(self.x + self.w / 2, self.y - 7, title, size=12, anchor="middle",
                        weight="bold")

    # ------------------------------------------------------------- mapping
    def px(self, v):
        return self.x + (float(v) - self.xlim[0]) / (self.xlim[1] - self.xlim[0]) * self.w

    def py(self, v):
        return self.y + self.h - (float(v) - self.ylim[0]) / (self.ylim[1] - self.ylim[0]) * self.h

    def scale(self):
        """Pixels per data unit (x, y)."""
        return (self.w / (self.xlim[1] - self.xlim[0]), self.h / (self.ylim[1] - self.ylim[0]))

    def _clip(self, v, axis):
        lo, hi = (self.xlim if axis == 0 else self.ylim)
        return min(max(float(v), lo), hi)

    # ------------------------------------------------------------- drawing
    def line(self, xs, ys, stroke="black", width=1.5, **attrs):
        pts = [(self.px(self._clip(x, 0)), self.py(self._clip(y, 1))) for x, y in zip(xs, ys)]
        self.c.polyline(pts, stroke=stroke, width=width, **attrs)

    def step(self, xs, ys, stroke="black", width=1.5, **attrs):
        """A staircase through (xs[i], ys[i]) holding each value until the next x."""
        sx, sy = [], []
        for i, (x, y) in enumerate(zip(xs, ys)):
            if i:
                sx.append(x)
                sy.append(sy[-1])
            sx.append(x)
            sy.append(y)
        self.line(sx, sy, stroke=stroke, width=width, **attrs)

    def points(self, xs, ys, r=3.0, fill="black", **attrs):
        for x, y in zip(xs, ys):
            self.c.circle(self.px(self._clip(x, 0)), self.py(self._clip(y, 1)), r, fill=fill,
                          **attrs)

    def cross(self, x, y, size=5.0, stroke="black", width=1.5):
        px, py = self.px(x), self.py(y)
        self.c.line(px - size, py - size, px + size, py + size, stroke=stroke, width=width)
        self.c.line(px - size, py + size, px + size, py - size, stroke=stroke, width=width)

    def text(self, x, y, text, dx=0.0, dy=0.0, **attrs):
        self.c.text(self.px(x) + dx, self.py(y) + dy, text, **attrs)

    def circle(self, x, y, radius, stroke="black", fill="none", **attrs):
        """A circle of data radius `radius` (x scale)."""
        sx, _ = self.scale()
        self.c.circle(self.px(x), self.py(y), radius * sx, fill=fill, stroke=stroke, **attrs)

    def cov_ellipse(self, mean2, cov2, nsigma=1.0, stroke="black", fill="none", **attrs):
        """The `nsigma` contour of a 2-D Gaussian (mean, 2x2 covariance)."""
        a, b, d = float(cov2[0][0]), float(cov2[0][1]), float(cov2[1][1])
        tr, det = a + d, a * d - b * b
        disc = math.sqrt(max(tr * tr / 4 - det, 0.0))
        l1, l2 = tr / 2 + disc, max(tr / 2 - disc, 0.0)
        theta = 0.5 * math.atan2(2 * b, a - d)  # of the major axis, data frame
        sx, sy = self.scale()
        # Map the axis directions to pixels (y flips), then measure lengths there.
        ux, uy = math.cos(theta) * math.sqrt(l1) * nsigma, math.sin(theta) * math.sqrt(l1) * nsigma
        vx, vy = -math.sin(theta) * math.sqrt(l2) * nsigma, math.cos(theta) * math.sqrt(l2) * nsigma
        rx = math.hypot(ux * sx, uy * sy)
        ry = math.hypot(vx * sx, vy * sy)
        angle = math.degrees(math.atan2(-uy * sy, ux * sx))
        self.c.ellipse(self.px(mean2[0]), self.py(mean2[1]), rx, ry, angle, fill=fill,
                       stroke=stroke, **attrs)

    def hbar(self, x0, x1, y, height, fill, **attrs):
        """A horizontal bar from x0 to x1 at data y, `height` pixels tall."""
        p0, p1 = self.px(self._clip(x0, 0)), self.px(self._clip(x1, 0))
        self.c.rect(min(p0, p1), self.py(y) - height / 2, abs(p1 - p0), height, fill=fill,
                    stroke="none", **attrs)

    def vbar(self, x, width_data, y0, y1, fill, **attrs):
        """A vertical bar centred on x, `width_data` wide, from y0 to y1."""
        p0, p1 = self.py(self._clip(y0, 1)), self.py(self._clip(y1, 1))
        sx, _ = self.scale()
        self.c.rect(self.px(x) - width_data * sx / 2, min(p0, p1), width_data * sx,
                    abs(p1 - p0), fill=fill, stroke="none", **attrs)

    def vline(self, x, stroke="black", width=1.0, **attrs):
        self.c.line(self.px(x), self.y, self.px(x), self.y + self.h, stroke=stroke, width=width,
                    **attrs)

    def hline(self, y, stroke="black", width=1.0, **attrs):
        self.c.line(self.x, self.py(y), self.x + self.w, self.py(y), stroke=stroke, width=width,
                    **attrs)
