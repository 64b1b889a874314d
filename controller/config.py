"""Typed, validated controller settings: one frozen dataclass per controller, unit suffixes in every name.

:class:`CommonConfig` holds what INDI and PID share (the controller's own vehicle model, actuator limits,
setpoint, derivative filter, touchdown strategy, attitude hold); :class:`IndiConfig` and :class:`PidConfig`
add their gains. Every field carries its documentation and bounds in ``metadata`` (``doc``, ``gt``, ``ge``,
``lt``, ``le``, ``choices``); ``__post_init__`` checks them with slopeland's one value checker
(:class:`slopeland.fields.Fields`), so a config object is valid however it was built.
:meth:`CommonConfig.from_settings` builds one from a scenario's ``[controller]`` table: unknown keys and bad
values raise :class:`~slopeland.errors.ConfigError` naming the key.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import MISSING, Field, dataclass, field, fields
from typing import Any, Self, get_type_hints

from slopeland.errors import ConfigError
from slopeland.fields import Fields

SECTION = "controller"


def setting(
    default: Any,
    doc: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    choices: tuple[str, ...] | None = None,
) -> Any:
    """A dataclass field with its documentation and the bounds ``__post_init__`` enforces."""
    bounds = {"gt": gt, "ge": ge, "lt": lt, "le": le}
    return field(default=default, metadata={"doc": doc, "choices": choices, **bounds})


_FIELDS = Fields(prefix=f"{SECTION}.")
"""The one value checker (:mod:`slopeland.fields`): messages read ``controller.k1_per_s: must be > 0 (got -1)``."""


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    """The type hints of a settings class, resolved once per class (``get_type_hints`` costs milliseconds)."""
    return get_type_hints(cls)


def _checked(f: Field, value: Any, hint: Any) -> Any:
    """``value`` checked against the field's type hint and its ``metadata`` bounds and choices; ints count as
    floats, nothing else is converted."""
    if value is None:
        if "None" in str(hint):
            return None
        raise _FIELDS.fail(f.name, "must not be None (got None)")
    meta = f.metadata
    if hint is bool:
        return _FIELDS.boolean(f.name, value)
    if meta.get("choices") is not None:
        return _FIELDS.choice(f.name, value, meta["choices"])
    if hint is str:
        return _FIELDS.string(f.name, value)
    if hint is int:
        return _FIELDS.integer(f.name, value, ge=meta.get("ge"), le=meta.get("le"))
    return _FIELDS.number(f.name, value, gt=meta.get("gt"), ge=meta.get("ge"), lt=meta.get("lt"), le=meta.get("le"))


@dataclass(frozen=True, kw_only=True)
class CommonConfig:
    """Settings shared by the INDI and PID controllers (defaults equal the plant FMU's defaults)."""

    setpoint_per_s: float = setting(
        -0.2, "Flow-divergence setpoint theta* [1/s] (negative = descending); the runner sets it.", lt=0.0
    )
    m_kg: float = setting(0.7, "Mass of the controller's model [kg].", gt=0.0)
    Ixx_kgm2: float = setting(0.01, "Roll moment of inertia of the controller's model [kg.m^2].", gt=0.0)
    b_c_m: float = setting(0.15, "Distance camera to body centre of the controller's model [m].", gt=0.0)
    h_contact_m: float = setting(
        0.1, "Camera-to-foot height of the controller's model [m]: contact when a camera is this high.", gt=0.0
    )
    g_mps2: float = setting(3.721, "Gravity of the controller's model [m/s^2] (Mars).", gt=0.0)
    tau_u1_s: float = setting(
        0.0, "Thrust actuator time constant of the controller's model [s]; 0 = ideal (INDI only).", ge=0.0
    )
    tau_u2_s: float = setting(
        0.0,
        "Roll-moment actuator time constant of the controller's model [s]; 0 = ideal (INDI only).",
        ge=0.0,
    )
    u1_min_N: float = setting(0.0, "Lower thrust command limit [N].", ge=0.0)
    u1_max_N: float = setting(8.0, "Upper thrust command limit [N].", gt=0.0)
    u2_max_Nm: float = setting(0.2, "Roll-moment command limit, symmetric [N.m].", gt=0.0)
    u1_initial_N: float | None = setting(
        None, "Thrust u_{1,k-1} assumed at reset [N]; None = the model's hover thrust m_kg * g_mps2.", ge=0.0
    )
    h_min_m: float = setting(
        0.05, "Floor applied to the height source before it enters the control effectiveness [m].", gt=0.0
    )
    epsilon_y_per_s: float = setting(
        0.02, "Roll engagement threshold on |y2| [1/s]; once crossed, roll control stays on.", gt=0.0
    )
    derivative: str = setting(
        "butterworth2",
        "Output-derivative estimator: 'butterworth2' (2nd-order Butterworth, Tustin, derivative state) "
        "or 'finite_difference' (unfiltered backward difference).",
        choices=("butterworth2", "finite_difference"),
    )
    derivative_cutoff_hz: float = setting(
        5.0, "Cutoff of the 'butterworth2' derivative filter [Hz] (also filters the INDI inputs).", gt=0.0
    )
    effectiveness: str = setting(
        "paper",
        "Thrust factor in the control effectiveness: 'paper' = 1 + phi*tan(alpha) (small angle), "
        "'exact' = cos(phi - alpha)/cos(alpha) (also on the roll channel).",
        choices=("paper", "exact"),
    )
    k3_per_s: float = setting(1.0, "Ventral-flow drift gain k3 in nu3 = -k3*y3 [1/s] (`eq:virtual_in3`).", gt=0.0)
    drift_compensation: str = setting(
        "paper",
        "Drift compensation: 'paper' (eq:control_input3, the two increments added), 'off', "
        "'wls' (weighted least-squares allocation of the divergence and drift objectives on thrust).",
        choices=("paper", "off", "wls"),
    )
    drift_min_abs_sin_phi: float = setting(
        0.05,
        "Drift compensation runs only while |sin(phi)| >= this [-] (`eq:delta_in3` is singular at 0).",
        gt=0.0,
        lt=1.0,
    )
    drift_weight: float = setting(
        1.0, "'wls' only: weight of the drift objective relative to the divergence objective [-].", gt=0.0
    )
    attitude_hold: bool = setting(
        False, "Before roll engagement, hold phi = 0 from the IMU (off = paper: no roll moment at all)."
    )
    attitude_hold_kp_per_s2: float = setting(
        16.0, "Attitude-hold stiffness [1/s^2]: u2 = -Ixx*(kp*phi + kd*omega).", gt=0.0
    )
    attitude_hold_kd_per_s: float = setting(8.0, "Attitude-hold damping [1/s].", gt=0.0)

    def __post_init__(self) -> None:
        hints = _hints(type(self))
        for f in fields(self):
            object.__setattr__(self, f.name, _checked(f, getattr(self, f.name), hints[f.name]))
        if self.u1_min_N >= self.u1_max_N:
            raise _FIELDS.fail("u1_min_N", f"must be < u1_max_N = {self.u1_max_N:g} (got {self.u1_min_N:g})")
        if self.u1_initial_N is not None and not self.u1_min_N <= self.u1_initial_N <= self.u1_max_N:
            raise _FIELDS.fail("u1_initial_N", f"must lie within [u1_min_N, u1_max_N] (got {self.u1_initial_N:g})")

    @property
    def u1_reset_N(self) -> float:
        """The thrust u_{1,k-1} assumed at reset: ``u1_initial_N`` or the model's hover thrust."""
        return self.m_kg * self.g_mps2 if self.u1_initial_N is None else self.u1_initial_N

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """All accepted setting names."""
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_settings(cls, settings: Mapping[str, Any]) -> Self:
        """Build from a mapping of setting name -> value; missing keys take their defaults."""
        if not isinstance(settings, Mapping):
            raise ConfigError(f"{SECTION}: settings must be a mapping (got {type(settings).__name__})")
        allowed = cls.keys()
        for key in settings:
            if key not in allowed:
                raise ConfigError(f"{SECTION}: unknown key {key!r} (allowed: {', '.join(allowed)})")
        return cls(**settings)

    @classmethod
    def describe(cls) -> list[tuple[str, Any, str]]:
        """(name, default, doc) of every setting, for documentation and reports."""
        return [(f.name, f.default if f.default is not MISSING else None, f.metadata["doc"]) for f in fields(cls)]


@dataclass(frozen=True, kw_only=True)
class IndiConfig(CommonConfig):
    """INDI controller settings: the common ones plus the outer-loop gains."""

    k1_per_s: float = setting(1.0, "Divergence-tracking gain k1 in nu1 = k1*(theta* - y1) [1/s].", gt=0.0)
    k2_per_s: float = setting(2.0, "Divergence-difference gain k2 in nu2 = -k2*y2 [1/s].", gt=0.0)


@dataclass(frozen=True, kw_only=True)
class PidConfig(CommonConfig):
    """PID baseline settings: the common ones plus the gains produced by ``pid_tuning.tune_pid()``."""

    kp1_Ns: float = setting(8.05, "Thrust PID proportional gain on e1 = theta* - y1 [N.s].", ge=0.0)
    ki1_N: float = setting(8.22, "Thrust PID integral gain [N].", ge=0.0)
    kd1_Ns2: float = setting(0.0, "Thrust PID derivative gain (on -y1_dot) [N.s^2].", ge=0.0)
    kp2_Nms: float = setting(0.363, "Roll PID proportional gain on e2 = -y2 [N.m.s].", ge=0.0)
    ki2_Nm: float = setting(3.65, "Roll PID integral gain [N.m].", ge=0.0)
    kd2_Nms2: float = setting(0.0, "Roll PID derivative gain (on -y2_dot) [N.m.s^2].", ge=0.0)


@dataclass(frozen=True, kw_only=True)
class IndiSoftConfig(CommonConfig):
    """``indi-soft``: INDI divergence descent on late-frame Kalman estimates, then the final touchdown manoeuvre.

    Of the common settings, ``epsilon_y_per_s`` is not used (roll engages by the manoeuvre's timing, not on
    |y2|), ``drift_compensation`` must stay "off" (drift is compensated through the attitude, not the thrust) and
    so ``k3_per_s``, ``drift_min_abs_sin_phi``, ``drift_weight`` are not used either;
    ``derivative``/``derivative_cutoff_hz`` only shape the recorded raw ``y*_dot`` signals. The attitude loop
    (``attitude_hold_*``) runs from the start and tracks the lateral guidance's tilt.
    """

    effectiveness: str = setting(
        "exact",
        "Thrust factor in the control effectiveness: 'paper' = 1 + phi*tan(alpha) (small angle), "
        "'exact' = cos(phi - alpha)/cos(alpha) (the estimator's model).",
        choices=("paper", "exact"),
    )
    drift_compensation: str = setting(
        "off", "Thrust-channel drift term: only 'off' (indi-soft steers drift through the attitude).", choices=("off",)
    )
    attitude_hold: bool = setting(True, "Attitude loop active before the roll manoeuvre (tracks the lateral tilt).")
    attitude_hold_kp_per_s2: float = setting(
        36.0,
        "Attitude-loop stiffness [1/s^2]: u2 = -Ixx*(kp*(phi - phi_cmd) + kd*omega), limited to u2_max_Nm.",
        gt=0.0,
    )
    attitude_hold_kd_per_s: float = setting(12.0, "Attitude-loop damping [1/s] (critically damped at 6 rad/s).", gt=0.0)
    k1_per_s: float = setting(1.0, "Divergence-tracking gain k1 in nu1 = k1*(theta* - y1) [1/s] (descent).", gt=0.0)
    final_height_m: float = setting(
        1.0, "The final phase begins when the height source reads at most this [m].", gt=0.0, le=2.0
    )
    final_speed_mps: float = setting(
        0.2, "World vertical descent speed v_f of the final phase [m/s] (about the touchdown speed).", gt=0.0
    )
    k_vz_per_s: float = setting(2.0, "Final-phase vertical speed gain: Zddot* = k*(-v_f - vZ) [1/s].", gt=0.0)
    lateral_kp_per_s2: float = setting(
        0.5, "Lateral guidance stiffness: Yddot* = a_ref + kp*(Y_ref - Y) + kd*(v_ref - vY) [1/s^2].", gt=0.0
    )
    lateral_kd_per_s: float = setting(1.4, "Lateral guidance damping [1/s].", gt=0.0)
    tilt_max_deg: float = setting(
        8.0, "Largest roll the lateral guidance commands [deg] (LND-ATT-001 allows |alpha| + 10).", gt=0.0, lt=10.0
    )
    roll_torque_fraction: float = setting(
        0.8,
        "Planned bang-bang roll moment as a fraction of u2_max_Nm (the rest is left to the tracking feedback).",
        gt=0.0,
        le=1.0,
    )
    roll_kp_per_s2: float = setting(100.0, "Roll-manoeuvre tracking stiffness [1/s^2].", gt=0.0)
    roll_kd_per_s: float = setting(20.0, "Roll-manoeuvre tracking damping [1/s].", gt=0.0)
    build_time_s: float = setting(
        1.0, "Duration of the uphill-speed build before the roll [s] (pre-compensation of g*tan(alpha)).", gt=0.0
    )
    hold_time_s: float = setting(
        0.06, "Planned time aligned with the slope before contact [s] (timing margin of the roll).", ge=0.0
    )
    k_vz_terminal_per_s: float = setting(
        6.0, "Vertical speed gain during the roll and the hold (terminal law) [1/s].", gt=0.0
    )
    terminal_speed_min_mps: float = setting(0.1, "Slowest descent speed the terminal law may ask for [m/s].", gt=0.0)
    terminal_speed_max_mps: float = setting(
        0.28, "Fastest descent speed the terminal law may ask for [m/s] (below the 0.3 m/s strict limit).", gt=0.0
    )
    terminal_min_s: float = setting(
        0.05, "Shortest time to contact the terminal law plans with [s] (bounds its gain near contact).", gt=0.0
    )
    contact_watchdog_s: float = setting(
        0.1, "No contact this long after the planned contact: descend relative to the terrain instead [s].", ge=0.0
    )
    clearance_m: float = setting(
        0.02, "Least planned height of the lower foot above the terrain during the roll [m].", ge=0.0
    )
    div_noise_per_s: float = setting(
        0.07, "Estimator: assumed white noise of each local divergence per frame [1/s].", gt=0.0
    )
    ventral_noise_per_s: float = setting(0.07, "Estimator: assumed white noise of the ventral flow [1/s].", gt=0.0)
    flow_noise_prop: float = setting(0.1, "Estimator: assumed proportional noise of the flows [-].", ge=0.0)
    accel_psd_m2ps3: float = setting(0.02, "Estimator: white acceleration noise of the model (PSD) [m^2/s^3].", gt=0.0)
    bias_psd_m2ps5: float = setting(
        0.05, "Estimator: random-walk PSD of the model acceleration bias [m^2/s^5].", gt=0.0
    )


@dataclass(frozen=True, kw_only=True)
class IndiFlowConfig(IndiSoftConfig):
    """``indi-flow``: ``indi-soft`` on its own height and slope estimates from the flows, the IMU and its thrust
    (:mod:`.flow_scale`), never the oracle's; these are what it assumes before the flows identify them."""

    h_prior_m: float = setting(
        10.0, "Height assumed until the flows identify it [m] (carried along the divergence's integral).", gt=0.0
    )
    h_identified_rel: float = setting(
        0.05, "The height estimate is used once its sigma is below this fraction of it [-].", gt=0.0
    )
    alpha_prior_deg: float = setting(0.0, "Slope assumed until the flows identify it [deg].", ge=-60.0, le=60.0)
    alpha_identified_deg: float = setting(
        10.0, "The slope estimate is used once its sigma (one frame's scatter, a bound) is below this [deg].", gt=0.0
    )
    reference_thrust_fraction: float = setting(
        0.8, "Share of the thrust authority the shaped descent reference may use [-] (docs/controller.md).",
        gt=0.0, le=1.0,
    )  # fmt: skip
    max_slope_deg: float = setting(
        50.0, "Steepest slope the vehicle lands on: steeper and the landing is aborted [deg] (docs/controller.md).",
        gt=0.0, lt=90.0,
    )  # fmt: skip
    abort_min_frames: int = setting(
        30, "Camera frames in the slope fit before it may abort a landing (its scatter needs them) [-].", ge=3
    )
    abort_sigmas: float = setting(
        2.0, "Abort only when |tan(alpha_est)| less this many of its sigmas exceeds tan(max_slope_deg) [-].", ge=0.0
    )
    abort_climb_mps: float = setting(0.3, "World vertical speed of the climb after an abort [m/s].", gt=0.0)
    abort_climb_s: float = setting(5.0, "Duration of the climb after an abort, then a hover [s].", ge=0.0)
