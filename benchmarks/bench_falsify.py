"""Benchmark: does the search beat sampling? Simulations-to-falsify per method on the pairs of falsify_pairs.toml.

ARCH-COMP style. For each (spec, requirement) pair:

1. the box centre's margin and how many of 256 seeded random box corners falsify (a pair that the centre or a
   corner falsifies is reported but cannot be the headline); for a box over input-signal control points, the
   corners of its static dimensions with the signals at zero, and the same points under each constant
   disturbance at the bound (every control point of one signal at one end of its range);
2. random search on seeds 0..R-1 and every optimiser (CMA-ES, differential evolution, PSY-TaLiRo's dual annealing
   when installed; its skip reason otherwise) on seeds 0..N-1, all with the pair's budget B and `slopeland
   falsify`'s own code and defaults (``falsify_command``: stop at the first falsification, settings fixed in
   code); a seed that does not falsify within B counts as B + 1;
3. the claims: B >= 3 x random's median; headline: random's median in 500-3,000, the default optimiser falsifies
   in >= 9 of 10 seeds with a median <= random's median / 5; smoke: every method within ``smoke_max``; suite:
   the default's median <= random's and >= 9 of 10 seeds on each pair, the geometric mean of the ratios <= 1/3.

Every seed's raw count goes to out/bench/falsify.json. Runs (method, seed) two at a time, each in one process
(``--serial`` executor: the records are the same on every executor); each finished run is also appended to
out/bench/falsify-runs.jsonl, so a killed benchmark continues where it stopped (``--fresh`` starts over).
Prints its wall time.

Run: ``make bench-falsify`` or ``.venv/bin/python benchmarks/bench_falsify.py [--pair NAME] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import io
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.fmus.build import ensure_fmu
from slopeland.verification.campaign.spec import INPUT_POINT, load_campaign, resolve_spec_path
from slopeland.verification.engine import Plan, RunInputs, executor_for, fly, requirements_sha, validated
from slopeland.verification.falsify.command import FalsifyOptions, falsify_command
from slopeland.verification.falsify.objective import Target
from slopeland.verification.falsify.optimisers import describe, method_missing
from slopeland.verification.falsify.prepare import DEFAULTS, default_noise_seed
from slopeland.verification.falsify.space import search_space
from slopeland.verification.monitors.requirements import BUILTIN, as_sources, load_requirements
from slopeland.verification.options import Where
from slopeland.verification.validation import read_toml

HERE = Path(__file__).resolve().parent
OPTIMIZERS = ("portfolio", "cma", "de", "nelder-mead", "tpe", "staliro")
CORNERS = 256


def load_pairs(path: Path) -> list[dict[str, Any]]:
    """The [[pair]] tables with paths resolved against the pairs file."""
    pairs = read_toml(path).get("pair", [])
    for pair in pairs:
        spec = path.parent / pair["spec"]
        pair["spec"] = str(spec if spec.exists() else resolve_spec_path(pair["spec"]))
        reqs = pair["requirements"]
        pair["requirements"] = reqs if reqs == BUILTIN else str((path.parent / reqs).resolve())
    return pairs


def run_one(pair: dict[str, Any], method: str, seed: int, work: str) -> int:
    """Simulations to falsify of one (method, seed), through falsify_command; B + 1 when it does not falsify."""
    out = Path(work) / f"{pair['name']}-{method}-{seed}"
    opts = FalsifyOptions(spec=pair["spec"], only=(pair["only"],), requirements=(pair["requirements"],),
                          budget=pair["budget"], optimizer=method, search_seed=seed, where=Where(serial=True),
                          plots=False, recordings=False, out=out)  # fmt: skip
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        falsify_command(opts, ensure_fmu(3), ["bench_falsify.py"])
    doc = json.loads((out / "falsify.json").read_text())
    if doc["interrupted"]:
        raise RuntimeError(f"{pair['name']} {method} seed {seed}: interrupted ({doc['interrupted']})")
    entry = doc["requirements"][pair["only"]]
    return entry["simulations_to_falsify"] or pair["budget"] + 1


def probe(pair: dict[str, Any]) -> dict[str, Any]:
    """The box centre's margin and the 256 seeded random corners (how many falsify). For a box with input-signal
    control points (``inputs.<signal>.values[i]``) the corners are those of the static dimensions with every
    signal at zero, and the same centre and corners fly again under each constant disturbance at the bound
    (every control point of one signal at its low, then its high end, the other signals at zero)."""
    spec = load_campaign(pair["spec"])
    space = search_space(spec)
    requirement = next(r for r in load_requirements(as_sources(pair["requirements"])) if r.id == pair["only"])
    target = Target.single(requirement)
    signals = _signal_dimensions(space)
    corners = np.random.default_rng(0).integers(0, 2, size=(CORNERS, space.d)).astype(float)
    static = [np.full(space.d, 0.5), *corners]
    for u in static:
        for dims in signals.values():
            u[dims] = [_unit_of_zero(space.dimensions[j]) for j in dims]
    constant = [_with(u, dims, end) for dims in signals.values() for end in (0.0, 1.0) for u in static]
    points = [*static, *constant]
    noise = spec.falsify.get("noise_seed", default_noise_seed(spec))
    scenarios = [(i, space.scenario(list(u), space.points[0], f"probe-{i}", noise)) for i, u in enumerate(points)]
    with executor_for(Where(jobs=2), len(scenarios), spec.time_limit_s) as pool:
        inputs = RunInputs.of(ensure_fmu(3), None, as_sources(pair["requirements"]))
        records = {x.index: x.record for x in fly(Plan(validated(scenarios), inputs), pool)}
    centre = records[0]
    falsifying = [i for i in range(1, len(static)) if target.falsified(records[i])]
    out = {
        "centre_margin": None if centre["error"] else target.verdicts(centre)[0]["margin"],
        "centre_falsifies": target.falsified(centre),
        "corners": CORNERS,
        "distinct_corners": len({tuple(c) for c in static[1:]}),
        "corners_falsifying": len(falsifying),
        "corners_errored": sum(records[i]["error"] is not None for i in range(1, len(static))),
    }
    if signals:
        flown = range(len(static), len(points))
        margins = [target.verdicts(records[i])[0]["margin"] for i in flown if not records[i]["error"]]
        out["signals"] = sorted(signals)
        out["constant_at_bound"] = len(constant)
        out["constant_at_bound_falsifying"] = sum(target.falsified(records[i]) for i in flown)
        out["constant_at_bound_errored"] = sum(records[i]["error"] is not None for i in flown)
        out["constant_at_bound_worst_margin"] = min((m for m in margins if m is not None), default=None)
    return out


def _signal_dimensions(space: Any) -> dict[str, list[int]]:
    """Signal name -> the searched dimensions that are its control points."""
    out: dict[str, list[int]] = {}
    for j, dim in enumerate(space.dimensions):
        if (point := INPUT_POINT.fullmatch(dim.field)) is not None:
            out.setdefault(point["signal"], []).append(j)
    return out


def _unit_of_zero(dim: Any) -> float:
    """The normalised coordinate of a control point's value 0 (its box must contain 0)."""
    if not dim.low <= 0.0 <= dim.high or dim.values:
        raise SystemExit(f"{dim.field}: a control point's box must be a continuous range containing 0")
    return (0.0 - dim.low) / (dim.high - dim.low)


