"""Scenarios as data: TOML files or plain dicts with the same structure, validated into :class:`Scenario`.

Top-level keys carry their unit in the name (see ``SCENARIO_FIELDS``); tables ``[plant]`` (contract parameter
overrides, SI), ``[sensors]`` (see ``slopeland.verification.cosim.sensors``), ``[controller]`` (``name`` plus the
controller's own settings, including its own model parameters, kept separate from the plant's so mismatch can be
studied), ``[limits]`` (stop conditions) and ``[inputs]`` (time-varying disturbance inputs through control
points, :mod:`.signals`). Every field is validated with a message naming the file, key and
allowed range; unknown keys are errors.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.errors import ConfigError

from ...fmus.variables import BY_NAME, PARAMETER_DEFAULTS
from ..validation import Fields, env_limit, read_toml
from .signals import SENSOR_SIGNALS, InputSignal, disturbance_table, sensor_schedules, validate_inputs

_INF = math.inf
#: key -> (default, exclusive lower bound, exclusive upper bound) for numeric top-level fields.
_NUMBER_FIELDS: dict[str, tuple[float, float, float]] = {
    "setpoint_per_s": (-0.2, -_INF, 0.0),
    "slope_deg": (0.0, -89.0, 89.0),
    "h0_m": (10.0, 0.0, _INF),
    "Y0_m": (0.0, -_INF, _INF),
    "phi0_deg": (0.0, -90.0, 90.0),
    "vY0_mps": (0.0, -_INF, _INF),
    "vZ0_mps": (0.0, -_INF, _INF),
    "omega0_dps": (0.0, -_INF, _INF),
    "step_s": (0.01, 0.0, _INF),
    "duration_s": (120.0, 0.0, _INF),
}
SCENARIO_FIELDS = (
    *_NUMBER_FIELDS,
    "id",
    "description",
    "seed",
    "tags",
    "controller_dir",
    "plant",
    "sensors",
    "controller",
    "limits",
    "inputs",
)

#: Plant contract parameters a scenario may override in [plant] (initial state and slope come from the top level).
PLANT_OVERRIDABLE = (
    "m",
    "Ixx",
    "g",
    "b_c",
    "tau_u1",
    "tau_u2",
    "u1_max",
    "u2_max",
    "h_contact",
    "internal_step",
)
_PLANT_FROM_TOP = ("alpha", "Y0", "Z0", "phi0", "vY0", "vZ0", "omega0")
#: Scenario key -> the contract parameters it sets (``plant.<name>`` keys set the parameter of that name).
PARAMETERS_OF_KEY: dict[str, tuple[str, ...]] = {
    "slope_deg": ("alpha", "Z0"),
    "h0_m": ("Z0",),
    "Y0_m": ("Y0", "Z0"),
    "phi0_deg": ("phi0",),
    "vY0_mps": ("vY0",),
    "vZ0_mps": ("vZ0",),
    "omega0_dps": ("omega0",),
    **{f"plant.{name}": (name,) for name in PLANT_OVERRIDABLE},
}

MAX_STEPS = 10_000_000
"""Most control steps (trace rows) one scenario may ask for, ``duration_s / step_s`` (override with
``SLOPELAND_MAX_STEPS``): checked before anything is allocated (10 million rows are ~4 GB of trace)."""
MAX_ID_BYTES = 200
"""Longest scenario id (UTF-8 bytes); ids name files (``traces/<id>.parquet``), which allow 255 bytes."""

_LIMIT_FIELDS: dict[str, float] = {
    "max_abs_phi_deg": 90.0,  # envelope: |phi| beyond this ends the run (end_reason "envelope")
    "max_abs_drift_m": 1000.0,  # envelope: |Y - Y0| beyond this ends the run
    "max_height_m": 1000.0,  # envelope: h above this ends the run (flying away)
}


def _search_dirs_for(controller_dir: str) -> tuple[str, ...]:
    """Where a ``module:Class`` controller is looked for beyond ``sys.path``: the working directory and
    ``controller_dir`` (empty ones left out, each folder once)."""
    return tuple(dict.fromkeys(d for d in (os.getcwd(), controller_dir) if d))


@dataclass(frozen=True)
class Scenario:
    """A validated scenario. ``data`` is the plain-dict form (picklable; what workers receive)."""

    id: str
    setpoint_per_s: float
    slope_deg: float
    h0_m: float
    Y0_m: float
    phi0_deg: float
    vY0_mps: float
    vZ0_mps: float
    omega0_dps: float
    step_s: float
    duration_s: float
    seed: int
    tags: tuple[str, ...]
    description: str
    plant: dict[str, float]
    sensors: dict[str, Any]
    controller_name: str
    controller_settings: dict[str, Any]
    limits: dict[str, float]
    data: dict[str, Any] = field(repr=False, compare=False)
    controller_dir: str = ""
    inputs: dict[str, InputSignal] = field(default_factory=dict)
    """The time-varying plant inputs (``[inputs]``: the disturbances, :mod:`.signals`), by contract name."""
    """Folder searched for a ``module:Class`` controller's module (the loader sets the scenario file's folder)."""

    @property
    def controller_search_dirs(self) -> tuple[str, ...]:
        """Where a ``module:Class`` controller is looked for beyond ``sys.path`` (:func:`_search_dirs_for`)."""
        return _search_dirs_for(self.controller_dir)

    @functools.cached_property
    def disturbance_table(self) -> np.ndarray | None:
        """The disturbance inputs flown over each control step (:func:`.signals.disturbance_table`), None
        when the scenario sets none (made once: the flight and its trace read it)."""
        return disturbance_table(self.inputs, self.step_s, self.n_steps)

    def sensor_schedules(self) -> dict[str, np.ndarray]:
        """The sensor settings the scenario varies over time, per control step (:func:`.signals.sensor_schedules`;
        empty when it varies none)."""
        return sensor_schedules(self.inputs, self.step_s, self.n_steps)

    @property
    def alpha_rad(self) -> float:
        return math.radians(self.slope_deg)

    @property
    def n_steps(self) -> int:
        """Number of control periods in ``duration_s`` (the time limit)."""
        return max(1, math.ceil(self.duration_s / self.step_s - 1e-9))

    def plant_parameters(self) -> dict[str, float]:
        """Every contract parameter (SI) for this scenario: defaults, [plant] overrides, initial state."""
        alpha = self.alpha_rad
        params = dict(PARAMETER_DEFAULTS)
        params.update(self.plant)
        params.update(
            alpha=alpha,
            Y0=self.Y0_m,
            Z0=self.h0_m + self.Y0_m * math.tan(alpha),  # h0 is measured from the terrain below the body centre
            phi0=math.radians(self.phi0_deg),
            vY0=self.vY0_mps,
            vZ0=self.vZ0_mps,
            omega0=math.radians(self.omega0_dps),
        )
        return params

    def explicit_keys(self) -> list[str]:
        """The scenario keys this scenario sets itself (``plant.<name>`` for [plant] overrides), in key order."""
        return [k for k in PARAMETERS_OF_KEY if k in self.data or k.removeprefix("plant.") in self.plant]

    def oracle_summary(self) -> str:
        """One line saying which inputs the controller receives from plant truth (the paper's assumptions)."""
        h_src = self.sensors.get("height_source", "truth")
        a_src = self.sensors.get("slope_source", "truth")
        return f"height source: {h_src}; slope source: {a_src}"


def _validate_plant(fields: Fields, table: dict[str, Any]) -> dict[str, float]:
    """[plant] overrides within the contract's parameter bounds (declared in ``fmus/variables.py``)."""
    for key in table:
        if key in _PLANT_FROM_TOP:
            raise fields.fail(
                key,
                "set the initial state and slope with the top-level keys "
                "(slope_deg, h0_m, Y0_m, phi0_deg, vY0_mps, vZ0_mps, omega0_dps)",
            )
    fields.unknown(table, PLANT_OVERRIDABLE)
    plant = {}
    for key, value in table.items():
        var = BY_NAME[key]
        upper = math.inf if var.gt is not None else None  # "(0, inf)": an open interval, as the FMU refuses 0
        plant[key] = fields.number(key, value, gt=var.gt, ge=var.ge, lt=upper)
    return plant


def _validate_limits(fields: Fields, table: dict[str, Any]) -> dict[str, float]:
    fields.unknown(table, _LIMIT_FIELDS)
    limits = dict(_LIMIT_FIELDS)
    for key, value in table.items():
        limits[key] = fields.number(key, value, gt=0.0, lt=math.inf)
    return limits


def validate_scenario(raw: Mapping[str, Any], source: str = "") -> Scenario:
    """Validate a scenario dict (from TOML or Python) into a :class:`Scenario`; ``source`` names it in errors."""
    from .sensors import check_oracles, validate_sensors

    if not isinstance(raw, Mapping):
        raise ConfigError(f"{source or 'scenario'}: must be a table (got {type(raw).__name__})")
    fields = Fields(source)
    fields.unknown(raw, SCENARIO_FIELDS)
    numbers = {
        key: fields.number(key, raw.get(key, default), gt=lo, lt=hi)
        for key, (default, lo, hi) in _NUMBER_FIELDS.items()
    }
    scenario_id = _scenario_id(fields, raw.get("id", "scenario"))
    _check_steps(fields, numbers["duration_s"], numbers["step_s"])
    seed = fields.integer("seed", raw.get("seed", 0), ge=0)
    tags = fields.strings("tags", raw.get("tags", []))
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise fields.fail("description", "must be a string")
    controller = fields.table("controller", raw.get("controller"))
    name = controller.pop("name", "indi")
    if not isinstance(name, str) or not name:
        raise fields.fail("controller.name", "must be a controller name or 'module:Class'")
    if "setpoint_per_s" in controller:
        raise fields.fail("controller.setpoint_per_s", "set the setpoint at the top level")
    controller_dir = fields.string("controller_dir", raw["controller_dir"]) if "controller_dir" in raw else ""
    _check_controller(source, name, controller, numbers["setpoint_per_s"], _search_dirs_for(controller_dir))
    tables = {key: fields.table(key, raw.get(key)) for key in ("plant", "sensors", "limits", "inputs")}
    data = {
        **{k: v for k, v in raw.items() if k not in ("plant", "sensors", "controller", "limits", "inputs")},
        "id": scenario_id,
        "seed": seed,
        "tags": tags,
        "plant": tables["plant"],
        "sensors": tables["sensors"],
        "controller": {"name": name, **controller},
        "limits": tables["limits"],
        **({"inputs": tables["inputs"]} if tables["inputs"] else {}),
    }
    both = [name for name in SENSOR_SIGNALS if name in tables["sensors"] and name in tables["inputs"]]
    if both:
        raise fields.fail(f"inputs.{both[0]}", f"sensors.{both[0]} is set too: set it in one place")
    sensors = validate_sensors(tables["sensors"], source)
    check_oracles(name, sensors, source)
    return Scenario(
        id=scenario_id,
        **numbers,
        seed=seed,
        tags=tuple(tags),
        description=description,
        plant=_validate_plant(fields.sub("plant."), tables["plant"]),
        sensors=sensors,
        controller_name=name,
        controller_settings=controller,
        limits=_validate_limits(fields.sub("limits."), tables["limits"]),
        data=data,
        controller_dir=controller_dir,
        inputs=validate_inputs(fields.sub("inputs."), tables["inputs"]),
    )


def _scenario_id(fields: Fields, value: Any) -> str:
    """A non-empty id usable as one file name: no '/', '\\', control characters, not only dots, bounded length."""
    sid = fields.string("id", value)
    if (
        any(c in "/\\" or ord(c) < 32 or ord(c) == 127 for c in sid)
        or set(sid) <= {"."}
        or len(sid.encode("utf-8")) > MAX_ID_BYTES
    ):
        raise fields.fail(
            "id",
            f"must be a name without '/', '\\', control characters or only dots, at most {MAX_ID_BYTES} bytes "
            f"(it names the scenario's trace and recording files; got {sid!r})",
        )
    return sid


def _check_steps(fields: Fields, duration_s: float, step_s: float) -> None:
    """``duration_s / step_s`` control steps within :data:`MAX_STEPS` (before any array is allocated)."""
    limit = env_limit("SLOPELAND_MAX_STEPS", MAX_STEPS)
    steps = duration_s / step_s
    if steps > limit:
        raise fields.fail(
            "duration_s",
            f"duration_s / step_s = {duration_s:g} / {step_s:g} = {steps:.4g} control steps, more than the limit "
            f"of {limit} (SLOPELAND_MAX_STEPS); shorten duration_s or lengthen step_s",
        )


def _check_controller(source: str, name: str, settings: dict[str, Any], setpoint_per_s: float,
                      search_dirs: tuple[str, ...]) -> None:  # fmt: skip
    """Configure a built-in controller once, so bad settings are reported with the scenario's file. A user's
    ``module:Class`` is checked as a name only: its code is imported and run in the supervised child that
    flies the scenario, never in this process."""
    from ...controller import check_name, make_controller

    try:
        if ":" in name:
            check_name(name, search_dirs)
        else:
            make_controller(name, {**settings, "setpoint_per_s": setpoint_per_s}, search_dirs)
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}" if source else str(exc)) from None


