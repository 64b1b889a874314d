"""Shared driver and closed forms for the Lander2D FMU tests (test_fmu_physics.py, test_fmu_interface.py).

Holds no tests itself (the ``test_`` prefix only keeps the helper next to the modules that use it).
:class:`Lander` drives one instance through FMPy's ``FMU2Slave``/``FMU3Slave`` behind one interface, with the
FMU's log messages captured; the functions below it are the paper's equations written out independently of
the C model (eq:dynamics, the exact eq:height geometry, eq:observation, eq:observation2).
"""

from __future__ import annotations

import atexit
import ctypes
import functools
import math
import shutil
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64

from slopeland.fmus.build import ensure_fmu
from slopeland.fmus.variables import PARAMETER_DEFAULTS, VARIABLES

FMI_VERSIONS = (3, 2)
_POSITIONS = ("t_touchdown", "y_drift", "other_foot_gap_m", "phi_touchdown_deg", "roll_error_touchdown_deg")
AGREEMENT_TOLERANCES = {  # docs/plant.md, "Agreement with the built-in plant"
    **dict.fromkeys((*_POSITIONS, "max_abs_phi_deg"), 1e-6),
    **dict.fromkeys(("vz_touchdown", "vy_touchdown", "v_normal_touchdown", "v_tangential_touchdown"), 2e-4),
    **dict.fromkeys(("rmse_div", "rmse_y2", "t_roll_engaged", "h_roll_engaged_m"), 1e-9),
    **dict.fromkeys(("max_u1_N", "min_u1_N", "max_abs_u2_Nm"), 1e-5),
}
"""Largest difference of each touchdown metric between a faithful external plant and the built-in one."""
#: The 17 continuous Real outputs (VR 30..46) and the latched touchdown outputs.
STATE_OUTPUTS = ("Y", "Z", "phi", "vY", "vZ", "omega")
REAL_OUTPUTS = tuple(v.name for v in VARIABLES if v.causality == "output" and not v.discrete)
CONTACT_OUTPUTS = tuple(v.name for v in VARIABLES if v.causality == "output" and v.discrete and not v.boolean)
PARAMETERS = tuple(PARAMETER_DEFAULTS)


def fmi_id(version: int) -> str:
    """Readable pytest id of an FMI version."""
    return f"fmi{version}"


@dataclass(frozen=True)
class ExtractedFMU:
    """An FMU unzipped once, with the model description FMPy reads from it."""

    version: int
    unzip_dir: str
    model_description: fmpy.model_description.ModelDescription

    @classmethod
    def from_dir(cls, version: int, unzip_dir: str | Path) -> ExtractedFMU:
        return cls(version, str(unzip_dir), fmpy.read_model_description(str(unzip_dir)))


@functools.cache
def extracted(version: int) -> ExtractedFMU:
    """The built-in Lander2D FMU of ``version`` (built if needed), extracted once per process."""
    unzip_dir = fmpy.extract(str(ensure_fmu(version)))
    atexit.register(shutil.rmtree, unzip_dir, True)
    return ExtractedFMU.from_dir(version, unzip_dir)


def parameters(**overrides: float) -> dict[str, float]:
    """A complete parameter set: the contract defaults with ``overrides``. Tests always set every parameter."""
    unknown = set(overrides) - set(PARAMETER_DEFAULTS)
    if unknown:
        raise TypeError(f"unknown Lander2D parameters: {sorted(unknown)}")
    return {**PARAMETER_DEFAULTS, **overrides}


