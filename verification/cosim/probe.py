"""Check a plant in a supervised child process before any landing: load, initialise, conformance manoeuvres.

:func:`conformance_report` extracts the archive, loads the binary, instantiates the FMU, initialises it with the
start values of a scenario (the nominal one unless given: the contract defaults) and flies the conformance
manoeuvres (:mod:`.manoeuvres`, :mod:`.conformance`), in a child process with a time limit. Whatever goes
wrong there (a corrupt archive member, a binary for another platform or class, a missing FMI function, a wrong
instantiation token, an error status, a crash or a hang) becomes one :class:`~slopeland.errors.FMUError` naming
the FMU, the reason and, when initialisation fails, the start values it used. :func:`probe_fmu` (every
command's preflight) also refuses a plant with a failing row.

A passing report is cached (:func:`cache_dir`), keyed by the FMU's SHA-256, the mapping's SHA-256, the
slopeland version, :data:`~.conformance.CONFORMANCE_VERSION` and the start values and step, so a changed
FMU, mapping, slopeland or check never reuses a stale pass; a warm cache starts no child at all.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from slopeland.errors import FMUError, SlopelandError

from .conformance import CONFORMANCE_VERSION, ConformanceReport
from .mapping import PlantBinding
from .problems import check_command, problem_text
from .scenario import Scenario, validate_scenario

__all__ = ["PROBE_TIMEOUT_S", "cache_dir", "conformance_report", "nominal_scenario", "probe_fmu"]

PROBE_TIMEOUT_S = 60.0
"""Wall-clock limit of the probe [s]: loading a well-behaved FMU and flying the manoeuvres takes milliseconds."""
NOMINAL = "the nominal scenario (the contract defaults)"
START_STATE = ("alpha", "Y0", "Z0", "phi0", "vY0", "vZ0", "omega0")
"""The start values an initialisation failure names (those the plant binds)."""

_REPORTS: dict[str, ConformanceReport] = {}
"""Reports of this process by cache key."""


def nominal_scenario() -> Scenario:
    """The scenario whose start values the manoeuvres fly unless another is given: every default."""
    return validate_scenario({"id": "nominal"}, NOMINAL)


def cache_dir() -> Path:
    """Where passing reports are kept: ``$SLOPELAND_CACHE_DIR``, else ``$XDG_CACHE_HOME/slopeland``, else
    ``~/.cache/slopeland`` (each with ``probe/`` below it)."""
    root = os.environ.get("SLOPELAND_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "slopeland"
    )
    return Path(root) / "probe"


def _start_values(binding: PlantBinding, scenario: Scenario) -> dict[str, float]:
    """The parameter values the manoeuvres set (those the plant binds and does not keep fixed)."""
    return {n: v for n, v in scenario.plant_parameters().items() if binding.settable(n)}


def cache_key(binding: PlantBinding, scenario: Scenario) -> str:
    """SHA-256 of everything a report depends on (docstring of this module)."""
    from slopeland import __version__

    from .archive import sha256_file

    doc = [sha256_file(binding.fmu_path), sha256_file(binding.map_path) if binding.map_path else None,
           __version__, CONFORMANCE_VERSION, sorted(scenario.plant_parameters().items()),
           scenario.step_s]  # fmt: skip
    return hashlib.sha256(json.dumps(doc).encode()).hexdigest()


def _read_cache(key: str) -> ConformanceReport | None:
    try:
        return ConformanceReport.from_dict(json.loads((cache_dir() / f"{key}.json").read_text()))
    except (OSError, ValueError, KeyError, TypeError):  # missing, unreadable or foreign: check again
        return None


def _write_cache(key: str, report: ConformanceReport) -> None:
    """Keep a passing report (atomically; a cache that cannot be written only costs the next run a check)."""
    folder = cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile("w", dir=folder, suffix=".tmp", delete=False) as f:
            json.dump(report.to_dict(), f)
        os.replace(f.name, folder / f"{key}.json")
    except OSError:
        pass


def _values_text(values: dict[str, float]) -> str:
    return ", ".join(f"{n} = {v:g}" for n, v in values.items()) or "none of them bound"


def _check_in_child(args: tuple[PlantBinding, dict[str, float], float, str]) -> dict[str, Any] | str:
    """In the child: load the plant, initialise it, fly the manoeuvres; the report as plain data, or the error."""
    from .conformance import evaluate
    from .manoeuvres import fly_manoeuvres, initialise
    from .plant import Plant

    binding, params, step_s, start = args
    try:
        plant = Plant(binding)
    except SlopelandError as exc:
        return str(exc)
    stage = "initialisation"
    try:
        values = initialise(plant, params)
        stage = "a conformance manoeuvre"
        flights = fly_manoeuvres(plant, params, step_s, values)
    except SlopelandError as exc:
        state = _values_text({n: params[n] for n in START_STATE if binding.settable(n)})
        return f"{binding.fmu_path}: {stage} failed with the start values of {start} ({state}): {exc}"
    return evaluate(flights, binding, params, values, start).to_dict()


def conformance_report(binding: PlantBinding, scenario: Scenario | None = None, start: str = NOMINAL,
                       timeout_s: float = PROBE_TIMEOUT_S) -> ConformanceReport:  # fmt: skip
    """The plant's conformance report, from the cache or flown in a supervised child; raises FMUError when the
    FMU cannot be loaded or initialised (or crashes, or hangs)."""
    from ..executors import supervise_one

    scenario = scenario or nominal_scenario()
    key = cache_key(binding, scenario)
    report = _REPORTS.get(key) or _read_cache(key)
    if report is not None:
        _REPORTS[key] = report
        return report
    args = (binding, scenario.plant_parameters(), scenario.step_s, start)
    outcome = supervise_one(_check_in_child, args, timeout_s)
    value = outcome.value if outcome.error is None else outcome.error
    if isinstance(value, str):
        raise FMUError(value if value.startswith(str(binding.fmu_path)) else f"{binding.fmu_path}: cannot be "
                       f"loaded: {value}")  # fmt: skip
    report = ConformanceReport.from_dict(value)
    if not report.failures:
        _REPORTS[key] = report
        _write_cache(key, report)
    return report


def refusal(binding: PlantBinding, report: ConformanceReport) -> str:
    """The message refusing a plant with failing rows (one per line)."""
    mapped = f" with mapping {binding.map_path}" if binding.map_path else ""
    head = f"{binding.fmu_path}: fails the plant contract's conformance checks{mapped}"
    return problem_text(head, [r.problem for r in report.failures], check_command(binding.fmu_path, binding.map_path))


def probe_fmu(binding: PlantBinding, scenario: Scenario | None = None, start: str = NOMINAL,
              timeout_s: float = PROBE_TIMEOUT_S) -> ConformanceReport:  # fmt: skip
    """The plant's conformance report; raises FMUError unless it loads, initialises and passes every row that
    the mapping does not skip."""
    report = conformance_report(binding, scenario, start, timeout_s)
    if report.failures:
        raise FMUError(refusal(binding, report))
    return report
