"""Axes that skip the work matplotlib repeats on every draw for nothing: every PNG slopeland draws calls
:func:`lean` once its axis labels and grid are set.

matplotlib 3.10 places each axis label on every draw from the bounding boxes of that axis's tick labels (it
updates the ticks a second time and measures every tick label and the spine for it), also for an axis whose label
is empty; and it asks the major locator a second time per draw to drop minor ticks that overlap major ones, also
when there are no minor ticks. On the dispersed campaign's scenario plot (10 panels, 2 axis labels) the two took
about a fifth of the drawing time. :func:`lean` turns both off where they cannot change a pixel: the label of an
axis with no label text gets fixed coordinates, and the overlap check goes where the minor locator is the default
:class:`~matplotlib.ticker.NullLocator`. Axes with a label keep matplotlib's own placement.

It also draws each axis's major tick marks and grid lines as one line each (``TickLines``) instead of two
lines per tick (each a full :class:`~matplotlib.lines.Line2D` draw): the same pixels (compared on the campaign's
scenario plots, bit for bit) for about a tenth less drawing time (measured 25 Dec 2026, 195 against
222 ms per scenario plot, interleaved in one process). Tick labels, minor ticks and the ticks on the
far side stay matplotlib's.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.axis import Axis

__all__ = ["lean"]


def lean(axes: Iterable[Axes]) -> None:
    """Turn off label placement for the unlabelled axes of ``axes`` and the minor-overlap check where there are
    no minor ticks; draw the major tick marks and grid lines as one line each. An axis that will ever show a
    label needs its text (any) before this call, and a grid is switched on or off before it."""
    from matplotlib.ticker import NullLocator  # matplotlib only where a figure is drawn

    for ax in axes:
        for axis in (ax.xaxis, ax.yaxis):
            if not axis.label.get_text():
                axis.set_label_coords(0.5, 0.5)  # never drawn: the label is empty
            if isinstance(axis.get_minor_locator(), NullLocator):
                axis.remove_overlapping_locs = False
            ax.add_artist(_tick_lines()(ax, axis))


@functools.cache
def _tick_lines() -> type:
    """The artist class drawing an axis's major tick marks and grid lines (made on first use: matplotlib is
    imported only where a figure is drawn)."""
    from matplotlib.artist import Artist
    from matplotlib.lines import Line2D

    class TickLines(Artist):
        """The major tick marks (``tick1``) and grid lines of one axis, each one line through every tick in view,
        styled and placed as the axis's own first tick draws them; the axis's own ticks stop drawing both."""

        def __init__(self, ax: Axes, axis: Axis) -> None:
            super().__init__()
            self._ax, self._axis = ax, axis
            tick = axis.majorTicks[0]
            self._lines = []
            for own in (tick.gridline, tick.tick1line):
                line = Line2D([], [])
                line.update_from(own)
                line.set_transform(own.get_transform())
                line.set_visible(own.get_visible())
                self._lines.append(line)
            self.set_zorder(axis.get_zorder())
            axis.set_tick_params(which="major", gridOn=False, tick1On=False)

        def draw(self, renderer: Any) -> None:
            ax, axis = self._ax, self._axis
            if not (ax.axison and axis.get_visible()):  # an axis turned off draws no ticks
                return
            low, high = sorted(axis.get_view_interval())
            locs = np.asarray(axis.get_majorticklocs(), dtype=float)
            slack = (high - low) * 1e-10  # a tick on the view's edge is drawn, as matplotlib draws it
            locs = locs[(locs >= low - slack) & (locs <= high + slack)]
            if not len(locs):
                return
            along = np.full(3 * len(locs), np.nan)  # each grid line from 0 to 1 across, NaN between them
            along[0::3] = along[1::3] = locs
            across = np.full(3 * len(locs), np.nan)
            across[0::3], across[1::3] = 0.0, 1.0
            zeros = np.zeros(len(locs))
            grid, marks = self._lines
            x_axis = axis is ax.xaxis
            grid.set_data((along, across) if x_axis else (across, along))
            marks.set_data((locs, zeros) if x_axis else (zeros, locs))
            for line in self._lines:
                line.axes, line.figure = ax, ax.figure
                line.draw(renderer)

    return TickLines
