"""Benchmark: what writing a Rerun recording costs, compared with the stepping time of the run it records.

Budget (issue 6): recording may cost at most 20 % on top of the stepping time, or 50 ms, whichever is larger.
Both are measured in this process on real landings: the stepping time is the runner's closed loop (FMU set /
doStep / get, sensor layer, INDI, trace) of the built-in Lander2D FMU (``trace.metrics["wall_s"]``), the
recording time is ``write_recording`` of that landing's trace with its verdicts. Best of ``--repeat`` each.

Run: ``.venv/bin/python benchmarks/bench_recording.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import validate_scenario
from slopeland.verification.monitors.requirements import default_requirements_path, evaluate_all, load_requirements

SENSORS = {"div_noise_std_per_s": 0.005, "camera_rate_hz": 50.0}
#: name -> scenario overrides (with the sensor layer on, the measured series are recorded as well)
CASES: dict[str, dict] = {
    "slope 20 deg, 100 Hz": {"slope_deg": 20.0, "step_s": 0.01},
    "flat -0.1 1/s, 100 Hz": {"setpoint_per_s": -0.1, "step_s": 0.01, "sensors": SENSORS},
    "flat -0.1 1/s, 500 Hz": {"setpoint_per_s": -0.1, "step_s": 0.002, "sensors": SENSORS},
}
ROW = "{:24s} {:>7} {:>12} {:>10} {:>10} {:>7} {:>6} {:>4}"


def best_of_s(run: Callable[[], object], repeat: int) -> float:
    """The fastest of ``repeat`` wall-clock timings of ``run()`` [s]."""
    timings = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        timings.append(time.perf_counter() - start)
    return min(timings)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="timings per case; the fastest is reported")
    repeat = parser.parse_args().repeat

    start = time.perf_counter()
    from slopeland.verification.recording.writer import record_trace

    print(f"import of the recording module (rerun): {1e3 * (time.perf_counter() - start):.0f} ms, once per process")
    plant = get_plant(ensure_fmu(3))
    requirements = load_requirements(default_requirements_path())
    print(ROW.format("case", "steps", "stepping ms", "record ms", "budget ms", "cost %", "MB", "ok"))
    with tempfile.TemporaryDirectory() as folder:
        for name, overrides in CASES.items():
            scenario = validate_scenario({"id": "bench", "duration_s": 200.0, **overrides})
            traces = [run_scenario(scenario, plant) for _ in range(repeat)]
            trace = traces[0]
            stepping = min(t.metrics["wall_s"] for t in traces)
            verdicts = evaluate_all(requirements, trace, scenario.id, scenario.tags)
            path = Path(folder) / "bench.rrd"

            def record(trace=trace, verdicts=verdicts, path=path) -> None:
                record_trace(path, trace, verdicts)

            record()  # warm-up: the first stream of a process starts rerun's threads
            recording = best_of_s(record, repeat)
            budget = max(0.2 * stepping, 0.05)
            timings = (f"{1e3 * seconds:.1f}" for seconds in (stepping, recording, budget))
            cost, size = f"{100 * recording / stepping:.1f}", f"{path.stat().st_size / 1e6:.2f}"
            print(
                ROW.format(name, trace.metrics["steps"], *timings, cost, size, "yes" if recording <= budget else "NO")
            )


if __name__ == "__main__":
    main()
