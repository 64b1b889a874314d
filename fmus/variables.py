"""The plant contract: every variable of the Lander2D FMU with its value reference, unit and default.

This table is the Python-side source of truth; the model descriptions are generated from it and a test checks
that the value references and defaults agree with the C model (``src/lander2d.h``, ``model_set_defaults``).
External plant FMUs are mapped onto the same contract names (see ``slopeland.verification.cosim.mapping``).
"""

from __future__ import annotations

from dataclasses import dataclass

MODEL_IDENTIFIER = "Lander2D"
#: Instantiation token (FMI 3) / GUID (FMI 2); must equal LANDER2D_TOKEN in src/lander2d.h.
INSTANTIATION_TOKEN = "{5b2f3c1e-7a4d-4e55-9a36-2d1f0c8e6b71}"


@dataclass(frozen=True)
class Variable:
    """One model variable. ``start`` is set for inputs and parameters only."""

    name: str
    value_reference: int
    causality: str  # "input" | "parameter" | "output"
    unit: str
    description: str
    start: float | None = None
    discrete: bool = False
    boolean: bool = False
    display_deg: bool = False
    gt: float | None = None
    """Parameters: exclusive lower bound (the C model refuses values at or below it)."""
    ge: float | None = None
    """Parameters: inclusive lower bound."""


