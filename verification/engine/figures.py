"""The figures of a command's tail (a campaign's histograms, sensitivity plots and requirement overlays), drawn on
the engine's workers in parallel: a :class:`Figure` names a PNG and the module-level function that draws it from
plain, picklable data; :func:`draw_figure` is what a worker runs for each (the parent side is
:func:`~slopeland.verification.engine.run.draw`).

A figure is not a landing: it flies nothing and checks nothing, so it is not a
:class:`~slopeland.verification.engine.landing.LandingTask`; it only lets the workers, idle once the landings are
flown, share the drawing that would otherwise run one figure after another in the parent.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["Figure", "draw_figure"]


@dataclass(frozen=True)
class Figure:
    """One PNG: ``draw(path, *args)`` writes it (``draw`` a module-level function, ``args`` plain data, both
    picklable); ``name`` says what it shows (``histogram LND-TD-001``) in progress and error lines; ``cost`` orders
    the drawing (the dearest first, so no worker is left with a long one at the end)."""

    name: str
    path: Path
    draw: Callable[..., Any]
    args: tuple[Any, ...] = field(default=())
    cost: float = 1.0


def draw_figure(figure: Figure) -> tuple[Path, float]:
    """Draw ``figure`` (in a worker, or in this process); its path and the seconds it took."""
    start = time.perf_counter()
    figure.draw(figure.path, *figure.args)
    return figure.path, time.perf_counter() - start
