"""The outputs of a falsification: per-requirement summaries, the falsifying scenarios (TOML, replay check,
trace, plot, Rerun recording, noise re-check), ``falsify.json`` and ``convergence.png``.

Simulations are counted over a target's searches in order (enumerated points one after another): candidate n of
the second point's search is simulation ``used(first) + n``. The falsifying case of a requirement is its most
violating falsifying landing (lowest objective, earliest on ties); with ``--stop first`` that is the first one.
"""

from __future__ import annotations

import shlex
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..engine import Keep, Plan, RunInputs, fly, scenario_result
from ..executors import Executor
from ..monitors.requirements import Requirement, requirement_files
from ..outdir import replacing, write_text
from .convergence import plot_convergence
from .noise import noise_recheck
from .objective import Target
from .search import Search
from .store import MANIFEST_FORMAT

if TYPE_CHECKING:
    from .command import FalsifyOptions
    from .prepare import Falsification

__all__ = ["falsify_files", "replay_words", "requirement_entry", "write_outputs", "written_files"]

CASE_SUFFIXES = (".toml", ".parquet", ".png", ".rrd")
"""The files of a falsifying case, ``falsifying/<requirement id><suffix>``."""


def falsify_files(plan: Falsification) -> list[str]:
    """Every file a falsification may write beside its store (names in its folder)."""
    cases = [f"falsifying/{r.id}{suffix}" for r in plan.selected for suffix in CASE_SUFFIXES]
    return ["falsify.json", "convergence.png", *cases, *(f"closest/{r.id}.toml" for r in plan.selected)]


def written_files(doc: Mapping[str, Any], opts: FalsifyOptions) -> list[str]:
    """The files :func:`write_outputs` wrote for ``doc`` (names in the folder)."""
    suffixes = [".toml", ".parquet", *([".png"] if opts.plots else []), *([".rrd"] if opts.recordings else [])]
    cases = [f"falsifying/{rid}{suffix}" for rid, e in doc["requirements"].items() if e["scenario_toml"]
             for suffix in suffixes]  # fmt: skip
    closest = [f"closest/{rid}.toml" for rid, e in doc["requirements"].items() if e["closest"]]
    return ["falsify.json", *(["convergence.png"] if opts.plots else []), *cases, *closest]


def _rows(searches: Sequence[Search]) -> list[tuple[int, Search, dict[str, Any]]]:
    """(simulation number over the target, search, record) of every landing, in counting order."""
    rows, offset = [], 0
    for search in searches:
        rows += [(offset + i + 1, search, record) for i, record in enumerate(search.records)]
        offset += search.used
    return rows


def _convergence(rows: list[tuple[int, Search, dict[str, Any]]], scores: list[float | None]) -> list[list[float]]:
    """[[n, best objective so far], ...] at every improvement and at the last simulation."""
    out: list[list[float]] = []
    best = None
    for (n, _, _), s in zip(rows, scores, strict=True):
        if s is not None and (best is None or s < best):
            best = s
            out.append([n, s])
    if rows and best is not None and out[-1][0] != rows[-1][0]:
        out.append([rows[-1][0], best])
    return out


def simulations_to_falsify(requirement: Requirement, searches: Sequence[Search]) -> int | None:
    """The first simulation (counted over ``searches``) that falsified ``requirement``, None when none did."""
    single = Target.single(requirement)
    return next((n for n, _, record in _rows(searches) if single.falsified(record)), None)


