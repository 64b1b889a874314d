"""Benchmark: what one co-simulation step of the Lander2D FMUs costs through FMPy, through ctypes, and in C.

Loops, per FMI version (FMI 2.0 and FMI 3.0 co-simulation):
- FMPy wrapper, doStep only (``FMU2Slave.doStep`` / ``FMU3Slave.doStep``);
- FMPy wrapper, set both inputs + doStep + get the 17 Real outputs (``setReal``/``getReal``, ``...Float64``);
- FMPy's raw bindings (``fmi2SetReal``, ``fmi2DoStep``, ``fmi2GetReal`` through FMPy's ``_call``) with buffers
  allocated once;
- direct ctypes calls into the loaded binary (argtypes set, buffers allocated once), doStep only and set+step+get;
- the same two loops in C: a harness compiled at run time dlopens the FMI 2 binary of the extracted FMU and
  times N fmi2DoStep calls (and N set/doStep/get rounds) with clock_gettime. That is the raw model cost.

The lander hovers (u1 = m g) so that no touchdown short-cuts the steps. With the default communication step
0.01 s and internal_step 1 ms, each doStep runs 10 RK4 sub-steps. Reported: the median over repeats of the
per-step mean, in microseconds, and its ratio to the C doStep loop.

Run: ``.venv/bin/python benchmarks/bench_fmu_step.py [--steps N] [--repeat R] [--step H] [--cpu K]``.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import shutil
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from slopeland.fmus.build import ensure_fmu, platform_binary_dir
from slopeland.fmus.variables import BY_NAME, PARAMETER_DEFAULTS, VARIABLES
from slopeland.verification.cosim.batch_step import BatchStep
from slopeland.verification.cosim.plant import get_plant

INPUT_VRS = (1, 2)
OUTPUT_VRS = tuple(v.value_reference for v in VARIABLES if v.causality == "output" and not v.discrete)
HOVER_N = PARAMETER_DEFAULTS["m"] * PARAMETER_DEFAULTS["g"]
assert len(OUTPUT_VRS) == 17

HARNESS_C = r"""
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2FunctionTypes.h"
#include "fmi3FunctionTypes.h"

static double now_ns(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return 1e9 * (double)ts.tv_sec + (double)ts.tv_nsec;
}

#define LOAD(T, name) T *name = (T *)dlsym(lib, #name); if (!name) { fprintf(stderr, "no %s\n", #name); return 2; }

#if FMI_VERSION == 2
static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    (void)env; (void)name; (void)status; (void)category;
    fprintf(stderr, "FMU: %s\n", message);
}
#define SET(c, vr, n, v) fmi2SetReal(c, vr, n, v)
#define GET(c, vr, n, v) fmi2GetReal(c, vr, n, v)
#define STEP(c, t, h) fmi2DoStep(c, t, h, fmi2True)
#else
static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    (void)env; (void)status; (void)category;
    fprintf(stderr, "FMU: %s\n", message);
}
#define SET(c, vr, n, v) fmi3SetFloat64(c, vr, n, v, n)
#define GET(c, vr, n, v) fmi3GetFloat64(c, vr, n, v, n)
#define STEP(c, t, h) fmi3DoStep(c, t, h, fmi3True, &event, &terminate, &early, &last)
#endif

/* usage: harness LIB TOKEN MODE(step|io) N REPEAT H U1 -> one line per repeat: ns per step */
int main(int argc, char **argv) {
    if (argc != 8) return 2;
    const char *mode = argv[3];
    const long n = atol(argv[4]), repeat = atol(argv[5]);
    const double h = atof(argv[6]), u1 = atof(argv[7]);
    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 2; }
    const unsigned int in_vr[2] = {1, 2};
    const unsigned int out_vr[17] = {30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46};
    double in[2] = {u1, 0.0}, out[17];
