"""FMPy adapter: one loaded co-simulation FMU instance, driven through FMI 2.0 or FMI 3.0 with one status policy.

Lifecycle calls go through FMPy's ``FMU2Slave``/``FMU3Slave``; the per-step calls (set inputs, doStep, get outputs)
are FMPy's raw ctypes functions with buffers allocated once, because FMPy's Python wrappers cost more than the
model. Every FMI status passes :meth:`FMUInstance._check`: Warning is logged, Discard/Error/Fatal raise
:class:`FMIStepError` with the FMU's own log messages, so a run ends with a clear reason and never hangs.

FMUs are extracted once per content hash and run, into the scratch folder the workers of an executor share
(:mod:`.archive`, bounded before extraction), and an instance is reused across runs (``reset`` +
re-initialisation). FMPy changes the working directory while loading a binary: load FMUs from
one thread only (the runner creates plants in the main thread of each process).
"""

from __future__ import annotations

import contextlib
import ctypes
import itertools
import logging
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from slopeland.errors import FMIStepError, FMUError

log = logging.getLogger("slopeland.fmu")


def extract_once(fmu_path: Path) -> str:
    """The FMU's extracted folder: checked against the archive limits and extracted once per content and run
    (:func:`~slopeland.verification.cosim.archive.extract_shared`)."""
    from .archive import extract_shared

    return str(extract_shared(fmu_path))


_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")

# FMI 2 loggers are variadic, so FMPy puts a native proxy in front of them; that proxy keeps ONE process-wide
# target logger (the last one registered). Every FMI 2 instance therefore registers the same dispatcher and is
# told apart by its componentEnvironment, so each FMU's messages reach its own instance.
_FMI2_BY_ENV: weakref.WeakValueDictionary[int, FMUInstance] = weakref.WeakValueDictionary()
_FMI2_NEXT_ENV = itertools.count(1)
_FMI2_LOGGER: list = []  # the dispatcher as a ctypes callback, created on first use (needs fmpy)


def _fmi2_dispatch(env, instance_name, status, category, message) -> None:
    instance = _FMI2_BY_ENV.get(env or 0)
    if instance is not None:
        instance._record(status, message)


def _fmi2_logger():
    if not _FMI2_LOGGER:
        from fmpy.fmi2 import fmi2CallbackLoggerTYPE

        _FMI2_LOGGER.append(fmi2CallbackLoggerTYPE(_fmi2_dispatch))
    return _FMI2_LOGGER[0]


def _unchecked(dll: ctypes.CDLL, name: str):
    """A separate handle on an FMI function without FMPy's ``argtypes``: the hot path passes ready ctypes objects
    (instance pointer, buffers, ``c_size_t`` counts), so per-call argument conversion (~0.6 us) is skipped."""
    function = dll[name]  # a new function object; FMPy's own (dll.<name>) keeps its argtypes
    function.argtypes = None
    function.restype = ctypes.c_int
    return function


@dataclass(frozen=True)
class FMUIdentity:
    """Which FMU to load: its archive, FMI version, model identifier and instantiation token (FMI 2: GUID)."""

    path: Path
    fmi_version: int
    model_identifier: str
    token: str


@dataclass(frozen=True)
class NativeCalls:
    """What a native loop needs to step one instance: the FMI version, the instance handle, the addresses of
    set Real, doStep, get Real and get Boolean (FMI 3: the Float64 calls), and the value references of the
    inputs (u1, u2, then any disturbance inputs), the Real reads and the Boolean reads."""

    fmi_version: int
    instance: int
    functions: tuple[int, int, int, int]
    input_vrs: tuple[int, ...]
    read_vrs: tuple[int, ...]
    bool_vrs: tuple[int, ...]


