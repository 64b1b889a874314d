"""Rerun recordings: read back with ``rr.chunk.RrdReader`` and compared with the trace they were written from.

The traces are a closed-form landing: h = h0 exp(theta* t) above a slope, phi ramping smoothly to alpha, a
small lateral drift; every standard column is filled consistently from that. The expected plot layout is
spelled out here (not taken from the writer's style table), so a wrong column, order or unit fails.
"""

from __future__ import annotations

import multiprocessing
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from slopeland.verification.cosim.trace import Trace
from slopeland.verification.monitors.verdict import Verdict
from slopeland.verification.recording import viewer
from slopeland.verification.recording import writer as recording

B_C_M = 0.5
H_CONTACT_M = 0.3
EPSILON_Y = 0.05
ALPHA_RAD = np.radians(20.0)
THETA = -0.2
H0_M = 10.0
MASS_KG = 1.0
INERTIA_KGM2 = 0.1
G_MPS2 = 1.62
STEP_S = 0.01
N_STEPS = 2001  # t = 0 ... 20 s
T_ROLL_S = 12.0
DRIFT_M = 0.4
NOISE = 0.01

VERDICTS = (
    Verdict("TD-SPEED", "slope-20", True, 0.05, "m/s", 20.0, "", "must"),
    Verdict("ROLL-ALIGN", "slope-20", False, -1.5, "deg", 19.5, "roll error too large", "must"),
    Verdict("DRIFT", "slope-20", False, -0.1, "m", 17.25, "drift 0.6 m", "should"),
    Verdict("ROLL-ENGAGE", "slope-20", False, None, "s", None, "roll control never engaged", "must"),
)


