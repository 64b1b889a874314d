"""``slopeland fmu check``: every contract variable with its binding, or why it is not bound, and one verdict line.

A bound variable shows its FMU name, value reference, conversion and unit (``auto`` when bound because the FMU
has a variable of the contract's name). An unbound one says who handles it instead ("handled by the runner
(reason)") or which scenario keys will be refused for it. The report ends with "contract satisfied" or the list
of problems; the FMU is also loaded once in a child process (:mod:`.probe`).
"""

from __future__ import annotations

from pathlib import Path

from slopeland.fmus.variables import BY_NAME
from slopeland.verification.cosim.mapping import (
    APPLIED,
    CONTACT_VALUES,
    CONTRACT_NAMES,
    GEOMETRY,
    PARAMETERS,
    Binding,
    PlantBinding,
    inspect_binding,
)
from slopeland.verification.cosim.scenario import PARAMETERS_OF_KEY

__all__ = ["check_report"]

_RUNNER_DOES = {
    **dict.fromkeys(GEOMETRY, "computed from the states with the exact eq:height camera geometry"),
    **dict.fromkeys(APPLIED, "taken equal to the commands"),
    "contact": "touchdown detected from the foot heights, located between steps by cubic Hermite",
    "alpha": "it models the terrain: the FMU has no geometry or contact output",
    "b_c": "it models the cameras: the FMU has no geometry or contact output",
    "h_contact": "it locates the touchdown",
}


def _bound(b: Binding) -> str:
    conv = "" if b.is_identity() else f" (x {b.scale:g} + {b.offset:g})"
    unit = "Boolean" if b.boolean else f"unit {b.unit}" if b.unit else "no unit declared"
    return f"<- {b.fmu_name} [vr {b.value_reference}]{conv}, {unit}" + (", automatic" if b.automatic else "")


def _unbound(name: str, binding: PlantBinding, handled: set[str]) -> str:
    if name in CONTACT_VALUES:
        how = "the FMU's contact row" if binding.has_contact else "interpolated at the located touchdown"
        return f"not bound: handled by the runner ({how})"
    if name in PARAMETERS:
        if name in handled:
            return f"not bound: handled by the runner ({_RUNNER_DOES[name]})"
        keys = [k for k, params in PARAMETERS_OF_KEY.items() if name in params]
        return f"not bound: scenario keys {', '.join(keys)} will be refused" if keys else "not bound (unused)"
    if name in _RUNNER_DOES:
        return f"not bound: handled by the runner ({_RUNNER_DOES[name]})"
    return "not bound"


def check_report(fmu_path: str | Path, map_path: str | Path | None = None) -> tuple[str, list[str]]:
    """The report text and the problems (empty: the contract is satisfied and the FMU loads)."""
    from slopeland.errors import FMUError
    from slopeland.verification.cosim.probe import probe_fmu

    binding, problems = inspect_binding(fmu_path, map_path)
    handled = binding.runner_parameters
    width = max(len(n) for n in CONTRACT_NAMES)
    fmu = binding.identity
    lines = [f"{fmu.path}: FMI {fmu.fmi_version}.0 co-simulation, model {fmu.model_identifier}"]
    for name in CONTRACT_NAMES:
        b = binding.bindings.get(name)
        shown = _bound(b) if b is not None else _unbound(name, binding, handled)
        lines.append(f"  {name:<{width}} {BY_NAME[name].unit or '-':<6} {shown}")
    lines += [f"  warning: {note}" for note in binding.notes]
    if not problems:
        try:
            probe_fmu(binding)
        except FMUError as exc:
            problems.append(str(exc))
    if problems:
        lines += ["problems:", *(f"  - {p}" for p in problems)]
    else:
        lines.append("contract satisfied")
    return "\n".join(lines), problems