UNITS: dict[str, dict[str, int]] = {
    "s": {"s": 1},
    "m": {"m": 1},
    "kg": {"kg": 1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "N.m": {"kg": 1, "m": 2, "s": -2},
    "kg.m2": {"kg": 1, "m": 2},
    "m/s": {"m": 1, "s": -1},
    "m/s2": {"m": 1, "s": -2},
    "rad/s": {"rad": 1, "s": -1},
    "1/s": {"s": -1},
}
#: Units that get a degree display unit (factor rad -> deg).
DEG_DISPLAY = {"rad": "deg", "rad/s": "deg/s"}
RAD_TO_DEG = 57.29577951308232


def _in(name: str, vr: int, unit: str, desc: str) -> Variable:
    return Variable(name, vr, "input", unit, desc, start=0.0)


def _par(name: str, vr: int, unit: str, desc: str, start: float, deg: bool = False, *,
         gt: float | None = None, ge: float | None = None) -> Variable:  # fmt: skip
    return Variable(name, vr, "parameter", unit, desc, start=start, display_deg=deg, gt=gt, ge=ge)


def _out(name: str, vr: int, unit: str, desc: str, discrete: bool = False, deg: bool = False) -> Variable:
    return Variable(name, vr, "output", unit, desc, discrete=discrete, display_deg=deg)


VARIABLES: tuple[Variable, ...] = (
    _in("u1", 1, "N", "Thrust command along the body z axis (saturated to [0, u1_max])"),
    _in("u2", 2, "N.m", "Roll moment command (saturated to [-u2_max, u2_max])"),
    _in("F_dist_Y", 3, "N", "Disturbance force along the world Y axis, on the body centre (default 0)"),
    _in("F_dist_Z", 4, "N", "Disturbance force along the world Z axis (up), on the body centre (default 0)"),
    _in("M_dist", 5, "N.m", "Disturbance moment about the body x axis, in the sense of u2 (default 0)"),
    _par("m", 10, "kg", "Vehicle mass", 0.7, gt=0.0),
    _par("Ixx", 11, "kg.m2", "Moment of inertia about the body x axis", 0.01, gt=0.0),
    _par("g", 12, "m/s2", "Gravitational acceleration (Mars)", 3.721, ge=0.0),
    _par("b_c", 13, "m", "Distance of each camera from the body centre along the body axis", 0.15, ge=0.0),
    _par("alpha", 14, "rad", "Terrain inclination (alpha > 0 raises the terrain towards +Y)", 0.0, deg=True),
    _par("Y0", 15, "m", "Initial lateral position of the body centre", 0.0),
    _par("Z0", 16, "m", "Initial altitude of the body centre (terrain passes through the origin)", 10.0),
    _par("phi0", 17, "rad", "Initial roll angle (phi > 0 lifts the right camera)", 0.0, deg=True),
    _par("vY0", 18, "m/s", "Initial lateral velocity", 0.0),
    _par("vZ0", 19, "m/s", "Initial vertical velocity", 0.0),
    _par("omega0", 20, "rad/s", "Initial roll rate", 0.0, deg=True),
    _par("tau_u1", 21, "s", "Thrust actuator first-order lag time constant (0 = ideal)", 0.0, ge=0.0),
    _par("tau_u2", 22, "s", "Roll-moment actuator first-order lag time constant (0 = ideal)", 0.0, ge=0.0),
    _par("u1_max", 23, "N", "Thrust saturation", 8.0, gt=0.0),
    _par("u2_max", 24, "N.m", "Roll-moment saturation (symmetric)", 0.2, ge=0.0),
    _par("h_contact", 25, "m", "Camera-to-foot height: touchdown when min(h_L, h_R) = h_contact", 0.1, gt=0.0),
    _par("internal_step", 26, "s", "Largest fixed RK4 step inside doStep", 1e-3, gt=0.0),
    _out("Y", 30, "m", "Lateral position of the body centre"),
    _out("Z", 31, "m", "Altitude of the body centre"),
    _out("phi", 32, "rad", "Roll angle", deg=True),
    _out("vY", 33, "m/s", "Lateral velocity"),
    _out("vZ", 34, "m/s", "Vertical velocity"),
    _out("omega", 35, "rad/s", "Roll rate", deg=True),
    _out("h", 36, "m", "Height of the body centre above the terrain, Z - Y tan(alpha)"),
    _out("h_L", 37, "m", "Height of the left camera above the terrain (exact eq:height)"),
    _out("h_R", 38, "m", "Height of the right camera above the terrain (exact eq:height)"),
    _out("hdot", 39, "m/s", "Rate of change of h, vZ - vY tan(alpha)"),
    _out("hdot_L", 40, "m/s", "Rate of change of h_L"),
    _out("hdot_R", 41, "m/s", "Rate of change of h_R"),
    _out("div_L", 42, "1/s", "Ideal local flow divergence of the left camera, hdot_L / h_L"),
    _out("div_R", 43, "1/s", "Ideal local flow divergence of the right camera, hdot_R / h_R"),
    _out("ventral_flow", 44, "1/s", "Ideal ventral flow, vY / h"),
    _out("u1_applied", 45, "N", "Thrust acting on the vehicle (after saturation and lag)"),
    _out("u2_applied", 46, "N.m", "Roll moment acting on the vehicle (after saturation and lag)"),
    _out("t_contact", 47, "s", "Touchdown instant (0 before contact)", discrete=True),
    _out("Y_contact", 48, "m", "Y at touchdown (0 before contact)", discrete=True),
    _out("Z_contact", 49, "m", "Z at touchdown (0 before contact)", discrete=True),
    _out("phi_contact", 50, "rad", "Roll angle at touchdown (0 before contact)", discrete=True, deg=True),
    _out("vY_contact", 51, "m/s", "Lateral velocity at touchdown (0 before contact)", discrete=True),
    _out("vZ_contact", 52, "m/s", "Vertical velocity at touchdown (0 before contact)", discrete=True),
    _out("omega_contact", 53, "rad/s", "Roll rate at touchdown (0 before contact)", discrete=True, deg=True),
    Variable(
        "contact",
        60,
        "output",
        "",
        "True from the touchdown instant on (latched)",
        discrete=True,
        boolean=True,
    ),
)

BY_NAME: dict[str, Variable] = {v.name: v for v in VARIABLES}
PARAMETER_DEFAULTS: dict[str, float] = {
    v.name: v.start for v in VARIABLES if v.causality == "parameter" and v.start is not None
}
