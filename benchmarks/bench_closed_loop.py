"""Benchmark: per-step cost of the full closed loop against the bare FMPy loop, in one process (issue 4).

Target: full closed loop (FMU set/step/get + sensor layer + controller + trace) at most 2x the bare loop
(FMU2Slave/FMU3Slave: setReal/setFloat64 of u1, u2 + doStep + getReal/getFloat64 of the same 17 outputs); a
30 s landing at 100 Hz well under 0.1 s of stepping; ``slopeland run --help`` under 1 s.

Every number is the median of ``--repeat`` warm repeats. The closed loop's stepping time is
``trace.metrics['wall_s'] / steps`` of :func:`run_scenario`. The breakdown times each stage of the closed loop
on its own in the same process (FMI calls through the runner's adapter, the controller replaying the
measurements of the landing, the sensor layer), and attributes the remainder to the runner's bookkeeping.

Run: ``.venv/bin/python benchmarks/bench_closed_loop.py [--repeat N] [--profile]``.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from slopeland.controller import make_controller
from slopeland.controller.base import Measurements
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.mapping import REAL_OUTPUTS
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import validate_scenario
from slopeland.verification.cosim.sensors import SensorLayer

STEP_S, N_BARE = 0.01, 3000  # 30 s at 100 Hz
HOVER_N = 0.7 * 3.721  # keeps the bare loop's plant flying (a landed plant steps for free)
LANDING_30S = {"setpoint_per_s": -0.155, "h0_m": 10.0, "duration_s": 40.0}  # touchdown near t = 30 s
SENSORS_ON = {"div_noise_std_per_s": 0.005, "div_noise_prop": 0.02, "div_bias_per_s": 0.002,
              "ventral_noise_std_per_s": 0.005, "camera_rate_hz": 50.0, "camera_delay_s": 0.015,
              "dropout_prob": 0.05, "imu_phi_noise_std_deg": 0.1, "imu_omega_noise_std_dps": 0.5,
              "imu_delay_s": 0.005}  # fmt: skip


def median_of(fn, repeat: int) -> float:
    fn()  # warm
    return statistics.median(fn() for _ in range(repeat))


# ---------------------------------------------------------------- bare FMPy loop
class BareLoop:
    """The bare FMPy loop on its own instance of the built-in FMU: ``one()`` returns us/step of one 30 s run."""

    def __init__(self, fmi_version: int) -> None:
        path = ensure_fmu(fmi_version)
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        self.vr_in, self.vr_out = [vr["u1"], vr["u2"]], [vr[n] for n in REAL_OUTPUTS]
        assert len(self.vr_out) == 17
        unzip = extract(str(path))
        ident = md.coSimulation.modelIdentifier
        if fmi_version == 2:
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=ident)
        else:
            self.fmu = FMU3Slave(guid=md.instantiationToken, unzipDirectory=unzip, modelIdentifier=ident)
        self.fmu.instantiate()
        self.version = fmi_version
        self.fresh = True

    def one(self) -> float:
        fmu = self.fmu
        set_, get = (fmu.setReal, fmu.getReal) if self.version == 2 else (fmu.setFloat64, fmu.getFloat64)
        if not self.fresh:
            fmu.reset()
        self.fresh = False
        if self.version == 2:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        set_(self.vr_in, [HOVER_N, 0.0])
        fmu.exitInitializationMode()
        u, vr_in, vr_out, do_step = [HOVER_N, 0.0], self.vr_in, self.vr_out, fmu.doStep
        t0 = time.perf_counter()
        for k in range(N_BARE):
            set_(vr_in, u)
            do_step(k * STEP_S, STEP_S)
            get(vr_out)
        dt = time.perf_counter() - t0
        fmu.terminate()
        return dt / N_BARE * 1e6


# ---------------------------------------------------------------- the full closed loop and its stages
def closed_loop_vs_bare(plant, scenario, bare: BareLoop, repeat: int) -> tuple[float, float, float, object]:
    """(closed-loop us/step, bare us/step, ratio, trace): medians over warm repeats, the two loops interleaved
    so that load from other processes on the machine hits both alike."""
    run_scenario(scenario, plant)
    bare.one()
    closed, bare_us, ratios = [], [], []
    for _ in range(repeat):
        b = bare.one()
        tr = run_scenario(scenario, plant)
        c = tr.metrics["wall_s"] / tr.metrics["steps"] * 1e6
        closed.append(c)
        bare_us.append(b)
        ratios.append(c / b)
    return statistics.median(closed), statistics.median(bare_us), statistics.median(ratios), tr


def fmi_stage_us(plant, scenario, trace, repeat: int) -> float:
    """The runner's FMU calls per step (set inputs, doStep, read) replaying the landing's commands."""
    u1, u2 = trace.columns["u1"], trace.columns["u2"]
    n = len(u1) - 1
    params = scenario.plant_parameters()

    def one() -> float:
        plant.begin(params, 0.0)
        plant.read(0.0)
        plant.set_inputs(u1[0], u2[0])
        plant.end_initialization()
        plant.read(0.0)
        a, b = u1.tolist(), u2.tolist()
        t0 = time.perf_counter()
        for k in range(n):
            plant.do_step(k * STEP_S, STEP_S)
            plant.read((k + 1) * STEP_S)
            plant.set_inputs(a[k + 1], b[k + 1])
        dt = time.perf_counter() - t0
        plant.terminate()
        return dt / n * 1e6

    return median_of(one, repeat)


def _measurements(trace) -> list[Measurements]:
    c = trace.columns
    names = ("div_L", "div_R", "ventral_flow", "phi", "omega", "h", "alpha")
    cols = [c[f"meas_{n}"].tolist() for n in names]
    return [Measurements(**dict(zip(names, row, strict=True))) for row in zip(*cols, strict=True)]


def controller_stage_us(scenario, trace, repeat: int) -> float:
    """ctrl.step + ctrl.signal_values per step, replaying the landing's measurements."""
    ctrl = make_controller(scenario.controller_name, {**scenario.controller_settings,
                                                      "setpoint_per_s": scenario.setpoint_per_s})  # fmt: skip
    meas = _measurements(trace)
    times = (trace.t).tolist()

    def one() -> float:
        ctrl.reset(0.0, meas[0])
        step, sig = ctrl.step, ctrl.signal_values
        t0 = time.perf_counter()
        for t, m in zip(times, meas, strict=True):
            step(t, m)
            sig()
        return (time.perf_counter() - t0) / len(times) * 1e6

    return median_of(one, repeat)


