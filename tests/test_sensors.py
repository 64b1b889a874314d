"""Sensor layer: seeded determinism, noise/bias statistics in closed form, delay, decimation, dropouts, identity."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slopeland.controller.base import Measurements
from slopeland.errors import ConfigError
from slopeland.verification.cosim.mapping import ROW_INDEX
from slopeland.verification.cosim.sensor_batch import SensorBatch
from slopeland.verification.cosim.sensors import is_ideal, make_sensing, validate_sensors

DT_S = 0.01
N = 40_000  # samples for the statistics; standard error of a std estimate ~ 1 / sqrt(2 N) = 0.35 %


BATCH_PREFIX = 1500
"""Steps of each run also flown through the batched layer (the same draws: the batch draws every step up front;
numpy on one landing costs about 15x the scalar layer per step, so not all 40,000)."""
FIELDS = ("div_L", "div_R", "ventral_flow", "phi", "omega", "h", "alpha", "frame_time_s", "new_frame")


def truth_rows(truth, n):
    """Contract rows (n x outputs), as the plant delivers them, from per-step truth arrays (name -> array)."""
    rows = np.zeros((n, len(ROW_INDEX)))
    for name in ("div_L", "div_R", "ventral_flow", "phi", "omega"):
        rows[:, ROW_INDEX[name]] = truth.get(name, np.zeros(n))
    rows[:, ROW_INDEX["h"]] = truth.get("h", np.ones(n))
    return rows


def run_one(settings, rows, seed, step_s, alpha_rad):
    """Each step's measurements of the one-landing layer (make_sensing: ideal or SensorLayer): name -> array."""
    n = len(rows)
    layer = make_sensing(settings, step_s, n - 1, seed, alpha_rad)
    out = {k: np.empty(n, dtype=bool if k == "new_frame" else float) for k in FIELDS}
    m = Measurements()
    for k in range(n):
        layer.measure(k, rows[k], m)
        for name in out:
            out[name][k] = getattr(m, name)
    return out


def run_layer(settings, truth, seed=0, step_s=DT_S):
    """Feed per-step truth arrays (dict of name -> array) through the sensor layer; return measured arrays. The
    batched layer at K = 1 is flown beside it and must measure the same, bit for bit (so every closed form below
    holds for both)."""
    n = len(truth["div_L"])
    settings, rows, alpha = validate_sensors(settings), truth_rows(truth, n), truth.get("alpha", 0.1)
    out = run_one(settings, rows, seed, step_s, alpha)
    batch = SensorBatch([settings], step_s, [n - 1], [seed], [alpha])
    prefix = min(n, BATCH_PREFIX)
    measured = {name: np.empty_like(out[name][:prefix]) for name in FIELDS}
    for k in range(prefix):
        m = batch.measure(k, rows[k : k + 1])
        for name in FIELDS:
            measured[name][k] = getattr(m, name)[0]
    for name in FIELDS:
        np.testing.assert_array_equal(measured[name], out[name][:prefix], err_msg=f"{name}: batched != one landing")
    return out


def constant(value, n=N):
    return {name: np.full(n, value) for name in ("div_L", "div_R", "ventral_flow", "phi", "omega")}


def ramp(n=200, slope=1.0):
    x = slope * np.arange(n) * DT_S
    return {"div_L": x, "div_R": 2 * x, "ventral_flow": -x, "phi": 0.5 * x, "omega": 3 * x}


def test_off_by_default_is_identity():
    assert is_ideal(validate_sensors({}))
    assert not is_ideal(validate_sensors({"div_bias_per_s": 0.01}))
    rng = np.random.default_rng(1)
    truth = {k: rng.normal(size=500) for k in ("div_L", "div_R", "ventral_flow", "phi", "omega")}
    truth["h"] = rng.uniform(0.5, 10.0, 500)
    out = run_layer({}, truth)
    for name in ("div_L", "div_R", "ventral_flow", "phi", "omega", "h"):
        np.testing.assert_array_equal(out[name], truth[name], err_msg=name)
    assert np.all(out["alpha"] == 0.1)


