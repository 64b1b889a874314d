"""The co-simulation runner: FMI 2/3 agreement, instance reuse, stop conditions, metrics, trace files, mapping.

The second plant (tests/fixtures/altplant) is an independent implementation of `eq:dynamics` with its own names,
units and integrator and no divergence/contact outputs; flown through its mapping it must land like Lander2D.
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np
import pytest
from altplant import MAPPING, build_altplant

from slopeland.errors import ConfigError, ControllerError, FMUError
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.mapping import bind_plant
from slopeland.verification.cosim.plant import camera_geometry, get_plant
from slopeland.verification.cosim.runner import END_REASONS, controller_for, run_scenario
from slopeland.verification.cosim.scenario import validate_scenario
from slopeland.verification.cosim.trace import Trace
from slopeland.verification.reports.landing import json_metrics

U2_MAX_NM, IXX_KGM2, M_KG, G_MPS2, H_CONTACT_M = 0.2, 0.01, 0.7, 3.721, 0.1  # contract defaults


# ---------------------------------------------------------------- controllers used as "module:Class"
class _Open:
    """Open-loop test controller: constant commands, optionally NaN from step ``nan_from`` on."""

    u1_N, u2_Nm, nan_from = M_KG * G_MPS2, 0.0, None
    signal_names = ("k",)

    def configure(self, settings):
        if settings.keys() - {"setpoint_per_s"}:
            raise ConfigError(f"unknown keys {sorted(settings)}")

    def reset(self, t0_s, measurements):
        self.k = -1

    def step(self, t_s, measurements):
        self.k += 1
        if self.nan_from is not None and self.k >= self.nan_from:
            return math.nan, 0.0
        return self.u1_N, self.u2_Nm

    def signal_values(self):
        return (float(self.k),)


class MaxRoll(_Open):
    """Hover thrust and a roll moment far above saturation: |phi| grows as (u2_max / Ixx) t^2 / 2."""

    u2_Nm = 50.0


class NanAfterFive(_Open):
    nan_from = 5


class NanAtOnce(_Open):
    nan_from = 0


class OverThrust(_Open):
    u1_N = 30.0  # above u1_max = 8 N: the alt plant clips it and warns once


class RaisesAtThree(_Open):
    """A user's controller with a bug: step 3 divides by zero."""

    def step(self, t_s, measurements):
        super().step(t_s, measurements)
        return self.u1_N / (3 - self.k), 0.0


class ReturnsOneNumber(_Open):
    def step(self, t_s, measurements):
        return 1.0


class ReturnsText(_Open):
    def step(self, t_s, measurements):
        return ("1.0", "0.0")


class ShortSignals(_Open):
    signal_names = ("k", "extra")


class SignalNamesNotATuple(_Open):
    signal_names = "k"


class ArrayHover(_Open):
    """_Open with numpy arrays for its commands and signals (accepted: two numbers and one number)."""

    def step(self, t_s, measurements):
        return np.array(super().step(t_s, measurements))

    def signal_values(self):
        return np.array(super().signal_values())


# ---------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def builtin():
    return {v: get_plant(ensure_fmu(v)) for v in (2, 3)}


@pytest.fixture(scope="module")
def alt_fmu(tmp_path_factory) -> Path:
    return build_altplant(tmp_path_factory.mktemp("alt"))


@pytest.fixture(scope="module")
def alt(alt_fmu):
    return get_plant(alt_fmu, MAPPING)


def scenario(**kw):
    return validate_scenario({"id": "t", **kw})


def landing(slope_deg=20.0, controller="indi", **kw):
    return scenario(slope_deg=slope_deg, duration_s=40.0, controller={"name": controller}, **kw)


def assert_same_trace(a: Trace, b: Trace) -> None:
    assert list(a.columns) == list(b.columns)
    for name in a.columns:
        np.testing.assert_array_equal(a.columns[name], b.columns[name], err_msg=name)
    assert a.events == b.events
    assert {k: v for k, v in a.metrics.items() if k != "wall_s"} == {
        k: v for k, v in b.metrics.items() if k != "wall_s"
    }