def load_scenario(path: str | Path) -> Scenario:
    """Load one scenario from a TOML file (top-level keys are the scenario)."""
    path = Path(path)
    raw = with_controller_dir(read_toml(path), path)
    raw.setdefault("id", path.stem)
    return validate_scenario(raw, str(path))


def with_controller_dir(raw: dict[str, Any], path: Path) -> dict[str, Any]:
    """``raw`` with ``controller_dir`` resolved against the folder of ``path``, the file it came from; set to that
    folder when the scenario names a ``module:Class`` controller and no folder."""
    controller = raw.get("controller")
    user_class = isinstance(controller, Mapping) and ":" in str(controller.get("name", ""))
    folder = path.resolve().parent
    given = raw.get("controller_dir")
    if isinstance(given, str) and given:
        return {**raw, "controller_dir": str((folder / given).resolve())}
    return {**raw, "controller_dir": str(folder)} if user_class and given is None else raw


def load_scenario_set(path: str | Path) -> list[Scenario]:
    """Load a scenario set: a TOML file with ``[defaults]`` (optional) and an array of ``[[scenario]]`` tables.

    Each scenario is its defaults deep-merged with its own keys (tables merge key by key). IDs must be unique.
    """
    path = Path(path)
    raw = read_toml(path)
    fields = Fields(str(path))
    fields.unknown(raw, ("defaults", "scenario"))
    defaults = fields.table("defaults", raw.get("defaults"))
    entries = raw.get("scenario", [])
    if not isinstance(entries, list) or not entries:
        raise ConfigError(f"{path}: needs at least one [[scenario]] table")
    scenarios: list[Scenario] = []
    seen: set[str] = set()
    for i, entry in enumerate(entries):
        if not isinstance(entry, Mapping):
            raise ConfigError(f"{path} [[scenario]] #{i + 1}: must be a table (got {type(entry).__name__})")
        merged = with_controller_dir(merge_tables(defaults, entry), path)
        sid = merged.get("id")
        where = f"{path} [[scenario]] #{i + 1}" + (f" ({sid})" if isinstance(sid, str) else "")
        if sid is None:
            raise ConfigError(f"{where}: id is required in a scenario set")
        if sid in seen:
            raise ConfigError(f"{where}: duplicate scenario id {sid!r}")
        seen.add(sid)
        scenarios.append(validate_scenario(merged, where))
    return scenarios


def merge_tables(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep-merge two plain-data tables (override wins; nested tables merge key by key)."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge_tables(out[key], value)
        else:
            out[key] = value
    return out
