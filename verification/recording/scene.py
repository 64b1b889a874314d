"""The 2D landing scene of a recording: terrain, trajectory, sites, and the lander drawn at every step.

World frame: Y to the right, Z up, terrain through the origin at height ``Y tan(alpha)``. Rerun's 2D views
draw y downward, so ``/world`` carries a static ``scale = (1, -1, 1)``; everything below it is in world
coordinates.

Per step, sent as columns (one row per trace row): the lander transform (translation (Y, Z), rotation phi
about the view normal) at ``/world/lander``, the thrust arrow in the body frame (along body Z, length
proportional to ``u1_applied``) and the camera rays in the world frame (straight down from each camera, length
h_L / h_R, so their tips lie on the terrain). The body box, the cameras at body Y = -/+ b_c and the legs
(h_contact below the cameras) are static in the body frame and move with the transform.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr

from . import style as st


def camera_positions(Y: np.ndarray, Z: np.ndarray, phi: np.ndarray, b_c_m: float) -> np.ndarray:
    """World positions of the left and right cameras, shape (N, 2, 2): [row, (L, R), (Y, Z)]."""
    axis = np.column_stack([np.cos(phi), np.sin(phi)])  # body Y axis in the world frame
    centre = np.column_stack([Y, Z])
    return np.stack([centre - b_c_m * axis, centre + b_c_m * axis], axis=1)


def terrain_points(Y: np.ndarray, alpha_rad: float, b_c_m: float) -> np.ndarray:
    """End points (2, 2) of the terrain line, covering the flown Y range plus a margin."""
    span = float(np.ptp(Y))
    margin = max(st.TERRAIN_MARGIN_OF_SPAN * span, st.TERRAIN_MARGIN_OF_B_C * b_c_m)
    ends = np.array([np.min(Y) - margin, np.max(Y) + margin])
    return np.column_stack([ends, ends * np.tan(alpha_rad)])


def thrust_vectors(u1_applied: np.ndarray, b_c_m: float) -> np.ndarray:
    """Thrust arrows (N, 2) in the body frame: along body Z, the largest one THRUST_MAX_LENGTH_OF_B_C b_c."""
    largest = float(np.max(np.abs(u1_applied), initial=0.0))
    scale = st.THRUST_MAX_LENGTH_OF_B_C * b_c_m / largest if largest > 0.0 else 0.0
    return np.column_stack([np.zeros_like(u1_applied), scale * u1_applied])


def z_rotation_quaternions(phi: np.ndarray) -> np.ndarray:
    """Quaternions (N, 4), xyzw, of rotations by phi about the z axis (the 2D view's normal)."""
    zeros = np.zeros_like(phi)
    return np.column_stack([zeros, zeros, np.sin(phi / 2.0), np.cos(phi / 2.0)])


def terrain_point(Y: float, alpha_rad: float) -> list[float]:
    """The terrain point (Y, Y tan alpha)."""
    return [Y, Y * np.tan(alpha_rad)]


def log_static_scene(
    rec: rr.RecordingStream, columns: Mapping[str, np.ndarray], *, b_c_m: float, h_contact_m: float
) -> None:
    """The y-up frame, terrain, flown trajectory (faint), intended site (Y0 on the terrain) and the lander's parts.

    Labels sit on their own points below the terrain (``LABEL_DROP_OF_B_C``), so the site and touchdown labels
    never cover each other or the lander; the lander's parts are drawn above everything (``DRAW_ORDER_BODY``).
    """
    Y, alpha = columns["Y"], float(columns["alpha"][0])
    line, marker = rr.Radius.ui_points(st.LINE_UI_POINTS), rr.Radius.ui_points(st.MARKER_UI_POINTS)
    site = terrain_point(float(Y[0]), alpha)
    body = {"draw_order": st.DRAW_ORDER_BODY}
    static = {
        st.WORLD: rr.Transform3D(scale=[1.0, -1.0, 1.0]),
        st.TERRAIN: rr.LineStrips2D([terrain_points(Y, alpha, b_c_m)], colors=st.TERRAIN_COLOR, radii=line),
        st.TRAJECTORY: rr.LineStrips2D(
            [np.column_stack([Y, columns["Z"]])], colors=st.TRAJECTORY_COLOR, radii=rr.Radius.ui_points(0.5)
        ),
        st.SITE: rr.Points2D([site], colors=st.SITE_COLOR, radii=marker),
        st.SITE_LABEL: _label(site, "intended site", st.LABEL_DROP_OF_B_C[0] * b_c_m, st.SITE_COLOR),
        st.BODY: rr.Boxes2D(
            half_sizes=[b_c_m, st.BODY_HALF_HEIGHT_OF_B_C * b_c_m], colors=st.BODY_COLOR, radii=line, **body
        ),
        st.CAMERAS: rr.Points2D([[-b_c_m, 0.0], [b_c_m, 0.0]], colors=st.CAMERA_COLOR, radii=marker, **body),
        st.LEGS: rr.LineStrips2D(
            [[[side, 0.0], [side, -h_contact_m]] for side in (-b_c_m, b_c_m)],
            colors=st.BODY_COLOR,
            radii=line,
            **body,
        ),
        st.THRUST: rr.Arrows2D.from_fields(colors=st.THRUST_COLOR, radii=line, draw_order=st.DRAW_ORDER_BODY),
        st.CAMERA_RAYS: rr.Arrows2D.from_fields(colors=st.RAY_COLOR, radii=line),
    }
    for entity, archetype in static.items():
        rec.log(entity, archetype, static=True)


def _label(point: Sequence[float], text: str, drop_m: float, colour: st.Rgb) -> rr.LineStrips2D:
    """A thin leader from ``point`` down by ``drop_m``, labelled at its end."""
    end = [point[0], point[1] - drop_m]
    return rr.LineStrips2D([[list(point), end]], colors=colour, radii=rr.Radius.ui_points(0.5), labels=[text],
                           show_labels=True)  # fmt: skip


def send_path(rec: rr.RecordingStream, indexes: Sequence[rr.TimeColumn], columns: Mapping[str, np.ndarray]) -> None:
    """The body centre as one point per row: with the blueprint's visible time range it grows with time."""
    positions = np.column_stack([columns["Y"], columns["Z"]])
    rec.log(st.PATH, rr.Points2D.from_fields(colors=st.TRAJECTORY_COLOR, radii=rr.Radius.ui_points(st.PATH_UI_POINTS),
                                             draw_order=st.DRAW_ORDER_PATH), static=True)  # fmt: skip
    rec.send_columns(st.PATH, indexes=indexes, columns=rr.Points2D.columns(positions=positions))


def visual_bounds(columns: Mapping[str, np.ndarray], b_c_m: float, Y_touchdown_m: float | None) -> tuple:
    """((Y min, Y max), (Z min, Z max)) the scene opens on: the last metres of the descent and the touchdown site.

    The rows whose height above the terrain is below ``FRAME_HEIGHT_M`` (at least the last row), the touchdown
    point, the intended site when it lies within that frame's width of it, and a margin of a few b_c.
    """
    Y, Z, alpha = columns["Y"], columns["Z"], float(columns["alpha"][0])
    h = columns["h"] if "h" in columns else Z - Y * np.tan(alpha)
    low = h <= st.FRAME_HEIGHT_M
    low[-1] = True
    ys, zs = list(Y[low]), list(Z[low])
    for y in ([] if Y_touchdown_m is None else [Y_touchdown_m]) + [float(Y[0])]:
        point = terrain_point(y, alpha)
        if y != float(Y[0]) or abs(y - float(Y[-1])) <= 2 * st.FRAME_HEIGHT_M:
            ys.append(point[0])
            zs.append(point[1])
    margin = st.FRAME_MARGIN_OF_B_C * b_c_m
    zs.append(min(zs) - st.LABEL_DROP_OF_B_C[1] * b_c_m)  # the labels below the terrain
    return (min(ys) - margin, max(ys) + margin), (min(zs) - margin, max(zs) + margin)


def send_lander(
    rec: rr.RecordingStream, indexes: Sequence[rr.TimeColumn], columns: Mapping[str, np.ndarray], b_c_m: float
) -> None:
    """The lander pose, thrust arrow and camera rays at every row, as columns."""
    Y, Z, phi = columns["Y"], columns["Z"], columns["phi"]
    n = len(Y)
    rec.send_columns(
        st.LANDER,
        indexes=indexes,
        columns=rr.Transform3D.columns(
            translation=np.column_stack([Y, Z, np.zeros(n)]), quaternion=z_rotation_quaternions(phi)
        ),
    )
    if "u1_applied" in columns:
        rec.send_columns(
            st.THRUST,
            indexes=indexes,
            columns=rr.Arrows2D.columns(vectors=thrust_vectors(columns["u1_applied"], b_c_m)),
        )
    if "h_L" in columns and "h_R" in columns:
        down = np.zeros((n, 2, 2))
        down[:, :, 1] = -np.column_stack([columns["h_L"], columns["h_R"]])
        rays = rr.Arrows2D.columns(
            origins=camera_positions(Y, Z, phi, b_c_m).reshape(-1, 2), vectors=down.reshape(-1, 2)
        )
        rec.send_columns(st.CAMERA_RAYS, indexes=indexes, columns=rays.partition(np.full(n, 2)))


def send_touchdown(rec: rr.RecordingStream, indexes: Sequence[rr.TimeColumn], Y_touchdown_m: float, alpha_rad: float,
                   b_c_m: float) -> None:  # fmt: skip
    """The touchdown point on the terrain and its label, appearing at the touchdown time (``indexes``: that row)."""
    point = terrain_point(Y_touchdown_m, alpha_rad)
    marker = rr.Points2D.columns(
        positions=[point], colors=[st.TOUCHDOWN_COLOR], radii=[rr.Radius.ui_points(st.MARKER_UI_POINTS)]
    )
    rec.send_columns(st.TOUCHDOWN, indexes=indexes, columns=marker)
    leader = [point, [point[0], point[1] - st.LABEL_DROP_OF_B_C[1] * b_c_m]]
    rec.log(st.TOUCHDOWN_LABEL, rr.LineStrips2D.from_fields(colors=st.TOUCHDOWN_COLOR, show_labels=True,
                                                            radii=rr.Radius.ui_points(0.5)), static=True)  # fmt: skip
    rec.send_columns(st.TOUCHDOWN_LABEL, indexes=indexes,
                     columns=rr.LineStrips2D.columns(strips=[leader], labels=["touchdown"]))  # fmt: skip