# ---------------------------------------------------------------- user controllers that fail
@pytest.mark.parametrize(
    ("cls", "message"),
    [
        ("RaisesAtThree", r"step\(\) at t = 0\.03 s raised ZeroDivisionError: float division by zero$"),
        ("ReturnsOneNumber", r"step\(\) at t = 0 s returned 1\.0, expected a tuple \(u1_N, u2_Nm\) of two numbers"),
        ("ReturnsText", r"step\(\) at t = 0 s returned \('1\.0', '0\.0'\), expected a tuple"),
        ("ShortSignals", r"signal_values\(\) at t = 0 s returned 1 values for 2 signal_names \(numbers\)"),
    ],
)
def test_a_failing_user_controller_ends_its_landing_with_one_named_error(builtin, cls, message):
    with pytest.raises(ControllerError, match=rf"^controller 'test_runner:{cls}': {message}"):
        run_scenario(scenario(controller={"name": f"test_runner:{cls}"}), builtin[3])
    assert run_scenario(scenario(duration_s=0.2), builtin[3]).metrics["steps"] == 20  # the plant is fine after


def test_arrays_of_numbers_are_accepted_as_commands_and_signals(builtin):
    plain = run_scenario(scenario(duration_s=0.5, controller={"name": "test_runner:_Open"}), builtin[3])
    arrays = run_scenario(scenario(duration_s=0.5, controller={"name": "test_runner:ArrayHover"}), builtin[3])
    assert_same_trace(plain, arrays)


def test_bad_signal_names_are_bad_input_when_the_controller_is_made():
    with pytest.raises(ConfigError, match=r"signal_names must be a tuple of signal names \(got 'k'\)"):
        controller_for(scenario(controller={"name": "test_runner:SignalNamesNotATuple"}))


# ---------------------------------------------------------------- FMI versions and reuse
def test_fmi2_and_fmi3_builtin_give_identical_traces(builtin):
    sc = landing(20.0)
    assert_same_trace(run_scenario(sc, builtin[2]), run_scenario(sc, builtin[3]))


def test_plant_loaded_once_and_instance_reused_with_identical_runs(builtin):
    plant = builtin[3]
    assert get_plant(ensure_fmu(3)) is plant
    instance = plant._instance
    sc = landing(10.0)
    first = run_scenario(sc, plant)
    failed = run_scenario(scenario(h0_m=0.05), plant)  # foot below the terrain: the FMU rejects the init
    assert failed.metrics["end_reason"] == "fmi_error"
    second = run_scenario(sc, plant)
    assert_same_trace(first, second)
    assert plant._instance is instance


# ---------------------------------------------------------------- stop conditions
def test_time_limit_with_drift_free_time(builtin):
    tr = run_scenario(scenario(duration_s=0.5, step_s=0.01), builtin[3])
    m = tr.metrics
    assert m["end_reason"] == "time_limit" and m["touchdown"] is False
    assert len(tr) == 51 and m["steps"] == 50
    np.testing.assert_array_equal(tr.t, np.arange(51) * 0.01)  # t_k = t0 + k h, not accumulated
    for key in ("t_touchdown", "vz_touchdown", "vy_touchdown", "phi_touchdown_deg", "y_drift", "rmse_div"):
        assert m[key] is None, key
    assert tr.events["touchdown"] is None and tr.events["end"] == pytest.approx(0.5)


def test_envelope_from_a_user_controller_class(builtin):
    tr = run_scenario(scenario(controller={"name": "test_runner:MaxRoll"}), builtin[3])
    assert tr.metrics["end_reason"] == "envelope"
    assert "phi" in tr.metrics["end_detail"]
    # saturated roll moment: phi = (u2_max/Ixx) t^2 / 2 reaches 90 deg at t* = sqrt(pi Ixx / u2_max)
    t_star = math.sqrt(math.pi * IXX_KGM2 / U2_MAX_NM)
    assert tr.t[-1] == pytest.approx(math.ceil(t_star / 0.01) * 0.01)
    phi = tr.columns["phi"]
    np.testing.assert_allclose(phi, 0.5 * U2_MAX_NM / IXX_KGM2 * tr.t**2, rtol=1e-9, atol=1e-12)
    assert abs(phi[-1]) > math.pi / 2 and np.all(np.abs(phi[:-1]) <= math.pi / 2)