#if FMI_VERSION == 2
    LOAD(fmi2InstantiateTYPE, fmi2Instantiate)
    LOAD(fmi2SetupExperimentTYPE, fmi2SetupExperiment)
    LOAD(fmi2EnterInitializationModeTYPE, fmi2EnterInitializationMode)
    LOAD(fmi2ExitInitializationModeTYPE, fmi2ExitInitializationMode)
    LOAD(fmi2SetRealTYPE, fmi2SetReal)
    LOAD(fmi2GetRealTYPE, fmi2GetReal)
    LOAD(fmi2DoStepTYPE, fmi2DoStep)
    LOAD(fmi2FreeInstanceTYPE, fmi2FreeInstance)
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, argv[2], "", &cb, fmi2False, fmi2False);
    if (!c) return 3;
    fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0);
    SET(c, in_vr, 2, in);
    fmi2EnterInitializationMode(c);
    if (fmi2ExitInitializationMode(c) != fmi2OK) return 4;
#else
    LOAD(fmi3InstantiateCoSimulationTYPE, fmi3InstantiateCoSimulation)
    LOAD(fmi3EnterInitializationModeTYPE, fmi3EnterInitializationMode)
    LOAD(fmi3ExitInitializationModeTYPE, fmi3ExitInitializationMode)
    LOAD(fmi3SetFloat64TYPE, fmi3SetFloat64)
    LOAD(fmi3GetFloat64TYPE, fmi3GetFloat64)
    LOAD(fmi3DoStepTYPE, fmi3DoStep)
    LOAD(fmi3FreeInstanceTYPE, fmi3FreeInstance)
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    fmi3Instance c = fmi3InstantiateCoSimulation("bench", argv[2], "", fmi3False, fmi3False, fmi3False, fmi3False,
                                                 NULL, 0, NULL, logger, NULL);
    if (!c) return 3;
    SET(c, in_vr, 2, in);
    fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0);
    if (fmi3ExitInitializationMode(c) != fmi3OK) return 4;
#endif
    double sink = 0.0;
    long k, r, step = 0;
    for (r = 0; r < repeat; r++) {
        const int io = mode[0] == 'i';
        double t0 = now_ns();
        for (k = 0; k < n; k++, step++) {
            if (io && SET(c, in_vr, 2, in) != 0) return 5;
            if (STEP(c, (double)step * h, h) != 0) return 5;
            if (io) {
                if (GET(c, out_vr, 17, out) != 0) return 5;
                sink += out[1];
            }
        }
        printf("%.3f\n", (now_ns() - t0) / (double)n);
    }
#if FMI_VERSION == 2
    fmi2FreeInstance(c);
#else
    fmi3FreeInstance(c);
