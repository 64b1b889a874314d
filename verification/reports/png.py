"""Every PNG slopeland draws is written by :func:`save_png`: atomically (:func:`~..outdir.replacing`: a reader
never sees half a file) and with zlib level 1, not Pillow's default 6: on a campaign's sensitivity plot level 6
took 40 ms to encode, level 1 18 ms, for a file 15 % smaller (103 against 121 kB)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ..outdir import replacing

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["save_png"]


def save_png(fig: Figure, path: str | Path, dpi: float | None = None) -> Path:
    """Write ``fig`` (with an Agg canvas) as the PNG at ``path`` (``dpi``: the figure's own when None)."""
    with replacing(path) as tmp:
        fig.savefig(tmp, dpi=dpi or fig.dpi, format="png", pil_kwargs={"compress_level": 1})
    return Path(path)
