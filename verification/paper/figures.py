"""The paper's figures redrawn from our runs (matplotlib, Agg canvas, no pyplot), as PNG files. Each figure has
fixed margins: matplotlib's constrained layout doubled its drawing time (Fig. 3: 4.0 s -> 2.2 s of CPU).

- ``fig2_horizontal.png`` (Fig. 2): h, hdot, y1 (with setpoints) and u1 over time, INDI, setpoints -0.1/-0.2/-0.3.
- ``fig3_slopes.png`` (Fig. 3): rows h, phi (with alpha), y2 (with the engagement band), u1, u2; columns the
  slopes 10/20/30 deg (left to right), INDI at -0.2 1/s; dotted lines at roll engagement.
- ``fig4_trajectories.png`` (Fig. 4): (Y, Z) trajectories over the terrain line for the three slopes, with the
  vehicle (a bar of length 2 b_c rotated by phi, cameras at its ends, a thrust tick) every :data:`SNAPSHOT_S`,
  the intended site (terrain below the start) and the touchdown point; a fourth panel with the three landings
  without drift compensation on their own axes (bodies not to scale there).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..cosim.trace import Trace
from ..reports.lean_axes import lean
from ..reports.png import save_png
from .reference import FIGURES, SETPOINTS_PER_S, SLOPES_DEG, flat_id, slope_id
from .runs import PaperRuns

#: Interval between vehicle snapshots in Fig. 4 [s].
SNAPSHOT_S = 1.0
COLORS = ("tab:blue", "tab:orange", "tab:green")
_DPI = 110


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    lean(fig.axes)
    return save_png(fig, path, _DPI)


def _missing(ax: Axes, label: str) -> None:
    ax.text(0.5, 0.5, f"{label}: no trace", transform=ax.transAxes, ha="center", va="center", color="red")


def fig2_horizontal(runs: PaperRuns, path: Path) -> Path:
    """Fig. 2 layout: h, hdot, y1, u1 for the three setpoints on horizontal terrain (INDI)."""

    fig = Figure(figsize=(15, 3.6))
    fig.subplots_adjust(left=0.045, right=0.99, bottom=0.15, top=0.87, wspace=0.3)
    axes = fig.subplots(1, 4)
    panels = (("h", "h [m]"), ("hdot", "hdot [m/s]"), ("y1", "y1 [1/s]"), ("u1", "u1 [N]"))
    for i, sp in enumerate(SETPOINTS_PER_S):
        trace = runs.trace(flat_id(sp, "indi"))
        label = f"theta* = {sp:g} 1/s"
        for ax, (signal, _) in zip(axes, panels, strict=True):
            if trace is None:
                _missing(ax, label)
                continue
            ax.plot(trace.t, trace.columns[signal], color=COLORS[i], lw=1.3, label=label)
            if signal == "y1":
                ax.axhline(sp, color=COLORS[i], ls="--", lw=0.8)
    for ax, (_, ylabel) in zip(axes, panels, strict=True):
        ax.set_xlabel("t [s]")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Fig. 2 (reproduced): INDI landings on horizontal terrain; dashed: setpoints")
    return _save(fig, path)


def fig3_slopes(runs: PaperRuns, path: Path) -> Path:
    """Fig. 3 layout: h, phi, y2, u1, u2 (rows) for slopes 10/20/30 deg (columns), INDI at -0.2 1/s."""

    rows = (("h", "h [m]"), ("phi_deg", "phi [deg]"), ("y2", "y2 [1/s]"), ("u1", "u1 [N]"), ("u2", "u2 [N.m]"))
    fig = Figure(figsize=(13, 11))
    fig.subplots_adjust(left=0.07, right=0.99, bottom=0.05, top=0.94, wspace=0.22, hspace=0.1)
    axes = fig.subplots(len(rows), len(SLOPES_DEG), sharex="col")
    for j, slope in enumerate(SLOPES_DEG):
        trace = runs.trace(slope_id(slope, "indi"))
        axes[0, j].set_title(f"alpha = {slope:g} deg", fontweight="bold")
        for i, (signal, ylabel) in enumerate(rows):
            ax = axes[i, j]
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(ylabel)
            if trace is None:
                _missing(ax, f"{slope:g} deg")
                continue
            ax.plot(trace.t, trace.columns[signal], color="tab:blue", lw=1.2)
            if signal == "phi_deg":
                ax.axhline(slope, color="k", ls="--", lw=0.8, label="alpha")
            if signal == "y2":
                eps = trace.info.epsilon_y_per_s
                if eps is not None:
                    ax.axhspan(-eps, eps, color="0.85", label="|y2| <= epsilon_y")
            t_roll = trace.events.get("roll_engaged")
            if t_roll is not None:
                ax.axvline(t_roll, color="tab:red", ls=":", lw=1.0, label="roll engaged")
        axes[-1, j].set_xlabel("t [s]")
    axes[1, 0].legend(fontsize=8)
    axes[2, 0].legend(fontsize=8)
    fig.suptitle("Fig. 3 (reproduced): INDI landings on inclined terrain at theta* = -0.2 1/s")
    return _save(fig, path)


def _body(ax: Axes, pose: tuple[float, float, float], b_c: float, color: str, scale: float = 1.0) -> None:
    """The vehicle: bar between the cameras (R at +b_c along the body axis), camera dots, a thrust tick."""
    Y, Z, phi = pose
    half = scale * b_c
    dy, dz = half * math.cos(phi), half * math.sin(phi)
    ax.plot([Y - dy, Y + dy], [Z - dz, Z + dz], color=color, lw=2.5, solid_capstyle="butt", zorder=3)
    ax.plot([Y - dy, Y + dy], [Z - dz, Z + dz], ".", color="0.1", ms=3, zorder=4)
    tick = 0.6 * half  # thrust direction (-sin phi, cos phi)
    ax.plot([Y, Y - tick * math.sin(phi)], [Z, Z + tick * math.cos(phi)], color=color, lw=1.0, zorder=3)


def _snapshots(trace: Trace) -> np.ndarray:
    """Row indices every SNAPSHOT_S from the start, plus the last row (touchdown)."""
    t = trace.t
    times = np.arange(0.0, t[-1], SNAPSHOT_S)
    idx = np.unique(np.searchsorted(t, times - 1e-9))
    return np.append(idx, len(t) - 1)


def _terrain(ax: Axes, alpha: float, y_lo: float, y_hi: float, color: str = "saddlebrown", fill: bool = True) -> None:
    ys = np.array([y_lo, y_hi])
    if fill:
        ax.fill_between(ys, ys * math.tan(alpha), ys * math.tan(alpha) - 1e3, color=color, alpha=0.15, lw=0)
    ax.plot(ys, ys * math.tan(alpha), color=color, lw=1.5)


def _sites(ax: Axes, trace: Trace, alpha: float, color: str, labels: bool) -> None:
    Y0 = float(trace.columns["Y"][0])
    ax.plot(Y0, Y0 * math.tan(alpha), "v", color="k", ms=8, label="intended site" if labels else None, zorder=5)
    if trace.metrics.get("y_drift") is not None:
        Ytd = Y0 + float(trace.metrics["y_drift"])
        ax.plot(Ytd, Ytd * math.tan(alpha), "x", color="red", ms=9, mew=2, label="touchdown" if labels else None,
                zorder=5)  # fmt: skip


def fig4_trajectories(runs: PaperRuns, path: Path) -> Path:
    """Fig. 4 layout: (Y, Z) trajectories with snapshots for the three slopes, plus the uncompensated landings."""

    fig = Figure(figsize=(16, 6.5))
    fig.subplots_adjust(left=0.04, right=0.99, bottom=0.1, top=0.89, wspace=0.2)
    axes = fig.subplots(1, 4, gridspec_kw={"width_ratios": [1, 1, 1, 1.6]})
    for j, slope in enumerate(SLOPES_DEG):
        ax, alpha = axes[j], math.radians(slope)
        trace = runs.trace(slope_id(slope, "indi"))
        ax.set_title(f"({'abc'[j]}) alpha = {slope:g} deg", fontweight="bold")
        ax.set_xlabel("Y [m]")
        ax.set_ylabel("Z [m]")
        if trace is None:
            _missing(ax, f"{slope:g} deg")
            continue
        c = trace.columns
        b_c = trace.info.b_c_m
        Y0, Z0 = float(c["Y"][0]), float(c["Z"][0])
        _terrain(ax, alpha, Y0 - 2.5, Y0 + 2.5)
        ax.plot(c["Y"], c["Z"], color="0.5", lw=0.8, zorder=2)
        for k in _snapshots(trace):
            _body(ax, (float(c["Y"][k]), float(c["Z"][k]), float(c["phi"][k])), b_c, COLORS[j])
        _sites(ax, trace, alpha, COLORS[j], labels=j == 0)
        ax.set_xlim(Y0 - 2.5, Y0 + 2.5)
        ax.set_ylim(Y0 * math.tan(alpha) - 1.5 - 2.5 * math.tan(alpha), Z0 + 1.0)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    # the sites' key above the panels: inside panel (a) it hid the vehicle at its start (Z = 10 m)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="upper left", bbox_to_anchor=(0.04, 0.995), ncol=2,
               fontsize=8, frameon=False)  # fmt: skip
    ax = axes[3]
    ax.set_title("Uncompensated drift (drift compensation off)", color="red", fontweight="bold")
    y_min, y_max = 0.0, 0.0
    for j, slope in enumerate(SLOPES_DEG):
        trace = runs.trace(slope_id(slope, "indi", drift_off=True))
        if trace is None:
            _missing(ax, f"{slope:g} deg")
            continue
        c, alpha = trace.columns, math.radians(slope)
        y_min, y_max = min(y_min, float(np.min(c["Y"]))), max(y_max, float(np.max(c["Y"])))
        drift = trace.metrics.get("y_drift")
        label = f"alpha = {slope:g} deg, drift {drift:+.1f} m" if drift is not None else f"alpha = {slope:g} deg"
        ax.plot(c["Y"], c["Z"], color=COLORS[j], lw=1.2, label=label)
        idx = _snapshots(trace)
        ax.plot(c["Y"][idx], c["Z"][idx], "o", color=COLORS[j], ms=3)
        b_c = trace.info.b_c_m
        _body(ax, (float(c["Y"][-1]), float(c["Z"][-1]), float(c["phi"][-1])), b_c, COLORS[j], scale=20.0)
        _sites(ax, trace, alpha, COLORS[j], labels=j == 0)
    pad = 0.05 * (y_max - y_min) + 1.0
    for j, slope in enumerate(SLOPES_DEG):
        _terrain(ax, math.radians(slope), y_min - pad, y_max + pad, color=COLORS[j], fill=False)
    ax.set_xlim(y_min - pad, y_max + pad)
    ax.set_ylim(min(y_min * math.tan(math.radians(SLOPES_DEG[-1])), 0.0) - 2.0, 12.0)
    ax.set_xlabel("Y [m]  (dots every 1 s; touchdown body drawn 20x)")
    ax.set_ylabel("Z [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    fig.suptitle(f"Fig. 4 (reproduced): INDI landing trajectories, vehicle every {SNAPSHOT_S:g} s")
    return _save(fig, path)


def write_figures(runs: PaperRuns, out: Path) -> list[Path]:
    """Write the three figures (:data:`FIGURES`) into ``out``; return their paths."""
    drawers = (fig2_horizontal, fig3_slopes, fig4_trajectories)
    return [draw(runs, out / name) for draw, name in zip(drawers, FIGURES, strict=True)]
