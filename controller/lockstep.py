"""The INDI and PID controllers over K landings flown in lockstep (issue 22's batched path; docs/batching.md).

The per-step frame of :class:`~slopeland.controller.stepper.LandingController` on arrays over the landings, with
the same stages in the same order: outputs (`eq:output`, `eq:y3`), derivative estimates, actuator model,
engagement, effectiveness (`eq:y1_derivative`, `eq:y3`), the law's increments, drift allocation
(`eq:control_input3`), saturation. The shared pieces are the same code as for one landing (the derivative
filters, :func:`~.outputs.divergence_outputs`, :func:`~.outputs.effectiveness` with ``xp = numpy``,
:class:`~.touchdown.Engagement`, :func:`~.touchdown.allocate_thrust`, :func:`~.touchdown.attitude_hold_Nm`,
:func:`~.indi.indi_increment`,
:class:`~.pid.IncrementalPid`); what a branch per landing decides there is a mask here.

Each landing has its own settings: numeric ones become arrays over the landings (a campaign's setpoints, gains),
the others (the choices and switches: ``derivative``, ``effectiveness``, ``drift_compensation``,
``attitude_hold``) must agree within a batch (:func:`batch_key`, what the engine groups landings by).
Measurements come as a :class:`~slopeland.verification.cosim.sensor_batch.MeasurementBatch`-like object (the
fields of :class:`~.base.Measurements`, arrays over the landings).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np

from .config import CommonConfig, IndiConfig, PidConfig
from .filters import make_filter
from .indi import indi_increment
from .outputs import divergence_outputs, effectiveness
from .pid import IncrementalPid
from .stepper import COMMON_SIGNALS, control_period_s
from .touchdown import Engagement, allocate_thrust, attitude_hold_Nm

__all__ = ["LockstepController", "LockstepIndi", "LockstepPid", "batch_key"]


def _is_numeric(config: CommonConfig, name: str) -> bool:
    value = getattr(config, name)
    return isinstance(value, int | float) and not isinstance(value, bool)


def batch_key(config: CommonConfig) -> tuple[Any, ...]:
    """What landings flown in one batch must share: the settings class and every setting that is not a number
    (an unset ``u1_initial_N`` included)."""
    fixed = [(f.name, getattr(config, f.name)) for f in fields(config) if not _is_numeric(config, f.name)]
    return (type(config), *fixed)


class _Lags:
    """First-order actuator lags a' = (u - a)/tau of the landings, the command held over each period (exact
    discretisation; tau = 0: ideal), as :class:`~.actuator.FirstOrderLag` per landing; a period per landing."""

    def __init__(self, tau_s: np.ndarray) -> None:
        self._tau_s = tau_s  # (the controller's own array: a landing put in a slot changes it, then :meth:`tune`)
        self.tune()
        self.output = np.zeros_like(tau_s)

    def tune(self) -> None:
        """Take the time constants as they are now."""
        self.ideal = self._tau_s == 0.0
        self.all_ideal = bool(self.ideal.all())

    def reset_where(self, starting: np.ndarray, a0: np.ndarray) -> None:
        self.output = np.where(starting, a0, self.output)

    def advance(self, command: np.ndarray, dt_s: np.ndarray) -> np.ndarray:
        if self.all_ideal:
            self.output = command
            return command
        decay = np.exp(-dt_s / np.where(self.ideal, 1.0, self._tau_s))
        lagged = np.where(dt_s > 0.0, command + (self.output - command) * decay, self.output)
        self.output = np.where(self.ideal, command, lagged)
        return self.output


class LockstepController:
    """Base of the batched INDI and PID controllers: K landings, one array operation per stage and step.

    :meth:`step` takes the landings' measurements at ``t_s`` and returns (u1 [N], u2 [N.m]) as arrays;
    :meth:`signal_values` the step's signals aligned with :attr:`signal_names`, each an array over the landings.
    """

    config_type: ClassVar[type[CommonConfig]] = CommonConfig
    law_signals: ClassVar[tuple[str, ...]] = ()
    event_names: ClassVar[tuple[str, ...]] = ()
    """The law's 0/1 signals whose first 1 is an event of the trace (as the one-landing controller's)."""

    def __init__(self, configs: Sequence[CommonConfig]) -> None:
        if not configs:
            raise ValueError("a batch needs at least one landing")
        keys = {batch_key(c) for c in configs}
        if len(keys) > 1 or not isinstance(configs[0], self.config_type):
            raise ValueError(f"{type(self).__name__}: the landings' settings differ in more than numbers")
        first = configs[0]
        self.k = len(configs)
        numeric = [f.name for f in fields(first) if _is_numeric(first, f.name)]
        self.p = SimpleNamespace(**{n: np.array([float(getattr(c, n)) for c in configs]) for n in numeric})
        self.p.u1_reset_N = np.array([c.u1_reset_N for c in configs])
        self.fixed = first
        self.signal_names: tuple[str, ...] = COMMON_SIGNALS + self.law_signals
        p = self.p
        self._output_filter = make_filter(first.derivative, p.derivative_cutoff_hz)  # on (y1, y2, y3) x landings
        self._actuator1, self._actuator2 = _Lags(p.tau_u1_s), _Lags(p.tau_u2_s)
        self._exact = first.effectiveness == "exact"
        self._drift_mode = first.drift_compensation
        self._engagement = Engagement(p.epsilon_y_per_s, self._drift_mode != "off", p.drift_min_abs_sin_phi, xp=np)
        self._configure_law()
        self._t_prev_s: np.ndarray | None = None
        self._u1_N, self._u2_Nm = p.u1_reset_N.copy(), np.zeros(self.k)
        self._zeros, self._off = np.zeros(self.k), np.zeros(self.k, dtype=bool)  # constants: never written
        self._engagement.reset(self._zeros)
        self._signals: tuple[np.ndarray, ...] = ()

    def load(self, i: int, config: CommonConfig) -> None:
        """Landing ``i`` of the batch takes ``config`` (settings that differ from the batch's only in numbers)
        from its next :meth:`reset_where` on; the other landings fly on."""
        if batch_key(config) != batch_key(self.fixed):
            raise ValueError(f"{type(self).__name__}: the landing's settings differ in more than numbers")
        p = self.p
        for name, values in vars(p).items():
            values[i] = float(config.u1_reset_N if name == "u1_reset_N" else getattr(config, name))
        self._output_filter.tune(p.derivative_cutoff_hz)
        self._actuator1.tune()
        self._actuator2.tune()
        self._tune_law()

    def reset(self, t0_s: float, m: Any) -> None:
        """Start the landings at ``t0_s``: outputs at rest at their first values, u1 = ``u1_reset_N``, u2 = 0."""
        self._t_prev_s = np.full(self.k, t0_s)
        self.reset_where(np.ones(self.k, dtype=bool), self._t_prev_s, m)

    def reset_where(self, starting: np.ndarray, t0_s: np.ndarray, m: Any) -> None:
        """Start the landings ``starting`` (a mask) at their ``t0_s`` as :meth:`reset` starts every landing; the
        others fly on."""
        y1, y2 = divergence_outputs(m.div_L, m.div_R)
        self._output_filter.reset_where(starting, np.array((y1, y2, m.ventral_flow), dtype=np.float64))
        self._u1_N = np.where(starting, self.p.u1_reset_N, self._u1_N)
        self._u2_Nm = np.where(starting, 0.0, self._u2_Nm)
        self._actuator1.reset_where(starting, self._u1_N)
        self._actuator2.reset_where(starting, self._u2_Nm)
        self._engagement.reset_where(starting)
        self._reset_law_where(starting)
        self._t_prev_s = np.where(starting, t0_s, self._zeros if self._t_prev_s is None else self._t_prev_s)

    def step(self, t_s: np.ndarray, m: Any) -> tuple[np.ndarray, np.ndarray]:
        """Commands (u1 [N], u2 [N.m]) of every landing for the period starting at its ``t_s`` (one time per
        landing: each counts its own steps)."""
        p, fixed = self.p, self.fixed
        x = self._sense(t_s, m)
        base1, du1, base2, du2, law_values = self._increments(x)
        nu3 = -p.k3_per_s * x.y3  # eq:virtual_in3
        du1_total, du1_drift = du1, self._zeros
        drift = self._engagement.drift
        if self._drift_mode != "off" and drift.any():
            g3 = np.where(drift, x.g3, 1.0)  # (sin(phi) may be 0 where drift is off: those values go unused)
            total, share = allocate_thrust(self._drift_mode, du1, x.g1, nu3 - x.y3_dot, g3, p.drift_weight)
            du1_total, du1_drift = np.where(drift, total, du1), np.where(drift, share, 0.0)
        u1_raw = base1 + du1_total  # eq:control_input / eq:control_input3
        hold = ~x.roll if fixed.attitude_hold else self._off
        u2_raw = self._roll_demand(x.roll, hold, base2 + du2, m)
        u1 = np.minimum(np.maximum(u1_raw, p.u1_min_N), p.u1_max_N)  # a NaN demand passes, as in touchdown.clamp
        u2 = np.minimum(np.maximum(u2_raw, -p.u2_max_Nm), p.u2_max_Nm)
        self._u1_N, self._u2_Nm = u1, u2
        signals = (
            x.y1, x.y2, x.y3, x.y1_dot, x.y2_dot, x.y3_dot, nu3, x.g1, x.g2, x.g3,
            du1, np.where(x.roll, du2, 0.0), du1_drift, u1_raw, u2_raw,
            u1 != u1_raw, u2 != u2_raw, x.roll, drift, hold, *law_values,
        )  # fmt: skip
        self._signals = signals
        return u1, u2

    def _sense(self, t_s: np.ndarray, m: Any) -> SimpleNamespace:
        """Outputs, derivative estimates, actuator model, engagement and effectiveness of this step."""
        dt_s = control_period_s(t_s, self._t_prev_s)
        self._t_prev_s = t_s
        p = self.p
        y1, y2 = divergence_outputs(m.div_L, m.div_R)
        y3 = m.ventral_flow
        x = SimpleNamespace(m=m, t_s=t_s, dt_s=dt_s, y1=y1, y2=y2, y3=y3)
        x.y1_dot, x.y2_dot, x.y3_dot = self._output_filter.update(np.array((y1, y2, y3)), dt_s)[1]
        x.a1_N = self._actuator1.advance(self._u1_N, dt_s)
        x.a2_Nm = self._actuator2.advance(self._u2_Nm, dt_s)
        self._engagement.update(y2, m.phi)
        x.roll = self._engagement.roll
        x.h_m = np.where(m.h > p.h_min_m, m.h, p.h_min_m)
        x.g1, x.g2, x.g3 = effectiveness(self._exact, m.phi, m.alpha, x.h_m, m_kg=p.m_kg, Ixx_kgm2=p.Ixx_kgm2,
                                         b_c_m=p.b_c_m, xp=np)  # fmt: skip
        return x

    def _roll_demand(self, roll: np.ndarray, hold: np.ndarray, law_u2_Nm: np.ndarray, m: Any) -> np.ndarray:
        """The roll moment asked for before saturation: the law once engaged, else attitude hold or 0."""
        if not self.fixed.attitude_hold:
            return np.where(roll, law_u2_Nm, 0.0)
        p = self.p
        held = attitude_hold_Nm(m.phi, m.omega, p.attitude_hold_kp_per_s2, p.attitude_hold_kd_per_s, p.Ixx_kgm2)
        return np.where(roll, law_u2_Nm, np.where(hold, held, 0.0))  # eq:control_input

    def signal_values(self) -> tuple[np.ndarray, ...]:
        """Signals of the last step, aligned with :attr:`signal_names`, each an array over the landings (the
        mode flags as bool arrays: 1.0/0.0 once recorded)."""
        return self._signals

    def initial_command(self) -> tuple[np.ndarray, np.ndarray]:
        """The commands set during initialisation: the thrust assumed at reset, no roll moment."""
        return self.p.u1_reset_N.copy(), np.zeros(self.k)

    # --- the control law (subclasses) ---

    def _configure_law(self) -> None:
        """Build the law's own components from ``self.p``."""

    def _tune_law(self) -> None:
        """Take ``self.p`` as it is now (a landing put in a slot changed it)."""

    def _reset_law_where(self, starting: np.ndarray) -> None:
        """Clear the law's own state of the landings ``starting`` (``self._u1_N`` / ``self._u2_Nm`` already hold
        their reset commands)."""

    def _increments(self, x: SimpleNamespace) -> tuple[Any, Any, Any, Any, tuple[np.ndarray, ...]]:
        """(base1 [N], du1 [N], base2 [N.m], du2 [N.m], law signal values) as arrays; u = base + du."""
        raise NotImplementedError


class LockstepIndi(LockstepController):
    """:class:`~.indi.IndiController` over K landings (nu1 = k1 (theta* - y1), nu2 = -k2 y2, du = (nu - y_dot)/g,
    around the synchronised modelled inputs)."""

    config_type: ClassVar[type[IndiConfig]] = IndiConfig
    law_signals: ClassVar[tuple[str, ...]] = ("nu1", "nu2", "u1_fs", "u2_fs")

    def _configure_law(self) -> None:
        self._input_filter = make_filter(self.fixed.derivative, self.p.derivative_cutoff_hz)  # (u1, u2) x landings

    def _tune_law(self) -> None:
        self._input_filter.tune(self.p.derivative_cutoff_hz)

    def _reset_law_where(self, starting: np.ndarray) -> None:
        self._input_filter.reset_where(starting, np.array((self._u1_N, self._u2_Nm)))

    def _increments(self, x: SimpleNamespace) -> tuple[Any, Any, Any, Any, tuple[np.ndarray, ...]]:
        p = self.p
        u1_fs, u2_fs = self._input_filter.update(np.array((x.a1_N, x.a2_Nm)), x.dt_s)[0]
        nu1 = p.k1_per_s * (p.setpoint_per_s - x.y1)  # eq:virtual_in2
        nu2 = -p.k2_per_s * x.y2
        du1 = indi_increment(nu1, x.y1_dot, x.g1)  # eq:delta_virtual_in2
        du2 = indi_increment(nu2, x.y2_dot, x.g2)
        return u1_fs, du1, u2_fs, du2, (nu1, nu2, u1_fs, u2_fs)


class LockstepPid(LockstepController):
    """:class:`~.pid.PidController` over K landings: incremental PID on y1 for thrust, on y2 once roll engages."""

    config_type: ClassVar[type[PidConfig]] = PidConfig
    law_signals: ClassVar[tuple[str, ...]] = ("e1", "e2", "du1_p", "du1_i", "du1_d", "du2_p", "du2_i", "du2_d")

    def _configure_law(self) -> None:
        p = self.p
        self._pid1 = IncrementalPid(p.kp1_Ns, p.ki1_N, p.kd1_Ns2)
        self._pid2 = IncrementalPid(p.kp2_Nms, p.ki2_Nm, p.kd2_Nms2)

    def _reset_law_where(self, starting: np.ndarray) -> None:
        self._pid1.reset_where(starting)
        self._pid2.reset_where(starting)

    def _increments(self, x: SimpleNamespace) -> tuple[Any, Any, Any, Any, tuple[np.ndarray, ...]]:
        e1 = self.p.setpoint_per_s - x.y1
        e2 = -x.y2
        p1, i1, d1 = self._pid1.increment(e1, -x.y1_dot, x.dt_s)
        p2, i2, d2 = self._pid2.increment_where(x.roll, e2, -x.y2_dot, x.dt_s)
        values = (e1, e2, p1, i1, d1, p2, i2, d2)
        return self._u1_N, p1 + i1 + d1, self._u2_Nm, p2 + i2 + d2, values
