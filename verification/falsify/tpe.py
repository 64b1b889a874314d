"""The search method ``tpe``: Optuna's tree-structured Parzen estimator, a surrogate-based (Bayesian) optimiser,
on the unit box (docs/falsification.md).

Optuna (``pip install 'slopeland[falsify-extra]'``) asks :data:`BATCH` candidates per generation with its
constant liar (pending candidates count as a bad objective, so one generation spreads out), tells them in ask
order once the generation is flown, and models all of them jointly (``multivariate``); its first
:data:`STARTUP` candidates are its own random start. The sampler is seeded from the search's stream, so a search
replays candidate for candidate (``--resume``). Landings given to start from (``--seed-from``) are enqueued: they
are the first candidates asked.
"""

from __future__ import annotations

import numpy as np

from ..options import OPTIMIZERS
from .optimisers import Evaluate, Starts

__all__ = ["BATCH", "STARTUP", "run_tpe", "tpe_missing"]

BATCH: int = OPTIMIZERS["tpe"].settings["batch"]
"""Candidates per generation (as random search's; the registry's setting)."""
STARTUP: int = OPTIMIZERS["tpe"].settings["n_startup_trials"]
"""Optuna's random candidates before the estimator guides the search (the registry's setting)."""


def tpe_missing() -> str | None:
    """Why Optuna cannot run here (None when it can)."""
    try:
        import optuna  # noqa: F401
    except ImportError as exc:
        return f"Optuna is not installed (pip install 'slopeland[falsify-extra]'): {exc}"
    return None


def run_tpe(evaluate: Evaluate, d: int, rng: np.random.Generator, starts: Starts = None) -> None:
    """Search the unit box [0, 1]^d until ``evaluate`` raises (the budget is spent or a candidate falsified),
    ``starts`` asked first."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=int(rng.integers(2**31)), n_startup_trials=STARTUP,
                                         multivariate=True, constant_liar=True)  # fmt: skip
    study = optuna.create_study(sampler=sampler)
    names = [f"x{i}" for i in range(d)]
    for row in [] if starts is None else starts:
        study.enqueue_trial(dict(zip(names, map(float, row), strict=True)))
    size = BATCH if starts is None else len(starts)  # the enqueued starts are the first generation
    while True:
        trials = [study.ask() for _ in range(size)]
        X = np.array([[trial.suggest_float(name, 0.0, 1.0) for name in names] for trial in trials])
        for trial, value in zip(trials, evaluate(X), strict=True):
            study.tell(trial, value)
        size = BATCH
