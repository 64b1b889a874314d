"""Physics of the Lander2D FMUs (FMI 3.0 and FMI 2.0) against closed forms and independent integrations.

Every expected value is computed here from the paper's equations (see fmu_support), never from a
captured FMU output. Tolerances:
- EXACT: RK4 integrates polynomials of degree <= 4 exactly, so constant-acceleration motion is exact up to
  round-off; over ~10^3 steps of states ~10 that is ~1e-12, checked with 1e-10.
- Non-polynomial motion is compared with scipy's DOP853 (rtol = atol = 1e-12) or with RK4 written out here.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmu_support import (
    CONTACT_OUTPUTS,
    FMI_VERSIONS,
    REAL_OUTPUTS,
    STATE_OUTPUTS,
    ballistic_contact,
    constant_acceleration,
    fmi_id,
    initial_state,
    lander_rhs,
    observations,
    open_lander,
    parameters,
)

EXACT = 1e-10
DEG = math.pi / 180.0
#: The contract's touchdown accuracy: time [s], velocity [m/s] and position [m] of the located instant.
CONTACT_TOL = 1e-6


@pytest.fixture(params=FMI_VERSIONS, ids=fmi_id)
def version(request) -> int:
    return request.param


def times(h: float, n: int) -> np.ndarray:
    return np.arange(n + 1) * h


# ---- constant thrust: closed-form quadratics -------------------------------------------------------------

# (u1 command, u1 the vehicle feels (saturated to [0, u1_max = 8 N]), phi0, vY0, vZ0)
CONSTANT_THRUST = {
    "free-fall": (0.0, 0.0, 0.0, 0.0, 0.0),
    "free-fall-moving": (0.0, 0.0, 0.0, 0.4, -0.5),
    "tilted-right": (5.0, 5.0, 0.2, 0.3, -0.5),
    "tilted-left": (6.0, 6.0, -0.35, -0.2, 0.1),
    "saturated-high": (20.0, 8.0, 0.1, 0.0, 0.0),
    "saturated-negative": (-3.0, 0.0, 0.3, 0.0, 0.0),
}


@pytest.mark.parametrize("case", CONSTANT_THRUST.values(), ids=CONSTANT_THRUST)
def test_constant_thrust_follows_the_closed_form_quadratics(version, case):
    u1, u1_felt, phi0, vY0, vZ0 = case
    p = parameters(phi0=phi0, vY0=vY0, vZ0=vZ0, Y0=-0.5, Z0=10.0, alpha=0.0)
    aY = -(u1_felt / p["m"]) * math.sin(phi0)
    aZ = (u1_felt / p["m"]) * math.cos(phi0) - p["g"]
    h, n = 0.01, 150
    with open_lander(version) as lander:
        lander.initialize(p, u1=u1)
        traj = lander.trajectory(h, n, ("Y", "Z", "vY", "vZ", "phi", "omega", "u1_applied"))
    np.testing.assert_allclose(traj[:, :4], constant_acceleration(p, aY, aZ, times(h, n)), rtol=0, atol=EXACT)
    np.testing.assert_array_equal(traj[:, 4:], np.tile([phi0, 0.0, u1_felt], (n + 1, 1)))


def test_hover_keeps_the_state_constant(version):
    p = parameters(Y0=1.0, Z0=5.0, phi0=0.0, vY0=0.0, vZ0=0.0, omega0=0.0)
    with open_lander(version) as lander:
        lander.initialize(p, u1=p["m"] * p["g"])
        traj = lander.trajectory(0.01, 200)
    np.testing.assert_allclose(traj, np.tile([1.0, 5.0, 0.0, 0.0, 0.0, 0.0], (201, 1)), rtol=0, atol=1e-12)


# (u2 command, u2 the vehicle feels (saturated to |u2| <= u2_max = 0.2 N m))
ROLL_TORQUE = {
    "positive": (0.05, 0.05),
    "negative": (-0.03, -0.03),
    "clamped-high": (1.0, 0.2),
    "clamped-low": (-1.0, -0.2),
}


@pytest.mark.parametrize("case", ROLL_TORQUE.values(), ids=ROLL_TORQUE)
def test_pure_roll_torque_gives_a_quadratic_roll_angle(version, case):
    u2, u2_felt = case
    p = parameters(phi0=-0.1, omega0=0.4, Z0=10.0)
    h, n = 0.01, 50
    t = times(h, n)
    with open_lander(version) as lander:
        lander.initialize(p, u1=0.0, u2=u2)
        traj = lander.trajectory(h, n, ("phi", "omega", "u2_applied"))
    alpha_dd = u2_felt / p["Ixx"]
    expected = np.column_stack([p["phi0"] + p["omega0"] * t + 0.5 * alpha_dd * t**2, p["omega0"] + alpha_dd * t])
    np.testing.assert_allclose(traj[:, :2], expected, rtol=0, atol=EXACT)
    np.testing.assert_array_equal(traj[:, 2], u2_felt)


# ---- outputs: geometry and optical flow --------------------------------------------------------------------

STATES = {
    "level-descent": dict(alpha=0.0, phi0=0.0, omega0=0.0, vY0=0.0, vZ0=-1.0, Y0=0.0, Z0=10.0),
    "slope20-rolling": dict(alpha=20 * DEG, phi0=0.1, omega0=0.5, vY0=0.4, vZ0=-1.2, Y0=-1.0, Z0=6.0),
    "slope-35-drifting": dict(alpha=-35 * DEG, phi0=-0.3, omega0=-0.8, vY0=-0.7, vZ0=0.5, Y0=2.0, Z0=8.0),
    "slope60-climbing": dict(alpha=60 * DEG, phi0=0.6, omega0=0.2, vY0=1.5, vZ0=2.0, Y0=-3.0, Z0=1.0),
}
FLOW_OUTPUTS = ("h", "h_L", "h_R", "hdot", "hdot_L", "hdot_R", "div_L", "div_R", "ventral_flow")


@pytest.mark.parametrize("state", STATES.values(), ids=STATES)
def test_flow_outputs_match_the_formulas_at_init_and_after_steps(version, state):
    p = parameters(**state)
    with open_lander(version) as lander:
        lander.set(**p, u1=3.0, u2=0.02)
        lander.enter_initialization()
        at_init_mode = lander.get(*FLOW_OUTPUTS)
        lander.slave.exitInitializationMode()
        at_start = lander.get(*FLOW_OUTPUTS)
        lander.step(0.01, 37)
        reported = dict(zip(STATE_OUTPUTS, lander.get(*STATE_OUTPUTS), strict=True))
        after_steps = lander.get(*FLOW_OUTPUTS)
    from_parameters = observations(p, Y=p["Y0"], Z=p["Z0"], phi=p["phi0"], vY=p["vY0"], vZ=p["vZ0"], omega=p["omega0"])
    from_state = observations(p, **reported)
    for measured, expected in ((at_init_mode, from_parameters), (at_start, from_parameters), (after_steps, from_state)):
        np.testing.assert_allclose(measured, [expected[k] for k in FLOW_OUTPUTS], rtol=1e-13, atol=1e-14)
    assert reported["phi"] != p["phi0"] and reported["Y"] != p["Y0"]  # the state really moved


@pytest.mark.parametrize("state", list(STATES.values())[1:], ids=list(STATES)[1:])
def test_height_rates_are_the_time_derivatives_of_the_heights(version, state):
    """hdot, hdot_L, hdot_R against central differences of h, h_L, h_R (error O(dt^2) ~ 1e-7)."""
    dt, n = 1e-3, 200
    with open_lander(version) as lander:
        lander.initialize(parameters(**state), u1=4.0, u2=0.05)
        traj = lander.trajectory(dt, n, ("h", "h_L", "h_R", "hdot", "hdot_L", "hdot_R"))
    central = (traj[2:, :3] - traj[:-2, :3]) / (2 * dt)
    np.testing.assert_allclose(central, traj[1:-1, 3:], rtol=0, atol=1e-5)


@pytest.mark.parametrize("alpha_deg", [-40.0, -10.0, 0.0, 15.0, 30.0, 60.0])
def test_body_parallel_to_the_slope_sees_equal_camera_heights(version, alpha_deg):
    p = parameters(alpha=alpha_deg * DEG, phi0=alpha_deg * DEG, Y0=0.7, Z0=4.0, vZ0=-0.8, vY0=0.2)
    with open_lander(version) as lander:
        lander.initialize(p)
        h, h_L, h_R, div_L, div_R = lander.get("h", "h_L", "h_R", "div_L", "div_R")
    assert h == pytest.approx(p["Z0"] - p["Y0"] * math.tan(p["alpha"]), abs=1e-14)
    assert h_L == pytest.approx(h, abs=1e-14) and h_R == pytest.approx(h, abs=1e-14)
    assert div_L == pytest.approx(div_R, abs=1e-14)


# ---- FMI 2.0 / FMI 3.0 agreement and step-size independence -----------------------------------------------


def varying_run(version: int, h: float = 0.01, n: int = 600) -> np.ndarray:
    """A run with lagged actuators, inputs changing every step and a touchdown: all Real outputs per step."""
    p = parameters(alpha=15 * DEG, phi0=0.05, omega0=-0.1, vY0=0.3, vZ0=-0.6, Z0=3.0, tau_u1=0.05, tau_u2=0.03)
    rows = []
    with open_lander(version) as lander:
        lander.initialize(p, u1=2.0)
        for k in range(n):
            lander.set(u1=2.0 + 1.5 * math.sin(0.07 * k), u2=0.01 * math.cos(0.11 * k))
            lander.step(h)
            rows.append(np.append(lander.outputs(), lander.contact))
    return np.array(rows)


def test_fmi2_and_fmi3_results_are_bitwise_identical():
    fmi3, fmi2 = varying_run(3), varying_run(2)
    assert fmi3[-1, -1] == 1.0, "the scenario must reach touchdown"
    np.testing.assert_array_equal(fmi3, fmi2)


COMM_STEPS = (0.001, 0.01, 0.05, 0.0137)


@pytest.mark.parametrize("h", COMM_STEPS, ids=lambda h: f"h={h}")
def test_closed_form_motion_is_independent_of_the_communication_step(version, h):
    u1, phi0 = 5.0, 0.2
    p = parameters(phi0=phi0, vY0=0.3, vZ0=-0.5, Z0=10.0)
    n = round(1.37 / h)
    with open_lander(version) as lander:
        lander.initialize(p, u1=u1)
        traj = lander.trajectory(h, n, ("Y", "Z", "vY", "vZ"))
    aY, aZ = -(u1 / p["m"]) * math.sin(phi0), (u1 / p["m"]) * math.cos(phi0) - p["g"]
    np.testing.assert_allclose(traj, constant_acceleration(p, aY, aZ, times(h, n)), rtol=0, atol=EXACT)


def rk4_substeps(p: dict[str, float], u: tuple[float, float], x: np.ndarray, h: float, n: int) -> np.ndarray:
    """Classical RK4 over one communication step h in n uniform sub-steps (written out, not scipy)."""
    f, dt = lander_rhs(p, *u), h / n
    for _ in range(n):
        k1 = f(0, x)
        k2 = f(0, x + 0.5 * dt * k1)
        k3 = f(0, x + 0.5 * dt * k2)
        k4 = f(0, x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def rolling_climb(**overrides: float) -> dict[str, float]:
    """Thrust, roll torque and both lags: motion without a closed form."""
    base = dict(phi0=0.1, omega0=0.3, vY0=0.2, vZ0=-0.3, Z0=8.0, tau_u1=0.1, tau_u2=0.05)
    return parameters(**{**base, **overrides})


ROLLING_INPUTS = (5.0, -0.004)  # within saturation: the felt commands equal these
STATE_AND_ACTUATORS = (*STATE_OUTPUTS, "u1_applied", "u2_applied")


@pytest.mark.parametrize("h", COMM_STEPS, ids=lambda h: f"h={h}")
def test_non_polynomial_motion_is_independent_of_the_communication_step(version, h):
    """Against DOP853 at rtol = atol = 1e-12: RK4 with sub-steps <= 1 ms has a global error below 1e-10 here
    (smooth motion, |d^5x/dt^5| of order 10), so 1e-8 passes for every step size, while a wrong input hold,
    a dropped sub-step or a lag applied per communication step would show at 1e-4 or more."""
    p = rolling_climb()
    n = round(1.37 / h)
    t = times(h, n)
    with open_lander(version) as lander:
        lander.initialize(p, *ROLLING_INPUTS)
        traj = lander.trajectory(h, n, STATE_AND_ACTUATORS)
    from scipy.integrate import solve_ivp  # (1 s to import: here, not in every xdist worker's collection)

    x0 = initial_state(p, *ROLLING_INPUTS)  # actuators start at the initial command
    ref = solve_ivp(lander_rhs(p, *ROLLING_INPUTS), (0, t[-1]), x0, "DOP853", t_eval=t, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(traj, ref.y.T, rtol=0, atol=1e-8)


@pytest.mark.parametrize(
    ("h", "internal_step", "n_sub"), [(0.07, 0.02, 4), (0.05, 0.015, 4), (0.03, 0.01, 3), (0.013, 0.02, 1)]
)
def test_do_step_uses_uniform_sub_steps_no_longer_than_internal_step(version, h, internal_step, n_sub):
    """The FMU's state after each doStep equals RK4 in ceil(h / internal_step) uniform sub-steps (to round-off),
    and differs measurably from RK4 with one sub-step more or fewer (so the comparison can fail)."""
    p = rolling_climb(internal_step=internal_step, tau_u1=0.03, tau_u2=0.02, omega0=2.0)
    u_initial, u_step = (3.0, 0.0), (6.0, 0.15)
    with open_lander(version) as lander:
        lander.initialize(p, *u_initial)
        lander.set(u1=u_step[0], u2=u_step[1])
        traj = lander.trajectory(h, 3, STATE_AND_ACTUATORS)[1:]
    x = initial_state(p, *u_initial)
    expected = {}
    for n in (n_sub - 1, n_sub, n_sub + 1):
        if n < 1:
            continue
        xs, rows = x, []
        for _ in range(3):
            xs = rk4_substeps(p, u_step, xs, h, n)
            rows.append(xs)
        expected[n] = np.array(rows)
    np.testing.assert_allclose(traj, expected[n_sub], rtol=0, atol=1e-13)
    for n, rows in expected.items():
        if n != n_sub:
            assert np.max(np.abs(rows - expected[n_sub])) > 1e-9, f"{n} sub-steps indistinguishable"


# ---- touchdown -------------------------------------------------------------------------------------------

DESCENTS = {
    "flat": dict(alpha=0.0, phi0=0.0, Y0=0.0, vY0=0.0, Z0=3.0, vZ0=-0.5),
    "slope20-drifting": dict(alpha=20 * DEG, phi0=0.0, Y0=0.5, vY0=0.3, Z0=4.0, vZ0=0.0),
    "slope-30-tilted": dict(alpha=-30 * DEG, phi0=0.15, Y0=-1.0, vY0=-0.2, Z0=5.0, vZ0=-1.0),
}
# (communication step, internal_step)
STEPPINGS = {"h=0.01": (0.01, 1e-3), "h=0.5": (0.5, 1e-3), "h=0.5,internal=0.05": (0.5, 0.05)}


def descend_until_contact(lander, h: float, t_max: float = 10.0) -> tuple[float, float]:
    """Step until touchdown; return the communication interval (t, t + h) of the contact step."""
    while not lander.contact:
        assert lander.time < t_max, "no touchdown"
        t_before = lander.time
        lander.step(h)
    return t_before, lander.time


@pytest.mark.parametrize("stepping", STEPPINGS.values(), ids=STEPPINGS)
@pytest.mark.parametrize("descent", DESCENTS.values(), ids=DESCENTS)
def test_touchdown_is_located_at_the_analytic_instant(version, descent, stepping):
    h, internal_step = stepping
    p = parameters(**descent, internal_step=internal_step, omega0=0.0)
    t_c, at_contact = ballistic_contact(p)
    sub_step = h / math.ceil(h / internal_step)
    assert 1e-3 < (t_c / sub_step) % 1.0 < 1 - 1e-3, "premise: the contact lies strictly inside a sub-step"
    with open_lander(version) as lander:
        lander.initialize(p, u1=0.0)
        t_before, t_after = descend_until_contact(lander, h)
        contact = dict(zip(CONTACT_OUTPUTS, lander.get(*CONTACT_OUTPUTS), strict=True))
        state = lander.get(*STATE_OUTPUTS)
        h_L, h_R = lander.get("h_L", "h_R")
    assert t_before < contact["t_contact"] <= t_after
    assert contact["t_contact"] == pytest.approx(t_c, abs=CONTACT_TOL)
    for name, value in at_contact.items():
        assert contact[f"{name}_contact"] == pytest.approx(value, abs=CONTACT_TOL), name
    np.testing.assert_array_equal(state, [contact[f"{n}_contact"] for n in STATE_OUTPUTS])
    assert min(h_L, h_R) == pytest.approx(p["h_contact"], abs=1e-9)


def test_outputs_are_frozen_after_touchdown(version):
    p = parameters(**DESCENTS["slope20-drifting"], tau_u1=0.05)
    with open_lander(version) as lander:
        lander.initialize(p, u1=1.0, u2=0.01)
        descend_until_contact(lander, 0.05)
        frozen = lander.outputs()
        lander.set(u1=8.0, u2=-0.2)
        statuses = [lander.step_status(h) for h in (0.05, 0.05, 0.3, 1e-3, 2.0)]
        assert statuses == [0] * 5, "doStep after contact must return OK"
        assert lander.contact
        np.testing.assert_array_equal(lander.outputs(), frozen)
    assert frozen[REAL_OUTPUTS.index("u1_applied")] > 0.0


def test_contact_outputs_read_zero_before_touchdown(version):
    p = parameters(**DESCENTS["slope-30-tilted"])
    t_c, _ = ballistic_contact(p)
    p["omega0"] = 0.05  # so that every touchdown output is non-zero once latched
    with open_lander(version) as lander:
        lander.initialize(p, u1=0.0)
        readings = [lander.get(*CONTACT_OUTPUTS)]
        contact_flags = [lander.contact]
        for _ in range(3):
            lander.step(0.3 * t_c / 3)
            readings.append(lander.get(*CONTACT_OUTPUTS))
            contact_flags.append(lander.contact)
        descend_until_contact(lander, 0.01)
        after = lander.get(*CONTACT_OUTPUTS)
    np.testing.assert_array_equal(readings, 0.0)
    assert not any(contact_flags)
    assert np.all(after != 0.0)


# ---- actuators -------------------------------------------------------------------------------------------

# channel, (command before init, applied at init), (command stepped to at t = 0, final applied), lag tau
LAG_CASES = {
    "u1-up": ("u1", (2.0, 2.0), (6.0, 6.0), 0.2),
    "u1-down": ("u1", (7.0, 7.0), (1.0, 1.0), 0.15),
    "u1-saturated-both-ends": ("u1", (-1.0, 0.0), (20.0, 8.0), 0.2),
    "u1-ideal": ("u1", (2.0, 2.0), (6.0, 6.0), 0.0),
    "u2-up": ("u2", (0.0, 0.0), (0.15, 0.15), 0.1),
    "u2-saturated-step": ("u2", (0.1, 0.1), (-0.5, -0.2), 0.1),
    "u2-saturated-start": ("u2", (0.5, 0.2), (0.0, 0.0), 0.05),
}


def lag_response(u0: float, u_final: float, tau: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Applied actuator value after a step of the command at t = 0, and its integral from 0 to t."""
    if tau == 0.0:
        return np.where(t > 0, u_final, u0), u_final * t
    decay = np.exp(-t / tau)
    return u_final + (u0 - u_final) * decay, u_final * t + (u0 - u_final) * tau * (1.0 - decay)


@pytest.mark.parametrize("case", LAG_CASES.values(), ids=LAG_CASES)
def test_actuator_lag_and_saturation_follow_the_closed_form(version, case):
    channel, (cmd0, applied0), (cmd1, applied1), tau = case
    p = parameters(tau_u1=tau if channel == "u1" else 0.0, tau_u2=tau if channel == "u2" else 0.0, Z0=20.0)
    velocity, gain, drift = ("vZ", 1.0 / p["m"], -p["g"]) if channel == "u1" else ("omega", 1.0 / p["Ixx"], 0.0)
    h, n = 0.01, 100
    t = times(h, n)
    with open_lander(version) as lander:
        lander.initialize(p, **{channel: cmd0})
        at_init = lander[f"{channel}_applied"]
        lander.set(**{channel: cmd1})
        traj = lander.trajectory(h, n, (f"{channel}_applied", velocity))
    applied, integral = lag_response(applied0, applied1, tau, t)
    assert at_init == applied0
    np.testing.assert_allclose(traj[1:, 0], applied[1:], rtol=0, atol=1e-10)
    np.testing.assert_allclose(traj[:, 1], gain * integral + drift * t, rtol=0, atol=1e-9)