#endif
    return sink == 42.0; /* keeps the outputs live */
}
"""


class Plant:
    """One hovering Lander2D instance loaded through FMPy, with direct ctypes handles and reused buffers."""

    def __init__(self, version: int, unzip_dir: str) -> None:
        md = fmpy.read_model_description(unzip_dir)
        self.version = version
        cls = FMU3Slave if version == 3 else FMU2Slave
        self.slave = cls(guid=md.guid, unzipDirectory=unzip_dir, modelIdentifier=md.coSimulation.modelIdentifier)
        self.slave.instantiate()
        if version == 3:
            self.set_w, self.get_w = self.slave.setFloat64, self.slave.getFloat64
            self.slave.enterInitializationMode(startTime=0.0)
        else:
            self.set_w, self.get_w = self.slave.setReal, self.slave.getReal
            self.slave.setupExperiment(startTime=0.0)
            self.slave.enterInitializationMode()
        self.set_w(list(INPUT_VRS), [HOVER_N, 0.0])
        self.slave.exitInitializationMode()
        self.step_index = 0
        self.in_vr = (ctypes.c_uint32 * 2)(*INPUT_VRS)
        self.out_vr = (ctypes.c_uint32 * 17)(*OUTPUT_VRS)
        self.inputs = (ctypes.c_double * 2)(HOVER_N, 0.0)
        self.outputs = (ctypes.c_double * 17)()
        self._bind_direct()

    def _bind_direct(self) -> None:
        dll, p, u32p, dp = (
            self.slave.dll,
            ctypes.c_void_p,
            ctypes.POINTER(ctypes.c_uint32),
            ctypes.POINTER(ctypes.c_double),
        )
        size, i32, dbl = ctypes.c_size_t, ctypes.c_int, ctypes.c_double
        prefix = "fmi3" if self.version == 3 else "fmi2"
        name = {"set": "SetFloat64", "get": "GetFloat64"} if self.version == 3 else {"set": "SetReal", "get": "GetReal"}
        self.c_set, self.c_get = getattr(dll, prefix + name["set"]), getattr(dll, prefix + name["get"])
        self.c_step = getattr(dll, prefix + "DoStep")
        extra = [size] if self.version == 3 else []  # FMI 3 passes nValues
        for fn in (self.c_set, self.c_get):
            fn.argtypes, fn.restype = [p, u32p, size, dp, *extra], i32
        if self.version == 3:
            self.flags = [ctypes.c_bool() for _ in range(3)]
            self.last_time = ctypes.c_double()
            bp = ctypes.POINTER(ctypes.c_bool)
            self.c_step.argtypes = [p, dbl, dbl, ctypes.c_bool, bp, bp, bp, dp]
            self.step_extra = (*(ctypes.byref(f) for f in self.flags), ctypes.byref(self.last_time))
        else:
            self.c_step.argtypes = [p, dbl, dbl, i32]
            self.step_extra = ()
        self.c_step.restype = i32
        self.io_extra = (2,) if self.version == 3 else ()
        self.out_extra = (17,) if self.version == 3 else ()

    def close(self) -> None:
        if self.slave.getBoolean([BY_NAME["contact"].value_reference])[0]:
            raise RuntimeError("the lander touched down: the timed steps were not all full RK4 steps")
        self.slave.terminate()
        self.slave.freeInstance()

    # the timed loops: each runs n steps from the current time t = k h
    def wrapper_step(self, n: int, h: float) -> None:
        k0, do_step = self.step_index, self.slave.doStep
        for k in range(k0, k0 + n):
            do_step(k * h, h)
        self.step_index += n

    def wrapper_io(self, n: int, h: float) -> None:
        k0, do_step, set_w, get_w = self.step_index, self.slave.doStep, self.set_w, self.get_w
        ins, outs, u = list(INPUT_VRS), list(OUTPUT_VRS), [HOVER_N, 0.0]
        for k in range(k0, k0 + n):
            set_w(ins, u)
            do_step(k * h, h)
            get_w(outs)
        self.step_index += n

    def fmpy_raw_io(self, n: int, h: float) -> None:
        s, c, k0 = self.slave, self.slave.component, self.step_index
        in_vr, out_vr, inputs, outputs = self.in_vr, self.out_vr, self.inputs, self.outputs
        if self.version == 3:
            flags = self.step_extra
            for k in range(k0, k0 + n):
                s.fmi3SetFloat64(c, in_vr, 2, inputs, 2)
                s.fmi3DoStep(c, k * h, h, True, *flags)
                s.fmi3GetFloat64(c, out_vr, 17, outputs, 17)
        else:
            for k in range(k0, k0 + n):
                s.fmi2SetReal(c, in_vr, 2, inputs)
                s.fmi2DoStep(c, k * h, h, 1)
                s.fmi2GetReal(c, out_vr, 17, outputs)
        self.step_index += n

    def direct_step(self, n: int, h: float) -> None:
        c, k0, step, extra = self.slave.component, self.step_index, self.c_step, self.step_extra
        for k in range(k0, k0 + n):
            if step(c, k * h, h, True, *extra):
                raise RuntimeError("doStep failed")
        self.step_index += n

    def direct_io(self, n: int, h: float) -> None:
        c, k0, step, set_, get = self.slave.component, self.step_index, self.c_step, self.c_set, self.c_get
        in_vr, out_vr, inputs, outputs = self.in_vr, self.out_vr, self.inputs, self.outputs
        extra, io_extra, out_extra = self.step_extra, self.io_extra, self.out_extra
        for k in range(k0, k0 + n):
            if set_(c, in_vr, 2, inputs, *io_extra) or step(c, k * h, h, True, *extra):
                raise RuntimeError("set/doStep failed")
            if get(c, out_vr, 17, outputs, *out_extra):
                raise RuntimeError("get failed")
        self.step_index += n


def time_python_loops(loops: dict[str, Callable[[int, float], None]], n: int, repeat: int, h: float):
    """Per loop: (median, min) over ``repeat`` runs of the mean cost of one step, in microseconds.

    The loops run round-robin (one warm-up round first), so that load from other processes on a shared machine
    hits every loop alike instead of biasing whichever loop ran during a busy second.
    """
    samples: dict[str, list[float]] = {label: [] for label in loops}
    for round_index in range(repeat + 1):
        for label, loop in loops.items():
            t0 = time.perf_counter_ns()
            loop(n, h)
            if round_index:
                samples[label].append((time.perf_counter_ns() - t0) / n / 1e3)
    return {label: (statistics.median(s), min(s)) for label, s in samples.items()}


def time_batch(batch: Batch, instance_steps: int, repeat: int, h: float) -> tuple[float, float]:
    """(median, min) over ``repeat`` runs of the cost of one instance-step of ``batch``, in microseconds; each run
    steps about ``instance_steps`` instance-steps (one warm-up run first)."""
    n = max(20, instance_steps // batch.k)
    samples = []
    for run in range(repeat + 1):
        t0 = time.perf_counter_ns()
        batch.io(n, h)
        if run:
            samples.append((time.perf_counter_ns() - t0) / (n * batch.k) / 1e3)
    return statistics.median(samples), min(samples)


def time_c_loops(unzip: dict[int, str], work: Path, n: int, repeat: int, h: float) -> dict[tuple[str, int], tuple]:
    """Compile the harness per FMI version, run it on that version's binary: (median, min) us per step of the
    'step' and 'io' loops, keyed (mode, version)."""
    source = work / "harness.c"
    source.write_text(HARNESS_C)
    headers = Path(fmpy.__file__).parent / "c-code"
    cc = os.environ.get("CC", "cc")
    result = {}
    for version, unzip_dir in unzip.items():
        exe = work / f"harness{version}"
        cmd = [cc, "-std=c99", "-O2", f"-DFMI_VERSION={version}", f"-I{headers}", str(source), "-o", str(exe), "-ldl"]
        subprocess.run(cmd, check=True)
        lib = Path(unzip_dir) / "binaries" / platform_binary_dir(version) / "Lander2D.so"
        token = fmpy.read_model_description(unzip_dir).guid
        for mode in ("step", "io"):
            args = [str(exe), str(lib), token, mode, str(n), str(repeat + 1), repr(h), repr(HOVER_N)]
            proc = subprocess.run(args, capture_output=True, text=True, check=True)
            per_step_us = [float(x) / 1e3 for x in proc.stdout.split()][1:]  # the first repeat warms up
            result[mode, version] = (statistics.median(per_step_us), min(per_step_us))
    return result


class Batch:
    """K hovering instances of the built-in plant stepped by slopeland's batched shim (``BatchStep``): set both
    inputs + doStep + get the 17 Real outputs and the contact flag of every instance, one native call per step."""

    def __init__(self, version: int, k: int) -> None:
        plant = get_plant(ensure_fmu(version))
        self.instances = [plant.make_instance() for _ in range(k)]
        for inst in self.instances:
            inst.begin({}, 0.0)
            inst.set_inputs(HOVER_N, 0.0)
            inst.end_initialization()
        self.batch = BatchStep(self.instances)
        assert self.batch.reals.shape == (k, 17)
        self.batch.inputs[:, :2] = (HOVER_N, 0.0)  # (the disturbance inputs stay 0)
        self.k = k
        self.step_index = 0

    def io(self, n: int, h: float) -> None:
        """``n`` steps of the K instances (the timer divides by n K: the cost per instance-step)."""
        step, inputs, times, k0 = self.batch.step, self.batch.inputs, self.batch.times_s, self.step_index
        for k in range(k0, k0 + n):
            inputs[:, 0] = HOVER_N  # the caller's per-step write of the commands and times
            times[:] = k * h
            if step(h):
                raise RuntimeError(f"batched step failed: {self.batch.error(int(np.argmax(self.batch.status)))}")
        self.step_index += n

    def close(self) -> None:
        if self.batch.bools[:, 0].any():
            raise RuntimeError("a batched lander touched down: the timed steps were not all full RK4 steps")
        for inst in self.instances:
            inst.terminate()
            inst.free()


PYTHON_LOOPS = {
    "FMPy wrapper: doStep": "wrapper_step",
    "FMPy wrapper: set + doStep + get 17": "wrapper_io",
    "FMPy raw bindings, reused buffers: set + doStep + get 17": "fmpy_raw_io",
    "direct ctypes, reused buffers: doStep": "direct_step",
    "direct ctypes, reused buffers: set + doStep + get 17": "direct_io",
}
C_LOOPS = {"C harness (dlopen the binary): doStep": "step", "C harness: set + doStep + get 17": "io"}
BATCH_SIZES = (1, 16, 64, 256)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000, help="steps per timed run of a Python loop")
    parser.add_argument("--c-steps", type=int, default=200000, help="steps per timed run of a C loop")
    parser.add_argument("--repeat", type=int, default=7, help="timed runs per loop (median reported)")
    parser.add_argument("--step", type=float, default=0.01, help="communication step [s]")
    parser.add_argument("--cpu", type=int, help="pin this process (and the harness) to one CPU")
    args = parser.parse_args()
    if args.cpu is not None:
        os.sched_setaffinity(0, {args.cpu})

    unzip = {v: fmpy.extract(str(ensure_fmu(v))) for v in (2, 3)}
    work = Path(tempfile.mkdtemp(prefix="bench_fmu_step_"))
    plants: list[Plant] = []
    batches: list[Batch] = []
    try:
        c_cost = time_c_loops(unzip, work, args.c_steps, args.repeat, args.step)
        plants = [Plant(version, unzip[version]) for version in (2, 3)]
        loops = {(label, p.version): getattr(p, method) for label, method in PYTHON_LOOPS.items() for p in plants}
        py_cost = time_python_loops(loops, args.steps, args.repeat, args.step)
        batches = [Batch(version, k) for version in (2, 3) for k in BATCH_SIZES]
        batch_cost = {(b.k, b.instances[0].fmi_version): time_batch(b, args.steps, args.repeat, args.step)
                      for b in batches}  # fmt: skip
    finally:
        for plant in [*plants, *batches]:
            plant.close()
        shutil.rmtree(work, ignore_errors=True)
        for d in unzip.values():
            shutil.rmtree(d, ignore_errors=True)

    ref = c_cost["step", 2][0]
    sub_steps = round(args.step / PARAMETER_DEFAULTS["internal_step"])
    print(f"Lander2D co-simulation step: h = {args.step} s ({sub_steps} RK4 sub-steps); us/step as median (min)")
    print(f"of {args.repeat} runs; ratio = median / median of the C doStep loop ({ref:.3f} us)\n")
    row = "{:<58}{:>18}{:>7}{:>18}{:>7}"
    print(row.format("loop", "FMI 2 us/step", "ratio", "FMI 3 us/step", "ratio"))
    print("-" * 108)

    def cells(cost: tuple[float, float] | None) -> tuple[str, str]:
        return ("-", "-") if cost is None else (f"{cost[0]:.3f} ({cost[1]:.3f})", f"{cost[0] / ref:.1f}")

    for label in PYTHON_LOOPS:
        print(row.format(label, *cells(py_cost[label, 2]), *cells(py_cost[label, 3])))
    for label, mode in C_LOOPS.items():
        print(row.format(label, *cells(c_cost[mode, 2]), *cells(c_cost[mode, 3])))
    print("\nbatched shim (verification/cosim/batch_step.c): set + doStep + get 17 + contact flag of K instances in")
    print("one call per step; us per instance-step, median (min); ratio = median / median of the C harness's")
    print("set + doStep + get 17 loop of the same FMI version")
    print(row.format("K", "FMI 2 us/step", "ratio", "FMI 3 us/step", "ratio"))
    print("-" * 108)
    for k in BATCH_SIZES:
        per_version = []
        for version in (2, 3):
            cost, floor = batch_cost[k, version], c_cost["io", version][0]
            per_version += [f"{cost[0]:.3f} ({cost[1]:.3f})", f"{cost[0] / floor:.2f}"]
        print(row.format(f"K = {k}", *per_version))


if __name__ == "__main__":
    main()