def _with(u: np.ndarray, dims: list[int], value: float) -> np.ndarray:
    out = u.copy()
    out[dims] = value
    return out


def pair_inputs(pair: dict[str, Any]) -> tuple[str, str]:
    """What every run of a pair depends on besides its method, seed and budget: the spec's identity and the hashes
    of the requirement files."""
    return load_campaign(pair["spec"]).identity(), requirements_sha(as_sources(pair["requirements"]))


def run_key(pair: dict[str, Any], inputs: tuple[str, str], method: str, seed: int) -> str:
    """What a run's count depends on: pair, method, seed, budget and the pair's ``inputs`` (:func:`pair_inputs`)."""
    return json.dumps([pair["name"], method, seed, pair["budget"], *inputs])


def measure(pair: dict[str, Any], methods: list[str], work: str, cache: Path) -> dict[str, list[int]]:
    """Raw counts per method, seeds 0..N-1 (random: random_seeds; optimisers: optimizer_seeds).

    Each finished run is appended to ``cache`` (JSON lines), and a run already there is not run again, so a
    killed benchmark continues where it stopped (``--fresh`` ignores the cache).
    """
    done = {}
    if cache.exists():
        done = {r["key"]: r["count"] for r in map(json.loads, cache.read_text().splitlines()) if r.get("key")}
    first = pair.get("first_seed", 0)
    seeds = {m: pair["random_seeds"] if m == "random" else pair["optimizer_seeds"] for m in methods}
    counts: dict[str, list[int]] = {m: [0] * n for m, n in seeds.items()}
    jobs = []
    inputs = pair_inputs(pair)
    for m in methods:
        for i in range(seeds[m]):
            key = run_key(pair, inputs, m, first + i)
            if key in done:
                counts[m][i] = done[key]
            else:
                jobs.append((m, i, key))
    print(f"  {sum(seeds.values()) - len(jobs)} runs from {cache}, {len(jobs)} to run")
    with concurrent.futures.ProcessPoolExecutor(2) as pool, open(cache, "a") as log:
        futures = {pool.submit(run_one, pair, m, first + i, work): (m, i, key) for m, i, key in jobs}
        for future in concurrent.futures.as_completed(futures):
            m, i, key = futures[future]
            counts[m][i] = future.result()
            log.write(json.dumps({"key": key, "count": counts[m][i]}) + "\n")
            log.flush()
            print(f"    {pair['name']} {m} seed {first + i}: {counts[m][i]}", flush=True)
    return counts


