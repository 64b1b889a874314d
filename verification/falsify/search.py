"""One search: an optimiser minimising one target on one enumerated point, each generation flown on an executor.

A generation is flown as one batch; its records are written to the store in ask order as soon as every earlier
candidate has finished (so the file is the same whichever executor ran it), and the objectives are told to the
optimiser in ask order once the whole batch has finished. A candidate already in the store (``--resume``) is
answered from it, after checking that the optimiser regenerated exactly the stored coordinates; only the missing
ones fly. Counting: a simulation is one landing flown (or answered from the store) for a candidate; candidate
``n`` is the n-th in ask order, whatever the completion order.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from slopeland.errors import ConfigError

from ..engine import Plan, RunInputs, fly, validated
from ..executors import Executor, signals_deferred
from .objective import Target, errored_score
from .optimisers import SearchOver, optimise
from .space import SearchSpace
from .store import FalsifyStore

__all__ = ["Search", "SearchContext"]


@dataclass(frozen=True)
class SearchContext:
    """What every search of one command shares: space, inputs, executor, store, seeds, stop rule."""

    space: SearchSpace
    inputs: RunInputs
    executor: Executor
    store: FalsifyStore
    stored: Mapping[tuple[str, int], Mapping[str, Any]]
    optimizer: str
    seed: int
    noise_seed: int
    stop_first: bool
    ship_files: bool = False
    on_generation: Callable[[Search], None] | None = None
    starts: Mapping[tuple[str, int], np.ndarray] = field(default_factory=dict)
    """(target name, point index) -> the landings its searches start from (``--seed-from``)."""

    def __post_init__(self) -> None:
        if self.ship_files:  # a remote scheduler's workers do not see this machine's files: they travel along
            object.__setattr__(self, "inputs", self.inputs.shipped())


@dataclass
class Search:
    """The state of one search: its records and objectives in ask order, generations, first falsification."""

    ctx: SearchContext
    target: Target
    point_index: int
    budget: int
    name: str
    records: list[dict[str, Any]] = field(default_factory=list)
    scores: list[float] = field(default_factory=list)
    generations: int = 0
    first_falsifying: int | None = None
    """1-based position of the first falsifying candidate in ask order (None: none yet)."""
    generation_size: int = 0
    """Candidates in the last generation flown (or answered from the store)."""

    @property
    def point(self) -> dict[str, Any]:
        return self.ctx.space.points[self.point_index]

    @property
    def used(self) -> int:
        return len(self.records)

    def run(self) -> Search:
        """Run the optimiser until the budget is spent (or the first falsification with ``--stop first``)."""
        if self.budget > 0:
            optimise(
                self.ctx.optimizer,
                self.evaluate,
                self.ctx.space.d,
                self.ctx.seed,
                self.ctx.starts.get((self.target.name, self.point_index)),
            )
        return self

    def evaluate(self, X: np.ndarray) -> list[float]:
        """Fly one generation (rows in ask order) and return its objectives; raises SearchOver at the end."""
        remaining = self.budget - self.used
        if remaining <= 0:
            raise SearchOver
        truncated = len(X) > remaining
        self.generations += 1
        candidates = [(self.used + i + 1, [float(x) for x in row]) for i, row in enumerate(X[:remaining])]
        ready = {n: self._stored(n, u) for n, u in candidates if (self.name, n) in self.ctx.stored}
        todo = [(n, u) for n, u in candidates if n not in ready]
        coordinates, flown = dict(candidates), {n for n, _ in todo}
        next_n = candidates[0][0]

        def on_record(record: dict[str, Any]) -> None:
            nonlocal next_n
            ready[record["index"]] = record
            while next_n in ready:  # write the longest finished prefix, in ask order
                self._add(ready[next_n], next_n, coordinates[next_n], write=next_n in flown)
                next_n += 1

        if todo:
            plan = Plan(validated((n, self._scenario(n, u)) for n, u in todo), self.ctx.inputs, size=len(todo))
            fly(plan, self.ctx.executor, lambda landing: on_record(landing.record))
        else:
            on_record(ready[candidates[0][0]])
        self.generation_size = len(candidates)
        if self.ctx.on_generation is not None:
            self.ctx.on_generation(self)
        if truncated or (self.ctx.stop_first and self.first_falsifying is not None):
            raise SearchOver
        return self.scores[-len(candidates) :]

    def scenario_id(self, n: int) -> str:
        return f"{self.ctx.space.spec.name}-{self.name}-{n:05d}"

    def _scenario(self, n: int, u: list[float]) -> dict[str, Any]:
        return self.ctx.space.scenario(u, self.point, self.scenario_id(n), self.ctx.noise_seed)

    def _stored(self, n: int, u: list[float]) -> dict[str, Any]:
        """The stored record of candidate n, refused when the regenerated candidate differs from it."""
        stored = dict(self.ctx.stored[(self.name, n)])
        if stored["normalised"] != u:
            raise ConfigError(
                f"{self.ctx.store.results_path}: cannot resume: candidate {n} of search {self.name} is {u} now, "
                f"{stored['normalised']} on disk (optimiser, library version or settings changed); use another --out"
            )
        return stored

    def _add(self, record: dict[str, Any], n: int, u: list[float], *, write: bool) -> None:
        """Score candidate n (all before it are scored), keep it, and append it to the store if it just flew."""
        objective = self.target.score(record)
        if objective is None:
            objective = errored_score(self.scores)
        falsified = self.target.falsified(record)
        if write:
            record = {**record, "search": self.name, "target": self.target.name, "point": self.point_index, "n": n,
                      "generation": self.generations, "normalised": u,
                      "values": self.ctx.space.values(u, self.point), "objective": objective,
                      "falsified": falsified}  # fmt: skip
        with signals_deferred():  # the store and the count agree at any interrupt (the partial summary reads both)
            if write:
                self.ctx.store.append(record)
            self.records.append(record)
            self.scores.append(objective)
        if falsified and self.first_falsifying is None:
            self.first_falsifying = n
