"""Signal baselines of ``compare`` and ``verify --against``: each changed pair's key signals, BASE against NEW.

For every pair that changed (a new failure, a fixed failure, a margin change beyond ``--tolerance``) of two verify
runs whose traces are kept (``traces/<id>.parquet`` beside each results.json), the signals its requirement reads
(the trace columns a formula names; the columns a metric is taken from, as the report's overlays draw them) are
compared sample by sample: NEW is interpolated onto BASE's times over the span both flew, and a sample is within
tolerance when ``|NEW - BASE| <= atol + rtol |BASE|`` (Simulink Test Manager's absolute and relative tolerance).
Each signal reports its largest difference and where, whether it stayed within the band, and with ``--out`` an
overlay (``signals/<requirement>__<scenario>.png``: both runs and the band around BASE). A pair whose trace one
side did not keep is listed as such. Configuration differences of the changed pairs (scenario settings as flown,
the plant FMU's hash, the requirement's check and threshold) are listed beside them.
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.errors import ConfigError

__all__ = ["MissingTrace", "SignalDiff", "SignalTolerance", "compare_signals", "configuration_changes",
           "overlay_name", "parse_tolerances", "plot_signals", "read_signals"]  # fmt: skip

DEFAULT_RTOL = 0.01
"""Default relative signal tolerance: 1 % of |BASE| (and no absolute tolerance)."""
_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class SignalTolerance:
    """The band ``atol + rtol |BASE|`` per signal: the defaults, and per-signal values where given."""

    atol: float = 0.0
    rtol: float = DEFAULT_RTOL
    atol_by_signal: Mapping[str, float] = field(default_factory=dict)
    rtol_by_signal: Mapping[str, float] = field(default_factory=dict)

    def of(self, signal: str) -> tuple[float, float]:
        """(atol, rtol) of ``signal``."""
        return self.atol_by_signal.get(signal, self.atol), self.rtol_by_signal.get(signal, self.rtol)


def parse_tolerances(flag: str, values: Sequence[str] | None, default: float) -> tuple[float, dict[str, float]]:
    """``--signal-atol 0.01 --signal-atol vZ=0.02``: (the default, per-signal values); one line on bad input."""
    base, per_signal = default, {}
    for text in values or ():
        name, eq, number = text.rpartition("=")
        try:
            value = float(number)
        except ValueError:
            raise ConfigError(f"{flag} {text!r}: expected a number or SIGNAL=NUMBER") from None
        if not value >= 0 or not np.isfinite(value) or (eq and not _WORD.fullmatch(name)):
            raise ConfigError(f"{flag} {text!r}: expected a finite number >= 0, or SIGNAL=NUMBER with a signal name")
        if eq:
            per_signal[name] = value
        else:
            base = value
    return base, per_signal


@dataclass(frozen=True)
class SignalDiff:
    """One key signal of a changed pair, BASE against NEW, over ``span_s`` (both flew it)."""

    requirement_id: str
    scenario_id: str
    signal: str
    unit: str
    max_abs_diff: float
    t_s: float
    """Where the difference exceeds its band most (or is largest, when it never does) [s]."""
    base_value: float
    new_value: float
    allowed: float
    """The band there: atol + rtol |BASE|."""
    within: bool
    atol: float
    rtol: float
    span_s: tuple[float, float]
    base_end_s: float
    new_end_s: float
    plot: str | None = None


@dataclass(frozen=True)
class MissingTrace:
    """A changed pair whose trace one side (or both) did not keep: no signal comparison."""

    requirement_id: str
    scenario_id: str
    missing: str
    """"BASE", "NEW" or "BASE and NEW"."""


def read_signals(check: str, columns: Iterable[str]) -> list[str]:
    """The trace columns a requirement's check text reads: the columns a metric is taken from (``|vz_touchdown|
    <= 0.5`` reads vZ), or every column a formula names, in the order it names them."""
    from ..monitors.checked import metric_columns

    names = set(columns)
    words = list(dict.fromkeys(_WORD.findall(check)))
    read = [c for w in words for c in metric_columns(w)] or [w for w in words if w in names]
    return [c for c in dict.fromkeys(read) if c in names]


def compare_signals(pairs: Iterable[tuple[str, str]], base: Any, new: Any, tolerance: SignalTolerance,
                    out: Path | None, claim: Callable[[list[str]], None] | None = None,
                    ) -> tuple[list[SignalDiff], list[MissingTrace]]:  # fmt: skip
    """The key signals of each (requirement, scenario) in ``pairs`` (:class:`~.compare.RunDoc` BASE and NEW, with
    their ``traces``), overlays drawn into ``out/signals/`` when ``out`` is given, each claimed through ``claim``
    first when given (a file of someone else there: that overlay is not drawn, a note says so)."""
    from ..cosim.trace import Trace, signal_columns

    diffs: list[SignalDiff] = []
    missing: list[MissingTrace] = []
    cache: dict[Path, dict[str, np.ndarray]] = {}

    def columns(path: Path) -> dict[str, np.ndarray]:
        if path not in cache:
            cache[path] = signal_columns(Trace.from_parquet(path).columns)
        return cache[path]

    for rid, sid in pairs:
        paths = {side: run.traces.get(sid) for side, run in (("BASE", base), ("NEW", new))}
        absent = [side for side, p in paths.items() if p is None or not p.is_file()]
        if absent:
            missing.append(MissingTrace(rid, sid, " and ".join(absent)))
            continue
        a, b = columns(paths["BASE"]), columns(paths["NEW"])
        check = str(new.requirements.get(rid, base.requirements.get(rid, {})).get("check", ""))
        pair = [_diff(rid, sid, name, a, b, tolerance) for name in read_signals(check, a.keys() & b.keys())]
        if out is not None and pair and _claimed(claim, overlay_name(rid, sid)):
            pair = _with_plot(out, rid, sid, pair, a, b)
        diffs += pair
    return diffs, missing


def _claimed(claim: Callable[[list[str]], None] | None, rel: str) -> bool:
    """True when the overlay ``rel`` may be written (``claim``ed, or the caller claimed it)."""
    if claim is None:
        return True
    try:
        claim([rel])
    except ConfigError as exc:  # (the rest of the comparison goes on)
        print(f"note: signal overlay {rel} not drawn: {exc}", file=sys.stderr)
        return False
    return True


def _diff(rid: str, sid: str, name: str, a: Mapping[str, np.ndarray], b: Mapping[str, np.ndarray],
          tolerance: SignalTolerance) -> SignalDiff:  # fmt: skip
    from ..cosim.trace import UNITS

    t_a, t_b = a["t"], b["t"]
    atol, rtol = tolerance.of(name)
    if not (len(t_a) and len(t_b)):  # (a landing without a row: nothing to compare)
        ends = (float(t_a[-1]) if len(t_a) else 0.0, float(t_b[-1]) if len(t_b) else 0.0)
        return SignalDiff(rid, sid, name, UNITS.get(name, ""), 0.0, 0.0, 0.0, 0.0, atol, True, atol, rtol, (0.0, 0.0),
                          *ends)  # fmt: skip
    end = min(float(t_a[-1]), float(t_b[-1]))
    keep = t_a <= end + 1e-12
    t, base = t_a[keep], a[name][keep]
    new = np.interp(t, t_b, b[name])
    diff, band = np.abs(new - base), atol + rtol * np.abs(base)
    excess = diff - band
    k = 0 if np.isnan(excess).all() else int(np.nanargmax(excess))
    return SignalDiff(rid, sid, name, UNITS.get(name, ""), float(np.nanmax(diff)), float(t[k]), float(base[k]),
                      float(new[k]), float(band[k]), bool(excess[k] <= 0.0), atol, rtol, (0.0, end),
                      float(t_a[-1]), float(t_b[-1]))  # fmt: skip


def _with_plot(out: Path, rid: str, sid: str, pair: list[SignalDiff], a: Mapping[str, np.ndarray],
               b: Mapping[str, np.ndarray]) -> list[SignalDiff]:  # fmt: skip
    from dataclasses import replace

    rel = overlay_name(rid, sid)
    plot_signals(out / rel, f"{rid} on {sid}: BASE and NEW", pair, a, b)
    return [replace(d, plot=rel) for d in pair]


def overlay_name(requirement_id: str, scenario_id: str) -> str:
    """The overlay of a changed pair, relative to the output folder: ``signals/<requirement>__<scenario>.png``."""
    from .model import safe_name

    return f"signals/{safe_name(requirement_id)}__{safe_name(scenario_id)}.png"


def plot_signals(path: Path, title: str, pair: Sequence[SignalDiff], a: Mapping[str, np.ndarray],
                 b: Mapping[str, np.ndarray], dpi: int = 72) -> Path:  # fmt: skip
    """One panel per signal: BASE (solid) with its band shaded, NEW (dashed), a cross where the difference
    exceeds the band most; the legend above the panels, clear of the data."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..outdir import ensure_folder
    from .lean_axes import lean
    from .png import save_png

    height_in = 1.0 + 2.6 * len(pair)
    fig = Figure(figsize=(12, height_in))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.08, right=0.98, top=1 - 0.9 / height_in, bottom=0.5 / height_in, hspace=0.55)
    axes = fig.subplots(len(pair), 1, squeeze=False)[:, 0]
    fig.suptitle(title, x=0.08, ha="left", fontsize=12, fontweight="bold")
    for ax, d in zip(axes, pair, strict=True):
        band = d.atol + d.rtol * np.abs(a[d.signal])
        ax.fill_between(a["t"], a[d.signal] - band, a[d.signal] + band, color="0.85", lw=0, label="BASE ± tolerance")
        ax.plot(a["t"], a[d.signal], "-", color="tab:blue", lw=1.3, label="BASE")
        ax.plot(b["t"], b[d.signal], "--", color="tab:orange", lw=1.3, label="NEW")
        ax.plot([d.t_s], [d.new_value], "X", color="red", ms=9, mec="k", mew=0.8, zorder=5,
                label="largest excess" if not d.within else "largest difference")  # fmt: skip
        verdict = "within" if d.within else "outside"
        ax.set_title(f"{d.signal} [{d.unit or '-'}]: largest difference {d.max_abs_diff:.4g} at t = {d.t_s:.3g} s, "
                     f"{verdict} atol {d.atol:g} + rtol {d.rtol:g} |BASE|", fontsize=10, loc="left")  # fmt: skip
        ax.grid(True, lw=0.3)
        ax.tick_params(labelsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(loc="lower right", bbox_to_anchor=(1.0, 1.18), ncol=4, fontsize=9, frameon=False)
    lean(axes)
    ensure_folder(path.parent)
    return save_png(fig, path, dpi)


def configuration_changes(pairs: Iterable[tuple[str, str]], base: Any, new: Any) -> list[dict[str, Any]]:
    """What differs in the configuration behind the changed pairs: each scenario's settings as flown (flattened
    keys), the plant FMU's hash, each requirement's check and threshold; one entry per difference."""
    pairs = list(pairs)
    out: list[dict[str, Any]] = []
    if base.fmu_sha256 != new.fmu_sha256:
        out.append({"what": "plant FMU sha256", "base": base.fmu_sha256, "new": new.fmu_sha256})
    for sid in dict.fromkeys(sid for _, sid in pairs):
        a, b = _flat(base.settings.get(sid, {})), _flat(new.settings.get(sid, {}))
        out += [{"what": f"scenario {sid}: {key}", "base": a.get(key), "new": b.get(key)}
                for key in sorted(a.keys() | b.keys()) if a.get(key) != b.get(key)]  # fmt: skip
    for rid in dict.fromkeys(rid for rid, _ in pairs):
        ra, rb = base.requirements.get(rid, {}), new.requirements.get(rid, {})
        out += [{"what": f"requirement {rid}: {key}", "base": ra.get(key), "new": rb.get(key)}
                for key in ("check", "threshold", "severity") if ra.get(key) != rb.get(key)]  # fmt: skip
    return out


def _flat(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in table.items():
        if key in ("id", "description"):
            continue
        if isinstance(value, Mapping):
            out |= _flat(value, f"{prefix}{key}.")
        else:
            out[f"{prefix}{key}"] = value
    return out
