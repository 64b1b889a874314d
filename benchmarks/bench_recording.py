"""Benchmark: what writing a Rerun recording costs, compared with the stepping time of the run it records.

Budget (issue 6): recording may cost at most 20 % on top of the stepping time, or 50 ms, whichever is larger.

The stepping reference is pluggable: :func:`stepping_reference_s` times a *bare closed loop* written in
this script (the paper's 2D dynamics, semi-implicit Euler, a constant-divergence thrust law, a roll PD to the
slope, the loop's signals stored per step), because the FMU runner is not wired in here yet. The real loop
(FMU doStep, INDI, sensor layer) is slower, so the relative cost printed here is an upper bound. To measure
against the real loop, replace the body of :func:`stepping_reference_s` (the lead will).

Run: ``.venv/bin/python benchmarks/bench_recording.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from slopeland.verification.trace import Trace

MASS_KG, INERTIA_KGM2, G_MPS2 = 1.0, 0.1, 1.62
B_C_M, H_CONTACT_M, EPSILON_Y = 0.5, 0.3, 0.05
H0_M, ALPHA_RAD, K_THRUST, KP_ROLL, KD_ROLL = 10.0, math.radians(20.0), 2.0, 4.0, 4.0
SENSOR_NOISE = 0.01  # measured flows differ from the truth, so the recording holds the measured series too
CASES = {"30 s at 100 Hz": (30.0, 100.0), "60 s at 500 Hz": (60.0, 500.0)}
ROW = "{:<16}{:>7}{:>13}{:>11}{:>11}{:>8}{:>6}  {}"

#: What the loop stores per step, in order (standard trace column names).
LOOP_COLUMNS = (
    *("t", "Y", "Z", "phi", "vY", "vZ", "omega", "h", "h_L", "h_R", "hdot", "hdot_L", "hdot_R"),
    *("div_L", "div_R", "ventral_flow", "u1_applied", "u2_applied", "y1", "y2", "nu1", "roll_engaged"),
)


def bare_loop(n_steps: int, step_s: float) -> Trace:
    """A constant-divergence landing on a 20 deg slope, stepped in plain Python for ``n_steps`` steps.

    The setpoint is chosen so that the height decays to 2 % over the run, whatever its length.
    """
    theta = math.log(0.02) / (n_steps * step_s)
    tan_a = math.tan(ALPHA_RAD)
    Y, Z, phi, vY, vZ, omega = 0.0, H0_M, 0.0, 0.0, theta * H0_M, 0.0
    engaged, rows = False, []
    for k in range(n_steps):
        h, hdot = Z - Y * tan_a, vZ - vY * tan_a
        shift = B_C_M * (math.sin(phi) - math.cos(phi) * tan_a)  # h_R - h
        shift_dot = B_C_M * omega * (math.cos(phi) + math.sin(phi) * tan_a)
        h_L, h_R, hdot_L, hdot_R = h - shift, h + shift, hdot - shift_dot, hdot + shift_dot
        div_L, div_R = hdot_L / h_L, hdot_R / h_R
        y1, y2 = 0.5 * (div_L + div_R), div_R - div_L
        engaged = engaged or abs(y2) > EPSILON_Y
        nu1 = K_THRUST * (theta - y1)
        u1 = MASS_KG * (G_MPS2 + theta * hdot + nu1 * h) / math.cos(phi)
        u2 = INERTIA_KGM2 * (KP_ROLL * (ALPHA_RAD - phi) - KD_ROLL * omega) if engaged else 0.0
        state = (k * step_s, Y, Z, phi, vY, vZ, omega)
        heights = (h, h_L, h_R, hdot, hdot_L, hdot_R)
        rows.append((*state, *heights, div_L, div_R, vY / h, u1, u2, y1, y2, nu1, float(engaged)))
        vY -= u1 / MASS_KG * math.sin(phi) * step_s
        vZ += (u1 / MASS_KG * math.cos(phi) - G_MPS2) * step_s
        omega += u2 / INERTIA_KGM2 * step_s
        Y, Z, phi = Y + vY * step_s, Z + vZ * step_s, phi + omega * step_s
    return _trace(np.array(rows).T, theta)


def _trace(rows: np.ndarray, theta: float) -> Trace:
    """All standard columns from the loop's rows: plant, measurements (noisy flows), commands, derived."""
    c = dict(zip(LOOP_COLUMNS, rows, strict=True))
    n, t_end = len(c["t"]), float(c["t"][-1])
    alpha = np.full(n, ALPHA_RAD)
    noise = np.random.default_rng(1).normal(0.0, SENSOR_NOISE, (3, n))
    c |= {f"meas_{name}": c[name] + dn for name, dn in zip(("div_L", "div_R", "ventral_flow"), noise, strict=True)}
    c |= {f"meas_{name}": c[name] for name in ("phi", "omega", "h")}
    c |= {
        "contact": (c["t"] >= t_end).astype(float),
        "setpoint": np.full(n, theta),
        "alpha": alpha,
        "meas_alpha": alpha,
        "u1": c["u1_applied"],
        "u2": c["u2_applied"],
        "phi_deg": np.degrees(c["phi"]),
        "alpha_deg": np.degrees(alpha),
        "roll_error_deg": np.degrees(c["phi"] - alpha),
        "track_error": c["y1"] - theta,
    }
    engaged = np.flatnonzero(c["roll_engaged"])
    t_roll = float(c["t"][engaged[0]]) if engaged.size else None
    events = {"roll_engaged": t_roll, "drift_engaged": None, "touchdown": t_end, "end": t_end}
    metrics = {
        "end_reason": "touchdown",
        "vz_touchdown": float(c["vZ"][-1]),
        "vy_touchdown": float(c["vY"][-1]),
        "roll_error_touchdown_deg": float(c["roll_error_deg"][-1]),
    }
    return Trace(c, events, metrics, {"id": f"bench-{n}", "tags": ["bench"]})


