"""What a recording plots and how it looks: entity paths, plot series, colours, sizes; declared once as data.

Plain data only (no rerun import): :mod:`slopeland.verification.recording.writer` turns it into static Rerun styling.
A plot series names a *signal*: a trace column, a derived signal (``recording.DERIVED``) or an epsilon_y band.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..cosim.trace import DRIFT

Rgb = tuple[int, int, int]

APPLICATION_ID = "slopeland"
SIM_TIME = "sim_time"
STEP = "step"

PLOTS_ROOT = "/plots"
WORLD = "/world"
EVENTS_ROOT = "/events"
RUN_EVENTS = f"{EVENTS_ROOT}/run"
VERDICT_EVENTS = f"{EVENTS_ROOT}/verdicts"

TERRAIN = f"{WORLD}/terrain"
TRAJECTORY = f"{WORLD}/trajectory"
PATH = f"{WORLD}/path"
SITE = f"{WORLD}/intended_site"
SITE_LABEL = f"{WORLD}/labels/intended_site"
TOUCHDOWN = f"{WORLD}/touchdown"
TOUCHDOWN_LABEL = f"{WORLD}/labels/touchdown"
CAMERA_RAYS = f"{WORLD}/camera_rays"
LANDER = f"{WORLD}/lander"
BODY = f"{LANDER}/body"
CAMERAS = f"{LANDER}/cameras"
LEGS = f"{LANDER}/legs"
THRUST = f"{LANDER}/thrust"

EPS_UPPER = "epsilon_y_upper"
EPS_LOWER = "epsilon_y_lower"


@dataclass(frozen=True)
class Series:
    """One line of a plot: the signal it draws, its legend name and colour."""

    signal: str
    name: str
    color: Rgb
    width: float = 1.5


@dataclass(frozen=True)
class Plot:
    """One time-series view: entity ``/plots/<key>`` holding all its series as one multi-scalar."""

    key: str
    title: str
    series: tuple[Series, ...]

    @property
    def entity(self) -> str:
        return f"{PLOTS_ROOT}/{self.key}"


BLUE: Rgb = (31, 119, 180)
GREEN: Rgb = (44, 160, 44)
RED: Rgb = (214, 39, 40)
PURPLE: Rgb = (148, 103, 189)
GREY: Rgb = (127, 127, 127)
LIGHT_BLUE: Rgb = (130, 180, 220)
LIGHT_RED: Rgb = (240, 150, 150)
ORANGE: Rgb = (255, 127, 14)
LIMIT_COLORS: dict[str, Rgb] = {"must": (200, 0, 0), "should": ORANGE, "actuator": GREY}
"""Limit lines by what sets them: a must requirement, a should one only, the plant's actuator range."""
LIMIT_WIDTH = 1.0


def _command_plot(key: str, title: str) -> Plot:
    """A command's plot: commanded, applied (after the actuator) and, where it differs, the demand before the
    controller's saturation."""
    return Plot(key, title, (Series(key, f"{key} commanded", ORANGE), Series(f"{key}_applied", f"{key} applied", BLUE),
                             Series(f"{key}_demand", f"{key} demanded", GREY, 1.0)))  # fmt: skip


