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


class SpecError(SlopelandError, ValueError):
    """A requirement spec is malformed (TOML syntax, formula, unknown signal, duplicate ID, unknown tag)."""