@pytest.mark.parametrize(("cls", "rows"), [("NanAfterFive", 6), ("NanAtOnce", 1)], ids=["after-5", "first"])
def test_non_finite_command_ends_the_run_before_the_fmu_sees_it(builtin, cls, rows):
    tr = run_scenario(scenario(controller={"name": f"test_runner:{cls}"}), builtin[3])
    m = tr.metrics
    assert m["end_reason"] == "non_finite", m["end_detail"]
    assert "controller returned" in m["end_detail"]
    assert len(tr) == rows  # every row computed before the stop is kept
    assert np.isnan(tr.columns["u1"][-1]) and np.all(np.isfinite(tr.columns["u1"][:-1]))
    assert np.all(np.isfinite(tr.columns["Z"]))
    json.loads(json_metrics(m), parse_constant=pytest.fail)  # NaN max_u1_N becomes null


def test_non_finite_plant_output_is_not_a_touchdown(tmp_path):
    fmu = build_altplant(tmp_path, nan_from_s=0.25)
    tr = run_scenario(scenario(), get_plant(fmu, MAPPING))
    assert tr.metrics["end_reason"] == "non_finite"
    assert tr.metrics["touchdown"] is False
    assert len(tr) == 26 and np.isnan(tr.columns["Z"][-1]) and np.all(np.isfinite(tr.columns["Z"][:-1]))


def test_fmu_discard_mid_run_is_fmi_error_and_keeps_rows(alt):
    # the alt plant returns Discard when |roll| > 80 deg after a step (before the 90 deg envelope)
    tr = run_scenario(scenario(controller={"name": "test_runner:MaxRoll"}), alt)
    m = tr.metrics
    assert m["end_reason"] == "fmi_error"
    assert "Discard" in m["end_detail"] and "roll_deg" in m["end_detail"]
    t_star = math.sqrt(2 * math.radians(80.0) * IXX_KGM2 / U2_MAX_NM)  # 80 deg on the roll parabola
    k_fail = math.ceil(t_star / 0.01)  # the step ending at k_fail * h is discarded
    assert len(tr) == k_fail and tr.t[-1] == pytest.approx((k_fail - 1) * 0.01)
    assert np.all(np.abs(tr.columns["phi_deg"]) < 80.0)


def test_fmu_rejecting_the_initialisation_is_fmi_error_with_its_own_message(builtin, alt):
    # two FMI 2 FMUs are loaded (Lander2D_fmi2 first, then AltLander): each FMU's log reaches its own instance
    tr = run_scenario(scenario(h0_m=0.05), builtin[2])
    assert tr.metrics["end_reason"] == "fmi_error"
    assert "below the terrain" in tr.metrics["end_detail"]
    assert not any("below the terrain" in x for x in alt.messages())
    assert set(tr.metrics) >= {"end_reason", "steps"} and tr.metrics["touchdown"] is False


def test_fmu_warning_is_logged_and_the_run_goes_on(alt, caplog):
    with caplog.at_level(logging.WARNING, logger="slopeland.fmu"):
        tr = run_scenario(scenario(duration_s=0.2, controller={"name": "test_runner:OverThrust"}), alt)
    assert tr.metrics["end_reason"] == "time_limit"
    assert [r.getMessage() for r in caplog.records if "clipped" in r.getMessage()]
    # clipped thrust: vZ = (u1_max/m - g) t
    np.testing.assert_allclose(tr.columns["vZ"], (8.0 / M_KG - G_MPS2) * tr.t, rtol=1e-12, atol=1e-12)


