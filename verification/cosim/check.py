"""``slopeland fmu check``: every contract variable with its binding, the conformance rows, and one verdict line.

A bound variable shows its FMU name, value reference, the conversion applied in each direction it is used (set:
``FMU = contract x a + b``, read: ``contract = FMU x scale + offset``) and its unit (``automatic`` when bound
because the FMU has a variable of the contract's name). An unbound one says who handles it instead ("handled by
the runner (reason)") or which scenario keys will be refused for it. The conformance rows (:mod:`.conformance`)
follow, flown in a child process from the nominal start values or ``--scenario FILE``'s. The text ends with
"contract satisfied"; the problems are the command's error (each once). ``--json`` gives the same as one object.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...fmus.variables import BY_NAME
from .conformance import FAIL, ConformanceReport
from .mapping import (
    APPLIED,
    CONTACT_VALUES,
    CONTRACT_NAMES,
    DISTURBANCE_INPUTS,
    GEOMETRY,
    INPUTS,
    PARAMETERS,
    Binding,
    PlantBinding,
    inspect_binding,
)
from .scenario import PARAMETERS_OF_KEY

__all__ = ["CheckResult", "check_plant"]

_RUNNER_DOES = {
    **dict.fromkeys(GEOMETRY, "computed from the states with the exact eq:height camera geometry"),
    **dict.fromkeys(APPLIED, "taken equal to the commands"),
    "contact": "touchdown detected from the foot heights and located on the last free-flight step",
    "alpha": "it models the terrain: the FMU has no geometry or contact output",
    "b_c": "it models the cameras: the FMU has no geometry or contact output",
    "h_contact": "it locates the touchdown",
}


def _affine(a: float, b: float) -> str:
    return f"x {a:g} {'-' if b < 0 else '+'} {abs(b):g}"


def conversion_text(binding: Binding) -> str:
    """The conversions applied to one bound variable, in the directions it is used."""
    if binding.boolean or binding.is_identity():
        return ""
    read = f"read: contract = FMU {_affine(binding.scale, binding.offset)}"
    write = f"set: FMU = contract {_affine(*binding.to_fmu_affine())}"
    if binding.contract in INPUTS or binding.contract in DISTURBANCE_INPUTS:
        return f" ({write})"
    if binding.contract in PARAMETERS and not binding.fixed:
        return f" ({write}; {read})"
    return f" ({read})"


def _bound(b: Binding) -> str:
    written = b.contract in INPUTS or b.contract in DISTURBANCE_INPUTS
    arrow = "->" if written else "<->" if b.contract in PARAMETERS and not b.fixed else "<-"
    unit = "Boolean" if b.boolean else f"unit {b.unit}" if b.unit else "no unit declared"
    extras = (", automatic" if b.automatic else "") + (", fixed: the plant's own value, read back" if b.fixed else "")
    return f"{arrow} {b.fmu_name} [vr {b.value_reference}]{conversion_text(b)}, {unit}{extras}"


def _unbound(name: str, binding: PlantBinding, handled: set[str]) -> str:
    if name in binding.fixed:
        return "fixed: the plant keeps its own value (the FMU has no such variable to read)"
    if name in CONTACT_VALUES:
        how = "the FMU's contact row" if binding.has_contact_values else "located on the last free-flight step"
        return f"not bound: handled by the runner ({how})"
    if name in PARAMETERS:
        if name in handled:
            return f"not bound: handled by the runner ({_RUNNER_DOES[name]})"
        keys = [k for k, params in PARAMETERS_OF_KEY.items() if name in params]
        return f"not bound: scenario keys {', '.join(keys)} will be refused" if keys else "not bound (unused)"
    if name in _RUNNER_DOES:
        return f"not bound: handled by the runner ({_RUNNER_DOES[name]})"
    if name in DISTURBANCE_INPUTS:
        return f"not bound: scenarios setting a non-zero [inputs.{name}] will be refused"
    return "not bound"


@dataclass
class CheckResult:
    """What ``fmu check`` found: the binding, the conformance report (None when it could not fly), problems."""

    binding: PlantBinding
    report: ConformanceReport | None
    problems: list[str] = field(default_factory=list)

    @property
    def warnings(self) -> list[str]:
        return [*self.binding.notes, *(self.report.warnings if self.report else ())]

    def variable_lines(self) -> list[str]:
        handled = self.binding.runner_parameters
        width = max(len(n) for n in CONTRACT_NAMES)
        lines = []
        for name in CONTRACT_NAMES:
            b = self.binding.bindings.get(name)
            shown = _bound(b) if b is not None else _unbound(name, self.binding, handled)
            lines.append(f"  {name:<{width}} {BY_NAME[name].unit or '-':<6} {shown}")
        return lines

    def conformance_lines(self) -> list[str]:
        if self.report is None:
            return []
        lines = [f"conformance manoeuvres (start values of {self.report.start}):"]
        width = max(len(r.name) for r in self.report.rows)
        for r in self.report.rows:  # a failing row's measurement and cause are the command's error (once)
            shown = "the error below says why" if r.status == FAIL else r.detail
            lines.append(f"  {r.name:<{width}} {r.status:<8} {shown}")
        return lines

    def text(self) -> str:
        """The human report (problems are not in it: they are the command's error)."""
        fmu = self.binding.identity
        lines = [f"{fmu.path}: FMI {fmu.fmi_version}.0 co-simulation, model {fmu.model_identifier}",
                 *self.variable_lines()]  # fmt: skip
        unused = [o for o in self.binding.offered
                  if o.split(" (")[0] not in {b.fmu_name for b in self.binding.bindings.values()}]  # fmt: skip
        if unused:
            lines.append(f"  FMU variables not bound: {', '.join(unused)}")
        lines += self.conformance_lines()
        lines += [f"  warning: {w}" for w in self.warnings]
        if not self.problems:
            lines.append("contract satisfied")
        return "\n".join(lines)

    def to_json(self) -> dict[str, Any]:
        """The same as one JSON-ready object."""
        fmu = self.binding.identity
        variables = {name: None if b is None else {"fmu_name": b.fmu_name, "value_reference": b.value_reference,
                                                   "scale": b.scale, "offset": b.offset, "unit": b.unit,
                                                   "boolean": b.boolean, "automatic": b.automatic, "fixed": b.fixed}
                     for name in CONTRACT_NAMES for b in [self.binding.bindings.get(name)]}  # fmt: skip
        return {"fmu": str(fmu.path), "fmi_version": fmu.fmi_version, "model_identifier": fmu.model_identifier,
                "map": None if self.binding.map_path is None else str(self.binding.map_path),
                "variables": variables, "fixed": sorted(self.binding.fixed),
                "conformance": None if self.report is None else self.report.to_dict(),
                "warnings": self.warnings, "problems": self.problems, "satisfied": not self.problems}  # fmt: skip


def check_plant(fmu_path: str | Path, map_path: str | Path | None = None,
                scenario_path: str | Path | None = None) -> CheckResult:  # fmt: skip
    """Bind the FMU, fly the conformance manoeuvres (from ``scenario_path``'s start values when given) and
    collect every problem (empty: the contract is satisfied)."""
    from slopeland.errors import FMUError

    from .probe import NOMINAL, conformance_report
    from .scenario import load_scenario

    scenario = load_scenario(scenario_path) if scenario_path is not None else None
    binding, problems = inspect_binding(fmu_path, map_path)
    result = CheckResult(binding, None, problems)
    if problems:
        return result
    try:
        result.report = conformance_report(binding, scenario, f"scenario {scenario_path}" if scenario else NOMINAL)
    except FMUError as exc:
        result.problems.append(str(exc).removeprefix(f"{fmu_path}: "))
        return result
    result.problems += [r.problem for r in result.report.failures]
    return result