def claims(pair: dict[str, Any], probe_doc: dict[str, Any], counts: dict[str, list[int]]) -> dict[str, Any]:
    """The pair's checks: budget rule, headline eligibility and the Done-when figures, or the smoke bound."""
    budget = pair["budget"]
    summary = {m: {"median": statistics.median(c), "falsified": sum(x <= budget for x in c), "seeds": len(c)}
               for m, c in counts.items()}  # fmt: skip
    random_median = summary["random"]["median"]
    default = summary[DEFAULTS["optimizer"]]
    out: dict[str, Any] = {"summary": summary, "budget_ok": budget >= 3 * random_median}
    if pair["role"] == "smoke":
        out["smoke_ok"] = all(max(c) <= pair["smoke_max"] for c in counts.values())
    elif pair["role"] == "suite":
        out["default_optimizer"] = DEFAULTS["optimizer"]
        out["ratio_of_medians"] = default["median"] / random_median
        out["suite_ok"] = default["falsified"] >= 9 and default["median"] <= random_median
    else:
        out["headline_eligible"] = (500 <= random_median <= 3000 and not probe_doc["centre_falsifies"]
                                    and probe_doc["corners_falsifying"] == 0)  # fmt: skip
        out["default_optimizer"] = DEFAULTS["optimizer"]
        out["done_when"] = default["falsified"] >= 9 and default["median"] <= random_median / 5
        out["speedup_of_medians"] = random_median / default["median"]
    return out


