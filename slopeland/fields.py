"""The one value checker of slopeland: the values of one settings table, each message naming where the value
came from (file, table, key) and what was wrong, in one line::

    scenario.toml: plant.m: must be in (0, inf) (got 0)

Used by every loader in ``verification/`` (scenarios, mappings, campaign specs, requirement specs: through
:mod:`slopeland.verification.validation`, which adds the bounded file readers) and by the controller settings
(``controller/config.py``), so a bad value reads the same wherever it was given. It lives beside
:mod:`slopeland.errors` because ``controller/`` may not import ``verification/``.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from slopeland.errors import ConfigError, SlopelandError

__all__ = ["Fields", "did_you_mean", "interval_text", "is_number"]


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """`` (did you mean 'x'?)`` with the closest of ``known`` to ``name``, or "" when none is close."""
    import difflib

    close = difflib.get_close_matches(name, sorted(known), n=1)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _fmt(bound: float) -> str:
    return "inf" if bound == math.inf else "-inf" if bound == -math.inf else f"{bound:g}"


def interval_text(gt: float | None, ge: float | None, lt: float | None, le: float | None) -> str:
    """``> 0`` for one bound, ``(0, inf)`` / ``[0, 1)`` for two."""
    lower = (gt, "(", ">") if gt is not None else (ge, "[", ">=") if ge is not None else None
    upper = (lt, ")", "<") if lt is not None else (le, "]", "<=") if le is not None else None
    if lower and upper:
        return f"in {lower[1]}{_fmt(lower[0])}, {_fmt(upper[0])}{upper[1]}"
    bound = lower or upper
    return f"{bound[2]} {_fmt(bound[0])}" if bound else "a number"


def _within(value: float, gt: float | None, ge: float | None, lt: float | None, le: float | None) -> bool:
    return (
        (gt is None or value > gt)
        and (ge is None or value >= ge)
        and (lt is None or value < lt)
        and (le is None or value <= le)
    )


def is_number(value: Any) -> bool:
    """True for int and float values, not for bool."""
    return not isinstance(value, bool) and isinstance(value, int | float)


class Fields:
    """Checks the values of one table; every message starts with ``where`` (file, table) and the key.

    ``where`` may be empty (values from the command line or Python); ``prefix`` is put before each key
    (``"plant."``); ``error`` is the exception class raised.
    """

    def __init__(self, where: str = "", prefix: str = "", error: type[SlopelandError] = ConfigError) -> None:
        self.where = where
        self.prefix = prefix
        self.error = error

    def sub(self, prefix: str) -> Fields:
        """The same checks for the keys of a nested table (``prefix`` such as ``"plant."``)."""
        return Fields(self.where, self.prefix + prefix, self.error)

    def name(self, key: str) -> str:
        """``where: prefix+key`` as the messages spell it."""
        full = self.prefix + key
        return f"{self.where}: {full}" if self.where else full

    def fail(self, key: str, problem: str) -> SlopelandError:
        """The error for ``key`` (to raise)."""
        return self.error(f"{self.name(key)}: {problem}")

    def unknown(self, table: Mapping[str, Any], allowed: Iterable[str], *, sort_allowed: bool = True) -> None:
        """Raise for the first key of ``table`` not in ``allowed`` (listing the allowed ones)."""
        allowed = list(allowed)
        extra = sorted(set(table) - set(allowed))
        if extra:
            shown = sorted(allowed) if sort_allowed else allowed
            raise self.fail(str(extra[0]), f"unknown key (allowed: {', '.join(shown)})")

    def number(self, key: str, value: Any, *, gt: float | None = None, ge: float | None = None,
               lt: float | None = None, le: float | None = None, unit: str = "") -> float:  # fmt: skip
        """A finite float within the bounds (ints accepted); ``unit`` is shown in the range message."""
        if not is_number(value) or not math.isfinite(value):
            raise self.fail(key, f"must be a finite number (got {value!r})")
        value = float(value)
        if not _within(value, gt, ge, lt, le):
            shown = f"{value:g}" + (f" {unit}" if unit else "")
            raise self.fail(key, f"must be {interval_text(gt, ge, lt, le)} (got {shown})")
        return value

    def integer(self, key: str, value: Any, *, ge: int | None = None, le: int | None = None) -> int:
        """An int (not bool) within the bounds."""
        if isinstance(value, bool) or not isinstance(value, int) or not _within(value, None, ge, None, le):
            bound = f" {interval_text(None, ge, None, le)}" if ge is not None or le is not None else ""
            raise self.fail(key, f"must be an integer{bound} (got {value!r})")
        return value

    def string(self, key: str, value: Any) -> str:
        """A non-empty string."""
        if not isinstance(value, str) or not value.strip():
            raise self.fail(key, f"must be a non-empty string (got {value!r})")
        return value

    def boolean(self, key: str, value: Any) -> bool:
        if not isinstance(value, bool):
            raise self.fail(key, f"must be true or false (got {value!r})")
        return value

    def choice(self, key: str, value: Any, choices: Iterable[Any]) -> Any:
        choices = tuple(choices)
        if value not in choices:
            raise self.fail(key, f"must be one of {', '.join(map(str, choices))} (got {value!r})")
        return value

    def table(self, key: str, value: Any) -> dict[str, Any]:
        """A mapping (None = empty)."""
        if value is None:
            return {}
        if not isinstance(value, Mapping):
            raise self.fail(key, f"must be a table (got {value!r})")
        return dict(value)

    def strings(self, key: str, value: Any) -> list[str]:
        """A list of strings."""
        if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
            raise self.fail(key, f"must be a list of strings (got {value!r})")
        return list(value)
