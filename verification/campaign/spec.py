"""Monte Carlo campaign specs as data: a base scenario, dispersions per field, a sample count and a seed.

A spec is a TOML file (format: docs/campaigns.md)::

    [campaign]
    name = "dispersed"        # scenario ids are "<name>-<k:05d>"
    samples = 1000            # scenarios per grid point (total = samples x grid points)
    seed = 20261201
    time_limit_s = 60.0       # wall-clock limit per scenario (a hung FMU is killed after it)

    [base]                    # one scenario, exactly as in a scenario file
    setpoint_per_s = -0.2
    controller = { name = "indi" }

    [[dispersion]]
    field = "plant.m"         # top-level key, or plant. / sensors. / controller. / limits. + key,
                              #   or an input signal's control point: "inputs.F_dist_Y.values[2]"
    kind = "normal"           # uniform (low, high) | normal (mean, std, [min, max]) | choice (values, [weights])
    mean = 1.0                #   | grid (values)
    std = 0.1
    apply = "factor"          # "value" (default): the draw is the value; "factor": nominal value x draw
    also = []                 # more fields that receive the same final value (e.g. "controller.m_kg")

Determinism: the draw of dispersion ``field`` for scenario k comes from
``numpy.random.default_rng(SeedSequence([seed, k, crc32(field)]))``, and the sensor-layer seed of scenario k
from ``SeedSequence([seed, k, crc32("seed")])``: scenario k is the same on every machine, whichever executor
runs it, in whatever order, and whatever the sample count (a larger campaign extends a smaller one). Grid fields
form a Cartesian product (``itertools.product`` order, last field fastest); scenario k sits on grid point
``k % G`` (G grid points), so every block of G consecutive indices covers the grid once.

A dispersed plant parameter changes the plant only: the controller keeps its own nominal model (its
``controller`` settings) unless the dispersion names controller fields in ``also``.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import re
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from slopeland.errors import ConfigError

from ..cosim.scenario import (
    PLANT_OVERRIDABLE,
    SCENARIO_FIELDS,
    Scenario,
    validate_scenario,
    with_controller_dir,
)
from ..cosim.signals import SIGNALS
from ..monitors.requirements import BUILTIN
from ..options import OPTIMIZERS, STOP_RULES
from ..validation import Fields, env_limit, is_number, read_toml

__all__ = ["CampaignSpec", "Dispersion", "builtin_campaigns_dir", "load_campaign", "resolve_spec_path", "seed_value"]

KINDS = {
    "uniform": (("low", "high"), ()),
    "normal": (("mean", "std"), ("min", "max")),
    "choice": (("values",), ("weights",)),
    "grid": (("values",), ()),
}
"""kind -> (required keys, optional keys)."""
_COMMON_KEYS = ("field", "kind", "apply", "also")
_TABLES = ("plant", "sensors", "controller", "limits")
_NOT_DISPERSIBLE = ("id", "description", "seed", "tags", "controller_dir", "inputs", *_TABLES)
_CAMPAIGN_KEYS = ("name", "description", "samples", "seed", "time_limit_s", "requirements")
_OUTPUT_KEYS = ("keep_worst", "keep_failures", "recordings")
_FALSIFY_KEYS = ("requirements", "budget", "optimizer", "stop", "seed", "noise_seed", "runs")
_NAME = re.compile(r"[A-Za-z0-9._-]+")
INPUT_POINT = re.compile(rf"inputs\.(?P<signal>{'|'.join(SIGNALS)})\.values\[(?P<index>[0-9]{{1,4}})\]")
"""A dispersed control point of an input signal (:mod:`~..cosim.signals`): ``inputs.F_dist_Y.values[2]``."""
DRAWS_KEPT = 65_536
"""Most scenarios whose draws a campaign spec keeps (about 1 kB each): a larger campaign draws its reports'
scenarios again."""
MAX_SCENARIOS = 10_000_000
"""Most scenarios one campaign may hold, samples x grid points (override with ``SLOPELAND_MAX_SCENARIOS``):
checked before the index lists of the sweep are built."""


def _seed_of(*entropy: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(e) for e in entropy])


def _field_key(field: str) -> int:
    return zlib.crc32(field.encode("utf-8"))


@dataclass(frozen=True)
class Dispersion:
    """One dispersed field: how its value for scenario k is drawn (or, for a grid, chosen)."""

    field: str
    kind: str
    params: Mapping[str, Any]
    apply: str = "value"
    also: tuple[str, ...] = ()

    def draw(self, seed: int, k: int) -> Any:
        """The raw draw for scenario ``k`` (before ``apply``); grid dispersions are chosen by the spec, not here."""
        rng = np.random.default_rng(_seed_of(seed, k, _field_key(self.field)))
        p = self.params
        if self.kind == "uniform":
            return float(rng.uniform(p["low"], p["high"]))
        if self.kind == "normal":
            value = float(rng.normal(p["mean"], p["std"]))
            lo, hi = p.get("min", -math.inf), p.get("max", math.inf)
            return min(max(value, lo), hi)
        if self.kind == "choice":
            values = p["values"]
            weights = p.get("weights")
            probs = None if weights is None else np.asarray(weights, dtype=float) / float(sum(weights))
            return values[int(rng.choice(len(values), p=probs))]
        raise AssertionError(f"draw() is not defined for kind {self.kind!r}")


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign: scenario k is :meth:`scenario_data` (k), a pure function of the spec and k."""

    name: str
    description: str
    source: str
    base: Mapping[str, Any]
    dispersions: tuple[Dispersion, ...]
    samples: int
    seed: int
    time_limit_s: float
    requirements: str | None
    keep_worst: int
    keep_failures: int
    recordings: bool
    nominals: Mapping[str, float]
    """Nominal (base) value of every ``apply = "factor"`` field."""
    falsify: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    """The optional ``[falsify]`` table, validated (``slopeland falsify`` defaults; campaigns ignore it, and it is
    not part of :meth:`identity`)."""
    _draws: dict[int, tuple[dict[str, Any], int]] = dataclasses.field(
        default_factory=dict, init=False, compare=False, repr=False
    )
    """Scenario k's raw draws and sensor seed, once drawn (a sweep draws every k, its reports again): at most
    :data:`DRAWS_KEPT` indices, then forgotten."""

    @property
    def grid(self) -> tuple[Dispersion, ...]:
        return tuple(d for d in self.dispersions if d.kind == "grid")

    @property
    def grid_points(self) -> int:
        """Number of grid points G (1 without grid dispersions)."""
        return math.prod(len(d.params["values"]) for d in self.grid)

    @property
    def total(self) -> int:
        """Number of scenarios: samples x grid points."""
        return self.samples * self.grid_points

    def scenario_id(self, k: int) -> str:
        return f"{self.name}-{k:05d}"

    def values(self, k: int) -> dict[str, Any]:
        """The final value of every dispersed field (and its ``also`` fields) in scenario ``k``."""
        return self.final_values(self.raw_values(k))

    def raw_values(self, k: int) -> dict[str, Any]:
        """The raw draw (or grid value) of every dispersion in scenario ``k``, by field, before ``apply``."""
        return dict(self._drawn(k)[0])

    def _drawn(self, k: int) -> tuple[dict[str, Any], int]:
        """Scenario ``k``'s raw draws and sensor seed, drawn once (each is eleven seeded generators for the
        dispersed campaign: 0.45 ms; its 1,000 scenarios' reports re-drew them all after the sweep)."""
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise ConfigError(f"{self.source}: scenario index must be an integer >= 0 (got {k!r})")
        drawn = self._draws.get(k)
        if drawn is None:
            if len(self._draws) >= DRAWS_KEPT:
                self._draws.clear()
            drawn = self._draws[k] = (self._draw(k), self._sensor_seed(k))
        return drawn

    def _draw(self, k: int) -> dict[str, Any]:
        grid = self.grid
        point: dict[str, Any] = {}
        if grid:
            combos = itertools.product(*(d.params["values"] for d in grid))
            chosen = next(itertools.islice(combos, k % self.grid_points, None))
            point = {d.field: v for d, v in zip(grid, chosen, strict=True)}
        return {d.field: point[d.field] if d.kind == "grid" else d.draw(self.seed, k) for d in self.dispersions}

    def final_values(self, raws: Mapping[str, Any]) -> dict[str, Any]:
        """The final field values for raw draws by dispersion field (``apply = "factor"`` scaled by the nominal
        value, each value also written to the dispersion's ``also`` fields); fields not in ``raws`` are left out."""
        out: dict[str, Any] = {}
        for d in self.dispersions:
            if d.field not in raws:
                continue
            raw = raws[d.field]
            value = raw * self.nominals[d.field] if d.apply == "factor" else raw
            for target in (d.field, *d.also):
                out[target] = value
        return out

    def scenario_with(self, raws: Mapping[str, Any], scenario_id: str, seed: int, description: str) -> dict[str, Any]:
        """A scenario as plain data: the base with the final values of these raw draws set (see
        :meth:`final_values`), and the given id, sensor seed and description; not yet validated."""
        data = copy.deepcopy(dict(self.base))
        for field, value in self.final_values(raws).items():
            _set_field(data, field, value)
        data["id"] = scenario_id
        data["seed"] = int(seed)
        data["description"] = description
        return data

    @property
    def dispersed_signals(self) -> tuple[str, ...]:
        """The input signals whose control points the spec disperses (the plant must have the disturbance ones)."""
        points = (INPUT_POINT.fullmatch(f) for d in self.dispersions for f in (d.field, *d.also))
        return tuple(dict.fromkeys(p["signal"] for p in points if p is not None))

    def sensor_seed(self, k: int) -> int:
        """Seed of scenario k's sensor layer."""
        return self._drawn(k)[1]

    def _sensor_seed(self, k: int) -> int:
        return int(_seed_of(self.seed, k, _field_key("seed")).generate_state(1, dtype=np.uint32)[0])

    def scenario_data(self, k: int) -> dict[str, Any]:
        """Scenario k as plain data (the base with the dispersed values set), not yet validated."""
        raws, seed = self._drawn(k)
        return self.scenario_with(raws, self.scenario_id(k), seed, f"campaign {self.name}, scenario {k}")

    def scenario(self, k: int) -> Scenario:
        """Scenario k, validated (raises ConfigError naming the campaign and index)."""
        return validate_scenario(self.scenario_data(k), f"{self.source} [scenario {k}]")

    def identity(self) -> str:
        """SHA-256 of everything that decides scenario k (base, dispersions, seed, name; not ``samples``)."""
        doc = {
            "name": self.name,
            "seed": self.seed,
            "base": self.base,
            "dispersions": [
                {"field": d.field, "kind": d.kind, "params": dict(d.params), "apply": d.apply, "also": list(d.also)}
                for d in self.dispersions
            ],
        }
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode("utf-8")).hexdigest()


