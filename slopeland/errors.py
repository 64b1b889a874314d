"""Project exceptions. Each mixes in a built-in so callers can catch either (python-control style).

The CLI turns any :class:`SlopelandError` into one line on stderr and exit code 2 (bad input);
nothing else in the code base prints tracebacks for user mistakes.
"""


class SlopelandError(Exception):
    """Base class of every error slopeland raises on purpose."""


class ConfigError(SlopelandError, ValueError):
    """A configuration, scenario, mapping or requirement value is invalid (names the file/field)."""


class FMUError(SlopelandError, RuntimeError):
    """An FMU cannot be built, loaded, checked against the plant contract, or stepped."""


class SpecError(SlopelandError, ValueError):
    """A requirement spec is malformed (TOML syntax, formula, unknown signal, duplicate ID, unknown tag)."""
