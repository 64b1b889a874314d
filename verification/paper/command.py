"""``slopeland paper``: fly the seed paper's experiments and set our numbers beside the published ones.

The experiments are the scenario set ``requirements/scenarios/paper.toml``; each one flies through the same
worker as ``slopeland verify`` (:func:`~slopeland.verification.verify.verify_one`: runner, requirement
monitors, Parquet trace), serially in this process (15 landings, about a second). The command then writes into
``--out``: ``paper.md`` and ``paper.json`` (Tables 1 and 2 ours vs paper, the Fig. 4 drifts, the paper's claims
with holds / does not hold and the numbers that decide them, requirement verdicts per landing), the figures
``fig2_horizontal.png``, ``fig3_slopes.png``, ``fig4_trajectories.png``, and ``traces/<scenario>.parquet``.
Tables: :mod:`.paper_tables`; claims: :mod:`.paper_claims`; figures: :mod:`.paper_figures`; published numbers:
:mod:`.paper_reference`.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from slopeland.errors import ConfigError
from slopeland.verification.cosim.scenario import Scenario, load_scenario_set
from slopeland.verification.cosim.trace import Trace
from slopeland.verification.monitors.results import ScenarioResult
from slopeland.verification.paper.reference import CONTROLLERS, SETPOINTS_PER_S, SLOPE_SETPOINT_PER_S, SLOPES_DEG

if TYPE_CHECKING:
    from slopeland.verification.monitors.requirements import Requirement

__all__ = [
    "PaperRuns",
    "check_paper_set",
    "default_paper_scenarios_path",
    "flat_id",
    "paper_command",
    "paper_report",
    "run_paper",
    "slope_id",
]


def default_paper_scenarios_path() -> Path:
    """The built-in paper scenario set (``requirements/scenarios/paper.toml``)."""
    from slopeland.verification.verify import default_requirements_path

    return default_requirements_path() / "scenarios" / "paper.toml"


def flat_id(setpoint_per_s: float, controller: str) -> str:
    """ID of the horizontal-terrain landing at this setpoint (Table 1 / Fig. 2)."""
    return f"paper-flat-sp{abs(setpoint_per_s):g}-{controller}"


def slope_id(slope_deg: float, controller: str, drift_off: bool = False) -> str:
    """ID of the sloped landing (Table 2 / Fig. 3; ``drift_off``: Fig. 4 rightmost)."""
    return f"paper-slope{slope_deg:g}-{controller}" + ("-driftoff" if drift_off else "")


def _expected() -> dict[str, tuple[float, float, str, str]]:
    """Scenario ID -> (setpoint, slope, controller, drift compensation) of every experiment the paper reports."""
    out = {flat_id(sp, c): (sp, 0.0, c, "paper") for c in CONTROLLERS for sp in SETPOINTS_PER_S}
    out |= {slope_id(a, c): (SLOPE_SETPOINT_PER_S, a, c, "paper") for c in CONTROLLERS for a in SLOPES_DEG}
    out |= {slope_id(a, "indi", True): (SLOPE_SETPOINT_PER_S, a, "indi", "off") for a in SLOPES_DEG}
    return out


def check_paper_set(scenarios: list[Scenario], source: str) -> None:
    """Raise ConfigError unless the set holds every paper experiment, each configured as its ID says."""
    by_id = {s.id: s for s in scenarios}
    for sid, (setpoint, slope, controller, drift) in _expected().items():
        s = by_id.get(sid)
        if s is None:
            raise ConfigError(f"{source}: paper experiment {sid!r} is missing")
        got = (s.setpoint_per_s, s.slope_deg, s.controller_name, s.controller_settings.get("drift_compensation"))
        want = (setpoint, slope, controller, None if drift == "paper" else drift)
        if got != want:
            raise ConfigError(
                f"{source} ({sid}): expected setpoint, slope, controller, drift_compensation = {want}, got {got}"
            )


@dataclass
class PaperRuns:
    """The paper experiments' results by scenario ID, and the requirements they were checked against."""

    results: dict[str, ScenarioResult]
    requirements: list[Requirement] = field(default_factory=list)
    wall_s: float = 0.0

    def result(self, scenario_id: str) -> ScenarioResult:
        return self.results[scenario_id]

    def trace(self, scenario_id: str) -> Trace | None:
        return self.results[scenario_id].trace

    def metric(self, scenario_id: str, name: str) -> float | None:
        """A metric of one landing (None when the run errored or the metric is undefined)."""
        trace = self.trace(scenario_id)
        value = None if trace is None else trace.metrics.get(name)
        return None if value is None else float(value)

    def failed_requirements(self, scenario_id: str) -> list[str]:
        """IDs of the requirements that failed on this landing (an errored run lists ``run``)."""
        result = self.results[scenario_id]
        failed = [v.requirement_id for v in result.verdicts if not v.passed]
        return ["run", *failed] if result.error else failed

    def passed(self, scenario_id: str, requirement_id: str) -> bool:
        """True when the requirement was checked on this landing and held."""
        verdicts = [v for v in self.results[scenario_id].verdicts if v.requirement_id == requirement_id]
        return bool(verdicts) and all(v.passed for v in verdicts)


