"""Axes that skip the layout work matplotlib repeats on every draw for nothing: every PNG slopeland draws calls
:func:`lean` once its axis labels are set.

matplotlib 3.10 places each axis label on every draw from the bounding boxes of that axis's tick labels (it
updates the ticks a second time and measures every tick label and the spine for it), also for an axis whose label
is empty; and it asks the major locator a second time per draw to drop minor ticks that overlap major ones, also
when there are no minor ticks. On the dispersed campaign's scenario plot (10 panels, 2 axis labels) the two took
about a fifth of the drawing time. :func:`lean` turns both off where they cannot change a pixel: the label of an
axis with no label text gets fixed coordinates, and the overlap check goes where the minor locator is the default
:class:`~matplotlib.ticker.NullLocator`. Axes with a label keep matplotlib's own placement.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["lean"]


def lean(axes: Iterable[Axes]) -> None:
    """Turn off label placement for the unlabelled axes of ``axes`` and the minor-overlap check where there are
    no minor ticks. An axis that will ever show a label needs its text (any) before this call."""
    from matplotlib.ticker import NullLocator  # matplotlib only where a figure is drawn

    for ax in axes:
        for axis in (ax.xaxis, ax.yaxis):
            if not axis.label.get_text():
                axis.set_label_coords(0.5, 0.5)  # never drawn: the label is empty
            if isinstance(axis.get_minor_locator(), NullLocator):
                axis.remove_overlapping_locs = False
