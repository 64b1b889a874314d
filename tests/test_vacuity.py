"""Every built-in requirement can fail: a real landing (built-in plant, real runner and monitors) violates it.

A check that cannot fail on any trace is a defect (LND-ACT-001/002 once checked the already clipped command and
could not). For each requirement of ``requirements/landing.toml`` one scenario below flies a landing whose
trace violates it, and the test asserts FAIL with a margin or reason that shows why (and so for
``requirements/estimation.toml``, ``envelope.toml`` and ``strict.toml``); a requirement added to a file without
a case here fails :func:`test_every_builtin_requirement_has_a_violating_landing`.
"""

from __future__ import annotations

from functools import cache

import pytest

from slopeland.controller import IndiController
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.scenario import validate_scenario
from slopeland.verification.engine import fly_and_check
from slopeland.verification.monitors.requirements import BUILTIN, load_requirements

SLOPE20 = {"slope_deg": 20.0}  # the paper's literal drift compensation cuts thrust: a hard, tracking-poor landing
NO_ROLL = {"slope_deg": 20.0, "controller": {"name": "indi", "epsilon_y_per_s": 10.0}}  # roll never engages
DELAYED = {"slope_deg": 20.0, "duration_s": 40.0, "sensors": {"camera_rate_hz": 30.0, "camera_delay_s": 0.067}}
NOISY = {"seed": 2, "sensors": {"div_noise_std_per_s": 0.05}}  # raw |y2| engagement under noise: the vehicle flips
FLOW = {"slope_deg": 20.0, "tags": ["indi-flow"], "controller": {"name": "indi-flow"}}  # both oracles off:
ORACLES_OFF = {"height_source": "none", "slope_source": "none"}  # the estimator requirements apply
#: requirement id -> (scenario keys, why the landing violates it)
CASES: dict[str, tuple[dict, str]] = {
    "LND-TRK-001": (SLOPE20, "the thrust cut of the drift law drags y1 far from the setpoint"),
    "LND-TRK-002": (SLOPE20, "the true divergence leaves the band when thrust is cut"),
    "LND-TD-001": (SLOPE20, "touchdown at about 1.6 m/s"),
    "LND-TD-002": (SLOPE20, "sliding down the slope at touchdown"),
    "LND-TD-003": (NO_ROLL, "level attitude on a 20 deg slope"),
    "LND-TD-004": (NO_ROLL, "the uphill foot 2 b_c tan(20 deg) above the terrain"),
    "LND-TD-005": ({"setpoint_per_s": -0.03, "duration_s": 200.0}, "ln(h0 / h_td) / 0.03 = 150 s of descent"),
    "LND-DRF-001": ({"slope_deg": 20.0, "controller": {"name": "indi", "drift_compensation": "off"}}, "slides ~37 m"),
    "LND-ACT-001": (DELAYED, "67 ms of delay: a limit cycle with thrust demands beyond the range"),
    "LND-ACT-002": (NOISY, "noise-driven roll demands beyond 0.21 N.m"),
    "LND-ATT-001": ({"phi0_deg": 15.0}, "starts 15 deg off a flat terrain"),
    "LND-ATT-002": (NOISY, "noise on y2 engages roll at the top of the descent"),
    "LND-FP-001": ({"controller": {"name": "test_vacuity:EarlyFinalPhase"}}, "declares its final phase at 10 m"),
    "EST-H-001": (
        {**FLOW, "plant": {"m": 0.9}, "sensors": ORACLES_OFF},
        "a 29 % mass error: the model error varies with the thrust, not the constant the fit takes",
    ),
    "EST-A-001": (
        {
            **FLOW,
            "sensors": {"camera_rate_hz": 30.0, "div_noise_std_per_s": 0.05, "div_noise_prop": 0.1, **ORACLES_OFF},
        },
        "divergence noise drowns the slope's share of y2",
    ),
    "LND-ABT-001": (
        {
            **FLOW,
            "slope_deg": 60.0,
            "tags": ["indi-flow", "beyond-envelope"],
            "sensors": ORACLES_OFF,
            "controller": {"name": "indi-flow", "max_slope_deg": 85.0},
        },
        "an envelope declared wider than the vehicle's: it attempts the 60 deg slope instead of aborting",
    ),
    "LND-ABT-002": (
        {"tags": ["beyond-envelope"], "controller": {"name": "test_vacuity:AbortAndLand"}},
        "raises its abort from the first step and lands all the same",
    ),
    "LND-ABT-003": (
        {**FLOW, "sensors": ORACLES_OFF, "controller": {"name": "indi-flow", "max_slope_deg": 10.0}},
        "an envelope declared narrower than the terrain: it aborts the 20 deg slope",
    ),
    "STR-TD-001": (SLOPE20, "touchdown at about 1.6 m/s"),
    "STR-TD-002": (SLOPE20, "sliding down the slope at touchdown"),
    "STR-TD-003": (NO_ROLL, "level attitude on a 20 deg slope"),
    "STR-DRF-001": ({"slope_deg": 20.0, "controller": {"name": "indi", "drift_compensation": "off"}}, "slides ~37 m"),
}


class _FlagFromTheStart(IndiController):
    """The paper's INDI with one more 0/1 signal, :attr:`flag`, an event raised from the first step."""

    flag = ""

    def __init__(self) -> None:
        super().__init__()
        self.signal_names = (*self.signal_names, self.flag)
        self.event_names = ("roll_engaged", "drift_engaged", self.flag)

    def signal_values(self) -> tuple[float, ...]:
        return (*super().signal_values(), 1.0)


class EarlyFinalPhase(_FlagFromTheStart):
    """Declares its final phase from the first step (excusing itself from tracking)."""

    flag = "final_phase"


class AbortAndLand(_FlagFromTheStart):
    """Raises an abort from the first step and lands all the same."""

    flag = "abort"


@cache
def verdicts(case: str) -> dict:
    keys, _ = CASES[case]
    scenario = validate_scenario({"id": case.lower(), "duration_s": 60.0, **keys}, f"vacuity case {case}")
    trace, found = fly_and_check(scenario, ensure_fmu(3), None, (BUILTIN,))
    return {v.requirement_id: v for v in found} | {"_trace": trace}


def test_every_builtin_requirement_has_a_violating_landing() -> None:
    assert sorted(r.id for r in load_requirements(BUILTIN)) == sorted(CASES)


@pytest.mark.parametrize("requirement_id", list(CASES))
def test_requirement_fails_on_a_landing_that_violates_it(requirement_id: str) -> None:
    verdict = verdicts(requirement_id)[requirement_id]
    assert not verdict.passed, f"{requirement_id} passed ({verdict.reason}) where {CASES[requirement_id][1]}"
    assert not verdict.unverifiable
    assert verdict.margin is None or verdict.margin < 0.0


def test_actuator_checks_read_the_demand_not_the_clipped_command() -> None:
    """The clipped command stays within its limits; the demand the controller made does not."""
    trace = verdicts("LND-ACT-002")["_trace"]
    assert abs(trace.columns["u2"]).max() <= 0.2 + 1e-12
    assert abs(trace.columns["u2_demand_Nm"]).max() > 0.21