def test_same_seed_same_measurements_other_seed_different():
    settings = {"div_noise_std_per_s": 0.05, "div_noise_prop": 0.1, "imu_omega_noise_std_dps": 1.0,
                "dropout_prob": 0.2, "camera_rate_hz": 30.0}  # fmt: skip
    truth = constant(0.3, 2000)
    a, b, c = run_layer(settings, truth, 7), run_layer(settings, truth, 7), run_layer(settings, truth, 8)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name])
    assert not np.array_equal(a["div_L"], c["div_L"]) and not np.array_equal(a["omega"], c["omega"])


@pytest.mark.parametrize(
    ("key", "channels", "std"),
    [
        ("div_noise_std_per_s", ("div_L", "div_R"), 0.03),
        ("ventral_noise_std_per_s", ("ventral_flow",), 0.02),
        ("imu_phi_noise_std_deg", ("phi",), math.radians(0.5)),
        ("imu_omega_noise_std_dps", ("omega",), math.radians(2.0)),
    ],
    ids=["div", "ventral", "imu-phi", "imu-omega"],
)
def test_additive_noise_has_the_set_std_and_zero_mean(key, channels, std):
    value = {"imu_phi_noise_std_deg": 0.5, "imu_omega_noise_std_dps": 2.0}.get(key, std)
    out = run_layer({key: value}, constant(0.25))
    for name in channels:
        e = out[name] - 0.25
        assert np.std(e) == pytest.approx(std, rel=4 / math.sqrt(2 * N))
        assert abs(np.mean(e)) < 4 * std / math.sqrt(N)
    others = {"div_L", "div_R", "ventral_flow", "phi", "omega"} - set(channels)
    for name in others:
        np.testing.assert_array_equal(out[name], 0.25)


def test_left_and_right_noise_are_independent():
    out = run_layer({"div_noise_std_per_s": 0.1}, constant(0.0))
    r = np.corrcoef(out["div_L"], out["div_R"])[0, 1]
    assert abs(r) < 4 / math.sqrt(N)


def test_proportional_noise_scales_with_the_value():
    out = run_layer({"div_noise_prop": 0.1, "ventral_noise_prop": 0.2}, constant(-0.4))
    assert np.std(out["div_L"]) == pytest.approx(0.1 * 0.4, rel=4 / math.sqrt(2 * N))
    assert np.std(out["ventral_flow"]) == pytest.approx(0.2 * 0.4, rel=4 / math.sqrt(2 * N))
    assert np.mean(out["div_R"]) == pytest.approx(-0.4, abs=4 * 0.04 / math.sqrt(N))
    zero = run_layer({"div_noise_prop": 0.1}, constant(0.0, 100))
    np.testing.assert_array_equal(zero["div_L"], 0.0)  # proportional: no noise on a zero value


def test_biases_are_constant_offsets_in_their_units():
    settings = {"div_bias_per_s": 0.02, "ventral_bias_per_s": -0.01, "imu_phi_bias_deg": 2.0,
                "imu_omega_bias_dps": -3.0}  # fmt: skip
    out = run_layer(settings, constant(0.1, 50))
    np.testing.assert_allclose(out["div_L"], 0.12, rtol=1e-15)
    np.testing.assert_allclose(out["div_R"], 0.12, rtol=1e-15)
    np.testing.assert_allclose(out["ventral_flow"], 0.09, rtol=1e-15)
    np.testing.assert_allclose(out["phi"], 0.1 + math.radians(2.0), rtol=1e-15)
    np.testing.assert_allclose(out["omega"], 0.1 - math.radians(3.0), rtol=1e-15)


@pytest.mark.parametrize("delay_s", [0.03, 0.025, 0.0037], ids=["whole", "half-sample", "fraction"])
def test_pure_delay_shifts_a_ramp_by_the_delay(delay_s):
    truth = ramp()
    out = run_layer({"camera_delay_s": delay_s, "imu_delay_s": delay_s}, truth)
    t = np.arange(200) * DT_S
    late = t >= delay_s + DT_S  # before the delay has elapsed the first sample is held
    for name, slope in (("div_L", 1), ("div_R", 2), ("ventral_flow", -1), ("phi", 0.5), ("omega", 3)):
        # linear interpolation between samples is exact on a ramp: output = truth(t - delay)
        np.testing.assert_allclose(out[name][late], slope * (t[late] - delay_s), atol=1e-12, err_msg=name)
        np.testing.assert_array_equal(out[name][t < delay_s], truth[name][0])


