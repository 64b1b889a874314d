"""The paper's qualitative claims, each a function deciding holds / does not hold from the runs, with its numbers.

Every claim has a stable ``id`` (the key of the claims table in ``docs/paper-reproduction.md``, which
``tests/test_paper.py`` compares with a fresh evaluation), the paper's statement, our precise definition, the
verdict and the numbers that decide it. A run that errored or did not touch down makes the claim not hold (its
numbers are None): a claim is never granted for lack of evidence.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from .reference import CONTROLLERS, SETPOINTS_PER_S, SLOPES_DEG, flat_id, slope_id
from .runs import PaperRuns

__all__ = ["CLAIMS", "DECAY_FINAL_FRACTION", "DECAY_RATIO_TOL", "DECAY_RESIDUAL_FRACTION", "Claim", "evaluate_claims"]

#: Final phase of the decay claims: from the first time h <= this fraction of h0 until touchdown [-].
DECAY_FINAL_FRACTION = 0.5
#: Decay claims: the true centre divergence hdot/h stays within this fraction of |theta*| of theta* [-].
DECAY_RATIO_TOL = 0.25
#: Decay claims: |hdot| at touchdown is at most this fraction of its peak over the descent [-].
DECAY_RESIDUAL_FRACTION = 0.05


@dataclass(frozen=True)
class Claim:
    """One claim's verdict. ``numbers`` maps each deciding quantity to its value (None = not computable)."""

    id: str
    statement: str
    definition: str
    holds: bool
    evidence: str
    numbers: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _all_less(pairs: Sequence[tuple[float | None, float | None]]) -> bool:
    return all(a is not None and b is not None and a < b for a, b in pairs)


def _increasing(values: Sequence[float | None]) -> bool:
    return all(v is not None for v in values) and all(a < b for a, b in itertools.pairwise(values))


def _abs(value: float | None) -> float | None:
    return None if value is None else abs(value)


def _n(value: float | None, spec: str = ".4f") -> str:
    return "n/a" if value is None else format(value, spec)


def _seq(values: Sequence[float | None], spec: str = ".4f") -> str:
    return "/".join(_n(v, spec) for v in values)


def _indi_better(runs: PaperRuns) -> Claim:
    indi = [runs.metric(flat_id(sp, "indi"), "rmse_div") for sp in SETPOINTS_PER_S]
    pid = [runs.metric(flat_id(sp, "pid"), "rmse_div") for sp in SETPOINTS_PER_S]
    return Claim(
        "indi-tracks-better",
        "INDI tracks the divergence setpoint better than PID at every setpoint (Sec. 4, Table 1)",
        "rmse_div(INDI) < rmse_div(PID) on horizontal terrain at each of -0.1, -0.2, -0.3 1/s",
        _all_less(list(zip(indi, pid, strict=True))),
        f"RMSE INDI {_seq(indi)} vs PID {_seq(pid)} 1/s",
        {"rmse_div_indi": indi, "rmse_div_pid": pid},
    )


def _rmse_grows(runs: PaperRuns) -> Claim:
    values = {c: [runs.metric(flat_id(sp, c), "rmse_div") for sp in SETPOINTS_PER_S] for c in CONTROLLERS}
    return Claim(
        "rmse-grows-with-setpoint",
        "The tracking RMSE grows with the setpoint magnitude for both controllers (Sec. 4, Table 1)",
        "rmse_div strictly increasing from -0.1 to -0.2 to -0.3 1/s, for INDI and for PID, horizontal terrain",
        all(_increasing(v) for v in values.values()),
        "; ".join(f"{c.upper()} {_seq(v)} 1/s" for c, v in values.items()),
        {f"rmse_div_{c}": v for c, v in values.items()},
    )


def decay_numbers(runs: PaperRuns, scenario_id: str) -> dict[str, float | None]:
    """For one landing: the largest |hdot/h - theta*|/|theta*| over the final phase and |hdot_td|/max|hdot|.

    h and hdot are the plant's true height of the body centre above the terrain and its rate (terrain-relative,
    so the definition holds on slopes too); hdot at touchdown is vZ - vY tan(alpha) at the contact instant.
    """
    trace = runs.trace(scenario_id)
    none: dict[str, float | None] = {"max_ratio_dev": None, "residual_fraction": None}
    if trace is None or trace.metrics.get("t_touchdown") is None:
        return none
    c, m = trace.columns, trace.metrics
    t, h, hdot = c["t"], c["h"], c["hdot"]
    before = t < float(m["t_touchdown"])
    low = np.flatnonzero(before & (h <= DECAY_FINAL_FRACTION * h[0]))
    if low.size == 0:
        return none
    final = before & (t >= t[low[0]])
    setpoint = float(c["setpoint"][0])
    ratio_dev = float(np.max(np.abs(hdot[final] / h[final] - setpoint)) / abs(setpoint))
    alpha = float(c["alpha"][0])
    hdot_td = float(m["vz_touchdown"]) - float(m["vy_touchdown"]) * math.tan(alpha)
    return {"max_ratio_dev": ratio_dev, "residual_fraction": abs(hdot_td) / float(np.max(np.abs(hdot[before])))}


