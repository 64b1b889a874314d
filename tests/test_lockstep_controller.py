"""The batched INDI, PID and ``indi-soft`` (controller/lockstep.py, controller/lockstep_soft.py) against the
one-landing controllers, landing by landing.

K landings with their own settings (setpoints, gains, actuator lags, filter cut-offs) get their own measurement
streams: a descent whose divergence difference grows until roll engages, with roll angles that engage the drift
compensation, and thrust demands that saturate. Each stream is fed to a one-landing controller and, with the
others, to one batched controller; commands and every signal must agree at every step (to rounding: numpy's
trigonometric and exponential functions may differ from :mod:`math` in the last bit).
"""

from __future__ import annotations

import numpy as np
import pytest

from slopeland.controller import IndiController, IndiSoftController, PidController
from slopeland.controller.base import Measurements
from slopeland.controller.lockstep import LockstepIndi, LockstepPid, batch_key
from slopeland.controller.lockstep_soft import LockstepIndiSoft
from slopeland.verification.cosim.sensor_batch import MeasurementBatch

STEP_S = 0.01
N_STEPS = 600


def streams(k: int, seed: int) -> dict[str, np.ndarray]:
    """Measurement streams (name -> steps x k): a noisy descent at about -0.2 1/s whose divergence difference
    ramps up at a landing-specific rate, with the roll following it (so roll and drift engage)."""
    rng = np.random.default_rng(seed)
    t = np.arange(N_STEPS)[:, None] * STEP_S
    ramp = rng.uniform(0.01, 0.08, k) * t
    y1 = -0.2 + 0.3 * np.sin(0.7 * t + rng.uniform(0, 3, k)) + rng.normal(0, 0.02, (N_STEPS, k))
    y2 = ramp + rng.normal(0, 0.01, (N_STEPS, k))
    phi = 0.5 * np.tanh(ramp * 3) + rng.normal(0, 0.002, (N_STEPS, k))
    return {
        "div_L": y1 - 0.5 * y2, "div_R": y1 + 0.5 * y2, "ventral_flow": rng.normal(0.05, 0.05, (N_STEPS, k)),
        "phi": phi, "omega": np.gradient(phi, STEP_S, axis=0),
        "h": np.repeat(np.linspace(8, 0.02, N_STEPS)[:, None], k, axis=1),
        "alpha": np.broadcast_to(rng.uniform(0, 0.5, k), (N_STEPS, k)),
    }  # fmt: skip


def fly_both(one_cls, batch_cls, settings: list[dict], seed: int, make=streams) -> dict[str, float]:
    """Fly the streams through both; the landing-steps that saturated, rolled, compensated drift, held attitude."""
    k = len(settings)
    s = make(k, seed)
    fields = tuple(name for name in s if name in Measurements.__slots__)
    alone = []
    for table in settings:
        ctrl = one_cls()
        ctrl.configure(table)
        alone.append(ctrl)
    batch = batch_cls([c.config for c in alone])
    assert batch.signal_names == alone[0].signal_names
    m_batch = MeasurementBatch(k)
    reached = dict.fromkeys(("saturated", "roll", "drift", "hold"), 0.0)
    for step in range(len(s["h"])):
        t = step * STEP_S
        for name in fields:
            setattr(m_batch, name, s[name][step].copy())
        if step == 0:
            batch.reset(t, m_batch)
        u1, u2 = batch.step(np.full(k, t), m_batch)  # (a time per landing, as in a batch)
        signals = batch.signal_values()
        for i, ctrl in enumerate(alone):
            m = Measurements(**{name: s[name][step, i].item() for name in fields})
            if step == 0:
                ctrl.reset(t, m)
            expected = ctrl.step(t, m)
            np.testing.assert_allclose(
                [u1[i], u2[i]], expected, rtol=1e-9, atol=1e-12, err_msg=f"landing {i} step {step}"
            )
            np.testing.assert_allclose([x[i] for x in signals], ctrl.signal_values(), rtol=1e-9, atol=1e-9,
                                       err_msg=f"signals of landing {i} at step {step}")  # fmt: skip
        for name, index in (("saturated", 15), ("saturated", 16), ("roll", 17), ("drift", 18), ("hold", 19)):
            reached[name] += signals[index].sum()
        for name, values in zip(batch.signal_names, signals, strict=True):
            reached[name] = reached.get(name, 0.0) + np.sum(values)
    return reached


INDI_SETTINGS = [
    {},
    {"setpoint_per_s": -0.3, "k1_per_s": 1.5, "k2_per_s": 3.0, "tau_u1_s": 0.03, "tau_u2_s": 0.02},
    {"setpoint_per_s": -0.1, "derivative_cutoff_hz": 3.0, "h_min_m": 0.2, "epsilon_y_per_s": 0.05, "m_kg": 0.8},
    {"u1_max_N": 3.0, "u2_max_Nm": 0.05, "k3_per_s": 2.0, "drift_min_abs_sin_phi": 0.1},
]


