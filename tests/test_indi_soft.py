"""indi-soft: the final phase's physics against closed forms, the late-frame estimator, and short closed loops."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slopeland.controller import IndiSoftController, Measurements, make_controller
from slopeland.controller.estimator import FlowEstimator
from slopeland.controller.final_phase import (
    RollProfile,
    bang_bang_duration_s,
    plan_touchdown,
    terminal_descent_speed,
)
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.mapping import ROW_INDEX
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import validate_scenario
from slopeland.verification.cosim.sensors import SensorLayer, validate_sensors

G = 3.721
IXX = 0.01
U2_MAX = 0.2


def _plan(alpha_deg: float, **kw):
    args = dict(speed_mps=0.2, g_mps2=G, roll_accel_rad_s2=0.8 * U2_MAX / IXX, build_s=1.0, hold_s=0.06,
                h_contact_m=0.1, b_c_m=0.15, clearance_m=0.02)  # fmt: skip
    args.update(kw)
    return plan_touchdown(math.radians(alpha_deg), **args)


# ---------------------------------------------------------------- roll manoeuvre
@pytest.mark.parametrize("delta_deg", [5.0, 20.0, 30.0, 45.0])
def test_bang_bang_roll_duration_at_the_actuator_limit(delta_deg):
    """Rest to rest by dphi at |u2| = u2_max: t = 2 sqrt(dphi Ixx/u2_max); the profile integrates its own accel."""
    dphi = math.radians(delta_deg)
    expected = 2.0 * math.sqrt(dphi * IXX / U2_MAX)
    roll = RollProfile(0.0, dphi, U2_MAX / IXX)
    assert roll.duration_s == pytest.approx(expected, rel=1e-12)
    assert bang_bang_duration_s(dphi, IXX, U2_MAX) == pytest.approx(expected, rel=1e-12)
    # integrate phi'' = accel(t) from rest independently: it ends at rest at dphi, half way at dphi/2
    n = 20000
    dt = expected / n
    phi = omega = 0.0
    for i in range(n):
        accel = roll.at((i + 0.5) * dt)[2]
        phi += omega * dt + 0.5 * accel * dt * dt
        omega += accel * dt
        assert abs(accel) == pytest.approx(U2_MAX / IXX)  # bang-bang: always at the limit
    assert phi == pytest.approx(dphi, abs=1e-6)
    assert omega == pytest.approx(0.0, abs=1e-6)
    assert roll.at(0.5 * expected)[0] == pytest.approx(0.5 * dphi)
    assert roll.at(0.5 * expected)[1] == pytest.approx(U2_MAX / IXX * 0.5 * expected)  # peak rate a T/2


def test_roll_profile_reaches_the_30_degree_slope_in_the_issues_time():
    """The issue's figure: a roll to 30 deg takes >= 0.32 s at u2_max = 0.2 N.m, Ixx = 0.01 kg.m^2."""
    assert bang_bang_duration_s(math.radians(30.0), IXX, U2_MAX) == pytest.approx(0.3236, abs=1e-4)


# ---------------------------------------------------------------- pre-compensation plan
def _integrate_lateral(plan, v0, n=20000):
    """Independent fine integration of Yddot = -g tan(phi_ref) over the roll then the hold: (v_end, dY)."""
    T = plan.roll.duration_s + plan.hold_s
    dt = T / n
    v, y = v0, 0.0
    for i in range(n):
        t = (i + 0.5) * dt
        phi = plan.roll.at(t)[0] if t < plan.roll.duration_s else plan.alpha_rad
        a = -G * math.tan(phi)
        y += v * dt + 0.5 * a * dt * dt
        v += a * dt
    return v, y