def run_paper(
    fmu_path: str | Path,
    out_dir: str | Path,
    scenarios_path: str | Path | None = None,
    map_path: str | Path | None = None,
) -> PaperRuns:
    """Fly every paper experiment like ``slopeland verify`` does (traces into ``out_dir/traces``)."""
    from slopeland.verification.verify import Task, default_requirements_path, verify_one

    wall0 = time.perf_counter()
    path = Path(scenarios_path) if scenarios_path else default_paper_scenarios_path()
    scenarios = load_scenario_set(path)
    check_paper_set(scenarios, str(path))
    req_path = default_requirements_path()
    results: dict[str, ScenarioResult] = {}
    for s in scenarios:
        task = Task(s.data, f"{path} ({s.id})", str(fmu_path), str(map_path) if map_path else None,
                    str(req_path), str(out_dir), False)  # fmt: skip
        result, _ = verify_one(task)
        results[s.id] = result
    from slopeland.verification.monitors.requirements import load_requirements

    return PaperRuns(results, load_requirements(req_path), time.perf_counter() - wall0)


def paper_report(runs: PaperRuns) -> dict[str, Any]:
    """Everything ``paper.json`` holds: tables, Fig. 4 drifts, claims, requirement failures per landing."""
    from slopeland.verification.paper.claims import evaluate_claims
    from slopeland.verification.paper.tables import fig4_rows, table1_rows, table2_rows

    return {
        "table1": table1_rows(runs),
        "table2": table2_rows(runs),
        "fig4_drift_off": fig4_rows(runs),
        "claims": [c.to_dict() for c in evaluate_claims(runs)],
        "failed_requirements": {sid: runs.failed_requirements(sid) for sid in runs.results},
        "errors": {sid: r.error for sid, r in runs.results.items() if r.error},
    }


def paper_command(args: argparse.Namespace, fmu_path: Path) -> int:
    """Run the reproduction, write paper.md / paper.json / figures into ``args.out``, print the tables."""
    from slopeland.verification.paper.figures import write_figures
    from slopeland.verification.paper.tables import markdown_report

    wall0 = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = run_paper(fmu_path, out, map_path=args.map)
    report = paper_report(runs)
    markdown = markdown_report(report)
    (out / "paper.md").write_text(markdown, encoding="utf-8")
    figures = write_figures(runs, out)
    report["figures"] = [p.name for p in figures]
    report["timings_s"] = {"runs_wall": runs.wall_s, "total_wall": time.perf_counter() - wall0}
    report["fmu"] = str(fmu_path)
    (out / "paper.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    print(markdown)
    print(
        f"wall {time.perf_counter() - wall0:.1f} s ({len(runs.results)} landings in {runs.wall_s:.1f} s); "
        f"wrote {out / 'paper.md'}, {out / 'paper.json'}, {', '.join(p.name for p in figures)}"
    )
    return 1 if report["errors"] else 0
