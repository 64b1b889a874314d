"""The optimisers, all on the unit box [0, 1]^d, all driven one generation at a time.

Each optimiser calls ``evaluate(X)`` with a generation (rows = candidates, in ask order) and gets the objectives
back in the same order; ``evaluate`` raises :class:`SearchOver` when the budget is spent (or, with ``--stop
first``, a candidate falsified), which ends the search. An optimiser that ends on its own before that (converged,
out of restarts) is started again from the next seed of the same sequence, so every search spends its budget.
Settings are fixed here, the same for every problem, and written to the outputs (:func:`describe`).

- ``portfolio`` (the default): a scrambled Sobol start, then CMA-ES runs from the best points, restarted on
  stagnation of the search's own history, each generation topped up with Sobol points
  (:mod:`~slopeland.verification.falsify.portfolio`).
- ``cma``: pycma's ``fmin2`` with IPOP restarts (population doubled at each restart, ``restarts`` unbounded),
  ``sigma0 = 0.3``, the default population ``4 + floor(3 ln d)``, ``x0`` uniform on the box from the seed (each
  restart draws a new one), the generation evaluated as one batch (``parallel_objective``). Bounds
  ``[0, 1]`` with pycma's default ``BoundTransform``: CMA samples unbounded, and each sample is mapped into the
  box by a smooth piecewise quadratic/linear reflection before it is evaluated (the landing flies the mapped,
  feasible point, which is also what is stored). pycma draws its normal variates from a
  ``numpy.random.Generator`` seeded from ``--seed`` (option ``randn``), never from NumPy's global state. pycma
  needs two dimensions: a one-dimensional space gets an inert second coordinate.
- ``de``: ``scipy.optimize.differential_evolution`` with ``polish=False``, ``updating='deferred'`` (a whole
  generation is asked before any is told), ``workers`` = the generation evaluator, SciPy's defaults otherwise
  (``best1bin``, ``popsize=15`` -> 15 d per generation, Latin hypercube start, mutation (0.5, 1), recombination
  0.7) and ``tol = atol = 0`` (no early convergence stop).
- ``nelder-mead``: the ``portfolio``'s Sobol start, then bounded adaptive Nelder-Mead polishes from the best
  points, one candidate per generation (:mod:`~slopeland.verification.falsify.nelder_mead`).
- ``tpe``: Optuna's tree-structured Parzen estimator (multivariate, constant liar), generations of 16, optional
  (``pip install 'slopeland[falsify-extra]'``; :mod:`~slopeland.verification.falsify.tpe`).
- ``random``: uniform samples on the box from ``numpy.random.default_rng`` seeded from ``--seed``, in
  generations of :data:`RANDOM_BATCH` (a fixed size, so generation numbers do not depend on the executor).
- ``staliro``: PSY-TaLiRo's ``DualAnnealing`` (SciPy's generalised simulated annealing without local search),
  optional (``pip install 'slopeland[falsify-extra]'``): sequential, one candidate per generation.
"""

from __future__ import annotations

import itertools
import zlib
from collections.abc import Callable
from typing import Any

import numpy as np

from slopeland.errors import ConfigError

from ..options import OPTIMIZERS

__all__ = ["RANDOM_BATCH", "RUNNERS", "SearchOver", "check_starts", "describe", "method_missing", "optimise",
           "staliro_missing"]  # fmt: skip

Evaluate = Callable[[np.ndarray], list[float]]
"""A generation (k x d, rows in ask order) -> the objective of each row, in the same order."""
Starts = np.ndarray | None
"""Candidates a search flies first and starts from (rows on the unit box: ``--seed-from``), or None."""

RANDOM_BATCH: int = OPTIMIZERS["random"].settings["batch"]
SIGMA0: float = OPTIMIZERS["cma"].settings["sigma0"]


class SearchOver(Exception):
    """Raised by the evaluator: the budget is spent, or a candidate falsified with ``--stop first``."""


