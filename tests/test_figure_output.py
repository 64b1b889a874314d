"""How every PNG is drawn and written (verification/reports/lean_axes.py, png.py): the lean axes give matplotlib's
own pixels, and the PNG writer's files decode (by Pillow, an independent decoder) to the figure's buffer."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from PIL import Image

from slopeland.verification.reports.lean_axes import lean
from slopeland.verification.reports.png import png_bytes, save_png


def _figure(lean_axes: bool) -> Figure:
    """Panels covering what slopeland's figures use: shared x with hidden labels, a grid of another style, a log
    axis, inward ticks, an inverted axis, a panel turned off, an empty panel and an axis label."""
    rng = np.random.default_rng(3)
    fig = Figure(figsize=(8, 6), dpi=72)
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 2, sharex="col").ravel()
    t = np.linspace(0.0, 7.3, 400)
    axes[0].plot(t, np.sin(t) * 3.1)
    axes[0].grid(True, lw=0.3)
    axes[1].semilogy(t, np.exp(t))
    axes[1].grid(True, alpha=0.3, color="tab:red", ls=":")
    axes[2].plot(t, rng.normal(size=t.size))
    axes[2].tick_params(direction="in", length=6, width=1.5, labelsize=7)
    axes[2].set_ylabel("a label [m]")
    axes[3].plot(t, -t)
    axes[3].invert_yaxis()
    axes[3].grid(True)
    axes[4].axis("off")
    axes[5].set_xlabel("t [s]")
    if lean_axes:
        lean(axes)
    return fig


def _pixels(fig: Figure) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy()


def test_lean_axes_draw_matplotlibs_own_pixels():
    plain, leaned = _pixels(_figure(False)), _pixels(_figure(True))
    assert plain.shape == leaned.shape
    assert np.array_equal(plain, leaned), f"{int((plain != leaned).any(-1).sum())} pixels differ"


def test_lean_axes_still_draw_ticks_and_grid():
    """A guard on the comparison above: the figure's ticks and grid lines are there to compare (the same figure
    without them differs)."""
    fig = _figure(True)
    with_lines = _pixels(fig)
    for ax in fig.axes:
        ax.tick_params(which="both", length=0)
        ax.grid(False)
    assert not np.array_equal(with_lines, _pixels(fig))


@pytest.mark.parametrize("opaque", [True, False], ids=["opaque", "translucent"])
def test_png_bytes_decode_to_the_image(tmp_path, opaque):
    rng = np.random.default_rng(11)
    rgba = rng.integers(0, 256, size=(37, 53, 4), dtype=np.uint8)
    if opaque:
        rgba[..., 3] = 255
    path = tmp_path / "x.png"
    path.write_bytes(png_bytes(rgba, 72.0))
    with Image.open(path) as image:
        image.load()
        assert image.mode == ("RGB" if opaque else "RGBA")
        assert image.info["dpi"] == pytest.approx((72.0, 72.0), abs=0.01)
        decoded = np.asarray(image)
    assert np.array_equal(decoded, rgba[..., :3] if opaque else rgba)


def test_save_png_writes_the_figure_as_savefig_draws_it(tmp_path):
    fig = _figure(True)
    fig.savefig(tmp_path / "mpl.png", dpi=90)  # matplotlib's own writer (Pillow), at another dpi than the figure's
    save_png(fig, tmp_path / "ours.png", 90)
    with Image.open(tmp_path / "mpl.png") as theirs, Image.open(tmp_path / "ours.png") as ours:
        assert ours.size == theirs.size == (720, 540)
        assert np.array_equal(np.asarray(ours.convert("RGBA")), np.asarray(theirs.convert("RGBA")))
