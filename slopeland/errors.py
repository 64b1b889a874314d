"""Project exceptions and exit codes. Each exception mixes in a built-in so callers can catch either.

The CLI turns any :class:`SlopelandError` into one line on stderr and exit code :data:`EXIT_BAD_INPUT`;
nothing else in the code base prints tracebacks for user mistakes.
"""

EXIT_OK = 0
"""Every "must" requirement holds on every non-baseline scenario (or a command succeeded)."""
EXIT_FAILED = 1
"""A "must" requirement fails, or could not be shown (errored run), on a non-baseline scenario."""
EXIT_BAD_INPUT = 2
"""Bad input: files, FMUs, mappings, scenarios, specs or values (one line on stderr)."""


class SlopelandError(Exception):
    """Base class of every error slopeland raises on purpose."""


class ConfigError(SlopelandError, ValueError):
    """A configuration, scenario, mapping or requirement value is invalid (names the file/field)."""


class FMUError(SlopelandError, RuntimeError):
    """An FMU cannot be built, loaded, checked against the plant contract, or stepped."""


class FMIStepError(FMUError):
    """An FMI call returned Discard, Error or Fatal (or the FMU asked to terminate) during a run."""


class ControllerError(SlopelandError, RuntimeError):
    """A controller raised or returned a bad value during a landing (that scenario is reported as errored)."""


class OutputError(SlopelandError, OSError):
    """An output cannot be written: the disk is full, a file-size or quota limit is reached, a folder is not
    writable (names the folder; what was computed before it is kept where the command keeps it)."""


class SpecError(SlopelandError, ValueError):
    """A requirement spec is malformed (TOML syntax, formula, unknown signal, duplicate ID, unknown tag)."""


def foreign_exit(exc: BaseException) -> bool:
    """True for a ``SystemExit`` or ``KeyboardInterrupt`` that code run on the user's behalf raised itself (a
    controller's ``sys.exit``), which is that code's failure; False for the interrupts slopeland raises on
    SIGINT/SIGTERM (subclasses of ``KeyboardInterrupt``), which must reach the command."""
    return type(exc) in (SystemExit, KeyboardInterrupt, GeneratorExit)


def ended_by(exc: BaseException) -> str:
    """How code ended, in words: ``exited with status 0`` (``sys.exit(0)``), ``raised KeyboardInterrupt``,
    ``raised ValueError: ...``."""
    if isinstance(exc, SystemExit):
        code = exc.code if exc.code is not None else 0
        return f"exited with status {code}" if isinstance(code, int) else f"exited (sys.exit({code!r:.80}))"
    detail = f": {exc}" if str(exc) else ""
    return f"raised {type(exc).__name__}{detail}"