def test_decimation_holds_the_last_frame_between_frames():
    truth = ramp(300)
    out = run_layer({"camera_rate_hz": 20.0}, truth)  # a frame every 5 control steps
    k = np.arange(300)
    frame_k = 5 * (k // 5)
    np.testing.assert_allclose(out["div_L"], truth["div_L"][frame_k], rtol=1e-15)
    np.testing.assert_allclose(out["ventral_flow"], truth["ventral_flow"][frame_k], rtol=1e-15)
    np.testing.assert_array_equal(out["phi"], truth["phi"])  # the IMU runs at the control rate


def test_non_integer_frame_ratio_uses_frame_times():
    truth = ramp(300)
    out = run_layer({"camera_rate_hz": 30.0}, truth)  # frame j at t = j / 30 s, taken at the next control step
    j = np.floor(np.arange(300) * DT_S * 30.0 + 1e-9)
    k_frame = np.ceil(j / (30.0 * DT_S) - 1e-9).astype(int)
    np.testing.assert_allclose(out["div_R"], truth["div_R"][k_frame], rtol=1e-15)
    assert len(np.unique(out["div_R"])) == j[-1] + 1


def test_dropouts_hold_the_previous_frame_at_the_set_rate():
    n = 20_000
    truth = {"div_L": np.arange(n, dtype=float), "div_R": np.zeros(n), "ventral_flow": np.zeros(n),
             "phi": np.zeros(n), "omega": np.zeros(n)}  # fmt: skip
    out = run_layer({"dropout_prob": 0.3}, truth)["div_L"]
    fresh = out == truth["div_L"]
    held = ~fresh
    # every held value is the last fresh frame
    last_fresh = np.maximum.accumulate(np.where(fresh, np.arange(n), 0))
    np.testing.assert_array_equal(out, truth["div_L"][last_fresh])
    assert fresh[0]  # the first frame is never dropped
    assert held.mean() == pytest.approx(0.3, abs=4 * math.sqrt(0.3 * 0.7 / n))


def test_height_and_slope_sources():
    truth = constant(0.0, 10)
    truth["h"] = np.linspace(1, 10, 10)
    out = run_layer({"height_source": "scaled", "height_scale": 1.2, "slope_source": "assumed",
                     "slope_assumed_deg": 15.0}, truth)  # fmt: skip
    np.testing.assert_allclose(out["h"], 1.2 * truth["h"], rtol=1e-15)
    np.testing.assert_array_equal(out["alpha"], math.radians(15.0))
    default = run_layer({"height_scale": 1.2}, truth)  # scale without the "scaled" source: truth
    np.testing.assert_array_equal(default["h"], truth["h"])


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"div_noise": 0.1}, r"sensors\.div_noise: unknown key \(allowed: .*div_noise_std_per_s"),
        ({"div_noise_std_per_s": -0.1}, r"sensors\.div_noise_std_per_s: must be >= 0 \(got -0\.1\)"),
        ({"camera_delay_s": "x"}, r"sensors\.camera_delay_s: must be a finite number"),
        ({"dropout_prob": 1.0}, r"sensors\.dropout_prob: must be in \[0, 1\)"),
        ({"height_scale": 0.0}, r"sensors\.height_scale: must be > 0"),
        ({"slope_assumed_deg": 89.0}, r"sensors\.slope_assumed_deg: must satisfy \|slope\| < 89"),
        ({"height_source": "lidar"}, r"sensors\.height_source: must be one of truth, scaled"),
        ({"imu_phi_noise_std_deg": math.inf}, r"sensors\.imu_phi_noise_std_deg: must be a finite number"),
    ],
    ids=["unknown", "negative", "type", "dropout", "height-scale", "slope", "choice", "inf"],
)
def test_bad_sensor_settings_are_named(table, match):
    with pytest.raises(ConfigError, match=match):
        validate_sensors(table, "s.toml")
    with pytest.raises(ConfigError, match=r"^s\.toml: sensors\."):
        validate_sensors(table, "s.toml")