def builtin_campaigns_dir() -> Path:
    """The folder of the built-in campaign specs (``requirements/campaigns``)."""
    import slopeland.requirements

    return Path(slopeland.requirements.__file__).resolve().parent / "campaigns"


def resolve_spec_path(spec: str | Path) -> Path:
    """``spec`` as a file path, or the name of a built-in campaign (``dispersed``)."""
    path = Path(spec)
    if path.exists():
        return path
    builtin = builtin_campaigns_dir() / f"{spec}.toml"
    if path.suffix == "" and builtin.exists():
        return builtin
    names = ", ".join(sorted(p.stem for p in builtin_campaigns_dir().glob("*.toml")))
    raise ConfigError(f"{spec}: campaign spec not found (a TOML file, or a built-in campaign: {names})")


def load_campaign(path: str | Path) -> CampaignSpec:
    """Load and validate a campaign spec (errors name the file and key)."""
    path = resolve_spec_path(path)
    src = str(path)
    raw = read_toml(path)
    fields = Fields(src)
    fields.unknown(raw, ("campaign", "output", "base", "dispersion", "falsify"), sort_allowed=False)
    camp = fields.table("campaign", raw.get("campaign", {}))
    fields.sub("campaign.").unknown(camp, _CAMPAIGN_KEYS, sort_allowed=False)
    output = fields.table("output", raw.get("output", {}))
    fields.sub("output.").unknown(output, _OUTPUT_KEYS, sort_allowed=False)
    base = with_controller_dir(fields.table("base", raw.get("base", {})), path)
    for key in ("id", "seed"):
        if key in base:
            raise fields.fail(f"base.{key}", "set by the campaign per scenario (use campaign.seed)")
    dispersions = _dispersions(src, raw.get("dispersion", []))
    base_scenario = validate_scenario(base, f"{src} [base]")
    _check_input_points(src, base_scenario, dispersions)
    spec = CampaignSpec(
        source=src,
        base=base,
        dispersions=dispersions,
        nominals=_nominals(src, base_scenario, dispersions),
        **_campaign_settings(fields.sub("campaign."), camp, path),
        **_output_settings(fields.sub("output."), output),
        falsify=_falsify_settings(fields, raw.get("falsify", {}), path),
    )
    _check_total(spec)
    _check_ranges(spec)
    spec.scenario(0)  # field paths and value types are checked on a real draw
    return spec


