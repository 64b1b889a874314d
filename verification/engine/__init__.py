"""Stage: the engine every command flies its landings through (``run``, ``verify``, ``campaign``, ``falsify``,
``paper``): options -> plan -> engine -> reports.

- :mod:`.inputs` :class:`RunInputs`: the plant FMU, mapping and requirement sources of a run, their SHA-256
  (hashed once) and the replay words naming the plant; :mod:`.bundle` the same files as bytes for remote workers;
- :mod:`.preflight` everything checked before the first landing (plant binding and conformance, parameters,
  controllers' signals, requirement signals and tags): bad input is exit 2 with nothing flown;
- :mod:`.plan` a :class:`Plan`: validated scenarios (validated once, in the parent; a campaign streams them
  lazily), one ``RunInputs`` and what to :class:`Keep` per landing (trace returned, files written where);
- :mod:`.landing` the one task type (:class:`LandingTask`) and the one outcome type (:class:`Landing`: record +
  optional trace) and the one conversion into the reports' ``ScenarioResult``;
- :mod:`.fly` the worker function (:func:`fly_one`: fly, check, write what is kept) on the process's plant;
- :mod:`.run` the executor a command asked for (serial, processes, Dask) and :func:`fly` (with :func:`draw` the
  only caller of ``Executor.run``), :func:`fly_alone` (one landing in a supervised child);
- :mod:`.figures` a tail's figures (:class:`Figure`: a PNG and the function drawing it), which :func:`draw` shares
  among the same workers once the landings are flown; :mod:`.overlays` the failed requirements' overlays drawn
  so from the traces the landings wrote (verify's, and a campaign's re-simulated ``report/``);
- :mod:`.replay` the command lines that fly one landing of a run again (verify and campaign reports);
- :mod:`.owned` the output folder owned with the interrupt guard armed from the instant the lock is held.

Nothing else in slopeland hands work to the executors, beside the one supervision helper of a single flight or
probe (:func:`~slopeland.verification.executors.supervise_one`); tests/test_layout.py checks it.
"""

from __future__ import annotations

from .figures import Figure
from .fly import cached_requirements, fly_and_check, run_error
from .inputs import RunInputs, requirements_sha
from .landing import (
    TIMING_FIELDS,
    Landing,
    LandingTask,
    errored_record,
    scenario_result,
)
from .owned import owned_run
from .plan import Invalid, Keep, Plan, default_scenarios_path, validated
from .preflight import (
    PlantCheck,
    check_pairs,
    controller_signals,
    known_controller_signals,
    preflight,
    tags_known_everywhere,
)
from .run import MAX_JOBS_PER_CORE, draw, executor_for, fly, fly_alone, job_count

__all__ = [
    "MAX_JOBS_PER_CORE",
    "TIMING_FIELDS",
    "Figure",
    "Invalid",
    "Keep",
    "Landing",
    "LandingTask",
    "Plan",
    "PlantCheck",
    "RunInputs",
    "cached_requirements",
    "check_pairs",
    "controller_signals",
    "default_scenarios_path",
    "draw",
    "errored_record",
    "executor_for",
    "fly",
    "fly_alone",
    "fly_and_check",
    "job_count",
    "known_controller_signals",
    "owned_run",
    "preflight",
    "requirements_sha",
    "run_error",
    "scenario_result",
    "tags_known_everywhere",
    "validated",
]
