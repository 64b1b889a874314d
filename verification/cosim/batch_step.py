"""Batched stepping: K instances of one FMU advanced by one communication step in one call into native code.

A batch of landings flown in lockstep pays, per step, one call from Python instead of 3 K (set inputs, doStep,
get outputs per instance): ``batch_step.c`` loops over the instances through the FMU's own FMI entry points,
taken from the instances FMPy loaded (FMPy stays the loader and the model-description reader; the instances are
created, initialised and terminated through :class:`~slopeland.verification.cosim.fmi.FMUInstance` as for one
landing). The shim is compiled on first use with the compiler and FMI headers the built-in plant is built with,
cached per source and compiler in the build folder (``native/``). Every status is checked per instance: a call
returning Discard, Error or Fatal (or an FMI 3 doStep asking to terminate) takes that instance out of the
batch (``active`` cleared) with its reason, and the others go on.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from slopeland.errors import FMIStepError, FMUError

from .fmi import FMUInstance

__all__ = ["BatchStep", "native_library"]

SOURCE = Path(__file__).resolve().with_name("batch_step.c")
_CALLS = {1: "set inputs", 2: "doStep", 3: "get outputs", 4: "get Boolean outputs"}
_TERMINATE = 5


@functools.cache
def native_library() -> ctypes.CDLL:
    """The compiled shim, built once per source and compiler into ``<build folder>/native/`` (FMUError when it
    cannot be built: no compiler, an unwritable folder)."""
    from slopeland.fmus.build import build_lock, compile_shared, compiler, default_build_dir

    digest = hashlib.sha256(SOURCE.read_bytes() + compiler().encode()).hexdigest()[:16]
    folder = default_build_dir() / "native"
    library = folder / f"batch_step-{digest}.so"
    try:
        with build_lock(folder):
            if not library.is_file():
                with tempfile.TemporaryDirectory(dir=folder) as tmp:
                    built = Path(tmp) / library.name
                    compile_shared([SOURCE], built, "the batched-stepping shim")
                    os.replace(built, library)
    except OSError as exc:
        reason = exc.strerror or exc
        raise FMUError(f"build folder {folder}: cannot build the batched-stepping shim ({reason})") from None
    return ctypes.CDLL(str(library))


class BatchStep:
    """K initialised instances of one FMU (the same FMI version and value references) stepped together.

    Per step the caller fills :attr:`inputs` (K x 2, the FMU's units) and calls :meth:`step`; the instances still
    :attr:`active` are set, stepped and read, their Real outputs into :attr:`reals` (K x reads) and their Boolean
    outputs into :attr:`bools`. An instance that fails leaves :attr:`active`; :meth:`error` says why.
    """

    def __init__(self, instances: Sequence[FMUInstance]) -> None:
        calls = [inst.entry_points() for inst in instances]
        if not calls:
            raise ValueError("a batch needs at least one instance")
        first = calls[0]
        for c in calls[1:]:
            if (c.fmi_version, c.input_vrs, c.read_vrs, c.bool_vrs) != (
                first.fmi_version, first.input_vrs, first.read_vrs, first.bool_vrs):  # fmt: skip
                raise ValueError("a batch steps instances of one FMI version reading the same variables")
        k, n_in, n_out, n_bool = len(calls), len(first.input_vrs), len(first.read_vrs), len(first.bool_vrs)
        self.instances = list(instances)
        self.inputs = np.zeros((k, n_in))
        self.reals = np.zeros((k, n_out))
        self.bools = np.zeros((k, max(1, n_bool)), dtype=np.uint8 if first.fmi_version == 3 else np.int32)
        self.times_s = np.zeros(k)
        """Each instance's current time [s], the start of its next step (the caller keeps it)."""
        self.active = np.ones(k, dtype=np.uint8)
        self.status = np.zeros(k, dtype=np.int32)
        self._failed_at_s = np.full(k, np.nan)
        vrs = ctypes.c_uint
        functions = [(ctypes.c_void_p * k)(*(c.functions[j] for c in calls)) for j in range(4)]
        self._keep = (  # the ctypes arrays the native call reads: alive as long as this object
            (ctypes.c_void_p * k)(*(c.instance for c in calls)),
            (vrs * n_in)(*first.input_vrs),
            (vrs * n_out)(*first.read_vrs),
            (vrs * max(1, n_bool))(*first.bool_vrs),
        )
        handles, vr_in, vr_out, vr_bool = self._keep
        self._entry_points = functions
        step = native_library()[f"slopeland_batch_step_fmi{first.fmi_version}"]
        step.argtypes, step.restype = None, ctypes.c_size_t
        self._step = step
        size, pointer = ctypes.c_size_t, ctypes.c_void_p
        self._head = (
            size(k),
            handles,
            pointer(self.active.ctypes.data),
            pointer(self.status.ctypes.data),
            *functions,
            vr_in,
            size(n_in),
            pointer(self.inputs.ctypes.data),
        )
        self._times = pointer(self.times_s.ctypes.data)
        self._tail = (vr_out, size(n_out), pointer(self.reals.ctypes.data), vr_bool, size(n_bool),
                      pointer(self.bools.ctypes.data))  # fmt: skip

    def step(self, h_s: float) -> int:
        """One communication step [t, t + h_s) of every active instance from its time in :attr:`times_s`; the
        number that failed in it."""
        failed = self._step(*self._head, self._times, ctypes.c_double(h_s), *self._tail)
        if failed:
            new = (self.status != 0) & np.isnan(self._failed_at_s)
            self._failed_at_s[new] = self.times_s[new]
        return failed

    def replace(self, i: int, instance: FMUInstance) -> None:
        """Instance ``i`` is now ``instance`` (of the same FMU: a plant made a new one after a failed run), active."""
        calls = instance.entry_points()
        self.instances[i] = instance
        self._keep[0][i] = calls.instance
        for table, function in zip(self._entry_points, calls.functions, strict=False):
            table[i] = function
        self.status[i], self._failed_at_s[i], self.active[i] = 0, np.nan, 1

    def error(self, i: int) -> FMIStepError | None:
        """Why instance ``i`` left the batch (the FMU's own messages included), or None while it has not."""
        code = int(self.status[i])
        if code == 0:
            return None
        call, status = code >> 8, code & 0xFF
        t_s = float(self._failed_at_s[i])
        inst = self.instances[i]
        if call == _TERMINATE:
            return inst.termination(t_s)
        name = _CALLS.get(call, f"call {call}")
        return inst.fail(f"doStep at t = {t_s:.6g} s" if call == 2 else name, status)