def requirement_entry(requirement: Requirement, searches: Sequence[Search]) -> dict[str, Any]:
    """One requirement's summary over the searches that looked at it (its own, or the combined one)."""
    single = Target.single(requirement)
    rows = _rows(searches)
    scores = [single.score(record) for _, _, record in rows]
    falsifying = [(s, n) for (n, _, record), s in zip(rows, scores, strict=True) if single.falsified(record)]
    scored = [(s, n) for (n, _, _), s in zip(rows, scores, strict=True) if s is not None]
    best_n = min(scored)[1] if scored else None
    worst_n = min(falsifying)[1] if falsifying else None
    by_n = {n: (search, record) for n, search, record in rows}
    best_record = by_n[best_n][1] if best_n else None
    entry = {
        "unit": requirement.unit,
        "falsified": bool(falsifying),
        "not_evaluable": None,
        "simulations_to_falsify": min(n for _, n in falsifying) if falsifying else None,
        "simulations_used": len(rows),
        "errored": sum(record["error"] is not None for _, _, record in rows),
        "errors": [{"n": n, "search": s.name, "error": record["error"]} for n, s, record in rows if record["error"]],
        "best_objective": min(scored)[0] if scored else None,
        "best_margin": single.verdicts(best_record)[0]["margin"] if best_record else None,
        "best_values": best_record["values"] if best_record else None,
        "best_simulation": best_n,
        "falsifying_simulation": worst_n,
        "scenario_toml": None,
        "replay": None,
        "noise_recheck": None,
        "label": None,
        "closest": None,
        "convergence": _convergence(rows, scores),
    }
    if worst_n is not None:
        entry["not_evaluable"] = single.verdicts(by_n[worst_n][1])[0]["margin"] is None
    return entry


def replay_words(toml: Path, inputs: RunInputs) -> list[str]:
    """``slopeland run FILE.toml --check`` with the search's requirement files (and the run's plant words)."""
    words = ["slopeland", "run", str(toml.resolve()), "--check"]
    for f in requirement_files(inputs.requirements):
        words += ["--requirements", str(Path(f).resolve())]
    return words + inputs.plant_words


def write_scenario_toml(path: Path, data: Mapping[str, Any], header: Sequence[str]) -> Path:
    """The whole scenario as TOML (floats as shortest round-trip ``repr``), ``header`` lines as comments."""
    import tomli_w

    text = "".join(f"# {line}\n" for line in header) + "\n" + tomli_w.dumps(dict(data))
    return write_text(path, text)


def _falsifying_case(plan: Falsification, opts: FalsifyOptions, requirement: Requirement, entry: dict[str, Any],
                     searches: Sequence[Search], executor: Executor) -> None:  # fmt: skip
    """Write the falsifying scenario, replay it (trace, plot, recording) and re-check it under other noise."""
    n = entry["falsifying_simulation"]
    search, record = _candidate(searches, n)
    stored = Target.single(requirement).verdicts(record)[0]
    headline = f"Falsifies {requirement.id} ({requirement.title}): margin {stored['margin']} {requirement.unit}"
    toml, command, data = _write_candidate(plan, requirement, search, record, n, folder="falsifying",
                                           headline=headline)  # fmt: skip
    entry["scenario_toml"] = str(toml)
    entry["replay"] = _replay(toml, requirement, stored, plan, opts, executor)
    entry["replay"]["command"] = command
    entry["noise_recheck"] = noise_recheck(data, requirement, plan, executor)
    entry["label"] = entry["noise_recheck"]["label"]


def _closest_case(plan: Falsification, requirement: Requirement, entry: Mapping[str, Any],
                  searches: Sequence[Search]) -> dict[str, Any] | None:  # fmt: skip
    """``closest/<ID>.toml``: the candidate of lowest objective (the closest approach; the most violating one when
    falsified), replayable with ``slopeland run FILE --check``; None before any landing."""
    n = entry["best_simulation"]
    if n is None:
        return None
    margin = entry["best_margin"]
    shown = "not evaluable" if margin is None else f"{margin:+.6g} {requirement.unit}".rstrip()
    headline = f"Closest approach to violating {requirement.id} ({requirement.title}): margin {shown}"
    toml, command, _ = _write_candidate(plan, requirement, *_candidate(searches, n), n, folder="closest",
                                        headline=headline)  # fmt: skip
    return {"scenario_toml": str(toml), "replay": command, "margin": margin, "unit": requirement.unit,
            "simulation": n}  # fmt: skip


def _candidate(searches: Sequence[Search], n: int) -> tuple[Search, dict[str, Any]]:
    """The search and record of simulation ``n``."""
    return next((s, r) for m, s, r in _rows(searches) if m == n)


