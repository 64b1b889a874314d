"""What the commands were asked to do, declared once: the shared option fields, the one precedence rule, and the
registry of the falsification search methods and stop rules.

Each command's options class (``RunOptions``, ``VerifyOptions``, ``CampaignOptions``, ``FalsifyOptions``,
``PaperOptions``) subclasses these bases and adds only its own fields, so no field is declared twice
(tests/test_layout.py reads the dataclasses). ``None`` means "not given": the command resolves it with
:func:`param`, flag > spec > default, in the order python-control's ``config._get_param`` uses (the function's
argument, then the keyword table, then the defaults).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["DEFAULT_OPTIMIZER", "OPTIMIZERS", "STOP_RULES", "FleetOptions", "JUnitOptions", "Options", "SearchMethod",
           "SpecOptions", "Where", "param"]  # fmt: skip


def param(key: str, flag: Any, *tables: Mapping[str, Any] | None, defaults: Mapping[str, Any]) -> Any:
    """The value of option ``key``: the flag when given (not None), else the first of ``tables`` (a spec's
    ``[falsify]`` table, its ``[campaign]`` values) that sets it, else ``defaults[key]``."""
    if flag is not None:
        return flag
    for table in tables:
        if table is not None and table.get(key) is not None:
            return table[key]
    return defaults[key]


@dataclass(frozen=True)
class Where:
    """Where the landings of a command fly: ``jobs`` local worker processes (0: one per core), a Dask scheduler
    at ``scheduler``, a Dask LocalCluster of ``dask_local`` workers, or ``serial`` in this process; ``batch``
    landings of one group flown in lockstep per worker item (None: the engine's choice; 1: one at a time)."""

    jobs: int = 0
    scheduler: str | None = None
    dask_local: int | None = None
    serial: bool = False
    batch: int | None = None


@dataclass(frozen=True, kw_only=True)
class Options:
    """What every command that flies takes (``--plant``, ``--fmi``, ``--map``, ``--requirements``, ``--only``,
    ``--timeout``, ``--out``, ``--overwrite``); None = not given (each command's default applies)."""

    plant: Path | None = None
    """``--plant``: the plant FMU given (None: the built-in Lander2D of ``fmi``)."""
    fmi: int = 3
    """FMI version of the built-in plant."""
    map_path: Path | None = None
    requirements: tuple[Path | str, ...] = ()
    only: tuple[str, ...] = ()
    """Requirement IDs to check (empty: all of them)."""
    timeout_s: float | None = None
    """Wall-clock limit per landing [s]."""
    out: Path | None = None
    overwrite: bool = False


@dataclass(frozen=True, kw_only=True)
class FleetOptions(Options):
    """What the commands that fly many landings add: where they fly, and the plots and recordings they write."""

    where: Where = field(default_factory=Where)
    plots: bool = True
    recordings: bool = True


@dataclass(frozen=True, kw_only=True)
class JUnitOptions:
    """``--junit-strict`` of the commands that write JUnit (verify, campaign)."""

    junit_strict: bool = False


@dataclass(frozen=True, kw_only=True)
class SpecOptions(FleetOptions):
    """What the commands flying a campaign spec's scenario space add (campaign, falsify)."""

    spec: str
    """Campaign spec TOML, or a built-in campaign name."""
    resume: bool = False


@dataclass(frozen=True)
class SearchMethod:
    """One falsification search method: the distribution whose version is recorded and its fixed settings."""

    library: str
    settings: Mapping[str, Any]
    takes_starts: bool = False
    """Whether the method starts from given landings (``--seed-from``)."""


OPTIMIZERS: dict[str, SearchMethod] = {
    "portfolio": SearchMethod("cma", {"start": 32, "start_batch": 16, "start_sequence": "scrambled Sobol (scipy)",
                                      "top_up_per_candidate": 0.5, "stall_generations": 8, "improve": 1e-3,
                                      "sigma_min": 1e-3, "sigma_local": 0.1, "sigma_wide": 0.3, "separation": 0.05,
                                      "runs": "small population (sigma_local) alternating with a doubling one "
                                              "(sigma_wide)", "bounds": "[0, 1]^d, BoundTransform"},
                              takes_starts=True),
    "cma": SearchMethod("cma", {"sigma0": 0.3, "x0": "uniform on [0, 1]^d from the seed",
                                "popsize": "default 4 + floor(3 ln d)",
                                "restarts": "IPOP (popsize x 2) until the budget is spent",
                                "bounds": "[0, 1]^d, BoundTransform"}, takes_starts=True),
    "de": SearchMethod("scipy", {"strategy": "best1bin", "popsize": 15, "init": "latinhypercube",
                                 "mutation": [0.5, 1], "recombination": 0.7, "polish": False, "updating": "deferred",
                                 "tol": 0.0, "atol": 0.0, "restarts": "new seed until the budget is spent"}),
    "nelder-mead": SearchMethod("scipy", {"start": "the portfolio's", "simplex": 0.1, "xatol": 1e-4,
                                          "fatol": "the portfolio's improve x the objective's spread",
                                          "polish": "minimize(method='Nelder-Mead'), bounds [0, 1]^d, adaptive",
                                          "batch": 1}, takes_starts=True),
    "tpe": SearchMethod("optuna", {"sampler": "TPESampler(multivariate=True, constant_liar=True)",
                                   "n_startup_trials": 16, "batch": 16, "space": "x_i uniform on [0, 1]",
                                   "optional": "pip install 'slopeland[falsify-extra]'"}, takes_starts=True),
    "random": SearchMethod("numpy", {"distribution": "uniform on [0, 1]^d", "batch": 16}),
    "staliro": SearchMethod("psy-taliro", {"algorithm": "DualAnnealing (no local search)", "batch": 1,
                                           "restarts": "new seed until the budget is spent"}),
}  # fmt: skip
"""The search methods of ``slopeland falsify`` by name (``--optimizer``, ``[falsify] optimizer``): the one list the
CLI's choices, the spec's check and the optimisers read (docs/falsification.md)."""

DEFAULT_OPTIMIZER = "portfolio"
"""The search method of ``slopeland falsify`` when neither ``--optimizer`` nor the spec's ``[falsify]`` sets one."""

STOP_RULES: dict[str, str] = {
    "first": "stop a requirement's search at its first falsification",
    "budget": "spend the whole budget",
}
"""The stop rules of ``slopeland falsify`` by name (``--stop``, ``[falsify] stop``)."""
