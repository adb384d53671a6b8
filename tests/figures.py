"""Checks of a figure's layout through matplotlib's objects (no pixels): every text inside
the figure, labels and titles clear of each other, legends clear of the data."""

from __future__ import annotations

from itertools import combinations

import numpy as np


def _renderer(fig):
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def labelled_texts(fig):
    """(what, Text) of every visible, non-empty text that is not a tick label."""
    out = []
    if fig._suptitle is not None:
        out.append(("suptitle", fig._suptitle))
    out += [("figure text", t) for t in fig.texts if t is not fig._suptitle]
    for i, ax in enumerate(fig.axes):
        out += [(f"axes {i} title", t) for t in (ax.title, ax._left_title, ax._right_title)]
        out += [(f"axes {i} xlabel", ax.xaxis.label), (f"axes {i} ylabel", ax.yaxis.label)]
        out += [(f"axes {i} text {t.get_text()!r}", t) for t in ax.texts]
        leg = ax.get_legend()
        if leg is not None:
            out += [(f"axes {i} legend", t) for t in leg.get_texts()]
    return [(w, t) for w, t in out if t.get_visible() and t.get_text().strip()]


def _inside(inner, outer, tol=1.0):
    return (inner.x0 >= outer.x0 - tol and inner.y0 >= outer.y0 - tol
            and inner.x1 <= outer.x1 + tol and inner.y1 <= outer.y1 + tol)  # fmt: skip


def _overlap(a, b, tol=0.5):
    return a.x0 < b.x1 - tol and b.x0 < a.x1 - tol and a.y0 < b.y1 - tol and b.y0 < a.y1 - tol


def layout_problems(fig) -> list[str]:
    """Texts (tick labels too) that leave the figure; titles, labels, annotations and
    legends that overlap one another (each legend as one box)."""
    r = _renderer(fig)
    problems = []
    everything = labelled_texts(fig)
    for i, ax in enumerate(fig.axes):
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            for tick in axis.get_major_ticks():
                t = tick.label1
                if t.get_visible() and t.get_text() and lo <= tick.get_loc() <= hi:
                    everything.append((f"axes {i} tick {t.get_text()!r}", t))
    for what, t in everything:
        if not _inside(t.get_window_extent(r), fig.bbox):
            problems.append(f"{what} leaves the figure")
    boxes = [(w, t.get_window_extent(r)) for w, t in labelled_texts(fig) if "legend" not in w]
    for i, ax in enumerate(fig.axes):
        leg = ax.get_legend()
        if leg is not None:
            boxes.append((f"axes {i} legend", leg.get_window_extent(r)))
    for (wa, a), (wb, b) in combinations(boxes, 2):
        if _overlap(a, b):
            problems.append(f"{wa} overlaps {wb}")
    return problems


def legend_covers_data(ax) -> int:
    """How many plotted points of ``ax``'s lines, inside the axes, fall in its legend box."""
    leg = ax.get_legend()
    if leg is None:
        return 0
    box = leg.get_window_extent(_renderer(ax.figure))
    frame = ax.bbox
    n = 0
    for line in ax.get_lines():
        xy = np.column_stack(line.get_data())
        if xy.size == 0:
            continue
        pts = ax.transData.transform(xy.astype(float))
        seen = ((pts[:, 0] >= frame.x0) & (pts[:, 0] <= frame.x1)
                & (pts[:, 1] >= frame.y0) & (pts[:, 1] <= frame.y1))  # fmt: skip
        n += int(np.sum(seen & (pts[:, 0] > box.x0) & (pts[:, 0] < box.x1)
                        & (pts[:, 1] > box.y0) & (pts[:, 1] < box.y1)))  # fmt: skip
    return n