class FMUInstance:
    """One instantiated FMU. ``read_vrs``/``bool_vrs`` are read by :meth:`read` into :attr:`reals`/:attr:`bools`."""

    def __init__(
        self,
        fmu: FMUIdentity,
        input_vrs: tuple[int, ...],
        read_vrs: tuple[int, ...],
        bool_vrs: tuple[int, ...] = (),
        instance_name: str = "plant",
    ) -> None:
        fmu_path, fmi_version = fmu.path, fmu.fmi_version
        self.fmu_path = fmu_path
        self.fmi_version = fmi_version
        self.messages: list[str] = []
        unzip = extract_once(fmu_path)
        try:
            self._load(unzip, fmu.model_identifier, fmu.token, instance_name)
        except FMUError:
            raise
        except Exception as exc:  # OSError from dlopen, FMPy's bare Exception on instantiate
            reason = str(exc).replace(f"{unzip}/", "")  # the scratch folder says nothing: paths inside the FMU
            raise FMUError(f"{fmu_path}: cannot load/instantiate the FMU: {reason}{self.last_messages()}") from None
        self.initialized = False
        self._fresh = True
        self._vr_in = (ctypes.c_uint * len(input_vrs))(*input_vrs)
        self._val_in = (ctypes.c_double * len(input_vrs))()
        """The inputs set every step: u1, u2, then any disturbance inputs (held until :meth:`set_disturbances`)."""
        self._vr_read = (ctypes.c_uint * len(read_vrs))(*read_vrs)
        self._n_read = len(read_vrs)
        self.reals = (ctypes.c_double * len(read_vrs))()
        self._vr_bool = (ctypes.c_uint * max(1, len(bool_vrs)))(*bool_vrs)
        self._n_bool = len(bool_vrs)
        self.bools = ((ctypes.c_bool if fmi_version == 3 else ctypes.c_int) * max(1, len(bool_vrs)))()
        # Hot-path calls: complete argument tuples built once over the buffers above (FMI 3 also passes nValues).
        comp, n_in, n_read, n_bool = (ctypes.c_void_p(self._comp), ctypes.c_size_t(len(input_vrs)),
                                      ctypes.c_size_t(self._n_read), ctypes.c_size_t(self._n_bool))  # fmt: skip
        v3 = fmi_version == 3
        self._set_args = (comp, self._vr_in, n_in, self._val_in, *((n_in,) if v3 else ()))
        self._get_args = (comp, self._vr_read, n_read, self.reals, *((n_read,) if v3 else ()))
        self._bool_args = (comp, self._vr_bool, n_bool, self.bools, *((n_bool,) if v3 else ()))

    # ---------------------------------------------------------------- loading
    def _logger3(self, env, status, category, message) -> None:
        self._record(status, message)

    def _record(self, status: int, message: bytes | None) -> None:
        text = message.decode("utf-8", "replace") if message else ""
        if len(self.messages) < 100:
            self.messages.append(text)
        if status == 1:
            log.warning("%s: %s", self.fmu_path.name, text)

    def last_messages(self) -> str:
        """The FMU's last three log messages as a suffix of an error line (empty without messages)."""
        return f" (FMU says: {' | '.join(self.messages[-3:])})" if self.messages else ""

    def _load(self, unzip: str, model_identifier: str, token: str, instance_name: str) -> None:
        if self.fmi_version == 2:
            from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions
            from fmpy.logging import addLoggerProxy

            self._fmu = FMU2Slave(
                guid=token, unzipDirectory=unzip, modelIdentifier=model_identifier, instanceName=instance_name
            )
            env = next(_FMI2_NEXT_ENV)
            _FMI2_BY_ENV[env] = self
            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = _fmi2_logger()
            self._callbacks.allocateMemory = defaultCallbacks.allocateMemory  # FMUs may rely on these
            self._callbacks.freeMemory = defaultCallbacks.freeMemory
            self._callbacks.componentEnvironment = env
            addLoggerProxy(ctypes.byref(self._callbacks))
            self._fmu.instantiate(callbacks=self._callbacks)
            dll, comp = self._fmu.dll, self._fmu.component
            self._set_real = _unchecked(dll, "fmi2SetReal")
            self._get_real = _unchecked(dll, "fmi2GetReal")
            self._get_bool = _unchecked(dll, "fmi2GetBoolean")
            self._do_step2 = dll.fmi2DoStep
        else:
            from fmpy.fmi3 import FMU3Slave

            self._fmu = FMU3Slave(
                guid=token, unzipDirectory=unzip, modelIdentifier=model_identifier, instanceName=instance_name
            )
            self._fmu.instantiate(logMessage=self._logger3)
            dll, comp = self._fmu.dll, self._fmu.component
            self._set_real = _unchecked(dll, "fmi3SetFloat64")
            self._get_real = _unchecked(dll, "fmi3GetFloat64")
            self._get_bool = _unchecked(dll, "fmi3GetBoolean")
            self._do_step3 = dll.fmi3DoStep
            self._flags = [ctypes.c_bool() for _ in range(3)]
            self._last_time = ctypes.c_double()
            self._flag_refs = [ctypes.byref(f) for f in self._flags]
            self._last_ref = ctypes.byref(self._last_time)
        self._comp = comp

    # ---------------------------------------------------------------- batched stepping
    def entry_points(self) -> NativeCalls:
        """The per-step FMI functions of this instance's binary as native addresses, its instance handle and
        its read buffers' value references, for a native loop over many instances (:mod:`.batch_step`)."""
        dll = self._fmu.dll
        names = ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal", "fmi2GetBoolean") if self.fmi_version == 2 else (
            "fmi3SetFloat64", "fmi3DoStep", "fmi3GetFloat64", "fmi3GetBoolean")  # fmt: skip
        functions = tuple(ctypes.cast(dll[name], ctypes.c_void_p).value or 0 for name in names)
        return NativeCalls(self.fmi_version, self._comp, functions, tuple(self._vr_in), tuple(self._vr_read),
                           tuple(self._vr_bool)[: self._n_bool])  # fmt: skip

    def fail(self, call: str, status: int) -> FMIStepError:
        """The error of ``call`` having returned FMI ``status`` (Discard or worse), with the FMU's messages."""
        label = _STATUS[status] if 0 <= status < len(_STATUS) else f"status {status}"
        return FMIStepError(f"{call} returned {label}{self.last_messages()}")

    def termination(self, t_s: float) -> FMIStepError:
        """The error of an FMI 3 doStep at ``t_s`` that asked to terminate the simulation."""
        return FMIStepError(f"fmi3DoStep at t = {t_s:.6g} s: the FMU requested termination{self.last_messages()}")

    # ---------------------------------------------------------------- status policy
    def _check(self, status: int, call: str) -> None:
        """The one place FMI status codes are handled."""
        if status == 0:
            return
        if status == 1:
            return  # the logger has already recorded the warning
        raise self.fail(call, status)

    def _lifecycle(self, call: str, fn, *args) -> None:
        from fmpy.fmi1 import FMICallException

        try:
            fn(*args)
        except FMICallException as exc:
            raise FMIStepError(f"{call} failed: {exc}{self.last_messages()}") from None

    # ---------------------------------------------------------------- run lifecycle
    def begin(self, parameters: dict[int, float], start_time: float) -> None:
        """Reset (if used before), set parameters, enter initialisation mode at ``start_time``; the disturbance
        inputs back to 0."""
        self.messages.clear()
        self.set_disturbances([0.0] * (len(self._val_in) - 2))
        if not self._fresh:
            self._lifecycle("reset", self._fmu.reset)
        self._fresh = False
        self.initialized = False
        fmu = self._fmu
        if self.fmi_version == 2:
            self._lifecycle("fmi2SetupExperiment", fmu.setupExperiment, None, start_time)
        if parameters:
            vrs, values = list(parameters), list(parameters.values())
            setter = fmu.setReal if self.fmi_version == 2 else fmu.setFloat64
            self._lifecycle("set parameters", setter, vrs, values)
        if self.fmi_version == 2:
            self._lifecycle("fmi2EnterInitializationMode", fmu.enterInitializationMode)
        else:
            self._lifecycle("fmi3EnterInitializationMode", fmu.enterInitializationMode, None, start_time)

    def end_initialization(self) -> None:
        self._lifecycle("exitInitializationMode", self._fmu.exitInitializationMode)
        self.initialized = True

    def set_inputs(self, u1: float, u2: float) -> None:
        v = self._val_in
        v[0] = u1
        v[1] = u2
        status = self._set_real(*self._set_args)
        if status:
            self._check(status, "set inputs")

    def set_disturbances(self, values: Sequence[float]) -> None:
        """The disturbance inputs (FMU units, in the order of the input value references after u1 and u2) the
        next :meth:`set_inputs` sends, and every one after it until changed."""
        for i, value in enumerate(values, start=2):
            self._val_in[i] = value

    def do_step(self, t: float, h: float) -> None:
        if self.fmi_version == 2:
            status = self._do_step2(self._comp, t, h, 1)
        else:
            f = self._flag_refs
            status = self._do_step3(self._comp, t, h, True, f[0], f[1], f[2], self._last_ref)
            if self._flags[1].value:
                raise self.termination(t)
        if status:
            self._check(status, f"doStep at t = {t:.6g} s")

    def read(self) -> None:
        """Read the Real and Boolean outputs into :attr:`reals` and :attr:`bools`."""
        status = self._get_real(*self._get_args)
        if status:
            self._check(status, "get outputs")
        if self._n_bool:
            status = self._get_bool(*self._bool_args)
            if status:
                self._check(status, "get Boolean outputs")

    def get_reals(self, vrs: list[int]) -> list[float]:
        """Read some Real variables outside the hot path (e.g. contact-instant values)."""
        fmu = self._fmu
        try:
            return list(fmu.getReal(vrs) if self.fmi_version == 2 else fmu.getFloat64(vrs))
        except Exception as exc:
            raise FMIStepError(f"reading variables {vrs} failed: {exc}{self.last_messages()}") from None

    def terminate(self) -> None:
        if self.initialized:
            self._lifecycle("terminate", self._fmu.terminate)
            self.initialized = False

    def free(self) -> None:
        """Free the FMU instance (after which this object is unusable); errors of a broken FMU are ignored."""
        with contextlib.suppress(Exception):  # the instance is being discarded because it failed
            self._fmu.freeInstance()