NORMAL_REACH_STD = 6.0
"""An unclipped normal dispersion (no ``min``/``max``) is checked against the scenario bounds at mean +- 6 std:
a draw beyond has a probability of 2e-9 (and is then an errored landing, as any invalid draw)."""


def _extremes(d: Dispersion) -> tuple[tuple[str, Any], ...]:
    """The raw values that bound what ``d`` can draw, each with its name in the messages."""
    p = d.params
    if d.kind == "uniform":
        return (("low", p["low"]), ("high", p["high"]))
    if d.kind == "normal":
        reach = NORMAL_REACH_STD * p["std"]
        return (("min", p["min"]) if "min" in p else ("mean - 6 std", p["mean"] - reach),
                ("max", p["max"]) if "max" in p else ("mean + 6 std", p["mean"] + reach))  # fmt: skip
    return tuple((f"values[{j}]", v) for j, v in enumerate(p["values"]))


def _check_ranges(spec: CampaignSpec) -> None:
    """Every dispersion over its whole range against the scenario bounds, at load: the base scenario with the
    dispersion at each end of its range (every value of a choice or grid) must validate, so a range that reaches
    past a bound (a slope uniform over 0-120 deg) is refused before anything flies, not landing by landing.
    Each dimension is checked with the others at their base values."""
    for i, d in enumerate(spec.dispersions):
        for label, raw in _extremes(d):
            value = spec.final_values({d.field: raw})[d.field]
            where = f"{spec.source}: dispersion #{i + 1} ({d.field}) at its {label} ({value!r})"
            validate_scenario(spec.scenario_with({d.field: raw}, spec.scenario_id(0), 0, where), where)