def test_end_reasons_are_the_documented_set():
    assert END_REASONS == ("touchdown", "time_limit", "abort", "non_finite", "envelope", "fmi_error", "plant_contract")


# ---------------------------------------------------------------- events and metrics
def test_events_and_metrics_agree_with_the_trace_columns(builtin):
    tr = run_scenario(landing(20.0), builtin[3])
    c, m, t = tr.columns, tr.metrics, tr.t
    assert m["end_reason"] == "touchdown" and m["touchdown"] is True
    t_td = m["t_touchdown"]
    assert t[-2] < t_td <= t[-1]
    # the contact state rests where the lower foot touched: exact eq:height geometry gives h_contact
    alpha = math.radians(20.0)
    _, h_L, h_R, *_ = camera_geometry((c["Y"][-1], c["Z"][-1], c["phi"][-1], 0, 0, 0), alpha, 0.15)
    assert min(h_L, h_R) == pytest.approx(H_CONTACT_M, abs=1e-9)
    assert m["vz_touchdown"] == c["vZ"][-1] and m["vy_touchdown"] == c["vY"][-1]
    # terrain frame: the normal speed is the rate of the height above the slope times cos(alpha)
    assert m["v_normal_touchdown"] == pytest.approx(c["hdot"][-1] * math.cos(alpha), abs=1e-12)
    speed = math.hypot(c["vY"][-1], c["vZ"][-1])
    assert math.hypot(m["v_normal_touchdown"], m["v_tangential_touchdown"]) == pytest.approx(speed, rel=1e-12)
    assert m["phi_touchdown_deg"] == pytest.approx(math.degrees(c["phi"][-1]), rel=1e-12)
    assert m["alpha_deg"] == pytest.approx(20.0)
    assert m["roll_error_touchdown_deg"] == pytest.approx(m["phi_touchdown_deg"] - 20.0)
    assert m["y_drift"] == pytest.approx(c["Y"][-1] - c["Y"][0], abs=1e-15)
    assert m["other_foot_gap_m"] == pytest.approx(max(h_L, h_R) - H_CONTACT_M, abs=1e-9)
    # y1, y2 from the measured divergences (eq:output); ideal sensing: measurements are plant truth
    np.testing.assert_array_equal(c["meas_div_L"], c["div_L"])
    y1 = 0.5 * (c["meas_div_R"] + c["meas_div_L"])
    y2 = c["meas_div_R"] - c["meas_div_L"]
    before = t < t_td
    assert m["rmse_div"] == pytest.approx(math.sqrt(np.mean((y1[before] + 0.2) ** 2)), rel=1e-12)
    on = np.flatnonzero(c["roll_engaged"] > 0.5)
    t_roll = t[on[0]]
    assert tr.events["roll_engaged"] == t_roll == m["t_roll_engaged"]
    window = before & (t >= t_roll)
    assert m["rmse_y2"] == pytest.approx(math.sqrt(np.mean(y2[window] ** 2)), rel=1e-12)
    assert m["h_roll_engaged_m"] == pytest.approx(c["h"][on[0]], abs=1e-12)
    assert m["max_abs_phi_deg"] == pytest.approx(np.degrees(np.max(np.abs(c["phi"]))))
    assert (m["max_u1_N"], m["min_u1_N"]) == (np.max(c["u1"]), np.min(c["u1"]))
    assert m["steps"] == len(t) - 1 and m["wall_s"] > 0
    assert tr.events["touchdown"] == t_td and tr.events["end"] == t[-1]
    assert np.all(c["contact"][:-1] == 0) and c["contact"][-1] == 1
    np.testing.assert_array_equal(c["track_error"], c["y1"] - c["setpoint"])


def test_json_metrics_have_null_never_nan(builtin):
    m = run_scenario(scenario(duration_s=0.1), builtin[3]).metrics
    text = json_metrics({**m, "rmse_div": math.nan, "y_drift": math.inf})
    parsed = json.loads(text, parse_constant=pytest.fail)
    assert parsed["rmse_div"] is None and parsed["y_drift"] is None and parsed["vz_touchdown"] is None


