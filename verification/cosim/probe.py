"""Load an FMU once in a supervised child process, so a broken one is reported before any landing, not suffered.

:func:`probe_fmu` extracts the archive, loads the binary, instantiates the FMU, runs it through initialisation
with its own start values and frees it, in a child process with a time limit. Whatever goes wrong there (a
corrupt archive member, a binary for another platform or class, a missing FMI function, a wrong instantiation
token, an error status, a crash or a hang) becomes one :class:`~slopeland.errors.FMUError` naming the FMU and the
reason. ``slopeland fmu check`` and the preflight of every command call it; each FMU (path, size, mtime) is probed
once per process.
"""

from __future__ import annotations

from slopeland.errors import FMUError, SlopelandError
from slopeland.verification.cosim.fmi import FMUIdentity, FMUInstance
from slopeland.verification.cosim.mapping import PlantBinding

__all__ = ["PROBE_TIMEOUT_S", "probe_fmu"]

PROBE_TIMEOUT_S = 60.0
"""Wall-clock limit of the probe [s]: loading and initialising a well-behaved FMU takes milliseconds."""

_PROBED: set[tuple[str, int, int]] = set()


def _load_and_initialise(args: tuple[FMUIdentity, tuple[int, int], tuple[int, ...]]) -> str | None:
    """In the child: instantiate, initialise with the start values, read the outputs, free; the error or None."""
    identity, input_vrs, read_vrs = args
    try:
        instance = FMUInstance(identity, input_vrs, read_vrs, instance_name="probe")
        try:
            instance.begin({}, 0.0)
            instance.end_initialization()
            instance.read()
            instance.terminate()
        finally:
            instance.free()
    except SlopelandError as exc:
        return str(exc)
    return None


def probe_fmu(binding: PlantBinding, timeout_s: float = PROBE_TIMEOUT_S) -> None:
    """Raise FMUError unless the FMU loads, instantiates and initialises in a child process."""
    from slopeland.verification.cosim.archive import file_key
    from slopeland.verification.executors import PebbleExecutor

    key = file_key(binding.fmu_path)
    if key in _PROBED:
        return
    b = binding.bindings
    reads = tuple(x.value_reference for x in b.values() if not x.boolean and x.contract not in ("u1", "u2"))
    args = (binding.identity, binding.input_vrs, reads)
    # "fork": a copy of this process with everything imported (no fork server to start); it is never replaced
    with PebbleExecutor(1, timeout_s, context="fork") as pool:
        (outcome,) = list(pool.run(_load_and_initialise, [(0, args)]))
    reason = outcome.error if outcome.error is not None else outcome.value
    if reason is not None:
        if not reason.startswith(str(binding.fmu_path)):
            reason = f"{binding.fmu_path}: cannot be loaded: {reason}"
        raise FMUError(reason)
    _PROBED.add(key)