def _check_total(spec: CampaignSpec) -> None:
    """samples x grid points within :data:`MAX_SCENARIOS`."""
    limit = env_limit("SLOPELAND_MAX_SCENARIOS", MAX_SCENARIOS)
    if spec.total > limit:
        raise ConfigError(
            f"{spec.source}: samples x grid points = {spec.samples} x {spec.grid_points} = {spec.total} "
            f"scenarios, more than the limit of {limit} (SLOPELAND_MAX_SCENARIOS)"
        )


def _campaign_settings(fields: Fields, camp: Mapping[str, Any], path: Path) -> dict[str, Any]:
    """The [campaign] table: name, description, samples, seed, time limit, requirement path."""
    name = camp.get("name", path.stem)
    if not isinstance(name, str) or not _NAME.fullmatch(name) or set(name) <= {"."}:
        raise fields.fail("name", f"must be a non-empty string of [A-Za-z0-9._-], not only dots (got {name!r})")
    description = camp.get("description", "")
    if not isinstance(description, str):
        raise fields.fail("description", "must be a string")
    requirements = camp.get("requirements")
    if requirements is not None:
        if not isinstance(requirements, str):
            raise fields.fail("requirements", "must be a path (string)")
        requirements = str((path.parent / requirements).resolve())
    return {
        "name": name,
        "description": description,
        "samples": fields.integer("samples", camp.get("samples", 100), ge=1),
        "seed": fields.integer("seed", camp.get("seed", 0), ge=0),
        "time_limit_s": fields.number("time_limit_s", camp.get("time_limit_s", 120.0), gt=0.0),
        "requirements": requirements,
    }


def _output_settings(fields: Fields, output: Mapping[str, Any]) -> dict[str, Any]:
    """The [output] table: what the re-simulation keeps."""
    return {
        "keep_worst": fields.integer("keep_worst", output.get("keep_worst", 3), ge=0),
        "keep_failures": fields.integer("keep_failures", output.get("keep_failures", 20), ge=0),
        "recordings": fields.boolean("recordings", output.get("recordings", True)),
    }


