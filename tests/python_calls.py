"""Cost without a clock: how many Python-level function calls a computation makes (``sys.setprofile``).

A vectorised computation makes about the same number of calls however long its input; a loop over samples in
Python makes at least one more call per sample. Tests compare the counts at two input lengths instead of timing
the computation (no wall-clock oracle: the count is the same on a loaded machine)."""

from __future__ import annotations

import sys
from collections.abc import Callable


def python_calls(compute: Callable[[], object]) -> int:
    """Python and C function calls ``compute()`` makes (its own call excluded)."""
    count = 0

    def profile(frame: object, event: str, arg: object) -> None:
        nonlocal count
        count += event in ("call", "c_call")

    sys.setprofile(profile)
    try:
        compute()
    finally:
        sys.setprofile(None)
    return count - 1
