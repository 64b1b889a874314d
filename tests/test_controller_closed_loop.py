"""INDI and PID against an independent reference model of the paper's plant (`eq:dynamics`, exact cameras)."""

from __future__ import annotations

import itertools
import math

import pytest

from slopeland.controller import IndiController, Measurements, make_controller
from slopeland.controller.touchdown import clamp

DT_S = 0.01
TOUCHDOWN_M = 0.1


class ReferencePlant:
    """2D lander: Ydd = -(u1/m) sin(phi), Zdd = (u1/m) cos(phi) - g, phidd = u2/Ixx; RK4; exact cameras."""

    def __init__(self, alpha_deg=0.0, h0_m=10.0, phi0_rad=0.0, omega0_rad_s=0.0, *, m=0.7, ixx=0.01, b_c=0.15):
        self.alpha = math.radians(alpha_deg)
        self.m, self.ixx, self.b_c, self.g = m, ixx, b_c, 3.721
        self.x = [0.0, h0_m, phi0_rad, 0.0, 0.0, omega0_rad_s]  # Y, Z, phi, vY, vZ, omega

    def _rates(self, x, u1, u2):
        return [
            x[3],
            x[4],
            x[5],
            -u1 / self.m * math.sin(x[2]),
            u1 / self.m * math.cos(x[2]) - self.g,
            u2 / self.ixx,
        ]

    def advance(self, u1, u2, dt_s, substeps=2):
        h = dt_s / substeps
        for _ in range(substeps):
            x = self.x
            k1 = self._rates(x, u1, u2)
            k2 = self._rates([a + 0.5 * h * b for a, b in zip(x, k1, strict=True)], u1, u2)
            k3 = self._rates([a + 0.5 * h * b for a, b in zip(x, k2, strict=True)], u1, u2)
            k4 = self._rates([a + h * b for a, b in zip(x, k3, strict=True)], u1, u2)
            self.x = [a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(x, k1, k2, k3, k4, strict=True)]

    def cameras(self):
        """h, (h_L, h_R), hdot, (hdot_L, hdot_R)."""
        y, z, phi, vy, vz, om = self.x
        ta = math.tan(self.alpha)
        h = z - y * ta
        d = self.b_c * math.sin(phi) - self.b_c * math.cos(phi) * ta
        hdot = vz - vy * ta
        d_dot = self.b_c * om * math.cos(phi - self.alpha) / math.cos(self.alpha)
        return h, (h - d, h + d), hdot, (hdot - d_dot, hdot + d_dot)

    def measure(self, m):
        h, (h_l, h_r), _, (hd_l, hd_r) = self.cameras()
        m.div_L, m.div_R, m.ventral_flow = hd_l / h_l, hd_r / h_r, self.x[3] / h
        m.phi, m.omega, m.h, m.alpha = self.x[2], self.x[5], h, self.alpha
        return m

    def output_rates(self, u1, u2):
        """Exact instantaneous (y1_dot, y2_dot, y3_dot) for inputs (u1, u2) at the current state."""
        _, _, phi, vy, _, om = self.x
        ydd, zdd, phidd = self._rates(self.x, u1, u2)[3:]
        ta = math.tan(self.alpha)
        h, heights, hdot, hdots = self.cameras()
        hdd = zdd - ydd * ta
        d_dd = self.b_c * (
            phidd * (math.cos(phi) + math.sin(phi) * ta) + om * om * (math.cos(phi) * ta - math.sin(phi))
        )
        rates = [(hdd + s * d_dd) / hc - (hdc / hc) ** 2 for s, hc, hdc in zip((-1, 1), heights, hdots, strict=True)]
        return 0.5 * (rates[0] + rates[1]), rates[1] - rates[0], ydd / h - vy * hdot / h**2

    def touched_down(self):
        return min(self.cameras()[1]) <= TOUCHDOWN_M


def land(controller, plant, t_max_s=60.0):
    """Closed-loop landing; per-step rows of plant state, commands and controller signals."""
    m = plant.measure(Measurements())
    controller.reset(0.0, m)
    rows = []
    for k in range(int(t_max_s / DT_S)):
        u1, u2 = controller.step(k * DT_S, m)
        h, _, hdot, _ = plant.cameras()
        rows.append(
            {"t": k * DT_S, "h": h, "hdot": hdot, "Y": plant.x[0], "phi": plant.x[2], "u1": u1, "u2": u2}
            | dict(zip(controller.signal_names, controller.signal_values(), strict=True))
        )
        plant.advance(u1, u2, DT_S)
        plant.measure(m)
        if plant.touched_down():
            break
    final = {"Y": plant.x[0], "phi": plant.x[2], "hdot": plant.cameras()[2], "t": (k + 1) * DT_S}
    return rows, final


