"""Everything checked before the first landing flies: the plant binding and its conformance, each scenario's
parameters against the plant, the controllers' signals, the requirement specs' signals and tags.

Bad input raises :class:`~slopeland.errors.SlopelandError` (exit code 2, nothing run). A user's ``module:Class``
controller is made in a supervised child (:func:`controller_signals`), never in this process.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..cosim.scenario import Scenario
from ..executors import DEFAULT_TIME_LIMIT_S

__all__ = [
    "PlantCheck",
    "check_pairs",
    "controller_signals",
    "known_controller_signals",
    "preflight",
    "tags_known_everywhere",
]


@dataclass(frozen=True)
class PlantCheck:
    """What the preflight found about the plant: the conformance report and the warnings every report carries."""

    warnings: tuple[str, ...]
    """Unit notes of the binding, conformance notes (unbound parameters, read-back values) and skipped rows."""
    conformance: dict[str, Any]
    """``skipped`` (row -> why), ``contact_case`` and ``start`` (where the manoeuvres' start values came from)."""
    plant: dict[str, Any] = field(default_factory=dict)
    """Which plant: ``fmu`` and ``map`` paths, ``fmi_version``, ``model_identifier``."""


def preflight(scenarios: Iterable[Scenario], requirements: list, fmu_path: Path, map_path: Path | None, *,
              check_tags: bool = True, timeout_s: float | None = DEFAULT_TIME_LIMIT_S, quiet: bool = False,
              signals: Iterable[str] = ()) -> PlantCheck:  # fmt: skip
    """Check specs, controllers and plant binding before anything flies (raises SlopelandError).

    The FMU is loaded, initialised with the nominal start values and flown through the conformance manoeuvres
    once in a child process (:func:`probe_fmu`, cached), so an FMU no landing could use is bad input (exit 2),
    not an error in every scenario. A user's ``module:Class`` controllers are made in a supervised child too
    (:func:`controller_signals`, ``timeout_s`` each; None: not at all); when one cannot be made there, the
    requirements' signals are not checked against it (its scenarios end as errors with the reason).
    ``check_tags=False`` accepts requirement tags no scenario has (one run checked alone: they do not apply).
    The plant's warnings are printed on stderr (one line each) unless ``quiet``. ``signals``: the input signals
    the run may set non-zero beyond ``scenarios`` (a spec's dispersed control points), which the plant must have.
    """
    from slopeland.errors import ConfigError

    from ..cosim.mapfile import DISTURBANCE_INPUTS
    from ..cosim.mapping import bind_plant
    from ..cosim.probe import probe_fmu
    from ..cosim.runner import check_plant_reaches

    binding = bind_plant(fmu_path, map_path)
    scenarios = list(scenarios)
    for scenario in scenarios:  # a parameter the plant cannot take is refused before the plant is flown at all
        check_plant_reaches(scenario, binding)
    missing = [name for name in signals if name in DISTURBANCE_INPUTS and not binding.has(name)]
    if missing:
        raise ConfigError(f"{fmu_path}: the plant has no disturbance input {', '.join(missing)}, which the spec "
                          f"disperses (inputs.{missing[0]}.values[...]); map it in the mapping file or remove "
                          "those dispersions")  # fmt: skip
    report = probe_fmu(binding)
    made = controller_signals(scenarios, timeout_s)
    if requirements:  # (none, as for a ``run`` without ``--check``: the monitors are not imported)
        _check_requirements(requirements, scenarios, made, check_tags)
    conformance = {"skipped": report.skips, "contact_case": report.contact_case, "start": report.start}
    identity = binding.identity
    plant = {"fmu": str(identity.path), "map": None if map_path is None else str(map_path),
             "fmi_version": identity.fmi_version, "model_identifier": identity.model_identifier}  # fmt: skip
    check = PlantCheck((*binding.notes, *report.warnings), conformance, plant)
    if not quiet:
        for warning in check.warnings:
            print(f"warning: plant {fmu_path.name}: {warning}", file=sys.stderr)
    return check


def _check_requirements(requirements: list, scenarios: list[Scenario], made: list[tuple[str, ...] | None],
                        check_tags: bool) -> None:  # fmt: skip
    """The requirements' signals against the trace's and the controllers' (``made``: per scenario; None: not
    known), their tags against the scenarios', the built-in controllers' names and ``beyond-envelope`` (a
    requirement on one controller's scenarios, as requirements/estimation.toml's, is n/a in a set without them;
    raises SpecError)."""
    from ..cosim.trace import STANDARD_SIGNALS
    from ..monitors.requirements import check_against

    signals = None if None in made else set(STANDARD_SIGNALS).union(known_controller_signals(), *made)
    tags = {tag for s in scenarios for tag in s.tags} | tags_known_everywhere()
    if not check_tags:
        tags |= {tag for r in requirements for tag in (*r.applies_to, *r.excludes)}
    check_against(requirements, signals, tags)


def tags_known_everywhere() -> set[str]:
    """Tags valid in every scenario set: the built-in controllers' names and ``beyond-envelope`` (a requirement
    on them is n/a where no scenario carries them, never an unknown tag)."""
    from slopeland.controller import CONTROLLERS

    from ..monitors.requirements import BEYOND_ENVELOPE

    return {*CONTROLLERS, BEYOND_ENVELOPE}


_USER_SIGNALS: dict[tuple[str, tuple[str, ...]], tuple[str, ...] | None] = {}
"""Signal names of the user controllers made in a child, by :func:`_user_key` (None: it could not be made)."""


def _user_key(scenario: Scenario) -> tuple[str, tuple[str, ...]]:
    """A user's controller class: its name and where its module is looked for (its settings do not name its
    signals, so a campaign dispersing them makes it once)."""
    return scenario.controller_name, scenario.controller_search_dirs


def _made_signals(scenario: Scenario) -> tuple[str, ...]:
    """In the child: make the scenario's controller (a user's class) and return its signal names."""
    from ..cosim.runner import controller_for

    return tuple(controller_for(scenario).signal_names)


def controller_signals(scenarios: Iterable[Scenario], timeout_s: float | None) -> list[tuple[str, ...] | None]:
    """Per scenario, the signal names of its controller: a built-in one made here, a user's ``module:Class`` made
    once per class (:func:`_user_key`, with the first such scenario's settings) in a supervised child with a time
    limit of ``timeout_s``, its code never run in this process; None for one that raised, exited, crashed or
    hung there (and for every user controller when ``timeout_s`` is None: none is made)."""
    from ..cosim.runner import controller_for
    from ..executors import supervise_one

    scenarios = list(scenarios)
    for scenario in scenarios:
        key = _user_key(scenario)
        if ":" not in scenario.controller_name or key in _USER_SIGNALS or timeout_s is None:
            continue
        outcome = supervise_one(_made_signals, scenario, timeout_s)  # one child per controller class
        _USER_SIGNALS[key] = outcome.value if outcome.error is None else None
    return [tuple(controller_for(s).signal_names) if ":" not in s.controller_name
            else _USER_SIGNALS.get(_user_key(s)) for s in scenarios]  # fmt: skip


def known_controller_signals() -> set[str]:
    """The signals of every built-in controller: a requirement may name one even when the scenarios' own
    controllers lack it (those scenarios then get it as unverifiable); any other name is a typo."""
    from ...controller import CONTROLLERS

    return {name for cls in CONTROLLERS.values() for name in cls().signal_names}


def check_pairs(requirements: list, scenarios: Iterable[Scenario], sources: Iterable[str] = ()) -> None:
    """Refuse a run in which no requirement applies to any scenario (nothing would be verified)."""
    from slopeland.errors import SpecError

    from ..monitors.requirements import applicable

    scenarios = list(scenarios)
    if not requirements:
        raise SpecError(f"{', '.join(sources) or 'requirements'}: no requirements to verify (empty)")
    if not any(applicable(r, s.tags) for r in requirements for s in scenarios):
        raise SpecError(
            f"nothing to verify: {len(requirements)} requirement(s) x {len(scenarios)} scenario(s) give no "
            "(requirement, scenario) pair (no requirement applies to any scenario's tags)"
        )
