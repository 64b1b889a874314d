"""``convergence.png``: one panel per requirement, its best margin so far against the simulations spent.

Each panel is in its requirement's own unit (the y label says which), with the budget on x and the limit
(margin 0) as a red line; a failure without a margin (no touchdown, an envelope exit: the objective's
not-evaluable band below :data:`~.objective.FLOOR`) is a red cross on the axis at the simulation that found it,
since it has no value in that unit. ``--combined`` searches add no panel (their objective is unitless).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..reports.png import save_png
from .objective import FLOOR

__all__ = ["plot_convergence"]

PANEL_IN = 2.0
"""Height of one requirement's panel [in]."""


def plot_convergence(path: Path, entries: Mapping[str, Mapping[str, Any]], optimizer: str, budget: int) -> Path:
    """Write the per-requirement convergence figure of ``entries`` (falsify.json's) into ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    from ..reports.lean_axes import lean

    fig = Figure(figsize=(8, 0.9 + PANEL_IN * max(len(entries), 1)))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(max(len(entries), 1), 1, sharex=True, squeeze=False)[:, 0])
    for ax, (rid, entry) in zip(axes, entries.items(), strict=False):
        _panel(ax, rid, entry)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[-1].set_xlabel("simulations")
    axes[-1].set_xlim(0, max(budget, 1))
    fig.suptitle(f"falsification ({optimizer}): best margin so far per requirement", fontsize=10)
    fig.subplots_adjust(left=0.12, right=0.97, top=1 - 0.45 / fig.get_figheight(), bottom=0.5 / fig.get_figheight(),
                        hspace=0.55)  # fmt: skip
    lean(fig.axes)
    return save_png(fig, path, 90)


def _panel(ax: Any, rid: str, entry: Mapping[str, Any]) -> None:
    points = np.array(entry["convergence"], dtype=float).reshape(-1, 2)
    finite = points[points[:, 1] > FLOOR] if len(points) else points
    unit = entry.get("unit") or "-"
    if len(finite):
        ax.step(finite[:, 0], finite[:, 1], where="post", color="tab:blue", lw=1.3)
    band = points[points[:, 1] <= FLOOR] if len(points) else points
    if len(band):  # falsified without a margin: no value in the unit, a cross on the limit where it was found
        ax.plot(band[:1, 0], [0.0], "x", color="red", ms=9, mew=2, label="failed, margin not evaluable")
        ax.legend(fontsize=7, loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False, borderaxespad=0.2)
    ax.axhline(0.0, color="red", lw=0.8, ls="--")
    ax.set_ylabel(f"margin [{unit}]", fontsize=8)
    verdict = "falsified" if entry.get("falsified") else "not falsified"
    ax.set_title(f"{rid}: {verdict}", fontsize=9, loc="left")
    ax.tick_params(labelsize=7)
    ax.grid(True, lw=0.3)