@pytest.mark.parametrize("name", ["indi", "pid"])
@pytest.mark.parametrize("setpoint", [-0.1, -0.3])
def test_flat_landing_tracks_constant_setpoint(name, setpoint):
    rows, final = land(make_controller(name, {"setpoint_per_s": setpoint}), ReferencePlant())
    settled = [r for r in rows if r["t"] > 5.0]
    assert max(abs(r["y1"] - setpoint) for r in settled) < 0.1 * abs(setpoint)
    assert final["hdot"] == pytest.approx(setpoint * TOUCHDOWN_M, rel=0.1)  # constant divergence: hdot = theta* h
    assert final["Y"] == 0.0 and all(r["roll_engaged"] == 0.0 and r["u2"] == 0.0 for r in rows)
    mid = [r for r in settled if 0.3 < r["h"] < 3.0]  # h(t) = h_c exp(theta* t) (`eq:const_div_landing`)
    mean_divergence = math.log(mid[-1]["h"] / mid[0]["h"]) / (mid[-1]["t"] - mid[0]["t"])
    assert mean_divergence == pytest.approx(setpoint, rel=0.02)


@pytest.mark.parametrize(("alpha_deg", "effectiveness"), [(0.0, "paper"), (0.0, "exact"), (20.0, "exact")])
def test_one_indi_step_with_exact_derivative_makes_predicted_ydot_equal_nu(alpha_deg, effectiveness):
    plant = ReferencePlant(alpha_deg=alpha_deg)
    ctrl = make_controller("indi", {"effectiveness": effectiveness, "k1_per_s": 0.7})
    m = plant.measure(Measurements())
    ctrl.reset(0.0, m)  # at rest at hover thrust: the exact y_dot is 0, which is the estimators' reset value
    assert plant.output_rates(ctrl.config.u1_reset_N, 0.0)[0] == pytest.approx(0.0, abs=1e-15)
    u1, _ = ctrl.step(0.0, m)
    sig = dict(zip(ctrl.signal_names, ctrl.signal_values(), strict=True))
    assert sig["y1_dot"] + sig["g1"] * sig["du1"] == pytest.approx(sig["nu1"])  # the controller's prediction
    rel = 1e-12 if alpha_deg == 0.0 else 1e-4  # remaining model error: h_L, h_R ~ h (b_c << h)
    assert plant.output_rates(u1, 0.0)[0] == pytest.approx(sig["nu1"], rel=rel)


@pytest.mark.parametrize(("phi_deg", "alpha_deg", "effectiveness"), [(0, 0, "paper"), (25, 25, "exact")])
def test_effectiveness_equals_reference_model_sensitivity(phi_deg, alpha_deg, effectiveness):
    plant = ReferencePlant(alpha_deg=alpha_deg, phi0_rad=math.radians(phi_deg), h0_m=3.0)
    ctrl = make_controller("indi", {"effectiveness": effectiveness})
    m = plant.measure(Measurements())
    ctrl.reset(0.0, m)
    ctrl.step(0.0, m)
    sig = dict(zip(ctrl.signal_names, ctrl.signal_values(), strict=True))
    base = plant.output_rates(2.0, 0.0)
    d_u1 = [(a - b) / 1.0 for a, b in zip(plant.output_rates(3.0, 0.0), base, strict=True)]
    d_u2 = [(a - b) / 0.01 for a, b in zip(plant.output_rates(2.0, 0.01), base, strict=True)]
    assert sig["g1"] == pytest.approx(d_u1[0], rel=1e-9)
    assert sig["g2"] == pytest.approx(d_u2[1], rel=1e-9)
    assert sig["g3"] == pytest.approx(d_u1[2], rel=1e-9, abs=1e-15)


def test_slope_signs_engagement_latch_and_roll_off_before():
    rows, final = land(make_controller("indi", {"derivative": "finite_difference"}), ReferencePlant(alpha_deg=20.0))
    k_eng = next(k for k, r in enumerate(rows) if r["roll_engaged"] == 1.0)
    before, after = rows[:k_eng], rows[k_eng:]
    assert all(abs(r["y2"]) <= 0.02 and r["u2"] == 0.0 and r["du2"] == 0.0 for r in before)
    assert after[0]["y2"] < -0.02 and after[0]["u2"] > 0.0  # alpha > 0 -> y2 < 0 -> u2 > 0
    assert all(r["roll_engaged"] == 1.0 for r in after)
    assert any(abs(r["y2"]) < 0.02 for r in after)  # latched: stays on after |y2| falls back
    assert 0.5 < after[0]["h"] < 2.0  # engages near the ground
    assert final["phi"] == pytest.approx(math.radians(20.0), abs=math.radians(3.0))  # phi -> +alpha
    assert final["Y"] < 0.0  # drifts towards -Y
    for prev, r in itertools.pairwise(rows):  # u_k = sat(u_{k-1} + du) with ideal actuators and finite differences
        assert r["u1"] == pytest.approx(clamp(prev["u1"] + r["du1"] + r["du1_drift"], 0.0, 8.0))