SLOT_CASES = [
    ({}, 3, 120, 0.2),
    ({"div_noise_std_per_s": 0.05, "div_noise_prop": 0.1, "camera_rate_hz": 30.0, "dropout_prob": 0.2}, 1, 150, 0.0),
    ({"camera_delay_s": 0.035, "imu_delay_s": 0.02, "ventral_noise_std_per_s": 0.02, "ventral_bias_per_s": -0.01,
      "imu_phi_noise_std_deg": 0.5, "imu_omega_bias_dps": 0.3}, 7, 90, 0.3),
    ({"height_source": "scaled", "height_scale": 1.1, "slope_source": "assumed", "slope_assumed_deg": -4.0,
      "div_bias_per_s": 0.02, "camera_rate_hz": 17.0, "camera_delay_s": 0.05}, 7, 150, 0.1),
    ({"height_noise_std_m": 0.02, "height_delay_s": 0.015, "height_rate_hz": 20.0, "camera_rate_hz": 30.0}, 11, 110,
     0.05),
]  # fmt: skip
"""(settings, seed, steps, slope [rad]) of landings measured in one batch: ideal sensing, noise and dropouts,
delays, oracle scale and assumed slope, the height oracle's own noise, delay and rate."""


def test_slots_refilled_at_their_own_steps_measure_each_landing_as_it_measures_alone():
    """Two slots fly the five landings one after another, each slot counting its own landing's steps: a landing
    put in a slot mid-batch (other delays, noise, rates) measures bit for bit what it measures alone."""
    rng = np.random.default_rng(8)
    n_max = max(steps for *_, steps, _ in SLOT_CASES) + 1
    truth = rng.normal(size=(len(SLOT_CASES), n_max, len(ROW_INDEX)))
    truth[:, :, ROW_INDEX["h"]] = rng.uniform(0.5, 10.0, (len(SLOT_CASES), n_max))
    settings = [validate_sensors(c[0]) for c in SLOT_CASES]
    steps = [c[2] for c in SLOT_CASES]
    batch = SensorBatch(settings, DT_S, steps, [c[1] for c in SLOT_CASES], [c[3] for c in SLOT_CASES], slots=2)
    alone = [run_one(x, truth[i, : c[2] + 1], c[1], DT_S, c[3])
             for i, (x, c) in enumerate(zip(settings, SLOT_CASES, strict=True))]  # fmt: skip
    held, k, queue, checked = [0, 1], np.zeros(2, dtype=np.int64), [2, 3, 4], 0
    while any(j is not None for j in held):
        m = batch.measure(k.copy(), np.stack([truth[j or 0, k[i]] for i, j in enumerate(held)]))
        for i, j in enumerate(held):
            if j is not None:
                for name in FIELDS:
                    assert getattr(m, name)[i] == alone[j][name][k[i]], (j, name, int(k[i]))
                checked += 1
        k += 1
        for i, j in enumerate(held):
            if j is not None and k[i] > steps[j]:  # its last step measured: the next landing takes the slot
                held[i] = queue.pop(0) if queue else None
                k[i] = 0
                if held[i] is not None:
                    batch.load(i, held[i])
    assert checked == sum(s + 1 for s in steps)


def test_a_batch_measures_each_landing_as_it_measures_alone():
    """K landings with their own settings, seeds, step counts and slopes in one batch (ideal sensing among them)."""
    cases = SLOT_CASES
    rng = np.random.default_rng(5)
    n_max = max(steps for *_, steps, _ in cases) + 1
    truth = rng.normal(size=(len(cases), n_max, len(ROW_INDEX)))
    truth[:, :, ROW_INDEX["h"]] = rng.uniform(0.5, 10.0, (len(cases), n_max))
    settings = [validate_sensors(c[0]) for c in cases]
    batch = SensorBatch(settings, DT_S, [c[2] for c in cases], [c[1] for c in cases], [c[3] for c in cases])
    alone = [
        run_one(x, truth[i, : c[2] + 1], c[1], DT_S, c[3]) for i, (x, c) in enumerate(zip(settings, cases, strict=True))
    ]
    for k in range(n_max):
        m = batch.measure(k, truth[:, k])
        for i, (_, _, steps, _) in enumerate(cases):
            if k <= steps:  # a landing's steps end with it (the batch's rows after that are not its own)
                for name in FIELDS:
                    assert getattr(m, name)[i] == alone[i][name][k], (i, name, k)