def _decay_ok(numbers: dict[str, float | None]) -> bool:
    dev, res = numbers["max_ratio_dev"], numbers["residual_fraction"]
    return dev is not None and res is not None and dev <= DECAY_RATIO_TOL and res <= DECAY_RESIDUAL_FRACTION


_DECAY_DEFINITION = (
    f"on every landing, from the first time h <= {DECAY_FINAL_FRACTION:g} h0 until touchdown the true divergence "
    f"hdot/h stays within {DECAY_RATIO_TOL:.0%} of theta* (h and hdot shrink at the same exponential rate), and "
    f"|hdot| at touchdown is at most {DECAY_RESIDUAL_FRACTION:.0%} of its peak (both reach ~0 together)"
)


def _decay_claim(claim_id: str, statement: str, where: str, ids: Sequence[str], labels: Sequence[str],
                 runs: PaperRuns) -> Claim:  # fmt: skip
    per_run = [decay_numbers(runs, sid) for sid in ids]
    evidence = "; ".join(
        f"{label}: max dev {_n(n['max_ratio_dev'], '.0%')}, residual {_n(n['residual_fraction'], '.1%')}"
        for label, n in zip(labels, per_run, strict=True)
    )
    return Claim(
        claim_id,
        statement,
        f"INDI, {where}: {_DECAY_DEFINITION}",
        all(_decay_ok(n) for n in per_run),
        evidence,
        {"runs": dict(zip(ids, per_run, strict=True))},
    )


def _decay_horizontal(runs: PaperRuns) -> Claim:
    return _decay_claim(
        "decay-together-horizontal",
        "Height and vertical speed decay exponentially to zero at the same time (Sec. 4, Fig. 2)",
        "horizontal terrain, setpoints -0.1/-0.2/-0.3 1/s",
        [flat_id(sp, "indi") for sp in SETPOINTS_PER_S],
        [f"{sp:g}" for sp in SETPOINTS_PER_S],
        runs,
    )


def _decay_sloped(runs: PaperRuns) -> Claim:
    return _decay_claim(
        "decay-together-sloped",
        "On every slope the vertical motion decays exponentially until touchdown (Sec. 5, Fig. 3)",
        "slopes 10/20/30 deg at -0.2 1/s with drift compensation",
        [slope_id(a, "indi") for a in SLOPES_DEG],
        [f"{a:g} deg" for a in SLOPES_DEG],
        runs,
    )


def _roll_aligns(runs: PaperRuns) -> Claim:
    ids = [slope_id(a, "indi") for a in SLOPES_DEG]
    err = [runs.metric(sid, "roll_error_touchdown_deg") for sid in ids]
    h_eng = [runs.metric(sid, "h_roll_engaged_m") for sid in ids]
    holds = all(runs.passed(sid, "LND-TD-003") and runs.passed(sid, "LND-ATT-002") for sid in ids)
    return Claim(
        "roll-aligns-near-touchdown",
        "The roll angle aligns with the slope near touchdown, roll control engaging only then (Sec. 5, Fig. 3)",
        "INDI, slopes 10/20/30 deg: requirements LND-TD-003 (|phi - alpha| <= 3 deg at touchdown) and LND-ATT-002 "
        "(roll never engaged above h = 2 m) both hold on every slope",
        holds,
        f"phi_td - alpha {_seq(err, '+.2f')} deg; h at engagement {_seq(h_eng, '.2f')} m",
        {"roll_error_touchdown_deg": err, "h_roll_engaged_m": h_eng},
    )