def _write_candidate(plan: Falsification, requirement: Requirement, search: Search, record: Mapping[str, Any],
                     n: int, *, folder: str, headline: str) -> tuple[Path, str, dict[str, Any]]:  # fmt: skip
    """Simulation ``n`` (``record`` of ``search``) as ``<folder>/<ID>.toml``: the whole scenario, with ``headline``,
    where it was found and how to replay it as comments; (path, replay command, scenario data)."""
    data = plan.space.scenario(record["normalised"], search.point, record["id"], plan.noise_seed)
    toml = plan.out / folder / f"{requirement.id}.toml"
    command = shlex.join(replay_words(toml, plan.inputs))
    write_scenario_toml(toml, data, [
        headline,
        f"found by slopeland falsify ({plan.optimizer}, seed {plan.seed}) at simulation {n} of search {search.name}",
        f"replay: {command}",
    ])  # fmt: skip
    return toml, command, data


def _replay(toml: Path, requirement: Requirement, stored: Mapping[str, Any], plan: Falsification,
            opts: FalsifyOptions, executor: Executor) -> dict[str, Any]:  # fmt: skip
    """Fly the written TOML again on the engine and compare its verdict with the search's, bit for bit; its trace,
    plot and recording written beside it (a replay that crashed or errored is not reproduced)."""
    from ..cosim.scenario import load_scenario

    scenario = load_scenario(toml)
    (landing,) = fly(Plan.of([scenario], plan.inputs, Keep(trace=True)), executor)
    verdict = next((v for v in landing.record["verdicts"] if v["requirement_id"] == requirement.id), None)
    if landing.trace is not None:
        verdicts = scenario_result(landing.record, scenario.data, landing.trace).verdicts
        _write_case(toml.parent, requirement.id, landing.trace, verdicts, opts)
    return {"reproduced": verdict == dict(stored), "margin": None if verdict is None else verdict["margin"],
            "passed": None if verdict is None else verdict["passed"], "stored_margin": stored["margin"]}  # fmt: skip


def _write_case(folder: Path, requirement_id: str, trace: Any, verdicts: list, opts: FalsifyOptions) -> None:
    """The falsifying landing's trace, plot and recording, ``falsifying/<requirement id>.*``."""
    with replacing(folder / f"{requirement_id}.parquet") as tmp:
        trace.to_parquet(tmp)
    if opts.plots:
        from ..reports.plots import ScenarioPlotter

        ScenarioPlotter().plot(trace, folder / f"{requirement_id}.png", verdicts)
    if opts.recordings:
        from ..recording import record_trace

        record_trace(folder / f"{requirement_id}.rrd", trace, verdicts)


