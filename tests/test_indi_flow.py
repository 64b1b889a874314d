"""``indi-flow`` (controller/indi_flow.py): ``indi-soft`` on its own height and slope estimates, both oracles off.

The default set's four flow cases (the paper's flat and 10/20/30 deg slopes, ideal sensing) land within every
must, the strict limits and the estimator requirements; and the controller reads no oracle: whatever the height
and slope sources give it, its commands are the same. Its safe envelope: 40 and 45 deg land without an abort,
60 and 75 deg are aborted above 1 m within 20 s and never touched; few-frame slope fits under noise abort nothing.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from slopeland.errors import ConfigError
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import validate_scenario

pytestmark = pytest.mark.xdist_group("default-verify")
"""Beside the session's one ``slopeland verify`` of the default set, which flies the flow cases."""

FLOW_CASES = ("flow-flat", "flow-slope10", "flow-slope20", "flow-slope30")
REALISTIC = {"camera_rate_hz": 30.0, "camera_delay_s": 0.067, "div_noise_std_per_s": 0.05, "div_noise_prop": 0.1,
             "ventral_noise_std_per_s": 0.05, "ventral_noise_prop": 0.1, "imu_phi_noise_std_deg": 0.1,
             "imu_omega_noise_std_dps": 0.5, "height_source": "none", "slope_source": "none"}  # fmt: skip
"""The issue's realistic sensing (30 Hz, 67 ms, 0.05 1/s + 10 % on every flow, IMU noise), both oracles off."""


def test_the_paper_matrix_lands_on_the_flows_alone_within_every_limit(default_verify):
    _, out = default_verify
    scenarios = {s["id"]: s for s in json.loads((out / "results.json").read_text())["scenarios"]}
    for sid in FLOW_CASES:
        verdicts = {v["requirement_id"]: v for v in scenarios[sid]["verdicts"]}
        assert {"EST-H-001", "EST-A-001", "STR-TD-003"} <= set(verdicts), sid  # the estimators' and the strict
        failed = [rid for rid, v in verdicts.items() if not v["passed"]]
        assert failed == [], (sid, failed)
        assert scenarios[sid]["scenario"]["sensors"]["height_source"] == "none"
        assert scenarios[sid]["scenario"]["sensors"]["slope_source"] == "none"


@pytest.mark.parametrize("sources", [{"height_source": "truth", "slope_source": "truth"},
                                     {"height_source": "scaled", "height_scale": 1.5, "slope_source": "assumed",
                                      "slope_assumed_deg": -7.0}])  # fmt: skip
def test_it_reads_no_oracle(sources):
    """The same landing with both oracles off and with them on (true, or biased): the same commands, step by step."""

    def fly(sensors: dict) -> object:
        scenario = {"id": "flow", "slope_deg": 20.0, "controller": {"name": "indi-flow"}, "sensors": sensors}
        return run_scenario(validate_scenario(scenario, "test"), get_plant(ensure_fmu(3)))

    traces = [fly(given) for given in ({"height_source": "none", "slope_source": "none"}, sources)]
    off, on = traces
    assert len(off) == len(on) > 100 and off.metrics["end_reason"] == "touchdown"
    for name in ("u1", "u2", "h_est", "alpha_est"):
        np.testing.assert_array_equal(off.columns[name], on.columns[name], err_msg=name)
    assert not np.array_equal(off.columns["meas_h"], on.columns["meas_h"], equal_nan=True)  # it was given them


@pytest.mark.parametrize("key", ["height_source", "slope_source"])
def test_the_oracle_flown_controllers_still_refuse_to_fly_without_them(key):
    validate_scenario({"controller": {"name": "indi-flow"}, "sensors": {key: "none"}}, "my.toml")  # accepted
    with pytest.raises(ConfigError, match=rf'^my.toml: sensors.{key} = "none": the controller \'indi-soft\''):
        validate_scenario({"controller": {"name": "indi-soft"}, "sensors": {key: "none"}}, "my.toml")


def test_the_envelope_lands_within_it_and_aborts_beyond_it(default_verify):
    """40/45 deg: every must, no abort (LND-ABT-003). 60/75 deg (tagged beyond-envelope): the abort above 1 m
    within 20 s, then a climb by abort_climb_mps x abort_climb_s and a hover; the landing requirements n/a."""
    _, out = default_verify
    scenarios = {s["id"]: s for s in json.loads((out / "results.json").read_text())["scenarios"]}
    for sid in ("flow-slope40", "flow-slope45"):
        verdicts = {v["requirement_id"]: v["passed"] for v in scenarios[sid]["verdicts"]}
        assert verdicts["LND-ABT-003"] and all(verdicts.values()), (sid, verdicts)
        assert scenarios[sid]["metrics"]["end_reason"] == "touchdown"
    for sid in ("flow-steep60-abort", "flow-steep75-abort"):
        s = scenarios[sid]
        verdicts = {v["requirement_id"]: v for v in s["verdicts"]}
        assert {"LND-ABT-001", "LND-ABT-002"} <= set(verdicts) and all(v["passed"] for v in verdicts.values()), sid
        assert not {"LND-TD-001", "LND-ABT-003", "EST-A-001"} & set(verdicts)  # excluded beyond the envelope
        assert s["cells"]["LND-TD-001"] == "n/a"
        assert s["metrics"]["end_reason"] == "abort" and not s["metrics"]["touchdown"]
        assert 0.0 < s["events"]["abort"] < 20.0
        assert verdicts["LND-ABT-002"]["margin"] > 8.0  # from 10 m: the lowest point after the abort 9+ m up


