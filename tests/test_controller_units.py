"""Controller building blocks against closed forms and independent implementations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slopeland.controller.actuator import FirstOrderLag
from slopeland.controller.base import Measurements
from slopeland.controller.filters import Butterworth2, FiniteDifference
from slopeland.controller.outputs import effectiveness, outputs, thrust_factor
from slopeland.controller.pid import IncrementalPid
from slopeland.controller.touchdown import Engagement, allocate_thrust, attitude_hold_Nm


def test_outputs_eq_output():
    y1, y2, y3 = outputs(Measurements(div_L=-0.3, div_R=-0.1, ventral_flow=0.05))
    assert (y1, y2, y3) == pytest.approx((-0.2, 0.2, 0.05))


def test_thrust_factor_paper_vs_exact_at_30_deg():
    a = math.radians(30.0)
    assert thrust_factor(False, a, a) == pytest.approx(1.0 + a * math.tan(a))  # 1.302
    assert thrust_factor(False, a, a) == pytest.approx(1.302, abs=1e-3)
    assert thrust_factor(True, a, a) == pytest.approx(1.0 / math.cos(a))  # 1.155
    assert thrust_factor(True, 0.0, 0.0) == thrust_factor(False, 0.0, 0.0) == 1.0


def test_effectiveness_closed_forms():
    phi, alpha, h, m, ixx, b = 0.2, 0.3, 2.0, 0.7, 0.01, 0.15
    g1, g2, g3 = effectiveness(False, phi, alpha, h, m_kg=m, Ixx_kgm2=ixx, b_c_m=b)
    assert g1 == pytest.approx((1 + phi * math.tan(alpha)) / (m * h))
    assert g2 == pytest.approx(2 * b / (ixx * h))
    assert g3 == pytest.approx(-math.sin(phi) / (m * h))
    e1, e2, _ = effectiveness(True, phi, alpha, h, m_kg=m, Ixx_kgm2=ixx, b_c_m=b)
    c = math.cos(phi - alpha) / math.cos(alpha)
    assert (e1, e2) == pytest.approx((c / (m * h), 2 * b * c / (ixx * h)))


def test_finite_difference():
    fd = FiniteDifference()
    fd.reset(1.0)
    assert fd.update(1.0, 0.0) == (1.0, 0.0)
    assert fd.update(1.5, 0.01) == pytest.approx((1.5, 50.0))


def test_butterworth2_matches_scipy_bilinear_and_tracks_a_ramp_slope():
    from scipy import signal  # (2.3 s to import: here, not in every xdist worker's collection)

    fc, dt = 5.0, 0.01
    w = 2 * math.pi * fc
    a = np.array([[0.0, 1.0], [-w * w, -math.sqrt(2) * w]])
    sys_d = signal.cont2discrete((a, np.array([[0.0], [w * w]]), np.eye(2), np.zeros((2, 1))), dt, "bilinear")
    ad, bd, cd, dd, _ = sys_d
    rng = np.random.default_rng(1)
    x = np.cumsum(rng.normal(size=200))
    filt = Butterworth2(fc)
    filt.reset(x[0])
    state = np.array([x[0], 0.0])  # scipy's bilinear form: s_k = Ad s_{k-1} + Bd u_{k-1}, y_k = C s_k + D u_k
    xi_prev = np.array([x[0], 0.0])
    for k in range(1, len(x)):
        ours = filt.update(float(x[k]), dt)
        xi = ad @ xi_prev + bd[:, 0] * x[k - 1]
        state = cd @ xi + dd[:, 0] * x[k]
        xi_prev = xi
        assert ours == pytest.approx(tuple(state), rel=1e-9, abs=1e-9)
    ramp = Butterworth2(fc)
    ramp.reset(0.0)
    for k in range(1, 300):
        value, rate = ramp.update(0.3 * k * dt, dt)
    assert rate == pytest.approx(0.3, rel=1e-6)
    assert value == pytest.approx(0.3 * (299 * dt - math.sqrt(2) / w), abs=1e-6)  # ramp lag 2 zeta / w


def test_first_order_lag_closed_form():
    lag = FirstOrderLag(0.02)
    lag.reset(1.0)
    assert lag.advance(3.0, 0.01) == pytest.approx(3.0 - 2.0 * math.exp(-0.5))
    ideal = FirstOrderLag(0.0)
    assert ideal.advance(3.0, 0.01) == 3.0


def test_engagement_latches_and_drift_is_guarded():
    eng = Engagement(0.02, drift_enabled=True, min_abs_sin_phi=0.05)
    eng.update(0.019, 0.3)
    assert not eng.roll and not eng.drift
    eng.update(-0.021, 0.0)
    assert eng.roll and not eng.drift  # sin(0) = 0 < guard
    eng.update(0.0, math.asin(0.049))
    assert eng.roll and not eng.drift
    eng.update(0.0, -math.asin(0.051))
    assert eng.roll and eng.drift
    eng.reset()
    assert not eng.roll and not eng.drift
    off = Engagement(0.02, drift_enabled=False, min_abs_sin_phi=0.05)
    off.update(0.5, 0.5)
    assert off.roll and not off.drift


def test_allocation_paper_adds_increments_and_wls_minimises_both_objectives():
    du1, g1, e3, g3 = 0.4, 1.0 / 7.0, 0.03, -math.sin(0.3) / 7.0
    total, drift = allocate_thrust("paper", du1, g1, e3, g3, 1.0)
    assert drift == pytest.approx(e3 / g3) and total == pytest.approx(du1 + e3 / g3)
    total, drift = allocate_thrust("wls", du1, g1, e3, g3, 2.0)
    candidates = np.linspace(-5.0, 5.0, 200001)
    cost = (g1 * candidates - g1 * du1) ** 2 + 2.0 * (g3 * candidates - e3) ** 2
    assert total == pytest.approx(candidates[np.argmin(cost)], abs=1e-3)
    assert drift == pytest.approx(total - du1)
    total, drift = allocate_thrust("wls", du1, g1, e3, 0.0, 1.0)  # no singularity at sin(phi) = 0
    assert (total, drift) == pytest.approx((du1, 0.0))


def test_attitude_hold_law():
    assert attitude_hold_Nm(0.1, 0.3, 16.0, 8.0, 0.01) == pytest.approx(-0.01 * (16.0 * 0.1 + 8.0 * 0.3))


def test_incremental_pid_equals_positional_pid():
    kp, ki, kd, dt = 2.0, 0.5, 0.1, 0.01
    pid = IncrementalPid(kp, ki, kd)
    rng = np.random.default_rng(2)
    e, e_dot = rng.normal(size=50), rng.normal(size=50)
    u = sum(pid.increment(e[0], e_dot[0], 0.0))
    integral = 0.0
    for k in range(1, 50):
        u += sum(pid.increment(e[k], e_dot[k], dt))
        integral += e[k] * dt
        assert u == pytest.approx(kp * e[k] + ki * integral + kd * e_dot[k])