def _stream(seed: int, name: str, restart: int) -> np.random.Generator:
    """The random stream of one optimiser run: ``SeedSequence([seed, crc32(name), restart])``."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), zlib.crc32(name.encode()), restart]))


def _run_cma(evaluate: Evaluate, d: int, seed: int, restart: int, starts: Starts) -> None:
    import cma

    rng = _stream(seed, "cma", restart)
    n = max(d, 2)
    options = {"bounds": [0.0, 1.0], "randn": lambda *shape: rng.standard_normal(shape), "verbose": -9,
               "verb_log": 0, "verb_disp": 0}  # fmt: skip
    first: list[np.ndarray] = []
    if starts is not None:  # the first x0 is the best start, every later one uniform
        first.append(np.resize(starts[int(np.argmin(evaluate(starts)))], n))
    cma.fmin2(None, lambda: first.pop() if first else rng.uniform(0.0, 1.0, n), SIGMA0, options,
              parallel_objective=lambda X: evaluate(np.asarray(X, dtype=float)[:, :d]),
              restarts=10**9, incpopsize=2)  # fmt: skip


def _run_de(evaluate: Evaluate, d: int, seed: int, restart: int, starts: Starts) -> None:
    from scipy.optimize import differential_evolution

    def generation(_func: Any, population: Any) -> list[float]:
        return evaluate(np.asarray(list(population), dtype=float))

    differential_evolution(_unused, [(0.0, 1.0)] * d, rng=_stream(seed, "de", restart), polish=False,
                           updating="deferred", workers=generation, maxiter=10**9, tol=0.0, atol=0.0)  # fmt: skip


def _unused(x: np.ndarray) -> float:
    raise AssertionError("the generation evaluator answers every candidate")


def _run_portfolio(evaluate: Evaluate, d: int, seed: int, restart: int, starts: Starts) -> None:
    from .portfolio import run_portfolio

    run_portfolio(evaluate, d, _stream(seed, "portfolio", restart), starts)


def _run_nelder_mead(evaluate: Evaluate, d: int, seed: int, restart: int, starts: Starts) -> None:
    from .nelder_mead import run_nelder_mead

    run_nelder_mead(evaluate, d, _stream(seed, "nelder-mead", restart), starts)


def _run_tpe(evaluate: Evaluate, d: int, seed: int, restart: int, starts: Starts) -> None:
    from .tpe import run_tpe

    run_tpe(evaluate, d, _stream(seed, "tpe", restart), starts)


def _run_random(evaluate: Evaluate, d: int, seed: int, restart: int, starts: Starts) -> None:
    rng = _stream(seed, "random", restart)
    while True:
        evaluate(rng.uniform(0.0, 1.0, (RANDOM_BATCH, d)))


def staliro_missing() -> str | None:
    """Why PSY-TaLiRo cannot run here (None when it can)."""
    try:
        import staliro.optimizers  # noqa: F401
    except ImportError as exc:
        return f"PSY-TaLiRo (psy-taliro, imports as staliro) is not installed: {exc}"
    return None


def _run_staliro(evaluate: Evaluate, d: int, seed: int, restart: int, starts: Starts) -> None:
    from staliro.optimizers import DualAnnealing, Optimizer
    from staliro.signals import Interval

    class Cost:
        def eval_sample(self, sample: Any) -> float:
            return evaluate(np.asarray([sample.values], dtype=float))[0]

        def eval_samples(self, samples: Any) -> list[float]:
            return [self.eval_sample(s) for s in samples]

    params = Optimizer.Params(seed=int(_stream(seed, "staliro", restart).integers(2**31)), budget=10**9,
                              input_bounds=[Interval(0.0, 1.0)] * d)  # fmt: skip
    DualAnnealing().optimize(Cost(), params)


RUNNERS: dict[str, Callable[[Evaluate, int, int, int, Starts], None]] = {
    "portfolio": _run_portfolio, "cma": _run_cma, "de": _run_de, "nelder-mead": _run_nelder_mead,
    "tpe": _run_tpe, "random": _run_random, "staliro": _run_staliro}  # fmt: skip
"""name -> the runner of one restart (``starts`` only for the first, and only for a method of the registry that
``takes_starts``; the others never get any); the names, libraries and fixed settings are the registry's
(:data:`slopeland.verification.options.OPTIMIZERS`)."""
assert RUNNERS.keys() == OPTIMIZERS.keys(), "every registered search method has a runner"


def describe(name: str) -> dict[str, Any]:
    """The optimiser's name, library and version and its fixed settings (for the manifest and falsify.json)."""
    from importlib.metadata import PackageNotFoundError, version

    library, settings = OPTIMIZERS[name].library, dict(OPTIMIZERS[name].settings)
    try:
        library_version = version(library)
    except PackageNotFoundError:
        library_version = None
    return {"name": name, "library": library, "version": library_version, "settings": settings}


def method_missing(name: str) -> str | None:
    """Why method ``name``'s optional library cannot run here (None when it can, or needs none)."""
    from .tpe import tpe_missing

    return {"staliro": staliro_missing, "tpe": tpe_missing}.get(name, lambda: None)()


def check_starts(name: str) -> None:
    """Refuse ``--seed-from`` for a method that does not start from given landings (one line)."""
    if not OPTIMIZERS[name].takes_starts:
        starting = ", ".join(n for n, method in OPTIMIZERS.items() if method.takes_starts)
        raise ConfigError(f"--seed-from: --optimizer {name} does not start from given landings (these do: "
                          f"{starting})")  # fmt: skip


def optimise(name: str, evaluate: Evaluate, d: int, seed: int, starts: Starts = None) -> None:
    """Run optimiser ``name`` on the unit box until ``evaluate`` raises :class:`SearchOver` (then returns), from
    ``starts`` (flown first) when given."""
    if name not in RUNNERS:
        raise ConfigError(f"--optimizer: must be one of {', '.join(OPTIMIZERS)} (got {name!r})")
    if starts is not None:
        check_starts(name)
    missing = method_missing(name)
    if missing:
        raise ConfigError(f"--optimizer {name}: {missing}")
    run = RUNNERS[name]
    calls = 0

    def counted(X: np.ndarray) -> list[float]:
        nonlocal calls
        calls += 1
        return evaluate(X)

    try:
        for restart in itertools.count():
            before = calls
            run(counted, d, seed, restart, starts if restart == 0 else None)
            if calls == before:
                raise RuntimeError(f"optimiser {name} ended without evaluating a candidate")
    except SearchOver:
        return