@pytest.mark.parametrize(
    "common",
    [{}, {"derivative": "finite_difference", "effectiveness": "exact", "drift_compensation": "wls",
          "attitude_hold": True}, {"drift_compensation": "off", "attitude_hold": True}, {"u1_initial_N": 1.0}],
    ids=["paper", "exact-wls-hold", "no-drift-hold", "initial-thrust"],
)  # fmt: skip
def test_batched_indi_commands_each_landing_as_it_flies_alone(common):
    reached = fly_both(IndiController, LockstepIndi, [{**common, **s} for s in INDI_SETTINGS], seed=1)
    assert reached["saturated"] and reached["roll"]  # the streams reach every branch the settings have
    assert bool(reached["drift"]) == (common.get("drift_compensation") != "off")
    assert bool(reached["hold"]) == common.get("attitude_hold", False)


def test_batched_pid_commands_each_landing_as_it_flies_alone():
    settings = [{}, {"kp1_Ns": 4.0, "ki1_N": 2.0, "kd1_Ns2": 0.3, "kd2_Nms2": 0.01, "setpoint_per_s": -0.35},
                {"kp2_Nms": 0.5, "ki2_Nm": 1.0, "epsilon_y_per_s": 0.1, "attitude_hold": False}]  # fmt: skip
    reached = fly_both(PidController, LockstepPid, settings, seed=3)
    assert reached["saturated"] and reached["roll"] and reached["drift"]


def test_settings_that_are_not_numbers_split_batches():
    a, b, c = IndiController(), IndiController(), IndiController()
    a.configure({"k1_per_s": 2.0})
    b.configure({"derivative": "finite_difference"})
    c.configure({"setpoint_per_s": -0.4})
    assert batch_key(a.config) == batch_key(c.config) != batch_key(b.config)
    with pytest.raises(ValueError, match="differ in more than numbers"):
        LockstepIndi([a.config, b.config])


def descent_streams(k: int, seed: int) -> dict[str, np.ndarray]:
    """Camera frames of a descent at 0.6 m/s to a height the vehicle stays at (the ground never comes: the
    contact watchdog fires): 30 Hz frames at a landing-specific phase, captured a landing-specific delay before
    they arrive, their divergences and ventral flow held between frames, noisy IMU roll following a lateral
    sway."""
    rng = np.random.default_rng(seed)
    t = np.arange(N_STEPS_SOFT)[:, None] * STEP_S
    h = np.maximum(2.4 - 0.6 * t, rng.uniform(0.05, 0.12, k))
    hdot = np.gradient(h, STEP_S, axis=0)
    delay = rng.uniform(0.0, 0.07, k)
    frame = (np.arange(N_STEPS_SOFT)[:, None] + rng.integers(0, 3, k)) % 3 == 0
    held = np.maximum.accumulate(np.where(frame, np.arange(N_STEPS_SOFT)[:, None], 0), axis=0)  # last frame's step
    phi = 0.05 * np.sin(1.3 * t + rng.uniform(0, 3, k)) + rng.normal(0, 0.002, (N_STEPS_SOFT, k))
    y1 = np.take_along_axis(hdot / h, held, axis=0) + rng.normal(0, 0.02, (N_STEPS_SOFT, k))
    y2 = rng.normal(0, 0.02, (N_STEPS_SOFT, k))
    return {
        "div_L": y1 - 0.5 * y2, "div_R": y1 + 0.5 * y2,
        "ventral_flow": np.take_along_axis(rng.normal(0.02, 0.05, (N_STEPS_SOFT, k)), held, axis=0),
        "phi": phi, "omega": np.gradient(phi, STEP_S, axis=0), "h": h,
        "alpha": np.broadcast_to(rng.uniform(-0.5, 0.5, k), (N_STEPS_SOFT, k)),
        "new_frame": frame, "frame_time_s": np.maximum(held * STEP_S - delay, 0.0),
    }  # fmt: skip


N_STEPS_SOFT = 560


SOFT_VARIANTS = [{}, {"effectiveness": "paper", "attitude_hold": False, "derivative": "finite_difference"}]


@pytest.mark.parametrize("common", SOFT_VARIANTS, ids=["default", "paper-nohold-fd"])
def test_batched_indi_soft_commands_each_landing_as_it_flies_alone(common):
    """Every phase of every landing (descent, final phase, the roll and the terminal law, contact overdue) on
    frames that arrive late and at their own instants, with settings that differ per landing."""
    settings = [{}, {"final_height_m": 1.5, "final_speed_mps": 0.3, "k1_per_s": 1.4, "tau_u1_s": 0.03},
                {"roll_torque_fraction": 0.6, "hold_time_s": 0.1, "tilt_max_deg": 5.0, "m_kg": 0.8,
                 "accel_psd_m2ps3": 0.05, "div_noise_per_s": 0.05},
                {"u2_max_Nm": 0.1, "build_time_s": 0.5, "contact_watchdog_s": 0.3, "u1_max_N": 1.3}]  # fmt: skip
    reached = fly_both(IndiSoftController, _CountingOverdue, [{**common, **x} for x in settings], seed=5,
                       make=descent_streams)  # fmt: skip
    assert reached["final_phase"] and reached["roll"] and reached["saturated"]
    assert _CountingOverdue.overdue_steps > 0  # the contact watchdog's law ran too


class _CountingOverdue(LockstepIndiSoft):
    """Counts the landing-steps flown with contact overdue (the watchdog's law), to show the streams reach it."""

    overdue_steps = 0

    def _increments(self, x):
        late_s = self._rolls.duration_s + self._plans.hold_s + self.p.contact_watchdog_s
        type(self).overdue_steps += int((self._rolling & (x.t_s - self._roll_t0_s >= late_s)).sum())
        return super()._increments(x)