def _indi_drifts_less(runs: PaperRuns) -> Claim:
    indi = [runs.metric(slope_id(a, "indi"), "y_drift") for a in SLOPES_DEG]
    pid = [runs.metric(slope_id(a, "pid"), "y_drift") for a in SLOPES_DEG]
    return Claim(
        "indi-drifts-less",
        "INDI drifts less from the intended landing site than PID (Sec. 5, Table 2)",
        "|y_drift(INDI)| < |y_drift(PID)| at each slope 10/20/30 deg, both with drift compensation",
        _all_less([(_abs(a), _abs(b)) for a, b in zip(indi, pid, strict=True)]),
        f"drift INDI {_seq(indi, '+.3f')} vs PID {_seq(pid, '+.3f')} m",
        {"y_drift_indi": indi, "y_drift_pid": pid},
    )


def _indi_y2_better(runs: PaperRuns) -> Claim:
    indi = [runs.metric(slope_id(a, "indi"), "rmse_y2") for a in SLOPES_DEG]
    pid = [runs.metric(slope_id(a, "pid"), "rmse_y2") for a in SLOPES_DEG]
    return Claim(
        "indi-regulates-y2-better",
        "INDI's RMSE of y2 regulation is smaller than PID's on every slope (Sec. 5, Table 2)",
        "rmse_y2(INDI) < rmse_y2(PID) at each slope 10/20/30 deg (window: roll engagement to touchdown)",
        _all_less(list(zip(indi, pid, strict=True))),
        f"RMSE y2 INDI {_seq(indi)} vs PID {_seq(pid)} 1/s",
        {"rmse_y2_indi": indi, "rmse_y2_pid": pid},
    )


def _compensation_reduces(runs: PaperRuns) -> Claim:
    on = [runs.metric(slope_id(a, "indi"), "y_drift") for a in SLOPES_DEG]
    off = [runs.metric(slope_id(a, "indi", drift_off=True), "y_drift") for a in SLOPES_DEG]
    return Claim(
        "drift-compensation-reduces-drift",
        "Drift compensation keeps the vehicle near the intended site; without it, it drifts far (Sec. 5, Fig. 4)",
        "INDI: |y_drift| with the paper's compensation < |y_drift| with it off, at each slope 10/20/30 deg",
        _all_less([(_abs(a), _abs(b)) for a, b in zip(on, off, strict=True)]),
        f"drift with {_seq(on, '+.2f')} vs without {_seq(off, '+.1f')} m",
        {"y_drift_compensated": on, "y_drift_off": off},
    )


def _drift_off_grows(runs: PaperRuns) -> Claim:
    off = [runs.metric(slope_id(a, "indi", drift_off=True), "y_drift") for a in SLOPES_DEG]
    return Claim(
        "drift-off-grows-with-slope",
        "Without compensation the drift grows with the slope (Fig. 4 rightmost: about -16/-98/-238 m)",
        "INDI, drift compensation off: |y_drift| strictly increasing from 10 to 20 to 30 deg",
        _increasing([_abs(v) for v in off]),
        f"drift without compensation {_seq(off, '+.1f')} m",
        {"y_drift_off": off},
    )


def _soft_touchdown_sloped(runs: PaperRuns) -> Claim:
    ids = [slope_id(a, "indi") for a in SLOPES_DEG]
    vz = [runs.metric(sid, "vz_touchdown") for sid in ids]
    vy = [runs.metric(sid, "vy_touchdown") for sid in ids]
    holds = all(runs.passed(sid, "LND-TD-001") and runs.passed(sid, "LND-TD-002") for sid in ids)
    return Claim(
        "soft-touchdown-sloped",
        "Alignment in a slow descent phase gives a safe and stable touchdown on the slope (Sec. 5)",
        "INDI with drift compensation, slopes 10/20/30 deg: requirements LND-TD-001 (|vZ| <= 0.5 m/s) and "
        "LND-TD-002 (|vY| <= 0.2 m/s) at touchdown both hold on every slope",
        holds,
        f"vZ td {_seq(vz, '+.2f')} m/s; vY td {_seq(vy, '+.2f')} m/s",
        {"vz_touchdown": vz, "vy_touchdown": vy},
    )


#: Every claim, in the order of the document's claims table.
CLAIMS: tuple[Callable[[PaperRuns], Claim], ...] = (
    _indi_better,
    _rmse_grows,
    _decay_horizontal,
    _decay_sloped,
    _roll_aligns,
    _indi_drifts_less,
    _indi_y2_better,
    _compensation_reduces,
    _drift_off_grows,
    _soft_touchdown_sloped,
)


def evaluate_claims(runs: PaperRuns) -> list[Claim]:
    """Every claim's verdict on these runs."""
    return [claim(runs) for claim in CLAIMS]
