"""Plain JSON-ready data: the one converter every JSON writer of the project uses (JSON has no NaN)."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

import numpy as np


def plain(value: Any) -> Any:
    """``value`` as JSON-ready data (mappings, sequences, numpy values); non-finite floats -> None."""
    kind = type(value)  # the plain types first, by exact type (a campaign's results hold hundreds of thousands)
    if kind is str or kind is int or kind is bool or value is None:
        return value
    if kind is float:
        return value if math.isfinite(value) else None
    if kind is dict:
        return {str(k): plain(v) for k, v in value.items()}
    if kind is list:
        return [plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, list | tuple | set | frozenset):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return plain(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if value is None or isinstance(value, bool | int | str):
        return value
    return str(value)


def dumps(value: Any, **kwargs: Any) -> str:
    """``json.dumps`` of :func:`plain` data, refusing NaN/inf."""
    return json.dumps(plain(value), allow_nan=False, **kwargs)


def dumps_outline(value: Any, depth: int = 2) -> str:
    """JSON of :func:`plain` ``value`` (NaN/inf refused) with the containers of its first ``depth`` levels one item
    per line, indented two spaces a level, and each deeper value on one line: ``results.json`` shows one scenario
    per line (readable, and a diff of two runs names the scenarios that changed). The lines come from json's C
    encoder, which ``indent`` turns off: a 1,000-landing campaign's 12 MB results.json took 0.54 s with
    ``indent=2`` and 0.15 s on one line."""
    return _outline(plain(value), 0, depth)


def _outline(value: Any, level: int, depth: int) -> str:
    if level >= depth or not value or not isinstance(value, dict | list):
        return json.dumps(value, allow_nan=False)
    pad, end = "\n" + "  " * (level + 1), "\n" + "  " * level
    if isinstance(value, dict):
        items = [f"{json.dumps(key)}: {_outline(item, level + 1, depth)}" for key, item in value.items()]
        return "{" + pad + ("," + pad).join(items) + end + "}"
    return "[" + pad + ("," + pad).join(_outline(item, level + 1, depth) for item in value) + end + "]"
