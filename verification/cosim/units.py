"""Units compared as FMI does: by their SI base-unit exponents and factor (and offset), never by name.

A unit is ``value_in_SI = factor * value + offset`` with base-unit exponents (kg, m, s, A, K, mol, cd, rad),
as in an FMI ``<BaseUnit>``. The plant contract's units (``fmus/variables.py``: ``UNITS``) are SI (factor 1).
A unit name is resolved from the FMU's own ``<UnitDefinitions>`` first, then from :data:`KNOWN_UNITS` (the
contract's units and a few common others: deg, deg/s, mm, cm, km, g, ms, min, kN, N.mm ...).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...fmus.variables import UNITS

__all__ = ["KNOWN_UNITS", "Unit", "resolve_unit"]

BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
"""FMI's base units, in the order of :attr:`Unit.exponents`."""


@dataclass(frozen=True)
class Unit:
    """A unit: its name, base-unit exponents (in :data:`BASE` order), factor and offset to SI."""

    name: str
    exponents: tuple[int, ...]
    factor: float = 1.0
    offset: float = 0.0

    @classmethod
    def of(cls, name: str, factor: float = 1.0, offset: float = 0.0, **exponents: int) -> Unit:
        return cls(name, tuple(int(exponents.get(b, 0)) for b in BASE), float(factor), float(offset))

    def dimension(self) -> str:
        """The exponents as text, e.g. ``kg.m2/s2`` style ``kg^1 m^2 s^-2`` (``1`` when dimensionless)."""
        parts = [f"{b}^{e}" if e != 1 else b for b, e in zip(BASE, self.exponents, strict=True) if e]
        return " ".join(parts) or "1"

    def converts_to(self, other: Unit) -> bool:
        """Same dimension (exponents), so a factor and an offset convert one into the other."""
        return self.exponents == other.exponents

    def conversion_to(self, other: Unit) -> tuple[float, float]:
        """(scale, offset) with ``other_value = self_value * scale + offset`` (same dimension required)."""
        scale = self.factor / other.factor
        return scale, (self.offset - other.offset) / other.factor


_DEG = math.pi / 180.0
KNOWN_UNITS: dict[str, Unit] = {
    **{name: Unit.of(name, **exps) for name, exps in UNITS.items()},
    "deg": Unit.of("deg", _DEG, rad=1),
    "deg/s": Unit.of("deg/s", _DEG, rad=1, s=-1),
    "deg/s2": Unit.of("deg/s2", _DEG, rad=1, s=-2),
    "rad/s2": Unit.of("rad/s2", rad=1, s=-2),
    "mm": Unit.of("mm", 1e-3, m=1),
    "cm": Unit.of("cm", 1e-2, m=1),
    "km": Unit.of("km", 1e3, m=1),
    "mm/s": Unit.of("mm/s", 1e-3, m=1, s=-1),
    "km/h": Unit.of("km/h", 1 / 3.6, m=1, s=-1),
    "g": Unit.of("g", 1e-3, kg=1),
    "ms": Unit.of("ms", 1e-3, s=1),
    "min": Unit.of("min", 60.0, s=1),
    "kN": Unit.of("kN", 1e3, kg=1, m=1, s=-2),
    "mN": Unit.of("mN", 1e-3, kg=1, m=1, s=-2),
    "N.mm": Unit.of("N.mm", 1e-3, kg=1, m=2, s=-2),
    "g.m2": Unit.of("g.m2", 1e-3, kg=1, m=2),
    "Hz": Unit.of("Hz", s=-1),
    "1": Unit.of("1"),
}
"""Units slopeland knows by name when an FMU does not define them (FMU definitions take precedence)."""


def fmu_units(model_description: Any) -> dict[str, Unit]:
    """The units an FMU defines in its ``<UnitDefinitions>`` (FMPy's model description), by name."""
    out: dict[str, Unit] = {}
    for unit in getattr(model_description, "unitDefinitions", None) or ():
        base = unit.baseUnit
        if base is None:
            continue
        exps = {b: getattr(base, b, 0) or 0 for b in BASE}
        out[unit.name] = Unit.of(unit.name, base.factor or 1.0, base.offset or 0.0, **exps)
    return out


def resolve_unit(name: str, defined: Mapping[str, Unit]) -> Unit | None:
    """The unit called ``name``: the FMU's definition, else a known one, else None."""
    return defined.get(name) or KNOWN_UNITS.get(name)
