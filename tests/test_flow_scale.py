"""The flow-only height and slope estimates (controller/flow_scale.py) against closed forms and the plant's own
camera geometry: a free fall given g, a constant-divergence descent with a model error, a hover (no scale), the
scale invariance of the divergence, and the slope inverted from a real landing's divergences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from slopeland.controller.flow_scale import HeightScale, SlopeFit, slope_terms
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import validate_scenario

G_MPS2, STEP_S = 9.81, 0.01


def fly(estimator: HeightScale, y1, mean_accel, steps: int) -> HeightScale:
    """Feed ``steps`` frames: y1(t) and the model's velocity change to t (``mean_accel``: over each period)."""
    estimator.reset(0.0, y1(0.0))
    dv = 0.0
    for k in range(1, steps + 1):
        dv += mean_accel(k * STEP_S) * STEP_S
        estimator.update(k * STEP_S, y1(k * STEP_S), dv)
    return estimator


def free_fall(h0_m: float, g_mps2: float = G_MPS2):
    """Exact divergence of a free fall from rest at h0: y1 = hdot/h = -g t / (h0 - g t^2 / 2)."""
    return lambda t: -g_mps2 * t / (h0_m - 0.5 * g_mps2 * t * t)


def test_a_free_fall_given_g_gives_the_height():
    est = fly(HeightScale(estimate_bias=False), free_fall(20.0), lambda t: -G_MPS2, 150)
    t = 150 * STEP_S
    assert est.h0_m == pytest.approx(20.0, rel=2e-5)  # (the divergence's integral by trapezoids)
    assert est.h_m == pytest.approx(20.0 - 0.5 * G_MPS2 * t * t, rel=2e-5)
    assert est.sigma_h_m < 1e-3


def test_the_divergence_alone_fixes_only_height_over_acceleration():
    """Scale invariance: the same divergences under twice the acceleration are twice the height (g / h0 is what
    the cameras see), and with the model error unknown a free fall from rest identifies nothing."""
    y1 = free_fall(20.0)
    once = fly(HeightScale(estimate_bias=False), y1, lambda t: -G_MPS2, 150)
    twice = fly(HeightScale(estimate_bias=False), y1, lambda t: -2 * G_MPS2, 150)
    assert twice.h0_m == pytest.approx(2 * once.h0_m, rel=1e-12)
    unknown = fly(HeightScale(estimate_bias=True), y1, lambda t: -G_MPS2, 150)
    assert math.isnan(unknown.h0_m) and unknown.sigma_h_m == math.inf  # h0 and b trade off exactly


@pytest.mark.parametrize("bias_mps2", [0.0, 0.98, -1.5])
def test_a_constant_divergence_descent_gives_the_height_and_the_model_error(bias_mps2):
    """h = h0 exp(theta t): the true acceleration theta^2 h, the model's short of it by ``bias_mps2`` (a 10 %
    mass error near hover is about 0.98 m/s^2); both come out."""
    theta, h0 = -0.3, 20.0

    def mean_true_accel(t: float) -> float:  # over the period ending at t
        return theta * h0 * (math.exp(theta * t) - math.exp(theta * (t - STEP_S))) / STEP_S

    est = fly(HeightScale(), lambda t: theta, lambda t: mean_true_accel(t) - bias_mps2, 400)
    assert est.h0_m == pytest.approx(h0, rel=1e-9) and est.b_mps2 == pytest.approx(bias_mps2, abs=1e-9)
    assert est.h_m == pytest.approx(h0 * math.exp(theta * 4.0), rel=1e-9)


def test_a_hover_never_identifies_the_scale():
    est = fly(HeightScale(), lambda t: 0.0, lambda t: 0.0, 300)
    assert math.isnan(est.h_m) and est.sigma_h_m == math.inf


@pytest.fixture(scope="module")
def sloped_landing():
    scenario = validate_scenario({"id": "slope", "slope_deg": 20.0, "h0_m": 8.0, "setpoint_per_s": -0.3}, "test")
    return run_scenario(scenario, get_plant(ensure_fmu(3)))


def slope_from_flow(*args: float) -> float:
    """The slope one instant shows (NaN where unobservable)."""
    numerator, denominator = slope_terms(*args)
    return math.atan(numerator / denominator) if denominator != 0.0 else math.nan


def test_the_slope_inverts_the_plants_camera_geometry(sloped_landing):
    """At every row before touchdown (roll and roll rate included), the plant's divergences at its true height
    give its slope: the plant's C geometry and the estimator's inversion are two implementations."""
    c = sloped_landing.columns
    rows = slice(0, len(sloped_landing) - 1)
    y1, y2 = 0.5 * (c["div_R"] + c["div_L"]), c["div_R"] - c["div_L"]
    descending = np.abs(y1[rows]) > 1e-3
    b_c = sloped_landing.scenario["plant_parameters_flown"]["b_c"]["value"]
    alpha = [slope_from_flow(h, a, b, p, w, b_c) for h, a, b, p, w in
             zip(c["h"][rows], y1[rows], y2[rows], c["phi"][rows], c["omega"][rows], strict=True)]  # fmt: skip
    assert np.abs(c["phi"][rows]).max() > math.radians(10)  # the roll manoeuvre is among the rows
    np.testing.assert_allclose(np.array(alpha)[descending], math.radians(20.0), rtol=0, atol=1e-9)


def test_a_height_error_is_the_same_error_in_the_slopes_tangent():
    h, alpha, b_c, y1 = 3.0, math.radians(25.0), 0.15, -0.3
    y2 = 2.0 * b_c * y1 * math.tan(alpha) / h  # level vehicle, no roll rate
    assert slope_from_flow(h, y1, y2, 0.0, 0.0, b_c) == pytest.approx(alpha, abs=1e-12)
    assert math.tan(slope_from_flow(1.1 * h, y1, y2, 0.0, 0.0, b_c)) == pytest.approx(1.1 * math.tan(alpha))
    assert math.isnan(slope_from_flow(h, 0.0, y2, 0.0, 0.0, b_c))  # no descent, no roll rate: unobservable


def test_the_slope_fit_of_a_landing_is_its_slope(sloped_landing):
    """Every row before touchdown (the roll included) in one fit at the true height: the slope, with a scatter of
    nothing; at a height 10 % high, the tangent 10 % steep (level rows only)."""
    c = sloped_landing.columns
    b_c = sloped_landing.scenario["plant_parameters_flown"]["b_c"]["value"]
    exact, high = SlopeFit(b_c), SlopeFit(b_c)
    for k in range(len(sloped_landing) - 1):
        y1, y2 = 0.5 * (c["div_R"][k] + c["div_L"][k]), c["div_R"][k] - c["div_L"][k]
        exact.update(c["h"][k], y1, y2, c["phi"][k], c["omega"][k])
        if abs(c["phi"][k]) < 1e-9 and abs(c["omega"][k]) < 1e-9:
            high.update(1.1 * c["h"][k], y1, y2, 0.0, 0.0)
    assert exact.alpha_rad == pytest.approx(math.radians(20.0), abs=1e-9) and exact.sigma_rad < 1e-9
    assert math.tan(high.alpha_rad) == pytest.approx(1.1 * math.tan(math.radians(20.0)), rel=1e-6)