def sensor_stage_us(scenario, trace, repeat: int) -> float:
    c = trace.columns
    rows = np.column_stack([c[n] for n in REAL_OUTPUTS]).tolist()  # contract rows, as the plant delivers them
    m = Measurements()

    def one() -> float:
        layer = SensorLayer(scenario.sensors, scenario.step_s, scenario.n_steps, scenario.seed,
                            alpha_rad=scenario.alpha_rad)  # fmt: skip
        t0 = time.perf_counter()
        for k, r in enumerate(rows):
            layer.measure(k, r, m)
        return (time.perf_counter() - t0) / len(rows) * 1e6

    return median_of(one, repeat)


def help_wall_s(repeat: int) -> float:
    script = Path(sys.executable).parent / "slopeland"
    cmd = [str(script)] if script.is_file() else [sys.executable, "-m", "slopeland.verification.cli"]

    def one() -> float:
        t0 = time.perf_counter()
        subprocess.run([*cmd, "run", "--help"], capture_output=True, check=True)
        return time.perf_counter() - t0

    return median_of(one, repeat)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--profile", action="store_true", help="also print a cProfile of one INDI landing (FMI 2)")
    args = ap.parse_args(argv)
    r = args.repeat

    cases = [
        ("INDI", "indi", {}, None),
        ("PID", "pid", {}, None),
        ("INDI + sensors", "indi", SENSORS_ON, None),
        ("INDI slope 20", "indi", {}, 20.0),
    ]
    head = "{:<16}{:>4}{:>7}{:>9}{:>9}{:>8}{:>12}{:>8}{:>8}{:>8}{:>8}"
    print(f"bare loop: FMU2Slave/FMU3Slave setReal/setFloat64 u1, u2 + doStep + get 17 outputs ({N_BARE} steps)")
    print("stages (closed loop): FMI = runner's adapter set/step/read; ctrl = step + signal_values; sens = sensor"
          " layer; rest = runner bookkeeping (difference)\n")  # fmt: skip
    print(head.format("case", "FMI", "steps", "bare us", "loop us", "ratio", "landing ms", "FMI us", "ctrl us",
                      "sens us", "rest us"))  # fmt: skip
    for version in (2, 3):
        plant = get_plant(ensure_fmu(version))
        bare = BareLoop(version)
        for label, ctrl, sensors, slope in cases:
            sc = validate_scenario({**LANDING_30S, "controller": {"name": ctrl}, "sensors": sensors,
                                    **({"slope_deg": slope} if slope is not None else {})})  # fmt: skip
            us, bare_us, ratio, tr = closed_loop_vs_bare(plant, sc, bare, r)
            steps = tr.metrics["steps"]
            fmi = fmi_stage_us(plant, sc, tr, r)
            ctl = controller_stage_us(sc, tr, r)
            sens = sensor_stage_us(sc, tr, r) if sensors else 0.0
            rest = us - fmi - ctl - sens
            print(head.format(label, version, steps, f"{bare_us:.2f}", f"{us:.2f}", f"{ratio:.2f}x",
                              f"{us * steps / 1e3:.1f}", f"{fmi:.2f}", f"{ctl:.2f}", f"{sens:.2f}",
                              f"{rest:.2f}"))  # fmt: skip
        bare.fmu.freeInstance()
    print(f"\nslopeland run --help: {help_wall_s(r) * 1e3:.0f} ms (median of {r})")

    if args.profile:
        plant = get_plant(ensure_fmu(2))
        sc = validate_scenario({**LANDING_30S})
        run_scenario(sc, plant)
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(5):
            run_scenario(sc, plant)
        prof.disable()
        pstats.Stats(prof).sort_stats("tottime").print_stats(25)
    return 0


if __name__ == "__main__":
    sys.exit(main())
