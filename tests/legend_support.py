"""Where a matplotlib legend would cover data: the check the plotting tests run on every figure with a legend."""

from __future__ import annotations

from typing import Any

import numpy as np

_SEGMENT_POINTS = 50
"""Points checked along each straight segment of a sparse line (a reference line crossing a legend has no vertex
inside it)."""


def legends_over_data(fig: Any) -> list[str]:
    """The legends of ``fig`` (drawn once here) that overlap another panel's box or hold a point of a plotted
    line of the panel they sit in: ``"<legend box> over <what>"`` each; empty when every legend is clear."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    found = []
    own = {ax.get_legend(): ax for ax in fig.axes if ax.get_legend() is not None}
    for legend in [*fig.legends, *own]:
        box = legend.get_window_extent(renderer)
        for ax in fig.axes:
            if not ax.get_visible() or not box.overlaps(ax.get_window_extent(renderer)):
                continue
            if own.get(legend) is not ax:
                found.append(f"{box} over another panel")
                continue
            for line in ax.get_lines():
                if line.get_visible() and _inside(_dense(line.get_transform().transform(line.get_xydata())), box):
                    found.append(f"{box} over line {line.get_label()!r}")
    return found


def _dense(points: np.ndarray) -> np.ndarray:
    points = points[np.isfinite(points).all(axis=1)]
    if len(points) < 2 or len(points) > 500:
        return points
    s = np.linspace(0.0, 1.0, _SEGMENT_POINTS)[:, None, None]
    return (points[:-1] + s * (points[1:] - points[:-1])).reshape(-1, 2)


def _inside(points: np.ndarray, box: Any) -> bool:
    x, y = points[:, 0], points[:, 1]
    return bool(((x > box.x0) & (x < box.x1) & (y > box.y0) & (y < box.y1)).any())