def _falsify_settings(fields: Fields, table: Any, path: Path) -> dict[str, Any]:
    """The optional [falsify] table (defaults of ``slopeland falsify``); only the keys given are returned.

    ``requirements`` is a path or a list of paths (relative to the spec file) or ``"builtin"``.
    """
    table = fields.table("falsify", table)
    fields = fields.sub("falsify.")
    fields.unknown(table, _FALSIFY_KEYS, sort_allowed=False)
    out: dict[str, Any] = {}
    if "requirements" in table:
        value = table["requirements"]
        sources = [value] if isinstance(value, str) else fields.strings("requirements", value)
        if not sources or not all(s.strip() for s in sources):
            raise fields.fail("requirements", f"must be a path, 'builtin' or a non-empty list of them (got {value!r})")
        out["requirements"] = [s if s == BUILTIN else str((path.parent / s).resolve()) for s in sources]
    for key in ("budget", "runs"):
        if key in table:
            out[key] = fields.integer(key, table[key], ge=1)
    for key, choices in (("optimizer", OPTIMIZERS), ("stop", STOP_RULES)):
        if key in table:
            out[key] = fields.choice(key, table[key], choices)
    for key in ("seed", "noise_seed"):
        if key in table:
            out[key] = seed_value(fields, key, table[key])
    return out


def seed_value(fields: Fields, key: str, value: Any) -> int:
    """A seed: an integer in [0, 2**32)."""
    seed = fields.integer(key, value, ge=0)
    if seed >= 2**32:
        raise fields.fail(key, f"must be below 2**32 = 4294967296 (got {seed})")
    return seed


def _dispersions(src: str, entries: Any) -> tuple[Dispersion, ...]:
    """The [[dispersion]] array, each validated; no field dispersed twice."""
    if not isinstance(entries, list) or not all(isinstance(e, Mapping) for e in entries):
        raise ConfigError(f"{src}: dispersion: must be an array of tables ([[dispersion]])")
    dispersions = tuple(_dispersion(src, i, e) for i, e in enumerate(entries))
    seen: set[str] = set()
    for i, d in enumerate(dispersions):
        for target in (d.field, *d.also):
            if target in seen:
                raise ConfigError(f"{src}: dispersion #{i + 1}: field {target!r} is dispersed twice")
            seen.add(target)
    return dispersions


def _nominals(src: str, base: Scenario, dispersions: tuple[Dispersion, ...]) -> dict[str, float]:
    """The base value of every ``apply = "factor"`` field."""
    nominals: dict[str, float] = {}
    for i, d in enumerate(dispersions):
        if d.apply == "factor":
            try:
                nominals[d.field] = _nominal(base, d.field)
            except ConfigError as exc:
                raise ConfigError(f"{src}: dispersion #{i + 1}: {d.field}: {exc}") from None
    return nominals


def with_samples(spec: CampaignSpec, samples: int) -> CampaignSpec:
    """The same campaign with another sample count (scenario k is unchanged)."""
    from dataclasses import replace

    spec = replace(spec, samples=Fields().integer("--samples", samples, ge=1))
    _check_total(spec)
    return spec


# ----------------------------------------------------------------------------------------------- helpers
def _check_input_points(src: str, base: Scenario, dispersions: tuple[Dispersion, ...]) -> None:
    """Every ``inputs.<signal>.values[i]`` field names a control point the base scenario's signal has."""
    for i, d in enumerate(dispersions):
        for target in (d.field, *d.also):
            point = INPUT_POINT.fullmatch(target)
            if point is None:
                continue
            signal, index = base.inputs.get(point["signal"]), int(point["index"])
            if signal is None or index >= len(signal.values):
                has = "no such signal" if signal is None else f"{len(signal.values)} control points"
                raise ConfigError(f"{src}: dispersion #{i + 1}: field {target!r}: the base scenario's "
                                  f"[inputs.{point['signal']}] has {has} (give it times_s and values)")  # fmt: skip


def _nominal(scenario: Scenario, field: str) -> float:
    table, _, key = field.partition(".")
    if (point := INPUT_POINT.fullmatch(field)) is not None:
        value = scenario.inputs[point["signal"]].values[int(point["index"])]
    elif not key:
        value = getattr(scenario, field)
    elif table == "plant":
        if key not in PLANT_OVERRIDABLE:
            raise ConfigError(f"plant.{key}: unknown key (allowed: {', '.join(PLANT_OVERRIDABLE)})")
        value = scenario.plant_parameters().get(key)
    elif table == "sensors":
        value = scenario.sensors.get(key)
    elif table == "limits":
        value = scenario.limits.get(key)
    elif ":" in scenario.controller_name:  # a user's class is never made in this process: its own value only
        value = scenario.controller_settings.get(key)
    else:
        from ..cosim.runner import controller_for

        value = getattr(getattr(controller_for(scenario), "config", None), key, None)
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ConfigError('no numeric nominal value to scale (apply = "factor")')
    return float(value)