def write_outputs(plan: Falsification, opts: FalsifyOptions, searches: Mapping[str, list[Search]],
                  workers: Mapping[str, Any], argv: list[str], wall_s: float, *, executor: Executor | None = None,
                  interrupted: str | None = None,
                  other_runs: Sequence[Mapping[str, list[Search]]] = ()) -> dict[str, Any]:  # fmt: skip
    """Falsifying cases (replayed and re-checked on ``executor``), ``falsify.json`` and ``convergence.png``; print
    the summary; return the document. ``workers``: the executor's name and number of workers; ``other_runs``:
    the searches of runs 1.. of ``--runs`` (their statistics in each entry's ``runs``).

    ``interrupted`` (the signal's name), or no ``executor``: a partial summary of what was flown, without the
    falsifying cases' re-flights (replay, noise re-check)."""
    from ..jsondata import dumps
    from ..reports.results_json import collect_provenance
    from .runs import run_statistics

    entries: dict[str, dict[str, Any]] = {}
    for requirement in plan.selected:
        mine = _looked_at(requirement, searches)
        entries[requirement.id] = entry = requirement_entry(requirement, mine)
        if plan.runs > 1:
            counts = [
                entry["simulations_to_falsify"],
                *(simulations_to_falsify(requirement, _looked_at(requirement, other)) for other in other_runs),
            ]
            entry["runs"] = run_statistics(counts, plan.seed)  # fmt: skip
        entry["closest"] = _closest_case(plan, requirement, entry, mine)
        if entry["falsified"] and interrupted is None and executor is not None:
            _falsifying_case(plan, opts, requirement, entry, mine, executor)
    manifest = plan.manifest
    doc = {
        "format": MANIFEST_FORMAT,
        "spec": {"name": plan.spec.name, "path": manifest["spec_path"], "identity": manifest["spec_identity"]},
        "search_space": plan.space.describe(),
        "optimizer": manifest["optimizer"],
        "seed": plan.seed,
        "noise_seed": plan.noise_seed,
        "budget": plan.budget,
        "stop": plan.stop,
        "runs": plan.runs,
        "interrupted": interrupted,
        "combined": _combined_entry(plan, searches) if opts.combined else None,
        "requirements": entries,
        "executor": dict(workers),
        "wall_s": wall_s,
        "plant_warnings": list(plan.plant_warnings),
        "provenance": collect_provenance(argv, plan.inputs.fmu_path, fmu_sha256=plan.inputs.fmu_sha256,
                                         seeds={"optimizer": plan.seed, "noise": plan.noise_seed}),
    }  # fmt: skip
    write_text(plan.out / "falsify.json", dumps(doc, indent=2) + "\n")
    if opts.plots:
        plot_convergence(plan.out / "convergence.png", entries, plan.optimizer, plan.budget)
    print(summary_text(doc, plan.out))
    return doc


def _looked_at(requirement: Requirement, searches: Mapping[str, list[Search]]) -> list[Search]:
    """The searches of one run that looked at ``requirement``: its own, or the combined one."""
    return searches.get(requirement.id) or searches.get("combined") or []


def _combined_entry(plan: Falsification, searches: Mapping[str, list[Search]]) -> dict[str, Any]:
    rows = _rows(searches["combined"])
    scores = [record["objective"] for _, _, record in rows]
    target = plan.targets[0]
    return {"requirements": list(target.ids), "scales": list(target.scales), "simulations_used": len(rows),
            "best_objective": min(scores) if scores else None, "convergence": _convergence(rows, scores)}  # fmt: skip


def summary_text(doc: Mapping[str, Any], out: Path) -> str:
    """The terminal summary: per requirement, falsified or not, simulations, best margin, replay."""
    lines = [f"\n{'requirement':<14} {'falsified':<10} {'sims':>6} {'used':>6} {'errored':>7}  best margin"]
    for rid, e in doc["requirements"].items():
        flag = ("yes (n/a)" if e["not_evaluable"] else "yes") if e["falsified"] else "no"
        margin = "n/a" if e["best_margin"] is None else f"{e['best_margin']:+.4g} {e['unit']}".rstrip()
        sims = e["simulations_to_falsify"] or "-"
        lines.append(f"{rid:<14} {flag:<10} {sims:>6} {e['simulations_used']:>6} {e['errored']:>7}  {margin}")
        if e["replay"]:
            recheck = e["noise_recheck"]
            lines.append(f"  replay ({'reproduced' if e['replay']['reproduced'] else 'NOT REPRODUCED'}): "
                         f"{e['replay']['command']}")  # fmt: skip
            if recheck["seeds"]:
                low, high = recheck["failure_rate_ci95"]
                lines.append(f"  {recheck['label']}: {recheck['why']} (failure rate Wilson 95 % "
                             f"[{100 * low:.0f}, {100 * high:.0f}] %)")  # fmt: skip
            else:
                lines.append(f"  {recheck['label']}: {recheck['why']} (no re-check flights)")
        elif e["closest"]:
            lines.append(f"  closest approach (simulation {e['closest']['simulation']}): {e['closest']['replay']}")
    from .runs import runs_text

    lines += runs_text(doc["requirements"])
    written = ["falsify.json", "results.jsonl"]
    written += [name for name in ("convergence.png", "falsifying/", "closest/") if (out / name).exists()]  # (made)
    lines.append(f"outputs: {out}/{', '.join(written)}")
    return "\n".join(lines)