def best_of_s(run: Callable[[], object], repeat: int) -> float:
    """The fastest of ``repeat`` wall-clock timings of ``run()`` [s]."""
    timings = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        timings.append(time.perf_counter() - start)
    return min(timings)


def stepping_reference_s(n_steps: int, repeat: int = 3) -> float:
    """Stepping time [s] of a run of ``n_steps`` control steps; here the bare loop (module docstring)."""
    return best_of_s(lambda: bare_loop(n_steps, 0.01), repeat)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timings per case; the fastest is reported")
    repeat = parser.parse_args().repeat

    start = time.perf_counter()
    from slopeland.verification.recording import write_recording

    import_ms = 1e3 * (time.perf_counter() - start)
    print(f"import of the recording module (rerun): {import_ms:.0f} ms, once per process")
    print(ROW.format("case", "steps", "stepping ms", "record ms", "budget ms", "cost %", "MB", "ok"))
    with tempfile.TemporaryDirectory() as folder:
        for name, (duration_s, rate_hz) in CASES.items():
            n_steps = round(duration_s * rate_hz)
            trace = bare_loop(n_steps, 1.0 / rate_hz)
            path = Path(folder) / f"{trace.scenario['id']}.rrd"

            def record(trace: Trace = trace, path: Path = path) -> None:
                write_recording(path, trace, b_c_m=B_C_M, h_contact_m=H_CONTACT_M, epsilon_y_per_s=EPSILON_Y)

            record()  # warm-up: the first stream of a process starts rerun's threads
            stepping, recording = stepping_reference_s(n_steps), best_of_s(record, repeat)
            budget = max(0.2 * stepping, 0.05)
            timings = (f"{1e3 * seconds:.1f}" for seconds in (stepping, recording, budget))
            cost, size = f"{100 * recording / stepping:.1f}", f"{path.stat().st_size / 1e6:.2f}"
            print(ROW.format(name, n_steps, *timings, cost, size, "yes" if recording <= budget else "NO"))


if __name__ == "__main__":
    main()