def test_trace_round_trips_through_parquet_and_csv(builtin, tmp_path):
    tr = run_scenario(landing(20.0), builtin[3])
    tr.to_parquet(tmp_path / "t.parquet")
    back = Trace.from_parquet(tmp_path / "t.parquet")
    assert_same_trace(tr, back)
    assert back.metrics["wall_s"] == tr.metrics["wall_s"] and back.scenario["id"] == "t"
    tr.to_csv(tmp_path / "t.csv")
    header = (tmp_path / "t.csv").read_text().splitlines()[0].split(",")
    data = np.loadtxt(tmp_path / "t.csv", delimiter=",", skiprows=1)
    assert header == list(tr.columns)
    for i, name in enumerate(header):
        np.testing.assert_array_equal(data[:, i], tr.columns[name], err_msg=name)


def test_sensor_layer_in_the_loop_is_seeded(builtin):
    noisy = {"div_noise_std_per_s": 0.01, "imu_phi_noise_std_deg": 0.1, "camera_rate_hz": 50.0}
    a, b = (run_scenario(landing(10.0, seed=3, sensors=noisy), builtin[3]) for _ in range(2))
    assert_same_trace(a, b)
    c = run_scenario(landing(10.0, seed=4, sensors=noisy), builtin[3])
    assert not np.array_equal(a.columns["meas_div_L"][:50], c.columns["meas_div_L"][:50])
    assert not np.array_equal(a.columns["meas_div_L"], a.columns["div_L"])


# ---------------------------------------------------------------- the independent alt plant through its mapping
@pytest.mark.parametrize("step_s", [0.01, 0.02], ids=["100Hz", "50Hz"])
@pytest.mark.parametrize("controller", ["indi", "pid"])
@pytest.mark.parametrize("slope_deg", [0.0, 20.0], ids=["flat", "slope20"])
def test_alt_plant_lands_like_the_builtin_plant(builtin, alt, slope_deg, controller, step_s):
    sc = landing(slope_deg, controller, step_s=step_s)
    ref, other = run_scenario(sc, builtin[3]), run_scenario(sc, alt)
    r, o = ref.metrics, other.metrics
    assert r["end_reason"] == o["end_reason"] == "touchdown"
    assert abs(o["vz_touchdown"] - r["vz_touchdown"]) < 1e-3
    assert abs(o["vy_touchdown"] - r["vy_touchdown"]) < 1e-3
    assert o["t_touchdown"] == pytest.approx(r["t_touchdown"], abs=1e-3)
    assert o["phi_touchdown_deg"] == pytest.approx(r["phi_touchdown_deg"], abs=0.05)
    # before touchdown both integrators follow the same trajectory
    n = min(len(ref), len(other)) - 1
    for name in ("Y", "Z", "phi", "vZ", "div_L", "div_R"):
        np.testing.assert_allclose(other.columns[name][:n], ref.columns[name][:n], atol=1e-8, err_msg=name)
    # runner-side touchdown: the last row is the state interpolated to the foot's contact instant
    assert min(other.columns["h_L"][-1], other.columns["h_R"][-1]) == pytest.approx(H_CONTACT_M, abs=1e-12)
    assert other.t[-2] < o["t_touchdown"] <= other.t[-1]


def test_alt_plant_receives_scenario_parameters_in_its_units(alt):
    # mass 0.7 kg and g from the contract (the FMU's own defaults are 1 kg and 9.81), phi0 in degrees
    tr = run_scenario(scenario(duration_s=0.3, phi0_deg=12.0, omega0_dps=-30.0, h0_m=7.0), alt)
    c = tr.columns
    assert c["Z"][0] == 7.0 and c["phi"][0] == pytest.approx(math.radians(12.0), rel=1e-15)
    assert c["omega"][0] == pytest.approx(math.radians(-30.0), rel=1e-15)
    geometry = camera_geometry([c[n][5] for n in ("Y", "Z", "phi", "vY", "vZ", "omega")], 0.0, 0.15)
    names = ("h", "h_L", "h_R", "hdot", "hdot_L", "hdot_R", "div_L", "div_R", "ventral_flow")
    assert tuple(c[n][5] for n in names) == geometry  # derived by the runner with the exact eq:height