class Lander:
    """One Lander2D instance behind a version-independent API; ``messages`` holds (status, text) of its log."""

    def __init__(self, fmu: ExtractedFMU, instance_name: str = "lander") -> None:
        md = fmu.model_description
        self.version = fmu.version
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.messages: list[tuple[int, str]] = []
        self.time = 0.0
        slave_class = FMU3Slave if fmu.version == 3 else FMU2Slave
        self.slave = slave_class(
            guid=md.guid,
            unzipDirectory=fmu.unzip_dir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        if fmu.version == 3:
            self.slave.instantiate(logMessage=self._log_fmi3)
            self._get_real, self._set_real = self.slave.getFloat64, self.slave.setFloat64
        else:
            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log_fmi2)
            self._callbacks.allocateMemory = defaultCallbacks.allocateMemory
            self._callbacks.freeMemory = defaultCallbacks.freeMemory
            self.slave.instantiate(callbacks=self._callbacks)
            self._get_real, self._set_real = self.slave.getReal, self.slave.setReal

    def _log_fmi3(self, env, status, category, message) -> None:
        self.messages.append((status, message.decode()))

    def _log_fmi2(self, env, instance_name, status, category, message) -> None:
        self.messages.append((status, message.decode()))

    # lifecycle
    def enter_initialization(self, start_time: float = 0.0) -> None:
        if self.version == 3:
            self.slave.enterInitializationMode(startTime=start_time)
        else:
            self.slave.setupExperiment(startTime=start_time)
            self.slave.enterInitializationMode()
        self.time = start_time

    def initialize(self, params: dict[str, float], u1: float = 0.0, u2: float = 0.0) -> None:
        """Set every parameter and both inputs, then run through initialisation mode."""
        self.set(**params, u1=u1, u2=u2)
        self.enter_initialization()
        self.slave.exitInitializationMode()

    def reset(self) -> None:
        self.slave.reset()
        self.time = 0.0

    def close(self) -> None:
        self.slave.freeInstance()

    # variables
    def set(self, **values: float) -> None:
        names = list(values)
        self._set_real([self.vr[n] for n in names], [values[n] for n in names])

    def get(self, *names: str) -> np.ndarray:
        return np.array(self._get_real([self.vr[n] for n in names]))

    def __getitem__(self, name: str) -> float:
        return float(self.get(name)[0])

    def outputs(self) -> np.ndarray:
        """Every Real output (continuous and latched touchdown outputs), in contract order."""
        return self.get(*REAL_OUTPUTS, *CONTACT_OUTPUTS)

    @property
    def contact(self) -> bool:
        return bool(self.slave.getBoolean([self.vr["contact"]])[0])

    # stepping: communication points t0 + k h, never accumulated
    def step(self, h: float, n: int = 1) -> None:
        t0 = self.time
        for k in range(n):
            self.slave.doStep(t0 + k * h, h)
        self.time = t0 + n * h

    def step_status(self, h: float) -> int:
        """One doStep through FMPy's raw binding, returning the FMI status (FMPy raises above Warning)."""
        if self.version == 3:
            flags = [fmi3Boolean() for _ in range(3)]
            status = self.slave.fmi3DoStep(
                self.slave.component, self.time, h, fmi3Boolean(True),
                *(ctypes.byref(f) for f in flags), ctypes.byref(fmi3Float64()),
            )  # fmt: skip
        else:
            status = self.slave.fmi2DoStep(self.slave.component, self.time, h, 1)
        self.time = self.time + h  # what the FMU itself does (time = t + h), so both stay bitwise equal
        return status

    def trajectory(self, h: float, n: int, names: tuple[str, ...] = STATE_OUTPUTS) -> np.ndarray:
        """Outputs ``names`` at t = 0, h, ..., n h (rows), stepping from the current time."""
        rows = [self.get(*names)]
        t0 = self.time
        for k in range(n):
            self.slave.doStep(t0 + k * h, h)
            rows.append(self.get(*names))
        self.time = t0 + n * h
        return np.array(rows)


@contextmanager
def open_lander(version: int, instance_name: str = "lander", fmu: ExtractedFMU | None = None):
    """A fresh :class:`Lander` of the built-in FMU (or ``fmu``), freed afterwards."""
    lander = Lander(fmu or extracted(version), instance_name)
    try:
        yield lander
    finally:
        lander.close()


# ---- the paper's equations, independent of the C model ----