def fly(slope_deg: float, sensors: dict, seed: int = 1, duration_s: float = 120.0, **settings: float) -> object:
    scenario = {"id": "flow", "slope_deg": slope_deg, "seed": seed, "duration_s": duration_s, "sensors": sensors,
                "controller": {"name": "indi-flow", **settings}}  # fmt: skip
    return run_scenario(validate_scenario(scenario, "test"), get_plant(ensure_fmu(3)))


def test_the_abort_climbs_then_hovers_level():
    """Beyond a declared 15 deg envelope, a 20 deg slope: the abort once the slope fit holds abort_min_frames,
    then the climb (abort_climb_mps for abort_climb_s) and a level hover to the time limit."""
    trace = fly(20.0, {"height_source": "none", "slope_source": "none"}, duration_s=12.0, max_slope_deg=15.0,
                abort_climb_mps=0.4, abort_climb_s=3.0)  # fmt: skip
    t, h = trace.t, trace.columns["h"]
    t_abort = trace.events["abort"]
    assert trace.metrics["end_reason"] == "abort" and 0.30 <= t_abort < 0.5  # not before 30 frames at 100 Hz
    i = np.searchsorted(t, t_abort)
    # the law's closed form: first order in vZ (tau = 1/k_vz) from its value at the abort to 0.4 m/s over 3 s,
    # then to 0: h rises by v_ref T + (v0 - v_ref) tau (1 - e^(-T/tau)) + v(T) tau
    tau, v0, v_ref, T = 1.0 / 2.0, trace.columns["vZ"][i], 0.4, 3.0
    v_T = v_ref + (v0 - v_ref) * np.exp(-T / tau)
    rise = v_ref * T + (v0 - v_ref) * tau * (1.0 - np.exp(-T / tau)) + v_T * tau
    assert h[-1] - h[i] == pytest.approx(rise, rel=0.02)
    hover = t > t_abort + 3.0 + 3.0  # after the climb, once the vertical speed settled
    assert np.ptp(h[hover]) < 0.02 and np.abs(trace.columns["phi_deg"][i:]).max() < 0.5


def test_few_frame_slope_fits_under_noise_abort_no_landable_slope():
    """Realistic sensing on flat ground, seeds 1-10: no abort (fits of two or three frames, with a scatter that
    says nothing, aborted six of these ten when the minimum of frames was not there)."""
    for seed in range(1, 11):
        trace = fly(0.0, REALISTIC, seed=seed, duration_s=3.0)  # (an abort comes in the first second or never)
        assert trace.events.get("abort") is None, seed


def test_the_opening_stays_within_the_actuator_limits_from_40_m_at_minus_0_7():
    """h0 40 m at -0.7 1/s: the constant-divergence descent would need 0.7^2 x 40 = 19.6 m/s^2 of deceleration
    (the thrust gives 7.7) and a step from rest a negative thrust. The shaped reference keeps the thrust demand
    within 0..8 N throughout (a LND-ACT-001 margin of at least 0.4 N) and every must holds; indi-soft, on the raw
    setpoint, breaks LND-ACT-001 there."""
    from slopeland.verification.engine import fly_and_check
    from slopeland.verification.monitors.requirements import BUILTIN

    def verdicts(name: str, sensors: dict) -> tuple[object, dict]:
        raw = {"id": "steep-start", "h0_m": 40.0, "setpoint_per_s": -0.7, "slope_deg": 20.0, "sensors": sensors,
               "controller": {"name": name}, "tags": [name]}  # fmt: skip
        trace, found = fly_and_check(validate_scenario(raw, "test"), ensure_fmu(3), None, (BUILTIN,))
        return trace, {v.requirement_id: v for v in found}

    trace, flow = verdicts("indi-flow", {"height_source": "none", "slope_source": "none"})
    assert flow["LND-ACT-001"].margin >= 0.4 and all(v.passed for v in flow.values() if v.severity == "must")
    demand = trace.columns["u1_demand"]
    assert demand.min() >= 0.0 and demand.max() <= 8.0
    c, m = trace.columns, 0.7
    flown = (c["final_phase"] < 0.5) & (c["h_est_sigma"] < 0.05 * c["h_est"])  # descent on the identified height
    steady = -np.sqrt(0.8 * (8.0 / m - 3.721) / c["h_est"][flown])  # where the thrust bound decides: closed form
    ref = c["y1_ref"][flown]
    assert (ref >= -0.7).all() and (ref >= steady - 1e-12).all() and np.isclose(ref, steady).sum() > 50
    _, soft = verdicts("indi-soft", {})
    assert not soft["LND-ACT-001"].passed