def smoothstep(t: np.ndarray, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s(t) rising from 0 at t0 to 1 at t1 (cubic), with its first and second derivatives."""
    x = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
    inside = (x > 0.0) & (x < 1.0)
    return 3 * x**2 - 2 * x**3, inside * 6 * x * (1 - x) / (t1 - t0), inside * (6 - 12 * x) / (t1 - t0) ** 2


def landing_trace(scenario_id: str, *, sensor_noise: bool = False, controller_signals: bool = True) -> Trace:
    """The closed-form landing on a 20 deg slope (see the module docstring), all standard columns filled."""
    t = np.arange(N_STEPS) * STEP_S
    t_end = t[-1]
    drift, vY, aY = (DRIFT_M * d for d in smoothstep(t, 0.0, t_end))
    ramp, ramp_dot, ramp_ddot = smoothstep(t, T_ROLL_S, t_end)
    Y = -1.0 + drift
    phi, omega, omega_dot = ALPHA_RAD * ramp, ALPHA_RAD * ramp_dot, ALPHA_RAD * ramp_ddot
    tan_a = np.tan(ALPHA_RAD)
    h = H0_M * np.exp(THETA * t)
    hdot = THETA * h
    Z, vZ = h + Y * tan_a, hdot + vY * tan_a
    shift = B_C_M * (np.sin(phi) - np.cos(phi) * tan_a)  # h_R - h = -(h_L - h)
    shift_dot = B_C_M * omega * (np.cos(phi) + np.sin(phi) * tan_a)
    h_L, h_R, hdot_L, hdot_R = h - shift, h + shift, hdot - shift_dot, hdot + shift_dot
    div_L, div_R, ventral = hdot_L / h_L, hdot_R / h_R, vY / h
    u1_applied = MASS_KG * (G_MPS2 + THETA**2 * h + aY * tan_a) / np.cos(phi)
    u2_applied = INERTIA_KGM2 * omega_dot
    noise = np.random.default_rng(7).normal(0.0, NOISE, (3, N_STEPS)) if sensor_noise else np.zeros((3, N_STEPS))
    meas_div_L, meas_div_R, meas_ventral = div_L + noise[0], div_R + noise[1], ventral + noise[2]
    y1, y2 = 0.5 * (meas_div_L + meas_div_R), meas_div_R - meas_div_L
    roll_engaged = (t >= T_ROLL_S).astype(float)
    columns = {
        "t": t, "Y": Y, "Z": Z, "phi": phi, "vY": vY, "vZ": vZ, "omega": omega,
        "h": h, "h_L": h_L, "h_R": h_R, "hdot": hdot, "hdot_L": hdot_L, "hdot_R": hdot_R,
        "div_L": div_L, "div_R": div_R, "ventral_flow": ventral,
        "u1_applied": u1_applied, "u2_applied": u2_applied, "contact": (t >= t_end).astype(float),
        "setpoint": np.full(N_STEPS, THETA), "alpha": np.full(N_STEPS, ALPHA_RAD),
        "meas_div_L": meas_div_L, "meas_div_R": meas_div_R, "meas_ventral_flow": meas_ventral,
        "meas_phi": phi.copy(), "meas_omega": omega.copy(), "meas_h": h.copy(),
        "meas_alpha": np.full(N_STEPS, ALPHA_RAD),
        "u1": u1_applied * 1.01, "u2": u2_applied * 0.99,
        "phi_deg": np.degrees(phi), "alpha_deg": np.full(N_STEPS, np.degrees(ALPHA_RAD)),
        "roll_error_deg": np.degrees(phi - ALPHA_RAD),
    }  # fmt: skip
    if controller_signals:
        columns |= {"y1": y1, "y2": y2, "nu1": 0.5 * (THETA - y1), "roll_engaged": roll_engaged}
        columns["track_error"] = y1 - THETA
    events = {"roll_engaged": T_ROLL_S, "drift_engaged": None, "touchdown": 19.995, "end": t_end}
    metrics = {
        "end_reason": "touchdown", "touchdown": True, "t_touchdown": 19.995, "vz_touchdown": -0.0271,
        "vy_touchdown": 0.0003, "phi_touchdown_deg": 19.9, "alpha_deg": 20.0,
        "roll_error_touchdown_deg": -0.1, "y_drift": DRIFT_M,
    }  # fmt: skip
    return Trace(columns, events, metrics, {"id": scenario_id, "tags": ["slope"]})


def write(path: Path, trace: Trace, verdicts=VERDICTS, epsilon: float | None = EPSILON_Y) -> Path:
    return recording.write_recording(
        path, trace, verdicts, b_c_m=B_C_M, h_contact_m=H_CONTACT_M, epsilon_y_per_s=epsilon
    )


def write_in_worker(args: tuple[str, str]) -> str:
    """Worker-process entry: write one scenario's recording."""
    scenario_id, path = args
    return str(write(Path(path), landing_trace(scenario_id)))


# ---- reading back ----


def read_rows(path: Path, entity: str, component: str) -> tuple[np.ndarray, np.ndarray, list]:
    """(sim_time [s], step, values) of one temporal component of one entity, sorted by sim_time."""
    chunks = rr.chunk.RrdReader(path).stream().filter(content=entity).to_chunks()
    batches = [c.to_record_batch() for c in chunks if not c.is_static]
    batches = [b for b in batches if component in b.schema.names]
    assert batches, f"no {component} on {entity} in {path}"
    t_ns = np.concatenate([b.column("sim_time").cast(pa.int64()).to_numpy() for b in batches])
    steps = np.concatenate([b.column("step").to_numpy() for b in batches])
    values = [v for b in batches for v in b.column(component).to_pylist()]
    order = np.argsort(t_ns, kind="stable")
    return t_ns[order] * 1e-9, steps[order], [values[i] for i in order]


def read_static(path: Path, entity: str, component: str) -> list:
    """The static value (list of instances) of one component of one entity."""
    chunks = rr.chunk.RrdReader(path).stream().filter(content=entity, is_static=True).to_chunks()
    found = [c.to_record_batch().column(component).to_pylist()[-1] for c in chunks]
    found = [v for v in found if v is not None]
    assert found, f"no static {component} on {entity}"
    return found[-1]


def read_scalars(path: Path, entity: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    t_s, steps, values = read_rows(path, entity, "Scalars:scalars")
    return t_s, steps, np.array(values, dtype=float)


def read_texts(path: Path, entity: str) -> list[tuple[float, str, str]]:
    t_s, _, texts = read_rows(path, entity, "TextLog:text")
    _, _, levels = read_rows(path, entity, "TextLog:level")
    return [(float(t), text[0], level[0]) for t, text, level in zip(t_s, texts, levels, strict=True)]


# ---- fixtures ----


@pytest.fixture(scope="module")
def trace() -> Trace:
    return landing_trace("slope-20")


@pytest.fixture(scope="module")
def rrd(trace: Trace, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write(tmp_path_factory.mktemp("rrd") / "slope-20.rrd", trace)


def expected_plots(c: dict[str, np.ndarray]) -> dict[str, list[np.ndarray]]:
    """The plot entities and their series, in order, for a trace without sensor noise."""
    eps = np.full(len(c["t"]), EPSILON_Y)
    return {
        "/plots/h": [c["h"]],
        "/plots/hdot": [c["vZ"], c["hdot"]],
        "/plots/y1": [c["y1"], c["setpoint"]],
        "/plots/y2": [c["y2"], eps, -eps],
        "/plots/drift": [c["Y"] - c["Y"][0]],
        "/plots/vY": [c["vY"]],
        "/plots/phi": [np.degrees(c["phi"]), np.degrees(c["alpha"])],
        "/plots/roll_error": [np.degrees(c["phi"] - c["alpha"])],
        "/plots/u1": [c["u1"], c["u1_applied"]],
        "/plots/u2": [c["u2"], c["u2_applied"]],
        "/plots/ventral_flow": [c["ventral_flow"]],
        "/plots/divergence": [c["div_L"], c["div_R"]],
    }


# ---- tests ----


def test_one_recording_per_scenario_with_blueprint(rrd: Path) -> None:
    reader = rr.chunk.RrdReader(rrd)
    assert [(s.application_id, s.recording_id) for s in reader.recordings()] == [("slopeland", "slope-20")]
    assert len(reader.blueprints()) == 1


@pytest.mark.parametrize("entity", list(expected_plots(landing_trace("x").columns)))
def test_plotted_values_equal_the_trace(rrd: Path, trace: Trace, entity: str) -> None:
    t_s, steps, values = read_scalars(rrd, entity)
    np.testing.assert_allclose(t_s, trace.t, atol=1e-9)
    np.testing.assert_array_equal(steps, np.arange(len(trace)))
    np.testing.assert_array_equal(values, np.column_stack(expected_plots(trace.columns)[entity]))


def test_series_are_named_once_as_static_data(rrd: Path) -> None:
    assert read_static(rrd, "/plots/y2", "SeriesLines:names") == ["y2", "+ε_y", "−ε_y"]
    assert read_static(rrd, "/plots/u1", "SeriesLines:names") == ["u1 commanded", "u1 applied"]


def test_measured_series_only_when_the_sensor_layer_changes_them(tmp_path: Path) -> None:
    noisy = landing_trace("noisy", sensor_noise=True)
    path = write(tmp_path / "noisy.rrd", noisy)
    c = noisy.columns
    _, _, divergences = read_scalars(path, "/plots/divergence")
    _, _, ventral = read_scalars(path, "/plots/ventral_flow")
    np.testing.assert_array_equal(
        divergences, np.column_stack([c["div_L"], c["div_R"], c["meas_div_L"], c["meas_div_R"]])
    )
    np.testing.assert_array_equal(ventral, np.column_stack([c["ventral_flow"], c["meas_ventral_flow"]]))


def test_y1_y2_from_measured_divergences_when_the_controller_has_none(tmp_path: Path) -> None:
    bare = landing_trace("bare", sensor_noise=True, controller_signals=False)
    path = write(tmp_path / "bare.rrd", bare, epsilon=None)
    c = bare.columns
    _, _, y1 = read_scalars(path, "/plots/y1")
    _, _, y2 = read_scalars(path, "/plots/y2")
    np.testing.assert_allclose(y1[:, 0], 0.5 * (c["meas_div_L"] + c["meas_div_R"]), rtol=1e-15)
    np.testing.assert_allclose(y2, (c["meas_div_R"] - c["meas_div_L"])[:, None], rtol=1e-15)


def test_lander_pose_is_the_trace_pose(rrd: Path, trace: Trace) -> None:
    c = trace.columns
    t_s, _, translation = read_rows(rrd, "/world/lander", "Transform3D:translation")
    _, _, quaternion = read_rows(rrd, "/world/lander", "Transform3D:quaternion")
    np.testing.assert_allclose(t_s, trace.t, atol=1e-9)
    np.testing.assert_allclose(np.array(translation)[:, 0], np.column_stack([c["Y"], c["Z"], 0 * c["Z"]]), atol=1e-5)
    x, y, z, w = np.array(quaternion)[:, 0].T
    np.testing.assert_allclose(np.hypot(x, y), 0.0, atol=1e-7)
    np.testing.assert_allclose(2 * np.arctan2(z, w), c["phi"], atol=1e-6)


def test_camera_rays_start_at_the_cameras_and_end_on_the_terrain(rrd: Path, trace: Trace) -> None:
    c = trace.columns
    _, _, origins = read_rows(rrd, "/world/camera_rays", "Arrows2D:origins")
    _, _, vectors = read_rows(rrd, "/world/camera_rays", "Arrows2D:vectors")
    origins, tips = np.array(origins), np.array(origins) + np.array(vectors)
    offset = B_C_M * np.column_stack([np.cos(c["phi"]), np.sin(c["phi"])])  # phi > 0 lifts the right camera
    centre = np.column_stack([c["Y"], c["Z"]])
    np.testing.assert_allclose(origins[:, 0], centre - offset, atol=1e-5)
    np.testing.assert_allclose(origins[:, 1], centre + offset, atol=1e-5)
    np.testing.assert_allclose(tips[..., 0], origins[..., 0], atol=1e-6)  # straight down
    np.testing.assert_allclose(tips[..., 1], tips[..., 0] * np.tan(ALPHA_RAD), atol=1e-5)


def test_thrust_arrow_is_along_body_z_and_proportional_to_u1_applied(rrd: Path, trace: Trace) -> None:
    _, _, vectors = read_rows(rrd, "/world/lander/thrust", "Arrows2D:vectors")
    vectors = np.array(vectors)[:, 0]
    u1 = trace.columns["u1_applied"]
    np.testing.assert_array_equal(vectors[:, 0], 0.0)
    np.testing.assert_allclose(vectors[:, 1] / u1, vectors[0, 1] / u1[0], rtol=1e-6)


def test_static_scene_terrain_site_and_touchdown(rrd: Path, trace: Trace) -> None:
    Y, tan_a = trace.columns["Y"], np.tan(ALPHA_RAD)
    (terrain,) = np.array(read_static(rrd, "/world/terrain", "LineStrips2D:strips"))
    assert terrain[0, 0] < Y.min() and terrain[1, 0] > Y.max()
    np.testing.assert_allclose(terrain[:, 1], terrain[:, 0] * tan_a, rtol=1e-6)
    trajectory = np.array(read_static(rrd, "/world/trajectory", "LineStrips2D:strips")[0])
    np.testing.assert_allclose(trajectory, np.column_stack([Y, trace.columns["Z"]]), atol=1e-5)
    t_s, _, path = read_rows(rrd, "/world/path", "Points2D:positions")  # grows with time: one point per row
    np.testing.assert_allclose(t_s, trace.t, atol=1e-9)
    np.testing.assert_allclose(np.array(path)[:, 0], np.column_stack([Y, trace.columns["Z"]]), atol=1e-5)
    np.testing.assert_allclose(read_static(rrd, "/world/intended_site", "Points2D:positions"), [[Y[0], Y[0] * tan_a]])
    assert read_static(rrd, "/world", "Transform3D:scale") == [[1.0, -1.0, 1.0]]
    t_s, _, touchdown = read_rows(rrd, "/world/touchdown", "Points2D:positions")
    y_td = np.interp(19.995, trace.t, Y)
    np.testing.assert_allclose(t_s, [19.995], atol=1e-9)
    np.testing.assert_allclose(touchdown, [[[y_td, y_td * tan_a]]], rtol=1e-6)


def test_run_events_at_their_times(rrd: Path) -> None:
    assert read_texts(rrd, "/events/run") == [
        (pytest.approx(12.0), "roll control engaged", "INFO"),
        (pytest.approx(19.995), "touchdown: vZ -0.0271 m/s, vY +0.0003 m/s, roll error -0.1 deg", "INFO"),
        (pytest.approx(20.0), "run ended: touchdown", "INFO"),
    ]


def test_verdicts_at_their_worst_time_with_margin(rrd: Path) -> None:
    assert read_texts(rrd, "/events/verdicts") == [
        (pytest.approx(17.25), "FAIL DRIFT (should): margin -0.1 m — drift 0.6 m", "WARN"),
        (pytest.approx(19.5), "FAIL ROLL-ALIGN (must): margin -1.5 deg — roll error too large", "ERROR"),
        (pytest.approx(20.0), "PASS TD-SPEED (must): margin +0.05 m/s", "INFO"),
        (pytest.approx(20.0), "FAIL ROLL-ENGAGE (must): margin n/a — roll control never engaged", "ERROR"),
    ]


def test_a_run_without_touchdown_logs_its_end_at_the_last_row(tmp_path: Path) -> None:
    hover = landing_trace("hover")
    hover.events = {"roll_engaged": None, "drift_engaged": None, "touchdown": None, "end": None}
    hover.metrics = {"end_reason": "timeout"}
    path = write(tmp_path / "hover.rrd", hover, verdicts=())
    assert read_texts(path, "/events/run") == [(pytest.approx(20.0), "run ended: timeout", "INFO")]
    assert not rr.chunk.RrdReader(path).stream().filter(content="/world/touchdown").to_chunks()
    assert not rr.chunk.RrdReader(path).stream().filter(content="/events/verdicts").to_chunks()


@pytest.mark.parametrize("start_method", ["fork", "spawn"])
def test_parallel_worker_processes_write_valid_recordings(tmp_path: Path, start_method: str) -> None:
    if start_method not in multiprocessing.get_all_start_methods():
        pytest.skip(f"no {start_method} on this platform")
    jobs = [(f"{start_method}-{i}", str(tmp_path / f"{start_method}-{i}.rrd")) for i in range(2)]
    with multiprocessing.get_context(start_method).Pool(2) as pool:
        paths = pool.map(write_in_worker, jobs)
    for (scenario_id, _), path in zip(jobs, paths, strict=True):
        assert [s.recording_id for s in rr.chunk.RrdReader(path).recordings()] == [scenario_id]
        _, _, h = read_scalars(Path(path), "/plots/h")
        np.testing.assert_array_equal(h[:, 0], landing_trace(scenario_id).columns["h"])
        assert_rrd_verify_accepts(Path(path))


def assert_rrd_verify_accepts(path: Path) -> None:
    rerun_cli = [sys.executable, "-m", "rerun_cli"]
    done = subprocess.run([*rerun_cli, "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr


def test_rrd_verify_accepts_the_recording(rrd: Path) -> None:
    assert_rrd_verify_accepts(rrd)


def test_view_without_display_says_how(monkeypatch: pytest.MonkeyPatch, capsys, rrd: Path) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    assert viewer.view([rrd]) == 0
    (line,) = capsys.readouterr().out.splitlines()
    assert f"rerun {rrd}" in line and "--serve-web" in line


def test_view_with_display_opens_the_viewer_on_all_files(monkeypatch: pytest.MonkeyPatch, rrd: Path) -> None:
    calls = []
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setattr(subprocess, "call", lambda argv: calls.append(argv) or 0)
    assert viewer.view([rrd, rrd]) == 0
    assert calls == [[sys.executable, "-m", "rerun_cli", str(rrd), str(rrd)]]


def test_view_of_a_missing_file_is_one_line_and_exit_2(capsys, tmp_path: Path) -> None:
    assert viewer.view([tmp_path / "nope.rrd"]) == 2
    assert capsys.readouterr().err.count("\n") == 1


# ---- the opening frame, labels, limit lines ----


def blueprint_values(path: Path, component: str) -> list:
    """Every value of one component in the recording's embedded blueprint."""
    reader = rr.chunk.RrdReader(path)
    found = []
    for chunk in reader.stream(store=reader.blueprints()[0]).to_chunks():
        batch = chunk.to_record_batch()
        if component in batch.schema.names:
            found += [v for v in batch.column(component).to_pylist() if v is not None]
    return found


def test_scene_opens_on_the_last_metres_and_the_touchdown_site(rrd: Path, trace: Trace) -> None:
    """Visual bounds (in the view's y-down frame) hold the last row, the touchdown point and the low rows only."""
    follow = {"x_range": [-1.5, 1.5], "y_range": [-1.5, 1.5]}  # (the view that follows the lander: its frame)
    ((bounds,),) = [b for b in blueprint_values(rrd, "VisualBounds2D:range") if b != [follow]]
    c, tan_a = trace.columns, np.tan(ALPHA_RAD)
    y_min, y_max = bounds["x_range"]
    z_min, z_max = -bounds["y_range"][1], -bounds["y_range"][0]
    h = c["Z"] - c["Y"] * tan_a
    low = h <= 1.5  # FRAME_HEIGHT_M
    y_td = np.interp(19.995, trace.t, c["Y"])
    for y, z in [*zip(c["Y"][low], c["Z"][low], strict=True), (y_td, y_td * tan_a)]:
        assert y_min < y < y_max and z_min < z < z_max
    assert z_max < c["Z"][0] - 5.0, "the start 10 m up is outside the opening frame"
    margin = 2 * B_C_M  # FRAME_MARGIN_OF_B_C
    sites_y = [y_td, c["Y"][0]]  # the intended site is 0.4 m from the last row: inside the frame
    assert z_max == pytest.approx(c["Z"][low].max() + margin)
    assert z_min == pytest.approx(min(min(sites_y) * tan_a, c["Z"][low].min()) - 4 * B_C_M - margin)  # labels
    assert (y_min, y_max) == pytest.approx((min(*sites_y, c["Y"][low].min()) - margin,
                                            max(*sites_y, c["Y"][low].max()) + margin))  # fmt: skip


def test_a_view_follows_the_lander_the_charts_fit_their_titles_and_hide_their_legends(rrd: Path) -> None:
    """The second scene view's origin is the lander's frame (it follows it all flight, +-1.5 m around it); the
    charts sit in three columns (titles not cut) with their legends hidden (they covered up to half a panel)."""
    origins = [o for (o,) in blueprint_values(rrd, "ViewBlueprint:space_origin")]
    assert "/world/lander" in origins and "/" in origins
    assert [{"x_range": [-1.5, 1.5], "y_range": [-1.5, 1.5]}] in blueprint_values(rrd, "VisualBounds2D:range")
    charts = [o for o in origins if o.startswith("/plots/")]
    assert blueprint_values(rrd, "PlotLegend:visible") == [[False]] * len(charts) and charts
    assert [3] in blueprint_values(rrd, "ContainerBlueprint:grid_columns")


def test_path_grows_with_time_and_the_event_log_hides_entity_paths(rrd: Path) -> None:
    grows = [[{"timeline": "sim_time", "range": {"start": None, "end": 0}}]]  # -inf .. the time cursor
    assert blueprint_values(rrd, "VisibleTimeRanges:ranges") == grows * 2  # in both scene views
    assert blueprint_values(rrd, "EntityBehavior:visible") == [[False]] * 2  # the whole trajectory starts hidden
    (columns,) = blueprint_values(rrd, "TextLogColumns:text_log_columns")
    assert [(col["kind"], col["visible"]) for col in columns] == [(1, False), (2, True), (3, True)]


def test_labels_hang_below_the_terrain_apart_and_the_lander_has_none(rrd: Path, trace: Trace) -> None:
    Y0, tan_a = trace.columns["Y"][0], np.tan(ALPHA_RAD)
    (site,) = np.array(read_static(rrd, "/world/labels/intended_site", "LineStrips2D:strips"))
    np.testing.assert_allclose(site, [[Y0, Y0 * tan_a], [Y0, Y0 * tan_a - 2 * B_C_M]], atol=1e-6)
    _, _, strips = read_rows(rrd, "/world/labels/touchdown", "LineStrips2D:strips")
    (touchdown,) = np.array(strips[0])
    assert touchdown[1, 1] == pytest.approx(touchdown[0, 1] - 4 * B_C_M)  # below the site's label
    chunks = rr.chunk.RrdReader(rrd).stream().filter(content="/world/lander/**").to_chunks()
    assert not any("Points2D:labels" in c.to_record_batch().schema.names for c in chunks)


def test_limit_lines_of_actuators_and_requirements(tmp_path: Path, trace: Trace) -> None:
    from slopeland.verification.monitors.requirements import load_requirements

    path = tmp_path / "limits.rrd"
    from slopeland.verification.monitors.requirements import default_requirements_path

    landing = load_requirements(default_requirements_path() / "landing.toml")  # strict.toml would add its own
    limits = recording.limit_lines(landing, {"u1_max": 8.0, "u2_max": 0.2})
    write_limits = recording.write_recording(path, trace, (), b_c_m=B_C_M, h_contact_m=H_CONTACT_M, limits=limits)
    names = read_static(write_limits, "/plots/hdot", "SeriesLines:names")
    assert names == ["vZ", "dh/dt", "LND-TD-001 limit -0.5", "LND-TD-001 limit 0.5"]
    _, _, values = read_scalars(path, "/plots/hdot")
    np.testing.assert_array_equal(values[:, 2:], np.tile([-0.5, 0.5], (len(trace), 1)))
    assert read_static(path, "/plots/u1", "SeriesLines:names")[2:] == [  # the demand equals the command: not drawn
        "LND-ACT-001 limit -0.4",
        "actuator limit 0",
        "actuator limit 8",
        "LND-ACT-001 limit 8.4",
    ]
    assert read_static(path, "/plots/u2", "SeriesLines:names")[2:] == [
        "LND-ACT-002 limit -0.21",
        "actuator limit -0.2",
        "actuator limit 0.2",
        "LND-ACT-002 limit 0.21",
    ]
    assert read_static(path, "/plots/drift", "SeriesLines:names")[1:] == [
        "LND-DRF-001 limit -0.5",
        "LND-DRF-001 limit 0.5",
    ]
    colours = read_static(path, "/plots/u1", "SeriesLines:colors")
    assert colours[0] != colours[1], "commanded and applied in distinct colours"


def test_the_demand_is_drawn_where_the_controller_clipped_it(tmp_path: Path, trace: Trace) -> None:
    """A demand beyond the command (the controller saturated it) is a third series on the command plot."""
    from dataclasses import replace

    u1 = trace.columns["u1"]
    demand = np.where(np.arange(len(u1)) < 10, u1 + 3.0, u1)
    clipped = replace(trace, columns={**trace.columns, "u1_demand_N": demand})
    path = write(tmp_path / "clipped.rrd", clipped)
    assert read_static(path, "/plots/u1", "SeriesLines:names") == ["u1 commanded", "u1 applied", "u1 demanded"]
    _, _, values = read_scalars(path, "/plots/u1")
    np.testing.assert_array_equal(values[:, 2], demand)
    assert read_static(path, "/plots/u2", "SeriesLines:names") == ["u2 commanded", "u2 applied"]


MAPS_CHECK = """
from pathlib import Path
from slopeland.verification.recording.writer import write_recording
from test_recording import B_C_M, H_CONTACT_M, landing_trace
write_recording(Path({path!r}), landing_trace("x"), (), b_c_m=B_C_M, h_contact_m=H_CONTACT_M)
sizes = [int(b, 16) - int(a, 16) for a, b in (line.split()[0].split("-") for line in open("/proc/self/maps"))]
print(max(sizes) // 2**20)
"""


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="reads the Linux process memory map")
def test_a_recording_process_reserves_no_gibibyte_arenas(tmp_path: Path) -> None:
    """mimalloc in the Rerun SDK reserves 1 GiB arenas by default (a `ulimit -v` counts them): the recording
    package sets MIMALLOC_ARENA_RESERVE unless the environment already does; an explicit value wins."""
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "MIMALLOC_ARENA_RESERVE"}
    env["PYTHONPATH"] = str(Path(__file__).resolve().parent)

    def largest_mapping_mib(extra: dict[str, str]) -> int:
        code = MAPS_CHECK.format(path=str(tmp_path / "r.rrd"))
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env={**env, **extra},
                             check=True).stdout  # fmt: skip
        return int(out.split()[-1])

    assert largest_mapping_mib({}) < 512
    assert (tmp_path / "r.rrd").stat().st_size > 0
    assert largest_mapping_mib({"MIMALLOC_ARENA_RESERVE": "1GiB"}) >= 1024  # the user's setting is kept


def test_limit_lines_take_the_colour_of_the_strongest_class_that_sets_them(tmp_path: Path) -> None:
    """must red, should (strict.toml) orange, the actuator range grey; a value a must and a should share is red."""
    from slopeland.verification.monitors.requirements import BUILTIN, load_requirements
    from slopeland.verification.recording import style

    same = tmp_path / "same.toml"  # a should on LND-TD-001's very limit
    same.write_text(
        '[MY-VZ-001]\ntitle = "t"\ntext = "t"\nrationale = "r"\nseverity = "should"\n'
        'applies_to = ["all"]\nunit = "m/s"\nmetric = "vz_touchdown"\nop = "abs<="\nthreshold = 0.5\n'
    )
    requirements = load_requirements([BUILTIN, str(same)])
    limits = recording.limit_lines(requirements, {"u1_max": 8.0, "u2_max": 0.2})
    by_name = {line.name: line.colour for lines in limits.values() for line in lines}
    assert by_name["LND-TD-001 MY-VZ-001 limit 0.5"] == style.LIMIT_COLORS["must"]
    assert by_name["STR-TD-001 limit 0.3"] == style.LIMIT_COLORS["should"]
    assert by_name["actuator limit 8"] == style.LIMIT_COLORS["actuator"]
    assert len(set(style.LIMIT_COLORS.values())) == 3


def test_a_disturbed_landing_records_its_disturbance_inputs(tmp_path: Path) -> None:
    disturbed = landing_trace("gust")
    n = len(disturbed)
    disturbed.columns |= {"F_dist_Y": np.linspace(0.0, 0.1, n), "F_dist_Z": np.where(np.arange(n) > n // 2, -0.1, 0.1),
                          "M_dist": np.zeros(n)}  # fmt: skip
    path = write(tmp_path / "gust.rrd", disturbed)
    _, _, forces = read_scalars(path, "/plots/disturbance_force")
    np.testing.assert_array_equal(
        forces, np.column_stack([disturbed.columns["F_dist_Y"], disturbed.columns["F_dist_Z"]])
    )
    assert read_static(path, "/plots/disturbance_force", "SeriesLines:names") == ["F_dist_Y (world Y)",
                                                                                   "F_dist_Z (world Z)"]  # fmt: skip
    calm = rr.chunk.RrdReader(write(tmp_path / "calm.rrd", landing_trace("calm")))
    assert rr.chunk.RrdReader(path).stream().filter(content="/plots/disturbance_moment").to_chunks()
    assert not calm.stream().filter(content="/plots/disturbance_moment").to_chunks()  # (no plot without signals)
    assert not calm.stream().filter(content="/plots/disturbance_force").to_chunks()


def test_view_at_opens_the_real_viewer_with_the_cursor_at_that_instant(rrd: Path, trace: Trace, monkeypatch) -> None:
    from slopeland.verification.recording.viewer import open_at

    monkeypatch.setenv("WGPU_BACKEND", "vulkan")  # (the software Vulkan driver of a machine without a GPU)
    client = open_at([rrd], 3.25, headless=True)
    try:
        state = client.get_state()
        shown = next(r for r in state.recordings if r.store_id == state.active_recording)
        assert shown.current_timeline == "sim_time" and shown.current_time == 3_250_000_000
    finally:
        client.quit()
    with pytest.raises(
        ValueError, match=rf"--at 999 s: the recording {rrd.name} spans 0-{trace.t[-1]:g} s of sim_time"
    ):
        open_at([rrd], 999.0, headless=True)  # (refused before a viewer starts)


def test_view_at_without_a_display_says_how_and_refuses_a_bad_time(slopeland, rrd: Path, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    done = slopeland("view", rrd, "--at", "3.25")
    assert done.returncode == 0 and "then move the time cursor to 3.25 s of sim_time" in done.stdout
    for bad in ("-1", "nan", "999"):
        done = slopeland("view", rrd, "--at", bad)
        assert done.returncode == 2 and done.stderr.strip().count("\n") == 0 and "--at" in done.stderr, done.stderr
    text = rrd.with_name("text.rrd")
    text.write_text("not a recording")
    done = slopeland("view", text, "--at", "1")
    assert done.returncode == 2 and done.stderr.strip().count("\n") == 0 and "not a readable Rerun recording" in \
        done.stderr  # fmt: skip
