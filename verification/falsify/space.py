"""The search space of a campaign spec: each dispersion becomes a searched, fixed or enumerated dimension.

- ``uniform`` -> ``[low, high]``; ``normal`` -> ``[min, max]`` when clipped on both sides, else
  ``mean +- 3 std`` (intersected with a one-sided clip); ``apply = "factor"`` dimensions are searched in factor
  space (the nominal value times the factor is what flies) and ``also`` fields follow the value.
- numeric ``choice`` -> an ordered integer dimension over its distinct values, sorted ascending (weights play no
  part: a search looks for the worst value, not a likely one).
- string (or mixed) ``choice`` and every ``grid`` -> enumerated: the Cartesian product of their values gives the
  points, and each point gets its own search.
- a dimension of zero width (``low == high``, ``std = 0``, one distinct choice) is held fixed and listed as fixed.

Every searched dimension is mapped to [0, 1]: continuous ``x = lo + u (hi - lo)``, integer
``values[min(floor(u n), n - 1)]``; the optimisers work on the unit box only.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

from slopeland.errors import ConfigError

from ..campaign.spec import CampaignSpec, Dispersion
from ..validation import is_number

__all__ = ["Dimension", "SearchSpace", "search_space"]


@dataclass(frozen=True)
class Dimension:
    """One searched dimension: a dispersion's raw value on ``[low, high]``, or one of ``values`` (integer)."""

    field: str
    low: float
    high: float
    values: tuple[Any, ...] = ()
    """The ordered values of an integer dimension (empty for a continuous one)."""

    def raw(self, u: float) -> Any:
        """The raw value at normalised coordinate ``u`` (clipped into [0, 1])."""
        u = min(max(float(u), 0.0), 1.0)
        if self.values:
            return self.values[min(math.floor(u * len(self.values)), len(self.values) - 1)]
        return self.low + u * (self.high - self.low)

    def describe(self) -> dict[str, Any]:
        out: dict[str, Any] = {"field": self.field, "low": self.low, "high": self.high}
        if self.values:
            out["values"] = list(self.values)
        return out


@dataclass(frozen=True)
class SearchSpace:
    """Searched dimensions (the unit box), fixed raw values, and the enumerated points of a spec."""

    spec: CampaignSpec
    dimensions: tuple[Dimension, ...]
    fixed: Mapping[str, Any]
    enumerated: tuple[tuple[str, tuple[Any, ...]], ...]
    """(field, values) of each enumerated dispersion, in spec order."""

    @property
    def d(self) -> int:
        return len(self.dimensions)

    @cached_property
    def points(self) -> list[dict[str, Any]]:
        """The enumerated points (raw value per enumerated field); one empty point without enumeration (built on
        first use)."""
        fields = [field for field, _ in self.enumerated]
        return [dict(zip(fields, combo, strict=True)) for combo in itertools.product(*(v for _, v in self.enumerated))]

    def raws(self, u: Sequence[float], point: Mapping[str, Any]) -> dict[str, Any]:
        """The raw value of every dispersion for normalised coordinates ``u`` on enumerated ``point``."""
        if len(u) != self.d:
            raise ValueError(f"expected {self.d} coordinates, got {len(u)}")
        searched = {dim.field: dim.raw(x) for dim, x in zip(self.dimensions, u, strict=True)}
        return {**self.fixed, **dict(point), **searched}

    def values(self, u: Sequence[float], point: Mapping[str, Any]) -> dict[str, Any]:
        """The natural (final) field values that fly for ``u`` on ``point`` (factors applied, ``also`` fields)."""
        return self.spec.final_values(self.raws(u, point))

    def scenario(self, u: Sequence[float], point: Mapping[str, Any], scenario_id: str, seed: int) -> dict[str, Any]:
        """The scenario (plain data) of candidate ``u`` on ``point``, flown with sensor seed ``seed``."""
        return self.spec.scenario_with(self.raws(u, point), scenario_id, seed,
                                       f"falsification of campaign {self.spec.name}")  # fmt: skip

    def describe(self) -> dict[str, Any]:
        """The space as plain data (falsify.json)."""
        return {
            "dimensions": [dim.describe() for dim in self.dimensions],
            "fixed": dict(self.fixed),
            "enumerated": [{"field": field, "values": list(values)} for field, values in self.enumerated],
            "points": len(self.points),
        }


def _interval(d: Dispersion) -> tuple[float, float]:
    p = d.params
    if d.kind == "uniform":
        return float(p["low"]), float(p["high"])
    lo, hi = p["mean"] - 3.0 * p["std"], p["mean"] + 3.0 * p["std"]
    return float(max(lo, p.get("min", -math.inf))), float(min(hi, p.get("max", math.inf)))


def search_space(spec: CampaignSpec) -> SearchSpace:
    """The search space of ``spec``; raises ConfigError when no dimension has a positive width."""
    dims: list[Dimension] = []
    fixed: dict[str, Any] = {}
    enumerated: list[tuple[str, tuple[Any, ...]]] = []
    for d in spec.dispersions:
        if d.kind == "grid" or (d.kind == "choice" and not all(is_number(v) for v in d.params["values"])):
            values = tuple(dict.fromkeys(d.params["values"]))
            if len(values) == 1:
                fixed[d.field] = values[0]
            else:
                enumerated.append((d.field, values))
        elif d.kind == "choice":
            values = tuple(sorted(dict.fromkeys(d.params["values"]), key=float))
            if len(values) == 1:
                fixed[d.field] = values[0]
            else:
                dims.append(Dimension(d.field, float(values[0]), float(values[-1]), values))
        else:
            lo, hi = _interval(d)
            if hi > lo:
                dims.append(Dimension(d.field, lo, hi))
            else:
                fixed[d.field] = lo
    if not dims:
        shown = ", ".join(f"{k} = {v!r}" for k, v in fixed.items()) or "none"
        raise ConfigError(
            f"{spec.source}: no dispersion with a positive width to search (fixed: {shown}; enumerated: "
            f"{', '.join(f for f, _ in enumerated) or 'none'})"
        )
    return SearchSpace(spec, tuple(dims), fixed, tuple(enumerated))