@pytest.mark.parametrize("alpha_deg", [10.0, 20.0, 30.0, -25.0])
def test_precompensation_speed_cancels_the_downhill_push(alpha_deg):
    plan = _plan(alpha_deg)
    alpha = math.radians(alpha_deg)
    v_end, dy = _integrate_lateral(plan, plan.v_start_mps)
    assert abs(plan.v_start_mps) > 0.05 * abs(math.tan(alpha))  # a real uphill speed is built
    assert math.copysign(1.0, plan.v_start_mps) == math.copysign(1.0, alpha)  # uphill
    assert v_end == pytest.approx(0.0, abs=2e-4)  # lateral speed 0 at contact
    assert dy == pytest.approx(-plan.y_start_m, abs=2e-4)  # touchdown on the start point
    # the build is a constant acceleration a_b = v_s/T_b at the tilt -atan(a_b/g) the roll starts from
    assert plan.build_accel_mps2 == pytest.approx(plan.v_start_mps / plan.build_s)
    assert plan.roll.phi0_rad == pytest.approx(-math.atan(plan.build_accel_mps2 / G), abs=1e-6)
    y0, v0, a0 = plan.lateral_reference(plan.build_s)
    y1, v1, a1 = plan.lateral_reference(0.0)
    assert (v0, a0) == (0.0, 0.0) and v1 == pytest.approx(plan.v_start_mps) and a1 == plan.build_accel_mps2
    assert y1 - y0 == pytest.approx(0.5 * plan.build_accel_mps2 * plan.build_s**2)  # Y = Y0 + a tau^2/2
    # body height at the roll start: contact height + descent + uphill closure (h = Z - Y tan(alpha))
    T = plan.roll.duration_s + plan.hold_s
    assert plan.h_start_m == pytest.approx(0.1 + 0.2 * T + math.tan(alpha) * dy, abs=1e-4)


def test_build_speed_is_the_roll_push_plus_g_tan_alpha_times_the_hold():
    """v_s = int_roll g tan(phi_ref) dt + g tan(alpha) hold: the roll's push by independent quadrature."""
    for hold in (0.06, 0.16):
        plan = _plan(30.0, hold_s=hold, clearance_m=0.0)
        assert plan.hold_s == pytest.approx(hold)
        T_r, n = plan.roll.duration_s, 20000
        roll_push = sum(G * math.tan(plan.roll.at((i + 0.5) * T_r / n)[0]) for i in range(n)) * T_r / n
        hold_push = G * math.tan(plan.alpha_rad) * hold
        assert plan.v_start_mps == pytest.approx(roll_push + hold_push, abs=2e-4)
        assert hold_push > 0.1 * plan.v_start_mps


def test_level_ground_plan_has_no_manoeuvre():
    plan = _plan(0.0)
    assert plan.v_start_mps == 0.0 and plan.y_start_m == 0.0 and plan.roll.duration_s == 0.0
    assert plan.h_start_m == pytest.approx(0.1 + 0.2 * plan.hold_s)


def test_terminal_law_on_plan_asks_for_the_planned_speed():
    """At the roll start, on plan, the terminal law's speed is the final-phase speed v_f."""
    plan = _plan(30.0)
    rest = {"g_mps2": G, "height_to_go_m": plan.h_start_m - 0.1, "hold_s": plan.hold_s, "t_min_s": 0.05}
    v = terminal_descent_speed(plan.roll, 0.0, plan.v_start_mps, **rest)
    assert v == pytest.approx(0.2, rel=0.02)
    # short of uphill speed: contact must come sooner, so it asks for a faster descent
    assert terminal_descent_speed(plan.roll, 0.0, 0.8 * plan.v_start_mps, **rest) > 0.21


# ---------------------------------------------------------------- estimator
def _frames(est, a_true, u1_N, delay_s, *, t_end=6.0, dt=0.01, rate_hz=30.0, h0=5.0, v0=-0.4):
    """Feed a vertical motion h = h0 + v0 t + a t^2/2 seen by 30 Hz frames delayed by delay_s; return errors."""
    m = Measurements()
    h = lambda t: h0 + v0 * t + 0.5 * a_true * t * t  # noqa: E731
    v = lambda t: v0 + a_true * t  # noqa: E731
    m.h, m.alpha, m.phi, m.omega = h(0.0), 0.0, 0.0, 0.0
    m.div_L = m.div_R = v(0.0) / h(0.0)
    m.frame_time_s, m.new_frame = 0.0, True
    est.reset(0.0, m)
    errs = []
    frame = 0
    for k in range(1, int(t_end / dt) + 1):
        t = k * dt
        m.h = h(t)
        new = math.floor(t * rate_hz + 1e-9) != frame
        if new:
            frame = math.floor(t * rate_hz + 1e-9)
            t_f = max(0.0, t - delay_s)
            m.div_L = m.div_R = v(t_f) / h(t_f)
            m.frame_time_s = t_f
        m.new_frame = new
        est.update(t, m, u1_N)
        errs.append(est.v_h_mps - v(t))
    return np.array(errs)