#: The plots in the order of the paper's figures (h, hdot, y1, y2, phi, u1, u2), the disturbance inputs (in the
#: recordings of disturbed landings only: a plot without its signals is left out), then the flow observables.
#: (Plain ASCII where the viewer's font lacks a glyph: it has no combining dot for ḣ.)
PLOTS: tuple[Plot, ...] = (
    Plot("h", "height h [m]", (Series("h", "h", BLUE), Series("h_est", "h estimate", ORANGE))),
    Plot("hdot", "vertical speed vZ and dh/dt [m/s]", (Series("vZ", "vZ", BLUE), Series("hdot", "dh/dt", GREY, 1.0))),
    Plot("y1", "mean divergence y1 [1/s]", (Series("y1", "y1", BLUE), Series("setpoint", "θ*", GREY))),
    Plot(
        "y2",
        "divergence difference y2 [1/s]",
        (
            Series("y2", "y2", BLUE),
            Series(EPS_UPPER, "+ε_y", GREY, 1.0),
            Series(EPS_LOWER, "−ε_y", GREY, 1.0),
        ),
    ),
    Plot("drift", "lateral drift Y − Y(0) [m]", (Series(DRIFT, "Y − Y(0)", BLUE),)),
    Plot("vY", "lateral speed vY [m/s]", (Series("vY", "vY", BLUE),)),
    Plot(
        "phi",
        "roll φ and slope α [deg]",
        (Series("phi_deg", "φ", BLUE), Series("alpha_deg", "α", GREY), Series("alpha_est_deg", "α estimate", ORANGE)),
    ),
    Plot("roll_error", "roll error φ − α [deg]", (Series("roll_error_deg", "φ − α", BLUE),)),
    _command_plot("u1", "thrust u1 [N]"),
    _command_plot("u2", "moment u2 [N·m]"),
    Plot(
        "disturbance_force",
        "disturbance forces [N]",
        (Series("F_dist_Y", "F_dist_Y (world Y)", PURPLE), Series("F_dist_Z", "F_dist_Z (world Z)", GREEN)),
    ),
    Plot("disturbance_moment", "disturbance moment [N·m]", (Series("M_dist", "M_dist", PURPLE),)),
    Plot(
        "ventral_flow",
        "ventral flow ϑ_y [1/s]",
        (Series("ventral_flow", "ϑ_y", GREEN), Series("meas_ventral_flow", "ϑ_y measured", PURPLE)),
    ),
    Plot(
        "divergence",
        "local divergences ϑ_L, ϑ_R [1/s]",
        (
            Series("div_L", "ϑ_L", BLUE),
            Series("div_R", "ϑ_R", RED),
            Series("meas_div_L", "ϑ_L measured", LIGHT_BLUE, 1.0),
            Series("meas_div_R", "ϑ_R measured", LIGHT_RED, 1.0),
        ),
    ),
)

#: The plot showing a checked signal, by the first trace column the check reads (limit lines go there).
PLOT_OF_SIGNAL: dict[str, str] = {
    "h": "h", "vZ": "hdot", "y2": "y2", "Y": "drift", "vY": "vY", "phi_deg": "phi", "roll_error_deg": "roll_error",
    "u1": "u1", "u2": "u2", "u1_demand": "u1", "u2_demand": "u2",
}  # fmt: skip
#: Actuator limits drawn on the command plots: plot -> (plant parameter, its sign(s)).
ACTUATOR_LIMITS: dict[str, tuple[str, tuple[float, ...]]] = {"u1": ("u1_max", (1.0,)), "u2": ("u2_max", (1.0, -1.0))}

#: Series plotted only where they differ from another: measurements from the truth they measure, the demand
#: before the controller's saturation from the command it became.
SHOWN_IF_DIFFERENT: dict[str, str] = {
    "meas_div_L": "div_L",
    "meas_div_R": "div_R",
    "meas_ventral_flow": "ventral_flow",
    "u1_demand": "u1",
    "u2_demand": "u2",
}

# Scene styling. Radii are in UI points (size independent of the zoom and of the lander's size).
TERRAIN_COLOR: Rgb = (139, 90, 43)
TRAJECTORY_COLOR: Rgb = (120, 120, 120)
BODY_COLOR: Rgb = (70, 70, 70)
CAMERA_COLOR: Rgb = BLUE
RAY_COLOR: Rgb = (160, 200, 235)
THRUST_COLOR: Rgb = ORANGE
SITE_COLOR: Rgb = GREEN
TOUCHDOWN_COLOR: Rgb = RED
LINE_UI_POINTS = 1.5
MARKER_UI_POINTS = 5.0
PATH_UI_POINTS = 1.2
LABEL_DROP_OF_B_C = (2.0, 4.0)  # labels of the intended site and the touchdown point: this many b_c below them
FRAME_HEIGHT_M = 1.5  # the scene opens on the last metres: the body's path below this height above the terrain
FRAME_MARGIN_OF_B_C = 2.0  # ... with this margin around it, the sites and the lander
DRAW_ORDER_BODY = 40.0  # the lander above everything else
DRAW_ORDER_PATH = 5.0

BODY_HALF_HEIGHT_OF_B_C = 0.25  # body box half height, as a fraction of b_c
THRUST_MAX_LENGTH_OF_B_C = 3.0  # thrust arrow length at the largest applied thrust, in units of b_c
TERRAIN_MARGIN_OF_SPAN = 0.2  # terrain extends this fraction of the flown Y span beyond it on each side
TERRAIN_MARGIN_OF_B_C = 12.0  # ... and at least this many b_c (wider than the opening frame)
