"""Every PNG slopeland draws is written by :func:`save_png`: atomically (:func:`~..outdir.replacing`: a reader
never sees half a file), from the figure's Agg buffer, each row unfiltered and the whole deflated at zlib level 1.

Why not ``savefig`` (Pillow's encoder): Pillow chooses a PNG row filter per row by trying all five, which on a
campaign's scenario plot (1300 x 1250 px) took 61-77 ms at zlib level 1 against 17 ms for unfiltered rows at the
same level, for a file 13 % smaller (191 against 220 kB; the figures are mostly flat colour, where the filters
gain nothing), and Pillow has no option to choose the filter. The container is the PNG standard's minimum
(IHDR, pHYs with the figure's dpi, one IDAT, IEND), read back by Pillow in the tests pixel for pixel.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..outdir import replacing

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["png_bytes", "save_png"]

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_INCH_M = 0.0254


def save_png(fig: Figure, path: str | Path, dpi: float | None = None) -> Path:
    """Write ``fig`` (with an Agg canvas) as the PNG at ``path`` (``dpi``: the figure's own when None; a figure
    given another dpi keeps it)."""
    if dpi is not None and dpi != fig.dpi:
        fig.set_dpi(dpi)
    fig.canvas.draw()
    data = png_bytes(np.asarray(fig.canvas.buffer_rgba()), fig.dpi)
    with replacing(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def png_bytes(rgba: np.ndarray, dpi: float) -> bytes:
    """The PNG of an ``(height, width, 4)`` uint8 image (straight alpha): RGB when every pixel is opaque, else
    RGBA; rows unfiltered, zlib level 1."""
    height, width, _ = rgba.shape
    opaque = bool((rgba[..., 3] == 255).all())
    pixels = rgba[..., :3] if opaque else rgba
    channels = pixels.shape[2]
    rows = np.zeros((height, 1 + width * channels), np.uint8)  # each row's first byte: filter 0 (none)
    rows[:, 1:].reshape(height, width, channels)[...] = pixels  # a view of rows (unit stride): one strided copy
    per_m = round(dpi / _INCH_M)
    return b"".join((
        _SIGNATURE,
        _chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 2 if opaque else 6, 0, 0, 0)),
        _chunk(b"pHYs", struct.pack(">IIB", per_m, per_m, 1)),
        _chunk(b"IDAT", zlib.compress(rows.tobytes(), 1)),
        _chunk(b"IEND", b""),
    ))  # fmt: skip


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
