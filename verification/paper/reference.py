"""The seed paper's published numbers (Ho & Zhou, IAC 2025) and the ids of its experiments, in one place.

Nothing else in slopeland repeats them.

Tables 1 and 2 are copied digit for digit. The paper prints no numbers for Fig. 4's uncompensated landings;
:data:`FIG4_DRIFT_OFF_APPROX_M` is read off the axis ticks of its rightmost panels (``anime_x_comp``: the
touchdown is framed at Y ~ -16, -98, -238 m with Z ~ Y tan(alpha)), good to about +-2 m.
"""

from __future__ import annotations

#: Divergence setpoints of Table 1 / Fig. 2 [1/s].
SETPOINTS_PER_S: tuple[float, ...] = (-0.1, -0.2, -0.3)
#: Slopes of Table 2 / Figs. 3 and 4 [deg].
SLOPES_DEG: tuple[float, ...] = (10.0, 20.0, 30.0)
#: Setpoint of every sloped landing (Section 5) [1/s].
SLOPE_SETPOINT_PER_S = -0.2
#: Controllers compared in both tables, in table order (slopeland registry names).
CONTROLLERS: tuple[str, ...] = ("indi", "pid")

#: Table 1: RMSE of divergence tracking on horizontal terrain [1/s], per controller, aligned with SETPOINTS_PER_S.
TABLE1_RMSE_DIV: dict[str, tuple[float, ...]] = {
    "indi": (0.0112, 0.0310, 0.0569),
    "pid": (0.0352, 0.0541, 0.0735),
}

#: Table 2 (with drift compensation), per controller and metric, aligned with SLOPES_DEG. Metric names are the
#: runner's: ``rmse_y2`` RMSE of y2 regulation [1/s], ``phi_touchdown_deg`` final roll angle phi_f [deg],
#: ``y_drift`` lateral drift Y_drift [m].
TABLE2: dict[str, dict[str, tuple[float, ...]]] = {
    "indi": {
        "rmse_y2": (0.0150, 0.0119, 0.0104),
        "phi_touchdown_deg": (7.9, 18.6, 31.0),
        "y_drift": (-0.02, -0.14, -0.41),
    },
    "pid": {
        "rmse_y2": (0.1413, 0.1216, 0.1010),
        "phi_touchdown_deg": (9.4, 20.1, 32.2),
        "y_drift": (-0.43, -1.05, -1.75),
    },
}

#: Fig. 4 (rightmost), INDI without drift compensation: lateral drift at touchdown [m], read off the axes (approx.).
FIG4_DRIFT_OFF_APPROX_M: tuple[float, ...] = (-16.0, -98.0, -238.0)


def flat_id(setpoint_per_s: float, controller: str) -> str:
    """ID of the horizontal-terrain landing at this setpoint (Table 1 / Fig. 2) in ``scenarios/paper.toml``."""
    return f"paper-flat-sp{abs(setpoint_per_s):g}-{controller}"


def slope_id(slope_deg: float, controller: str, drift_off: bool = False) -> str:
    """ID of the sloped landing (Table 2 / Fig. 3; ``drift_off``: Fig. 4 rightmost) in ``scenarios/paper.toml``."""
    return f"paper-slope{slope_deg:g}-{controller}" + ("-driftoff" if drift_off else "")


FIGURES = ("fig2_horizontal.png", "fig3_slopes.png", "fig4_trajectories.png")
"""The file names of the reproduced figures, in order (drawn by :mod:`.figures`: matplotlib is imported only when
they are drawn)."""
