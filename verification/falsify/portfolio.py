"""The default search method ``portfolio``: a scrambled Sobol start, then CMA-ES runs restarted on stagnation,
every generation topped up with further Sobol points (docs/falsification.md).

Why not plain CMA-ES (``cma``): on a thin failure band or ridge its step size collapses onto a local face, and
pycma's own restart tests (tolerances of 1e-11) wait for hundreds of generations there (on one such problem its
first restart came after 1,528 landings; on the benchmark's ``thrust-corner`` one seed of ten did not falsify
within 3,000 landings where random search's median is 466), so random search can win.
This method keeps three things a falsification search needs:

- **space filling** (scipy.stats.qmc's scrambled Sobol sequence): :data:`START` points first, then
  ``ceil(SHARE x popsize)`` more in every generation, so that about a third of the budget samples the box
  evenly whatever the local search does; no region is starved when the local search is stuck;
- **local search from the best points**: each CMA-ES run starts from the best candidate seen so far that no
  earlier run started from or ended at (within :data:`SEPARATION` in the unit box), told only its own candidates;
- **restarts on the search's own history**: a run ends after :data:`STALL` generations without improving its
  best by :data:`IMPROVE` of the objective's spread seen so far, or when its largest standard deviation
  (pycma's ``stds``, unit box) falls below :data:`SIGMA_MIN`; runs alternate a small population with a local step
  (``sigma`` :data:`SIGMA_LOCAL`) and a population doubled at each such restart with a wide step
  (:data:`SIGMA_WIDE`), as BIPOP-CMA-ES alternates them.

Every draw comes from the search's seeded stream, so a search replays candidate for candidate (``--resume``).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from ..options import OPTIMIZERS
from .optimisers import Evaluate, Starts

__all__ = ["IMPROVE", "SEPARATION", "SHARE", "SIGMA_LOCAL", "SIGMA_MIN", "SIGMA_WIDE", "STALL", "START", "History",
           "Sobol", "run_portfolio", "space_filling_start"]  # fmt: skip

_SETTINGS = OPTIMIZERS["portfolio"].settings  # the registry's, written to the outputs: the one source
START: int = _SETTINGS["start"]
"""Sobol points flown before the first local run (a power of two: Sobol's balance), in generations of
:data:`START_BATCH` (a search that stops at its first falsification stops after the generation that found it)."""
START_BATCH: int = _SETTINGS["start_batch"]
SHARE: float = _SETTINGS["top_up_per_candidate"]
"""Sobol points added to each CMA-ES generation, per CMA-ES candidate."""
STALL: int = _SETTINGS["stall_generations"]
"""Generations a run may go without improving its best before it is restarted."""
IMPROVE: float = _SETTINGS["improve"]
"""An improvement counts when it exceeds this fraction of the spread of every objective seen so far."""
SIGMA_MIN: float = _SETTINGS["sigma_min"]
"""A run whose largest standard deviation (unit box) falls below this is restarted."""
SIGMA_LOCAL: float = _SETTINGS["sigma_local"]
"""The initial step of the small-population (local) runs."""
SIGMA_WIDE: float = _SETTINGS["sigma_wide"]
"""The initial step of the growing-population (wide) runs."""
SEPARATION: float = _SETTINGS["separation"]
"""A run starts from a candidate farther than this (max norm, unit box) from every earlier run's start and end."""


class Sobol:
    """Scrambled Sobol points on [0, 1]^d, drawn so that the sequence's length stays a power of two (its balance:
    the first block, then blocks doubling it) and handed out in any number, in sequence order."""

    def __init__(self, d: int, rng: np.random.Generator) -> None:
        from scipy.stats import qmc

        self._engine = qmc.Sobol(d, scramble=True, rng=rng)
        self._ready = np.empty((0, d))
        self._drawn = 0

    def take(self, n: int) -> np.ndarray:
        while len(self._ready) < n:
            m = math.ceil(math.log2(max(n, 2))) if not self._drawn else int(math.log2(self._drawn))
            self._ready = np.vstack([self._ready, self._engine.random_base2(m)])
            self._drawn += 2**m
        out, self._ready = self._ready[:n], self._ready[n:]
        return out


class History:
    """Every candidate flown and its objective, in ask order; the starts and ends of the local runs."""

    def __init__(self, d: int) -> None:
        self.x, self.f = np.empty((0, d)), np.empty(0)
        self.used: list[np.ndarray] = []

    def add(self, x: np.ndarray, f: list[float]) -> None:
        self.x, self.f = np.vstack([self.x, x]), np.concatenate([self.f, np.asarray(f, dtype=float)])

    def spread(self) -> float:
        """The range of the finite objectives seen so far."""
        finite = self.f[np.isfinite(self.f)]
        return float(finite.max() - finite.min()) if finite.size else 0.0

    def tolerance(self) -> float:
        """The least improvement that counts: :data:`IMPROVE` of the spread."""
        return IMPROVE * self.spread() + 1e-12

    def start(self) -> np.ndarray:
        """The best candidate away from every earlier run (the best of all when every one is near one)."""
        order = np.argsort(self.f, kind="stable")
        for i in order:
            if all(np.max(np.abs(self.x[i] - u)) > SEPARATION for u in self.used):
                return self.x[i]
        return self.x[order[0]]


def space_filling_start(evaluate: Evaluate, d: int, rng: np.random.Generator,
                        starts: Starts = None) -> tuple[Sobol, History]:  # fmt: skip
    """Fly ``starts`` (given landings: ``--seed-from``), then the first :data:`START` Sobol points; the sequence (to
    draw on) and the history."""
    sobol, history = Sobol(d, rng), History(d)
    if starts is not None:
        history.add(starts, evaluate(starts))
    for _ in range(START // START_BATCH):
        points = sobol.take(START_BATCH)
        history.add(points, evaluate(points))
    return sobol, history


def run_portfolio(evaluate: Evaluate, d: int, rng: np.random.Generator, starts: Starts = None) -> None:
    """Search the unit box [0, 1]^d until ``evaluate`` raises (the budget is spent or a candidate falsified),
    ``starts`` flown first."""
    import cma

    n = max(d, 2)  # pycma needs two dimensions: a one-dimensional space gets an inert second coordinate
    sobol, history = space_filling_start(evaluate, d, rng, starts)
    base = 4 + int(3 * math.log(n))
    wide_runs = 0
    for run in itertools.count():
        local = run % 2 == 0
        if not local:
            wide_runs += 1
        popsize = base if local else base * 2**wide_runs
        x0 = history.start()
        history.used.append(x0)
        options = {"bounds": [0.0, 1.0], "popsize": popsize, "randn": lambda *shape: rng.standard_normal(shape),
                   "seed": int(rng.integers(1, 2**31)), "verbose": -9, "verb_log": 0, "verb_disp": 0}  # fmt: skip
        es = cma.CMAEvolutionStrategy(np.resize(x0, n), SIGMA_LOCAL if local else SIGMA_WIDE, options)
        history.used.append(_cma_run(es, evaluate, d, sobol, history))


def _cma_run(es: Any, evaluate: Evaluate, d: int, sobol: Sobol, history: History) -> np.ndarray:
    """Generations of one CMA-ES run, each with its Sobol top-up, until it stalls or its step collapses; where it
    ended (its best candidate)."""
    best, best_x, stalled = math.inf, None, 0
    while not es.stop():
        asked = np.asarray(es.ask(), dtype=float)
        fill = sobol.take(math.ceil(SHARE * len(asked)))
        values = evaluate(np.vstack([asked[:, :d], fill]))
        own = values[: len(asked)]
        history.add(np.vstack([asked[:, :d], fill]), values)
        es.tell(list(asked), own)
        i = int(np.argmin(own))
        if own[i] < best - history.tolerance():
            stalled = 0
        else:
            stalled += 1
        if own[i] < best:
            best, best_x = own[i], asked[i, :d]
        if stalled >= STALL or float(np.max(es.stds)) < SIGMA_MIN:
            break
    return best_x if best_x is not None else history.start()