def observations(p: dict[str, float], *, Y, Z, phi, vY, vZ, omega) -> dict[str, np.ndarray]:
    """Heights, their rates, local divergences and ventral flow (exact eq:height, eq:observation(2))."""
    b, ta = p["b_c"], math.tan(p["alpha"])
    h = Z - Y * ta
    h_L = h - b * np.sin(phi) + b * np.cos(phi) * ta
    h_R = h + b * np.sin(phi) - b * np.cos(phi) * ta
    hdot = vZ - vY * ta
    dhdot = b * omega * np.cos(phi - p["alpha"]) / math.cos(p["alpha"])
    hdot_L, hdot_R = hdot - dhdot, hdot + dhdot
    return {
        "h": h, "h_L": h_L, "h_R": h_R, "hdot": hdot, "hdot_L": hdot_L, "hdot_R": hdot_R,
        "div_L": hdot_L / h_L, "div_R": hdot_R / h_R, "ventral_flow": vY / h,
    }  # fmt: skip


def constant_acceleration(p: dict[str, float], aY: float, aZ: float, t: np.ndarray) -> np.ndarray:
    """Rows (Y, Z, vY, vZ) at times ``t`` under constant accelerations (eq:dynamics with phi and u1 fixed)."""
    return np.column_stack(
        [
            p["Y0"] + p["vY0"] * t + 0.5 * aY * t**2,
            p["Z0"] + p["vZ0"] * t + 0.5 * aZ * t**2,
            p["vY0"] + aY * t,
            p["vZ0"] + aZ * t,
        ]
    )


def lander_rhs(p: dict[str, float], u1: float, u2: float):
    """Right-hand side of eq:dynamics with first-order actuator lags, state (Y, Z, phi, vY, vZ, omega, u1a, u2a).

    ``u1``, ``u2`` are the already saturated commands.
    """

    def rhs(_t, x):
        _, _, phi, vY, vZ, omega, u1a, u2a = x
        du1 = (u1 - u1a) / p["tau_u1"] if p["tau_u1"] > 0 else 0.0
        du2 = (u2 - u2a) / p["tau_u2"] if p["tau_u2"] > 0 else 0.0
        thrust = u1a / p["m"]
        return np.array(
            [vY, vZ, omega, -thrust * math.sin(phi), thrust * math.cos(phi) - p["g"], u2a / p["Ixx"], du1, du2]
        )

    return rhs


def initial_state(p: dict[str, float], u1a: float, u2a: float) -> np.ndarray:
    return np.array([p["Y0"], p["Z0"], p["phi0"], p["vY0"], p["vZ0"], p["omega0"], u1a, u2a])


def ballistic_contact(p: dict[str, float]) -> tuple[float, dict[str, float]]:
    """Touchdown of an unpowered, non-rotating lander: first t with min(h_L, h_R) = h_contact, and the state then.

    With u1 = 0 and omega0 = 0, phi stays phi0, so both camera offsets from h are constant and
    min(h_L, h_R) - h_contact = h0 + off + hdot0 t - g t^2 / 2 is a quadratic in t.
    """
    b, ta, phi = p["b_c"], math.tan(p["alpha"]), p["phi0"]
    off = -abs(b * math.sin(phi) - b * math.cos(phi) * ta)  # the lower camera's offset from h
    gap0 = p["Z0"] - p["Y0"] * ta + off - p["h_contact"]
    hdot0 = p["vZ0"] - p["vY0"] * ta
    t = (hdot0 + math.sqrt(hdot0**2 + 2.0 * p["g"] * gap0)) / p["g"]
    state = {
        "Y": p["Y0"] + p["vY0"] * t,
        "Z": p["Z0"] + p["vZ0"] * t - 0.5 * p["g"] * t**2,
        "phi": phi,
        "vY": p["vY0"],
        "vZ": p["vZ0"] - p["g"] * t,
        "omega": 0.0,
    }
    return t, state