def _estimator():
    return FlowEstimator(0.7, G, 0.15, div_noise_per_s=0.07, flow_noise_prop=0.1, ventral_noise_per_s=0.07,
                         accel_psd=0.02, bias_psd=0.05)  # fmt: skip


def test_estimator_compensates_the_frame_delay_with_a_known_input():
    """Model acceleration known (thrust m (g + a)): the estimate at the control instant is v(t), not v(t - delay)."""
    a = 0.3
    errs = _frames(_estimator(), a, 0.7 * (G + a), delay_s=0.1)
    assert np.max(np.abs(errs)) < 1e-9
    lag_error = a * 0.1  # what reading the delayed frame as current would cost
    assert lag_error > 0.01


def test_estimator_learns_an_unknown_acceleration_as_bias():
    """Model says hover (thrust m g) but the body accelerates at a: the bias converges to a, the estimate to v(t)."""
    a = 0.3
    est = _estimator()
    errs = _frames(est, a, 0.7 * G, delay_s=0.1, t_end=10.0)
    assert est.bias_h_mps2 == pytest.approx(a, abs=0.01)
    assert np.max(np.abs(errs[-100:])) < 0.005
    assert np.max(np.abs(errs[:30])) > 0.005  # it did have something to learn


def test_sensor_layer_stamps_frames_with_their_capture_time():
    s = validate_sensors({"camera_rate_hz": 30.0, "camera_delay_s": 0.067})
    layer = SensorLayer(s, 0.01, 200, seed=1)
    m = Measurements()
    row = np.zeros(len(ROW_INDEX))
    row[ROW_INDEX["div_L"]] = row[ROW_INDEX["div_R"]] = 0.1
    row[ROW_INDEX["h"]] = 5.0
    stamps = []
    for k in range(200):
        layer.measure(k, row, m)
        stamps.append((m.new_frame, m.frame_time_s))
    new = [k for k, (flag, _) in enumerate(stamps) if flag]
    assert len(new) == 60  # 30 Hz over 2 s
    for k in new[3:]:
        assert stamps[k][1] == pytest.approx(k * 0.01 - 0.067)
    for k in range(1, 200):  # held between frames
        if not stamps[k][0]:
            assert stamps[k][1] == stamps[k - 1][1]


# ---------------------------------------------------------------- closed loop through the runner
@pytest.fixture(scope="module")
def plant():
    return get_plant(ensure_fmu(3))


def _fly(plant, **kw):
    sc = validate_scenario({"id": "soft", "duration_s": 30.0, "controller": {"name": "indi-soft"}, **kw})
    return run_scenario(sc, plant)


def test_closed_loop_strict_limits_on_a_30_degree_slope(plant):
    tr = _fly(plant, slope_deg=30.0, h0_m=2.5)
    mt, c = tr.metrics, tr.columns
    assert mt["end_reason"] == "touchdown"
    assert abs(mt["vz_touchdown"]) <= 0.3
    assert abs(mt["vy_touchdown"]) <= 0.15
    assert abs(mt["roll_error_touchdown_deg"]) <= 2.0
    assert abs(mt["y_drift"]) <= 0.2
    assert mt["other_foot_gap_m"] <= 0.05
    t_fp = tr.events["final_phase"]
    assert t_fp is not None and np.interp(t_fp, c["t"], c["h"]) <= 2.0
    assert tr.events["roll_engaged"] > t_fp
    assert np.max(np.abs(c["u2_demand_Nm"])) <= 0.2 + 1e-12  # bang-bang at the limit, never beyond
    assert np.all(np.abs(c["phi_deg"]) <= 40.0)


def test_closed_loop_realistic_sensing_with_a_biased_height_oracle(plant):
    sensors = {"camera_rate_hz": 30.0, "camera_delay_s": 0.1, "div_noise_std_per_s": 0.1, "div_noise_prop": 0.1,
               "ventral_noise_std_per_s": 0.1, "height_source": "scaled", "height_scale": 0.9}  # fmt: skip
    tr = _fly(plant, slope_deg=20.0, h0_m=3.0, sensors=sensors, seed=3)
    mt = tr.metrics
    assert mt["end_reason"] == "touchdown"
    assert abs(mt["vz_touchdown"]) <= 0.5 and abs(mt["vy_touchdown"]) <= 0.2
    assert abs(mt["roll_error_touchdown_deg"]) <= 3.0 and abs(mt["y_drift"]) <= 0.5