@pytest.mark.parametrize("key", ["height_source", "slope_source"])
def test_an_oracle_switched_off_measures_nan_and_the_other_channels_are_unchanged(key):
    rng = np.random.default_rng(3)
    truth = {k: rng.normal(size=300) for k in ("div_L", "div_R", "ventral_flow", "phi", "omega")}
    truth["h"] = rng.uniform(0.5, 10.0, 300)
    settings = {"div_noise_std_per_s": 0.02, "camera_rate_hz": 30.0}
    on, off = run_layer(settings, truth), run_layer({**settings, key: "none"}, truth)  # both layers, bit for bit
    switched = "h" if key == "height_source" else "alpha"
    assert np.isnan(off[switched]).all() and np.isfinite(on[switched]).all()
    for name in ("div_L", "div_R", "ventral_flow", "phi", "omega", "h", "alpha"):
        if name != switched:
            np.testing.assert_array_equal(off[name], on[name], err_msg=name)


@pytest.mark.parametrize("controller", ["indi", "pid", "indi-soft"])
@pytest.mark.parametrize("key", ["height_source", "slope_source"])
def test_a_built_in_controller_without_an_oracle_it_needs_is_refused_in_one_line(controller, key):
    from slopeland.verification.cosim.scenario import validate_scenario

    with pytest.raises(
        ConfigError, match=rf'^my.toml: sensors.{key} = "none": the controller \'{controller}\' needs it'
    ):
        validate_scenario({"controller": {"name": controller}, "sensors": {key: "none"}}, "my.toml")


def test_a_users_controller_flies_without_the_oracles_and_reports_say_so(tmp_path):
    from slopeland.verification.cosim.scenario import validate_scenario

    (tmp_path / "blind.py").write_text("from slopeland.controller import IndiController as Blind\n")
    scenario = validate_scenario({"controller": {"name": "blind:Blind"}, "controller_dir": str(tmp_path),
                                  "sensors": {"height_source": "none", "slope_source": "none"}}, "my.toml")  # fmt: skip
    assert scenario.oracle_summary() == "height source: none; slope source: none"


def test_height_noise_has_its_std_and_its_own_stream():
    truth = constant(0.25)
    truth["h"] = np.full(N, 4.0)
    noisy_cameras = {"div_noise_std_per_s": 0.03, "imu_phi_noise_std_deg": 0.5, "dropout_prob": 0.1}
    plain = run_layer(noisy_cameras, truth, seed=7)
    out = run_layer({**noisy_cameras, "height_noise_std_m": 0.05}, truth, seed=7)
    e = out["h"] - 4.0
    assert np.std(e) == pytest.approx(0.05, rel=4 / math.sqrt(2 * N))
    assert abs(np.mean(e)) < 4 * 0.05 / math.sqrt(N)
    for name in ("div_L", "div_R", "ventral_flow", "phi", "omega", "frame_time_s", "new_frame"):
        np.testing.assert_array_equal(out[name], plain[name], err_msg=name)  # the other draws did not shift


def test_height_delay_and_rate_delay_and_hold_the_height_source():
    n = 300
    h = 5.0 - np.arange(n) * DT_S  # a descent at 1 m/s
    truth = {**ramp(n), "h": h}
    out = run_layer({"height_delay_s": 0.05, "height_source": "scaled", "height_scale": 1.1}, truth)
    t = np.arange(n) * DT_S
    np.testing.assert_allclose(out["h"][t >= 0.05], 1.1 * (5.0 - (t[t >= 0.05] - 0.05)), rtol=1e-12)
    np.testing.assert_array_equal(out["h"][t < 0.05], 1.1 * h[0])
    held = run_layer({"height_rate_hz": 10.0}, truth)  # a sample every 10 control steps
    k = np.arange(n)
    np.testing.assert_array_equal(held["h"], h[10 * (k // 10)])
    np.testing.assert_array_equal(held["div_L"], truth["div_L"])  # the cameras at the control rate still