def test_scenario_parameter_the_mapping_cannot_reach_is_an_error(alt):
    with pytest.raises(ConfigError, match=r"plant AltLander.fmu cannot take plant.tau_u1 \(needs tau_u1\)"):
        run_scenario(scenario(plant={"tau_u1": 0.05}), alt)
    run_scenario(scenario(duration_s=0.05, plant={"b_c": 0.2, "h_contact": 0.2}), alt)  # the runner's own


def _write_map(tmp_path: Path, **changes: str) -> Path:
    lines = []
    for line in MAPPING.read_text().splitlines():
        key = line.split("=")[0].strip()
        if key in changes:
            line = f"{key} = {changes[key]}"
        lines.append(line)
    path = tmp_path / "map.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize(
    ("changes", "problem"),
    [
        ({"Z": '"altitude"'}, r"Z -> 'altitude' is not a variable of the FMU"),
        ({"u1": '"pos_y"'}, r"u1 -> 'pos_y' has causality output, needs input"),
        ({"m": '"thrust_N"'}, r"m -> 'thrust_N' has causality input, needs parameter"),
        ({"vZ": '""'}, r"vZ -> '' is not a variable"),
        ({"Z": '"pos_zz"'}, r"Z -> 'pos_zz' is not a variable of the FMU \(did you mean 'pos_z'\?\)$"),
    ],
    ids=["absent", "output-as-input", "input-as-parameter", "empty-name", "typo"],
)
def test_bad_mapping_is_one_short_line_naming_the_cause(alt_fmu, tmp_path, changes, problem):
    with pytest.raises(FMUError, match=problem) as err:
        bind_plant(alt_fmu, _write_map(tmp_path, **changes))
    text = str(err.value)
    assert "\n" not in text and len(text) <= 300  # the FMU's variables are listed by fmu check, not here


def test_many_mapping_problems_are_one_per_line_and_at_most_ten(alt_fmu, tmp_path):
    names = ("Y", "Z", "phi", "vY", "vZ", "omega", "m", "Ixx", "g", "Y0", "Z0", "phi0")
    with pytest.raises(FMUError) as err:
        bind_plant(alt_fmu, _write_map(tmp_path, **{n: f'"nothing_{i}"' for i, n in enumerate(names)}))
    lines = str(err.value).splitlines()
    assert lines[0].endswith(": 12 problems") and all(line.startswith("  - ") for line in lines[1:11])
    assert lines[11] == f"  ... and 2 more (slopeland fmu check {alt_fmu} --map {tmp_path / 'map.toml'})"
    assert len(lines) == 12 and max(map(len, lines)) <= 300 and len(set(lines)) == len(lines)


def test_missing_required_state_is_named(alt_fmu, tmp_path):
    path = tmp_path / "map.toml"
    path.write_text("\n".join(x for x in MAPPING.read_text().splitlines() if not x.startswith("omega ")))
    with pytest.raises(FMUError, match=r"required contract variables not mapped: omega\b"):
        bind_plant(alt_fmu, path)


def test_alt_fmu_without_mapping_lacks_the_contract(alt_fmu):
    with pytest.raises(FMUError, match=r"required contract variables not mapped: u1, u2, Y, Z, phi, vY, vZ, omega"):
        bind_plant(alt_fmu)


@pytest.mark.parametrize("name", ["indi", "pid", "indi-soft"])
def test_the_resolved_settings_are_every_field_of_the_controllers_config(name):
    import dataclasses

    from slopeland.controller import make_controller
    from slopeland.verification.cosim.runner import controller_settings

    ctrl = make_controller(name, {"setpoint_per_s": -0.3})
    assert controller_settings(ctrl) == dataclasses.asdict(ctrl.config)
    assert controller_settings(ctrl)["setpoint_per_s"] == -0.3