def test_drift_compensation_modes_and_the_soft_touchdown_conflict():
    results = {
        mode: land(make_controller("indi", {"drift_compensation": mode}), ReferencePlant(alpha_deg=20.0))
        for mode in ("off", "paper", "wls")
    }
    rows_off, off = results["off"]
    assert all(r["drift_engaged"] == 0.0 and r["du1_drift"] == 0.0 for r in rows_off)
    assert off["Y"] < -5.0 and off["hdot"] > -0.05  # soft, but drifts far (paper Fig. 4 right)
    rows_paper, paper = results["paper"]
    engaged = [r for r in rows_paper if r["drift_engaged"] == 1.0]
    assert engaged and all(abs(math.sin(r["phi"])) >= 0.05 for r in engaged)  # guarded near phi = 0
    k_roll = next(k for k, r in enumerate(rows_paper) if r["roll_engaged"] == 1.0)
    assert rows_paper[k_roll]["drift_engaged"] == 0.0
    assert paper["Y"] > -0.5  # drift compensated ...
    assert paper["hdot"] < -1.0  # ... by cutting thrust: the literal law lands hard (the conflict, kept visible)
    assert min(r["u1"] for r in engaged) == 0.0 and min(r["du1_drift"] for r in engaged) < 0.0
    _, wls = results["wls"]
    assert paper["Y"] < wls["Y"] < off["Y"] or off["Y"] < wls["Y"] < paper["Y"]  # a compromise between the two
    assert paper["hdot"] < wls["hdot"] < off["hdot"]


@pytest.mark.parametrize("name", ["indi", "pid"])
def test_saturation_does_not_wind_up(name):
    ctrl = make_controller(name, {"derivative": "finite_difference", "u1_max_N": 3.0})
    m = Measurements(h=1.0)
    ctrl.reset(0.0, m)
    m.div_L = m.div_R = 0.5  # far above the setpoint: the law keeps asking for less thrust
    u1_seq = [ctrl.step(k * DT_S, m)[0] for k in range(1, 200)]
    assert u1_seq[-1] == 0.0 and ctrl.signal_values()[ctrl.signal_names.index("u1_saturated")] == 1.0
    m.div_L = m.div_R = -0.7  # now far below: the very next command leaves the lower limit
    u1 = ctrl.step(200 * DT_S, m)[0]
    du1 = ctrl.signal_values()[ctrl.signal_names.index("du1")]
    assert u1 == pytest.approx(clamp(0.0 + du1, 0.0, 3.0)) and u1 > 0.0


def test_attitude_hold_before_engagement():
    plant = ReferencePlant(phi0_rad=0.05, omega0_rad_s=0.1)
    rows, _ = land(make_controller("indi", {}), plant, t_max_s=1.0)
    assert all(r["u2"] == 0.0 for r in rows)  # paper: no roll moment, so the initial rate is never corrected
    assert plant.x[2] == pytest.approx(0.05 + 0.1 * 1.0, rel=1e-9)
    plant = ReferencePlant(phi0_rad=0.05, omega0_rad_s=0.1)
    rows, _ = land(make_controller("indi", {"attitude_hold": True}), plant, t_max_s=3.0)
    assert rows[0]["attitude_hold_active"] == 1.0 and rows[0]["u2"] < 0.0
    assert abs(plant.x[2]) < 0.005 and abs(plant.x[5]) < 0.01


def test_reset_reuses_instance_deterministically_and_returns_floats():
    ctrl = IndiController()
    first, _ = land(ctrl, ReferencePlant(alpha_deg=10.0), t_max_s=20.0)
    second, _ = land(ctrl, ReferencePlant(alpha_deg=10.0), t_max_s=20.0)
    assert first == second
    assert all(type(v) is float for v in ctrl.signal_values())
    with pytest.raises(RuntimeError, match="reset"):
        IndiController().step(0.0, Measurements())
    with pytest.raises(ValueError, match="backwards"):
        ctrl.reset(1.0, Measurements())
        ctrl.step(0.5, Measurements())