def test_declared_events_and_roll_moment_limit_in_the_law():
    ctrl = make_controller("indi-soft", {})
    assert isinstance(ctrl, IndiSoftController)
    assert "final_phase" in ctrl.event_names and "final_phase" in ctrl.signal_names
    assert "roll_engaged" in ctrl.signal_names


# ---------------------------------------------------------------- the API additions leave indi and pid untouched
def test_indi_and_pid_default_scenarios_ignore_the_frame_stamps(plant, monkeypatch):
    """Bit-identical metrics whatever the new Measurements fields say: every indi/pid scenario of the default set
    flies once as is and once with ``frame_time_s`` and ``new_frame`` scrambled after the sensor layer."""
    from slopeland.verification.cosim import runner
    from slopeland.verification.cosim.scenario import load_scenario_set
    from slopeland.verification.engine import default_scenarios_path

    def scrambled(*args, **kwargs):
        sensing = make_sensing(*args, **kwargs)

        class Scrambled:
            def measure(self, k, row, m):
                sensing.measure(k, row, m)
                m.frame_time_s, m.new_frame = -1e9 * (k + 1), not m.new_frame

        return Scrambled()

    make_sensing = runner.make_sensing
    scenarios = [s for s in load_scenario_set(default_scenarios_path()) if s.controller_name in ("indi", "pid")]
    assert len(scenarios) == 16
    plain = {s.id: run_scenario(s, plant).metrics for s in scenarios}
    monkeypatch.setattr(runner, "make_sensing", scrambled)
    for s in scenarios:
        other = run_scenario(s, plant).metrics
        assert {k: v for k, v in other.items() if k != "wall_s"} == {
            k: v for k, v in plain[s.id].items() if k != "wall_s"
        }, s.id


SOFT_COUNTERPARTS = {
    "soft-flat-sp0.1": "paper-flat-sp0.1-indi",
    "soft-flat-sp0.2": "paper-flat-sp0.2-indi",
    "soft-flat-sp0.3": "paper-flat-sp0.3-indi",
    "soft-slope10": "paper-slope10-indi",
    "soft-slope20": "paper-slope20-indi",
    "soft-slope30": "paper-slope30-indi",
    "soft-sense-noise-slope20": "sense-noise-slope20-indi",
    "soft-sense-delay-slope20": "sense-delay-slope20-indi",
    "soft-sense-noise-delay-flat": "sense-noise-delay-flat-indi",
}


def test_soft_scenarios_are_their_indi_counterparts_with_the_other_controller():
    from slopeland.verification.cosim.scenario import load_scenario_set
    from slopeland.verification.engine import default_scenarios_path
    from slopeland.verification.monitors.requirements import BUILTIN, applicable, load_requirements

    by_id = {s.id: s for s in load_scenario_set(default_scenarios_path())}
    soft_ids = [sid for sid in by_id if sid.startswith("soft-")]
    assert soft_ids == list(SOFT_COUNTERPARTS)  # appended after the existing ones, in this order
    flow_ids = [sid for sid in by_id if sid.startswith("flow-")]  # (appended after them: test_indi_flow.py)
    assert list(by_id).index(soft_ids[0]) == len(by_id) - len(soft_ids) - len(flow_ids)
    requirements = load_requirements(BUILTIN)
    for soft_id, indi_id in SOFT_COUNTERPARTS.items():
        soft, indi = by_id[soft_id], by_id[indi_id]
        assert soft.tags == tuple("indi-soft" if t == "indi" else t for t in indi.tags)
        assert soft.controller_name == "indi-soft" and indi.controller_name == "indi"
        keys = ("setpoint_per_s", "slope_deg", "h0_m", "step_s", "duration_s", "seed", "sensors", "plant", "limits")
        assert [getattr(soft, k) for k in keys] == [getattr(indi, k) for k in keys], soft_id
        assert [r.id for r in requirements if applicable(r, soft.tags)] == [
            r.id for r in requirements if applicable(r, indi.tags)
        ]
