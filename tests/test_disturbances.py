"""Disturbance inputs (issue 24's input signals): the FMU's F_dist_Y, F_dist_Z, M_dist against closed forms, the
signals through control points against hand-computed samples, the runner's and the batch's use of them, an
external plant without them refused, and campaign fields that disperse control points."""

from __future__ import annotations

import math

import numpy as np
import pytest
from contractplant import build_contractplant
from fmpy.fmi1 import FMICallException
from fmu_support import FMI_VERSIONS, fmi_id, open_lander, parameters
from test_lockstep import assert_same_landing

from slopeland.errors import ConfigError
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.campaign.spec import load_campaign
from slopeland.verification.cosim.lockstep import fly_lockstep
from slopeland.verification.cosim.mapping import bind_plant
from slopeland.verification.cosim.plant import get_plant, get_plants
from slopeland.verification.cosim.runner import check_plant_reaches, run_scenario
from slopeland.verification.cosim.scenario import validate_scenario
from slopeland.verification.cosim.signals import InputSignal

H_S = 0.01
M_KG, IXX = 0.7, 0.01


def signal(values, times=None, interpolation="linear"):
    return {"times_s": list(times if times is not None else range(len(values))), "values": list(values),
            "interpolation": interpolation}  # fmt: skip


# ---------------------------------------------------------------- the FMU
@pytest.mark.parametrize("version", FMI_VERSIONS, ids=fmi_id)
def test_constant_disturbances_accelerate_a_free_body_as_newton_says(version):
    # No gravity, no thrust: a constant force or moment gives x = F / (2 m) t^2, which RK4 integrates exactly.
    f_y, f_z, m_x = 0.13, -0.05, 0.002
    with open_lander(version) as lander:
        lander.initialize(parameters(g=0.0, Z0=50.0, u1_max=8.0))
        lander.set(F_dist_Y=f_y, F_dist_Z=f_z, M_dist=m_x)
        rows = lander.trajectory(H_S, 200, ("Y", "Z", "phi", "vY", "vZ", "omega"))
    t = np.arange(201) * H_S
    np.testing.assert_allclose(rows[:, 3], f_y / M_KG * t, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(rows[:, 4], f_z / M_KG * t, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(rows[:, 5], m_x / IXX * t, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(rows[:, 0], f_y / (2 * M_KG) * t**2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(rows[:, 1], 50.0 + f_z / (2 * M_KG) * t**2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(rows[:, 2], m_x / (2 * IXX) * t**2, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("version", FMI_VERSIONS, ids=fmi_id)
def test_the_disturbance_moment_acts_in_the_sense_of_u2_and_the_vertical_force_against_gravity(version):
    with open_lander(version) as lander:  # u2 = -M_dist and F_dist_Z = m g with no thrust: nothing moves
        lander.initialize(parameters(Z0=20.0), u1=0.0, u2=-0.004)
        lander.set(M_dist=0.004, F_dist_Z=M_KG * 3.721)
        rows = lander.trajectory(H_S, 100, ("Z", "phi", "vZ", "omega"))
    np.testing.assert_allclose(rows, np.tile([20.0, 0.0, 0.0, 0.0], (101, 1)), atol=1e-12)


@pytest.mark.parametrize("version", FMI_VERSIONS, ids=fmi_id)
def test_a_non_finite_disturbance_is_refused_naming_it_and_a_reset_clears_them(version):
    with open_lander(version) as lander:
        lander.initialize(parameters())
        with pytest.raises(FMICallException):
            lander.set(F_dist_Z=math.nan)
        assert any("F_dist_Z" in text for _, text in lander.messages)
        lander.set(M_dist=0.01)
        lander.reset()
        assert lander.get("F_dist_Y", "F_dist_Z", "M_dist").tolist() == [0.0, 0.0, 0.0]


# ---------------------------------------------------------------- signals
def test_signals_interpolate_linearly_or_hold_and_keep_their_end_values():
    t = np.array([-1.0, 0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 9.0])
    linear = InputSignal("F_dist_Y", (0.0, 1.0, 2.0), (0.0, 1.0, -3.0))
    held = InputSignal("F_dist_Y", (0.0, 1.0, 2.0), (0.0, 1.0, -3.0), "constant")
    assert linear.sample(t).tolist() == [0.0, 0.0, 0.5, 1.0, -1.0, -3.0, -3.0, -3.0]
    assert held.sample(t).tolist() == [0.0, 0.0, 0.0, 1.0, 1.0, -3.0, -3.0, -3.0]
    late = InputSignal("M_dist", (2.0,), (0.5,), "constant")  # before its first point: its first value
    assert late.sample(np.array([0.0, 2.0, 5.0])).tolist() == [0.5, 0.5, 0.5]


def test_the_disturbance_table_is_the_signal_at_each_step_start():
    s = validate_scenario({"step_s": 0.5, "duration_s": 2.0,
                           "inputs": {"F_dist_Z": signal([0.0, 1.0], [0.0, 1.0]),
                                      "M_dist": signal([0.0, 2.0], [0.0, 0.75], "constant")}})  # fmt: skip
    assert s.disturbance_table.tolist() == [[0.0, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 1.0, 2.0], [0.0, 1.0, 2.0],
                                              [0.0, 1.0, 2.0]]  # fmt: skip
    assert validate_scenario({"inputs": {"F_dist_Y": signal([0.0, 0.0])}}).disturbance_table is None


@pytest.mark.parametrize(
    ("inputs", "message"),
    [
        ({"F_dist_X": signal([1.0])}, r"inputs\.F_dist_X: unknown key"),
        ({"F_dist_Y": {"values": [1.0]}}, r"inputs\.F_dist_Y\.times_s: required"),
        ({"F_dist_Y": signal([1.0, 2.0], [0.0, 0.0])}, r"inputs\.F_dist_Y\.times_s: must be strictly increasing"),
        ({"F_dist_Y": signal([1.0], [-1.0])}, r"inputs\.F_dist_Y\.times_s: must be >= 0"),
        ({"F_dist_Y": {"times_s": [0.0, 1.0], "values": [1.0]}}, r"inputs\.F_dist_Y\.values: needs one value per"),
        ({"M_dist": signal([1.0, math.inf])}, r"inputs\.M_dist\.values\[1\]: must be a finite number"),
        ({"M_dist": signal([1.0], interpolation="cubic")}, r"inputs\.M_dist\.interpolation"),
        ({"M_dist": signal([1.0]) | {"unit": "N"}}, r"inputs\.M_dist\.unit: unknown key"),
    ],
)
def test_bad_signals_are_refused_in_one_line_naming_the_key(inputs, message):
    with pytest.raises(ConfigError, match=message) as err:
        validate_scenario({"inputs": inputs}, "s.toml")
    assert "\n" not in str(err.value) and str(err.value).startswith("s.toml")


# ---------------------------------------------------------------- landings
def test_a_constant_lateral_force_on_flat_ground_gives_the_touchdown_speed_newton_predicts():
    # The paper's INDI never engages roll on flat terrain, and its thrust has no lateral component at phi = 0:
    # the only lateral force is the disturbance, so vY at touchdown is F / m times the touchdown instant.
    f_n = 0.13
    s = validate_scenario({"h0_m": 4.0, "inputs": {"F_dist_Y": signal([f_n], [0.0])}})
    trace = run_scenario(s, get_plant(ensure_fmu(3)))
    m = trace.metrics
    assert m["end_reason"] == "touchdown" and trace.events["roll_engaged"] is None
    assert m["vy_touchdown"] == pytest.approx(f_n / M_KG * m["t_touchdown"], rel=1e-9)
    assert (trace.columns["F_dist_Y"] == f_n).all() and (trace.columns["M_dist"] == 0.0).all()
    undisturbed = run_scenario(validate_scenario({"h0_m": 4.0}), get_plant(ensure_fmu(3)))
    assert "F_dist_Y" not in undisturbed.columns  # (traces without [inputs] keep their columns)


@pytest.mark.parametrize("version", FMI_VERSIONS, ids=fmi_id)
def test_disturbed_landings_fly_the_same_in_a_batch_as_alone(version):
    rng = np.random.default_rng(5)
    scenarios = []
    for i in range(9):
        raw = {"id": f"d{i}", "slope_deg": float(rng.uniform(0, 15)), "h0_m": 4.0, "duration_s": 30.0}
        if i % 3:  # a third fly undisturbed in the same batch (their slots' disturbances are zero)
            raw["inputs"] = {"F_dist_Z": signal(rng.uniform(-0.13, 0.13, 5), [0, 2, 4, 6, 8], "constant"),
                             "M_dist": signal([0.0, float(rng.uniform(-0.004, 0.004))], [0.0, 3.0])}  # fmt: skip
        scenarios.append(validate_scenario(raw))
    fmu = ensure_fmu(version)
    alone = [run_scenario(s, get_plant(fmu)) for s in scenarios]
    batched = fly_lockstep(scenarios, get_plants(fmu, None, 3))  # slots refilled: disturbed after undisturbed
    assert len({a.metrics["t_touchdown"] for a in alone}) == len(alone)  # the disturbances changed the landings
    for b, a in zip(batched, alone, strict=True):
        assert_same_landing(b, a)


def test_a_plant_without_disturbance_inputs_is_refused_only_for_a_non_zero_signal(tmp_path):
    binding = bind_plant(build_contractplant(tmp_path, "values", 2))
    assert binding.disturbances == () and len(binding.input_vrs) == 2
    check_plant_reaches(validate_scenario({"inputs": {"F_dist_Y": signal([0.0])}}), binding)
    with pytest.raises(ConfigError, match=r"has no disturbance input F_dist_Y for \[inputs\.F_dist_Y\]"):
        check_plant_reaches(validate_scenario({"inputs": {"F_dist_Y": signal([0.0, 0.1])}}), binding)


# ---------------------------------------------------------------- campaigns
CAMPAIGN = """
[campaign]
name = "gusts"
samples = 20
seed = 3
[base]
[base.inputs.F_dist_Z]
times_s = [0.0, 5.0, 10.0]
values = [0.0, 0.0, 0.0]
[[dispersion]]
field = "{field}"
kind = "uniform"
low = -0.1
high = 0.1
"""


def test_a_campaign_disperses_a_control_point_of_a_signal(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.format(field="inputs.F_dist_Z.values[1]"))
    spec = load_campaign(path)
    drawn = [spec.scenario(k).inputs["F_dist_Z"].values for k in range(20)]
    assert all(v[0] == 0.0 and v[2] == 0.0 and -0.1 <= v[1] <= 0.1 for v in drawn)
    assert len({v[1] for v in drawn}) == 20
    assert spec.scenario(4).inputs["F_dist_Z"].values[1] == spec.values(4)["inputs.F_dist_Z.values[1]"]


@pytest.mark.parametrize(
    ("field", "message"),
    [
        (
            "inputs.F_dist_Z.values[3]",
            r"field 'inputs\.F_dist_Z\.values\[3\]': the base scenario's "
            r"\[inputs\.F_dist_Z\] has 3 control points",
        ),
        ("inputs.M_dist.values[0]", r"\[inputs\.M_dist\] has no such signal"),
        ("inputs.F_dist_Z.times_s[1]", r"an input signal's control point is 'inputs\.<signal>\.values\[<i>\]'"),
        ("inputs", r"an input signal's control point"),
    ],
)
def test_a_campaign_field_naming_a_missing_control_point_is_refused(tmp_path, field, message):
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.format(field=field))
    with pytest.raises(ConfigError, match=message) as err:
        load_campaign(path)
    assert "\n" not in str(err.value) and str(err.value).startswith(str(path))


@pytest.mark.parametrize("command", ["campaign", "falsify"])
def test_a_spec_dispersing_an_input_the_plant_lacks_is_refused_before_anything_flies(slopeland, tmp_path, command):
    plant = build_contractplant(tmp_path, "values", 2)
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.format(field="inputs.F_dist_Z.values[1]"))
    done = slopeland(command, path, "--plant", plant, "--out", tmp_path / "out")
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "ContractLander.fmu" in lines[0] and "has no disturbance input F_dist_Z" in lines[0]
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------- sensor settings over time
def _flown(raw):
    scenario = validate_scenario({"h0_m": 4.0, "duration_s": 30.0, "seed": 9, **raw})
    return run_scenario(scenario, get_plant(ensure_fmu(3)))


def test_a_constant_sensor_signal_measures_what_the_sensor_setting_measures():
    sensors = {"camera_rate_hz": 30.0, "div_noise_std_per_s": 0.02}
    fixed = _flown({"sensors": {**sensors, "camera_delay_s": 0.047, "dropout_prob": 0.2}})
    signalled = _flown({"sensors": sensors, "inputs": {"camera_delay_s": signal([0.047], [0.0]),
                                                       "dropout_prob": signal([0.2], [0.0])}})  # fmt: skip
    for name in ("meas_div_L", "meas_div_R", "meas_ventral_flow", "Z", "u1"):
        np.testing.assert_array_equal(signalled.columns[name], fixed.columns[name], err_msg=name)


def test_the_camera_delay_and_the_dropout_rate_follow_their_signals():
    # The delay steps from 0 to 0.1 s at t = 2 s: before, each measurement is that step's truth; after, the truth
    # of 10 steps earlier. The loss probability is 0 until 3 s and 0.99 after: frames stop coming.
    trace = _flown({"inputs": {"camera_delay_s": signal([0.0, 0.1], [0.0, 2.0], "constant"),
                               "dropout_prob": signal([0.0, 0.99], [0.0, 3.0], "constant")}})  # fmt: skip
    measured, truth = trace.columns["meas_div_L"], trace.columns["div_L"]
    np.testing.assert_array_equal(measured[:200], truth[:200])
    np.testing.assert_array_equal(measured[200:300], truth[190:290])
    after = np.diff(measured[300:])
    assert len(after) > 100 and (after == 0.0).mean() > 0.95  # (about 1 % of the frames still arrive)


def test_sensor_signals_are_checked_and_set_in_one_place():
    with pytest.raises(ConfigError, match=r"inputs\.dropout_prob\.values\[1\]: must be in \[0, 1\) \(got 1\.0\)"):
        validate_scenario({"inputs": {"dropout_prob": signal([0.0, 1.0])}})
    with pytest.raises(ConfigError, match=r"inputs\.camera_delay_s\.values\[0\]: must be in \[0, 10\]"):
        validate_scenario({"inputs": {"camera_delay_s": signal([-0.01])}})
    with pytest.raises(ConfigError, match=r"inputs\.camera_delay_s: sensors\.camera_delay_s is set too"):
        validate_scenario({"sensors": {"camera_delay_s": 0.01}, "inputs": {"camera_delay_s": signal([0.02])}})


def test_landings_with_sensor_signals_need_no_plant_input(tmp_path):
    varying = validate_scenario({"inputs": {"dropout_prob": signal([0.0, 0.3])}})
    check_plant_reaches(varying, bind_plant(build_contractplant(tmp_path, "values", 2)))


def test_sensor_signals_measure_the_same_in_a_batch_as_alone():
    rng = np.random.default_rng(11)
    scenarios = []
    for i in range(8):
        raw = {"id": f"v{i}", "slope_deg": float(rng.uniform(0, 15)), "h0_m": 4.0, "duration_s": 20.0 + i, "seed": i}
        if i % 4 == 1:  # a varying delay on a noisy 30 Hz camera
            raw |= {
                "sensors": {"camera_rate_hz": 30.0, "div_noise_std_per_s": 0.01},
                "inputs": {"camera_delay_s": signal([0.0, 0.03, 0.012], [0.0, 4.0, 8.0])},
            }
        elif i % 4 == 2:  # a varying frame-loss rate on ideal sensing otherwise
            raw["inputs"] = {"dropout_prob": signal([0.0, 0.5], [0.0, 5.0], "constant")}
        elif i % 4 == 3:  # both, with a constant delay sensor set beside
            raw |= {
                "sensors": {"imu_delay_s": 0.01},
                "inputs": {
                    "camera_delay_s": signal([0.05, 0.0], [2.0, 9.0], "constant"),
                    "dropout_prob": signal([0.1, 0.3]),
                },
            }
        scenarios.append(validate_scenario(raw))  # (and every fourth as the paper senses)
    fmu = ensure_fmu(3)
    alone = [run_scenario(s, get_plant(fmu)) for s in scenarios]
    batched = fly_lockstep(scenarios, get_plants(fmu, None, 3))  # slots refilled across the kinds
    for b, a in zip(batched, alone, strict=True):
        assert_same_landing(b, a)


def test_a_disturbed_landings_plot_draws_its_disturbances_on_right_hand_axes(tmp_path):
    from slopeland.verification.reports.plots import PANELS, ScenarioPlotter

    plant = get_plant(ensure_fmu(3))
    gust = run_scenario(
        validate_scenario(
            {
                "id": "gust",
                "h0_m": 4.0,
                "inputs": {
                    "F_dist_Z": signal([0.0, 0.1, -0.1], [0.0, 3.0, 6.0], "constant"),
                    "M_dist": signal([0.0, 0.002]),
                },
            }
        ),
        plant,
    )
    calm = run_scenario(validate_scenario({"id": "calm", "h0_m": 4.0}), plant)  # fmt: skip
    plotter = ScenarioPlotter()
    plotter.plot(calm, tmp_path / "calm.png")
    assert plotter._inputs is None  # (an undisturbed plot draws what it drew before: no extra axes at all)
    plotter.plot(gust, tmp_path / "gust.png")
    (u1_axis, u1_lines, _), (u2_axis, u2_lines, _) = plotter._inputs
    assert u1_axis.get_visible() and u2_axis.get_visible()
    np.testing.assert_array_equal(u1_lines[0].get_ydata(), gust.columns["F_dist_Z"])
    np.testing.assert_array_equal(u2_lines[0].get_ydata(), gust.columns["M_dist"])
    labels = [text.get_text() for text in plotter._labels]
    assert "F_dist_Z" in labels[8] and "M_dist" in labels[9]
    plotter.plot(calm, tmp_path / "calm-again.png")  # the next undisturbed plot: axes hidden, labels back
    assert not u1_axis.get_visible() and [t.get_text() for t in plotter._labels] == [p.ylabel for p in PANELS]
    assert (tmp_path / "calm.png").read_bytes() == (tmp_path / "calm-again.png").read_bytes()
