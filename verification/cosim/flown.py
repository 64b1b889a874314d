"""The contract parameters a landing flew, on record: each one's value as flown and where it came from.

``value`` is read back from the FMU after initialisation when the plant binds the parameter, the scenario's
value when the runner applies it itself (terrain slope and camera offset of plants that model no terrain,
the contact height where the runner locates the touchdown), and None when nobody knows it (the plant keeps an
unbound parameter of its own). ``source`` is one of :data:`SOURCES`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .mapping import PARAMETERS, PlantBinding
from .scenario import PARAMETERS_OF_KEY

SCENARIO, DEFAULT, DISPERSION = "scenario", "default", "dispersion"
FIXED, UNBOUND, RUNNER = "mapping (fixed: the plant's own value)", "plant (unbound)", "runner"
SOURCES = (SCENARIO, DEFAULT, DISPERSION, FIXED, UNBOUND, RUNNER)
"""``scenario``: the scenario sets it; ``default``: the contract default (the scenario does not name it);
``dispersion``: a campaign dispersion sets it; the mapping declares it ``fixed``; the plant keeps its own value
of an unbound parameter; the runner applies it itself."""


def parameters_of_keys(keys: list[str]) -> set[str]:
    """The contract parameters these scenario keys set (``h0_m`` sets Z0, ``plant.m`` sets m, ...)."""
    return {name for key in keys for name in PARAMETERS_OF_KEY.get(key, ())}


def flown_parameters(requested: Mapping[str, float], flown: Mapping[str, float], binding: PlantBinding,
                     named: set[str]) -> dict[str, dict[str, Any]]:  # fmt: skip
    """Every contract parameter as ``{"value": ..., "source": ...}``: ``requested`` the scenario's values,
    ``flown`` the plant's read back, ``named`` the parameters the scenario sets itself."""
    handled = binding.runner_parameters
    out: dict[str, dict[str, Any]] = {}
    for name in PARAMETERS:
        if name in binding.fixed:
            value, source = flown.get(name), FIXED
        elif name in flown:
            value, source = flown[name], SCENARIO if name in named else DEFAULT
        elif name in handled:
            value, source = requested[name], RUNNER
        else:
            value, source = None, UNBOUND
        out[name] = {"value": value, "source": source}
    return out


def with_dispersion_sources(record: Mapping[str, Mapping[str, Any]],
                            dispersed_keys: list[str]) -> dict[str, dict[str, Any]]:  # fmt: skip
    """``record`` with the source of every parameter a dispersion sets (of those the scenario set) relabelled."""
    dispersed = parameters_of_keys(dispersed_keys)
    return {name: {**entry, "source": DISPERSION} if name in dispersed and entry["source"] == SCENARIO else dict(entry)
            for name, entry in record.items()}  # fmt: skip