def bench_pair(pair: dict[str, Any], work: str, cache: Path, optimizers: list[str]) -> dict[str, Any]:
    start = time.perf_counter()
    print(f"\n== {pair['name']} ({pair['role']}): {pair['only']} on {Path(pair['spec']).name}, B = {pair['budget']}")
    probe_doc = probe(pair)
    print(f"  box centre margin {probe_doc['centre_margin']}, corners falsifying "
          f"{probe_doc['corners_falsifying']} of {CORNERS} ({probe_doc['distinct_corners']} distinct)")  # fmt: skip
    if "signals" in probe_doc:
        print(f"  constant disturbances at the bound ({', '.join(probe_doc['signals'])}): "
              f"{probe_doc['constant_at_bound_falsifying']} of {probe_doc['constant_at_bound']} falsify, worst "
              f"margin {probe_doc['constant_at_bound_worst_margin']}")  # fmt: skip
    optimizers = [m for m in optimizers if m in pair.get("optimizers", optimizers)]  # the pair's own list, if any
    skipped = {m: method_missing(m) for m in optimizers if method_missing(m)}  # an optional library is missing
    methods = ["random", *(m for m in optimizers if m not in skipped)]
    for m, why in skipped.items():
        print(f"  {m} skipped: {why}")
    counts = measure(pair, methods, work, cache)
    keys = ("name", "role", "spec", "requirements", "only", "controller", "budget", "why")
    doc = {**{k: pair[k] for k in keys}, "probe": probe_doc, "counts": counts,
           "optimizers": {m: describe(m) for m in methods}, "skipped": skipped,
           "staliro_skipped": skipped.get("staliro", None if "staliro" in methods else "not requested"),
           **claims(pair, probe_doc, counts), "wall_s": time.perf_counter() - start}  # fmt: skip
    for m, s in doc["summary"].items():
        print(f"  {m:<8} median {s['median']:>7} falsified {s['falsified']}/{s['seeds']}  raw {counts[m]}")
    print("  " + ", ".join(f"{k} {doc[k]}" for k in ("budget_ok", "smoke_ok", "headline_eligible", "done_when",
                                                      "speedup_of_medians", "suite_ok", "ratio_of_medians")
                           if k in doc))  # fmt: skip
    return doc


def suite_claim(docs: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The suite's claim over its pairs: every pair's (default median <= random's, >= 9/10 falsified), and the
    geometric mean of the ratios of medians at most 1/3 (None: no suite pair was run)."""
    suite = [doc for doc in docs if doc["role"] == "suite"]
    if not suite:
        return None
    geometric_mean = float(np.exp(np.mean([np.log(doc["ratio_of_medians"]) for doc in suite])))
    return {"pairs": [doc["name"] for doc in suite], "geometric_mean_ratio": geometric_mean,
            "ok": all(doc["suite_ok"] for doc in suite) and geometric_mean <= 1 / 3}  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", type=Path, default=HERE / "falsify_pairs.toml")
    parser.add_argument("--pair", action="append", help="run only this pair (repeatable)")
    parser.add_argument("--out", type=Path, default=Path("out/bench/falsify.json"))
    parser.add_argument("--fresh", action="store_true", help="ignore the runs cached beside --out")
    parser.add_argument(
        "--optimizers",
        nargs="+",
        choices=OPTIMIZERS,
        default=list(OPTIMIZERS),
        help="optimisers to compare with random search (default: all)",
    )
    args = parser.parse_args()
    cache = args.out.with_name(args.out.stem + "-runs.jsonl")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if args.fresh:
        cache.unlink(missing_ok=True)
    start = time.perf_counter()
    pairs = [p for p in load_pairs(args.pairs) if not args.pair or p["name"] in args.pair]
    ensure_fmu(3)
    with tempfile.TemporaryDirectory(prefix="bench-falsify-") as work:
        docs = [bench_pair(p, work, cache, args.optimizers) for p in pairs]
    wall_s = time.perf_counter() - start
    suite = suite_claim(docs)
    if suite:
        print(f"\nsuite: {suite}")
    args.out.write_text(json.dumps({"pairs": docs, "suite": suite, "wall_s": wall_s, "cpu_count": os.cpu_count()},
                                   indent=2) + "\n")  # fmt: skip
    print(f"\nwrote {args.out}; wall time {wall_s:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