def _set_field(data: dict[str, Any], field: str, value: Any) -> None:
    table, _, key = field.partition(".")
    if (point := INPUT_POINT.fullmatch(field)) is not None:  # (a deep copy of the base: its lists are its own)
        data["inputs"][point["signal"]]["values"][int(point["index"])] = value
    elif key:
        data[table] = {**data.get(table, {}), key: value}
    else:
        data[field] = value


def _check_field(where: str, field: Any) -> str:
    if not isinstance(field, str) or not field:
        raise ConfigError(f"{where}: field: must be a string such as 'slope_deg' or 'plant.m' (got {field!r})")
    table, dot, key = field.partition(".")
    if table == "inputs":
        if INPUT_POINT.fullmatch(field) is None:
            raise ConfigError(f"{where}: field {field!r}: an input signal's control point is "
                              f"'inputs.<signal>.values[<i>]' with a signal of {', '.join(SIGNALS)}")  # fmt: skip
        return field
    if dot:
        if table not in _TABLES or not key or "." in key:
            raise ConfigError(f"{where}: field {field!r}: tables are {', '.join(_TABLES)} (e.g. 'plant.m'), "
                              "or inputs.<signal>.values[<i>]")  # fmt: skip
        return field
    allowed = [f for f in SCENARIO_FIELDS if f not in _NOT_DISPERSIBLE]
    if field not in allowed:
        raise ConfigError(f"{where}: field {field!r}: not a dispersible scenario key (allowed: {', '.join(allowed)})")
    return field


def _dispersion(src: str, i: int, entry: Mapping[str, Any]) -> Dispersion:
    where = f"{src}: dispersion #{i + 1}"
    field = _check_field(where, entry.get("field"))
    fields = Fields(f"{where} ({field})")
    kind = fields.choice("kind", entry.get("kind"), KINDS)
    required, optional = KINDS[kind]
    fields.unknown(entry, (*_COMMON_KEYS, *required, *optional), sort_allowed=False)
    for key in required:
        if key not in entry:
            raise fields.fail(key, f"required for kind {kind!r}")
    apply = fields.choice("apply", entry.get("apply", "value"), ("value", "factor"))
    also = entry.get("also", [])
    if not isinstance(also, list):
        raise fields.fail("also", "must be a list of fields")
    also = tuple(_check_field(f"{fields.where}: also", a) for a in also)
    params = {
        key: entry[key] if key in ("values", "weights") else fields.number(key, entry[key])
        for key in (*required, *optional)
        if key in entry
    }
    _check_params(fields, kind, params)
    if apply == "factor" and kind in ("choice", "grid") and not all(is_number(v) for v in params["values"]):
        raise ConfigError(f'{fields.where}: apply = "factor" needs numeric values')
    return Dispersion(field, kind, params, apply, also)


def _check_params(fields: Fields, kind: str, params: Mapping[str, Any]) -> None:
    """Consistency of one dispersion's parameters (ranges, value lists, weights)."""
    where = fields.where
    if kind == "uniform" and not params["low"] <= params["high"]:
        raise ConfigError(f"{where}: need low <= high (got {params['low']:g} > {params['high']:g})")
    if kind == "normal":
        fields.number("std", params["std"], ge=0.0)
        if params.get("min", -math.inf) > params.get("max", math.inf):
            raise ConfigError(f"{where}: need min <= max")
    if kind in ("choice", "grid"):
        values = params["values"]
        if not isinstance(values, list) or not values:
            raise fields.fail("values", "must be a non-empty list")
        if any(isinstance(v, Mapping | list) for v in values):
            raise fields.fail("values", "must be numbers or strings")
        weights = params.get("weights")
        if weights is not None and (
            not isinstance(weights, list)
            or len(weights) != len(values)
            or any(not is_number(w) or not w >= 0 for w in weights)
            or not sum(weights) > 0
        ):
            raise fields.fail("weights", f"must be {len(values)} numbers >= 0 with a positive sum")
