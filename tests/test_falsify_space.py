"""Falsification building blocks against closed forms: search space mapping, objective order, [falsify] table."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pytest

from slopeland.errors import ConfigError
from slopeland.verification.campaign.spec import load_campaign
from slopeland.verification.falsify.noise import noise_seeds
from slopeland.verification.falsify.objective import ERRORED_FIRST, FLOOR, Target, errored_score, scale_of, score
from slopeland.verification.falsify.optimisers import SearchOver, optimise, staliro_missing
from slopeland.verification.falsify.runs import point_budgets
from slopeland.verification.falsify.space import search_space
from slopeland.verification.monitors.ranking import worst_first_key
from slopeland.verification.monitors.requirements import load_requirements

SPEC = """
[campaign]
name = "space"
seed = 5

[base]
h0_m = 5.0
tags = ["indi"]
plant = { m = 0.8 }

[[dispersion]]
field = "slope_deg"
kind = "uniform"
low = 2.0
high = 12.0

[[dispersion]]
field = "plant.m"
kind = "normal"
apply = "factor"
mean = 1.0
std = 0.1
also = ["controller.m_kg"]

[[dispersion]]
field = "plant.Ixx"
kind = "normal"
mean = 0.01
std = 0.004
min = 0.008
max = 0.02

[[dispersion]]
field = "h0_m"
kind = "normal"
mean = 6.0
std = 1.0
min = 4.0

[[dispersion]]
field = "sensors.camera_delay_s"
kind = "choice"
values = [0.067, 0.0, 0.033, 0.0]

[[dispersion]]
field = "controller.name"
kind = "choice"
values = ["indi", "pid"]

[[dispersion]]
field = "setpoint_per_s"
kind = "grid"
values = [-0.1, -0.2, -0.3]

[[dispersion]]
field = "phi0_deg"
kind = "uniform"
low = 1.5
high = 1.5
"""


def write(folder: Path, text: str, name: str = "spec.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture
def space(tmp_path):
    return search_space(load_campaign(write(tmp_path, SPEC)))


def test_dimensions_follow_the_documented_rules(space):
    dims = {d.field: d for d in space.dimensions}
    assert list(dims) == ["slope_deg", "plant.m", "plant.Ixx", "h0_m", "sensors.camera_delay_s"]
    assert (dims["slope_deg"].low, dims["slope_deg"].high) == (2.0, 12.0)
    assert (dims["plant.m"].low, dims["plant.m"].high) == pytest.approx((0.7, 1.3))  # factor space, mean +- 3 std
    assert (dims["plant.Ixx"].low, dims["plant.Ixx"].high) == (0.008, 0.02)  # clipped on both sides
    assert (dims["h0_m"].low, dims["h0_m"].high) == (4.0, 9.0)  # one-sided clip meets mean + 3 std
    assert dims["sensors.camera_delay_s"].values == (0.0, 0.033, 0.067)  # ordered, distinct
    assert space.fixed == {"phi0_deg": 1.5}
    assert space.enumerated == (("controller.name", ("indi", "pid")), ("setpoint_per_s", (-0.1, -0.2, -0.3)))
    assert len(space.points) == 6 and space.points[1] == {"controller.name": "indi", "setpoint_per_s": -0.2}


def test_unit_box_maps_to_values_and_scenarios(space):
    u = [0.25, 0.5, 1.0, 0.0, 0.5]
    values = space.values(u, space.points[5])
    assert values["slope_deg"] == 2.0 + 0.25 * 10.0
    assert values["plant.m"] == pytest.approx(1.0 * 0.8)  # the factor times the base's plant.m
    assert values["controller.m_kg"] == values["plant.m"]  # also follows
    assert values["plant.Ixx"] == 0.02 and values["h0_m"] == 4.0
    assert values["sensors.camera_delay_s"] == 0.033  # floor(0.5 * 3) = 1
    assert values["phi0_deg"] == 1.5 and values["setpoint_per_s"] == -0.3 and values["controller.name"] == "pid"
    for u_delay, expected in ((0.0, 0.0), (0.3333, 0.0), (0.34, 0.033), (0.999, 0.067), (1.0, 0.067), (1.5, 0.067)):
        assert space.dimensions[4].raw(u_delay) == expected
    data = space.scenario(u, space.points[0], "cand-1", 77)
    assert (data["id"], data["seed"], data["plant"]["m"], data["controller"]["name"]) == ("cand-1", 77, 0.8, "indi")
    assert data["tags"] == ["indi"] and data["phi0_deg"] == 1.5


def test_a_space_without_positive_width_is_refused(tmp_path):
    text = SPEC.split("[[dispersion]]")[0] + textwrap.dedent("""
        [[dispersion]]
        field = "slope_deg"
        kind = "uniform"
        low = 3.0
        high = 3.0

        [[dispersion]]
        field = "setpoint_per_s"
        kind = "grid"
        values = [-0.1, -0.2]
        """)
    with pytest.raises(ConfigError, match=r"no dispersion with a positive width .*slope_deg = 3\.0"):
        search_space(load_campaign(write(tmp_path, text)))


def test_objective_orders_as_the_shared_worst_first_rule():
    rng = np.random.default_rng(3)
    items = []
    for i in range(400):
        kind = rng.integers(4)
        margin = None if kind == 0 else float(rng.normal(0, 10 ** rng.uniform(-3, 5)))
        end = None if kind == 0 and rng.uniform() < 0.2 else float(rng.uniform(0, 60))
        items.append((margin, end, i))
    items += [(None, 0.0, 400), (None, 1e9, 401), (-1e5, 3.0, 402), (math.nan, 2.0, 403)]
    by_key = sorted(items, key=lambda it: worst_first_key(*it))
    by_score = sorted(items, key=lambda it: (score(it[0], it[1]), it[2]))
    assert by_score == by_key
    assert score(-1e300, 1.0) == FLOOR > score(None, 1e9) > score(None, 1.0) > score(None, 0.0) > score(None, None)
    assert score(0.25, None) == 0.25


def test_errored_scores_the_worst_seen_so_far_and_never_falsifies():
    assert errored_score([]) == ERRORED_FIRST
    assert errored_score([-3.0, 2.5, FLOOR - 1]) == 2.5
    target = Target("R-A-1", ("R-A-1",), (1.0,))
    record = {"error": "worker crashed (signal 11, SIGSEGV)", "events": None, "verdicts": []}
    assert target.score(record) is None and not target.falsified(record)


def test_combined_divides_by_the_scale(tmp_path):
    reqs = write(tmp_path, """
        [T-M-001]
        title = "t"
        text = "t"
        rationale = "r"
        severity = "must"
        applies_to = ["all"]
        unit = "m/s"
        metric = "vz_touchdown"
        op = "abs<="
        threshold = -0.5

        [T-F-001]
        title = "t"
        text = "t"
        rationale = "r"
        severity = "must"
        applies_to = ["all"]
        unit = "N"
        formula = "always (u1 <= 8)"
        scale = 4.0

        [T-F-002]
        title = "t"
        text = "t"
        rationale = "r"
        severity = "must"
        applies_to = ["all"]
        unit = "N"
        formula = "always (u1 <= 8)"

        [T-D-001]
        title = "t"
        text = "t"
        rationale = "r"
        severity = "must"
        applies_to = ["all"]
        unit = "N"
        condition = "u1 <= 8"
        max_violation_s = 0.25
        """, "reqs.toml")  # fmt: skip
    metric, scaled, unscaled, duration = load_requirements(reqs)
    assert (scale_of(metric), scale_of(scaled)) == (0.5, 4.0)
    for unscaled_check in (unscaled, duration):  # a duration margin is a robustness [N], not its time allowance
        with pytest.raises(ConfigError, match=r"T-[FD]-00[12]\]: --combined needs a margin scale"):
            scale_of(unscaled_check)
    target = Target.combined([metric, scaled])
    record = {"error": None, "events": {"end": 9.0}, "verdicts": [
        {"requirement_id": "T-M-001", "margin": 0.1, "passed": True},
        {"requirement_id": "T-F-001", "margin": -2.0, "passed": False}]}  # fmt: skip
    assert target.score(record) == -0.5 and target.falsified(record)
    assert not target.falsified(record, "T-M-001")


def test_falsify_table_is_validated_ignored_by_campaigns_and_not_in_the_identity(tmp_path):
    plain = load_campaign(write(tmp_path, SPEC, "a.toml"))
    table = '\n[falsify]\nrequirements = ["reqs", "builtin"]\nbudget = 50\noptimizer = "de"\nstop = "budget"\n'
    table += "seed = 4\n"
    with_table = load_campaign(write(tmp_path, SPEC + table, "b.toml"))
    assert with_table.falsify == {"requirements": [str(tmp_path / "reqs"), "builtin"], "budget": 50,
                                  "optimizer": "de", "stop": "budget", "seed": 4}  # fmt: skip
    assert plain.falsify == {}
    assert with_table.identity() == plain.identity()
    assert with_table.scenario_data(3) == plain.scenario_data(3)
    for bad, message in (("budget = 0", r"falsify\.budget: must be an integer >= 1"),
                         ('budget = "ten"', r"falsify\.budget: must be an integer"),
                         ('optimizer = "nelder"', r"falsify\.optimizer: must be one of portfolio, cma, de, "
                                                   "nelder-mead, tpe, random"),
                         ("colour = 1", r"falsify\.colour: unknown key")):  # fmt: skip
        with pytest.raises(ConfigError, match=message):
            load_campaign(write(tmp_path, SPEC + f"\n[falsify]\n{bad}\n", "bad.toml"))


def test_point_budgets_split_evenly():
    assert point_budgets(10, 3) == [4, 3, 3]
    assert sum(point_budgets(301, 7)) == 301 and max(point_budgets(301, 7)) - min(point_budgets(301, 7)) <= 1


def test_noise_recheck_seeds_are_distinct_and_other_than_the_search_seed():
    seeds = noise_seeds(1234)
    assert len(seeds) == len(set(seeds)) == 20 and 1234 not in seeds
    assert seeds == noise_seeds(1234)


@pytest.mark.parametrize("name", ["portfolio", "cma", "de", "nelder-mead", "tpe", "random"])
def test_each_optimiser_minimises_a_bowl_on_the_unit_box(name):
    """A quadratic bowl centred at 0.73: every method stays inside the box, the guided ones get close."""
    seen: list[np.ndarray] = []

    def evaluate(X):
        if sum(len(x) for x in seen) >= 600:
            raise SearchOver
        seen.append(X)
        return [float(np.sum((x - 0.73) ** 2)) for x in X]

    optimise(name, evaluate, 3, seed=1)
    X = np.concatenate(seen)
    assert X.min() >= 0.0 and X.max() <= 1.0
    best = float(np.min(np.sum((X - 0.73) ** 2, axis=1)))
    assert best < {"portfolio": 1e-4, "cma": 1e-6, "de": 1e-3, "nelder-mead": 1e-6, "tpe": 0.01, "random": 0.05}[name]


def _generations(name: str, objective, d: int, seed: int, budget: int) -> list[np.ndarray]:
    """The generations optimiser ``name`` asks for on ``objective`` (one value per row) within ``budget``
    candidates, or until a candidate's objective is below 0."""
    seen: list[np.ndarray] = []

    def evaluate(X):
        if sum(len(x) for x in seen) >= budget:
            raise SearchOver
        seen.append(np.array(X))
        values = [float(objective(x)) for x in X]
        if min(values) < 0:
            raise SearchOver
        return values

    optimise(name, evaluate, d, seed=seed)
    return seen


def _to_falsify(name: str, objective, d: int, seed: int, budget: int = 3000) -> int:
    """Candidates until the first with an objective below 0 (ask order), budget + 1 when none."""
    X = np.concatenate(_generations(name, objective, d, seed, budget))
    values = np.array([objective(x) for x in X])
    hits = np.flatnonzero(values < 0)
    return int(hits[0]) + 1 if hits.size else budget + 1


def test_the_default_starts_with_a_balanced_sobol_set_and_replays_candidate_for_candidate():
    """32 scrambled Sobol points first, in two generations of 16: in each coordinate one in every 1/32 of the
    range (the sequence's balance); the same seed asks the same candidates, another seed others."""
    from slopeland.verification.falsify.portfolio import START

    def bowl(x):
        return float(np.sum((x - 0.4) ** 2))

    first = _generations("portfolio", bowl, 4, 7, 300)
    assert [len(X) for X in first[:2]] == [16, 16] and START == 32
    for column in np.vstack(first[:2]).T:
        assert sorted(np.floor(column * 32).astype(int)) == list(range(32))
    again = _generations("portfolio", bowl, 4, 7, 300)
    assert all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not np.array_equal(first[0], _generations("portfolio", bowl, 4, 8, 300)[0])


def test_the_default_restarts_a_stalled_run_alternating_small_and_doubling_populations():
    """On a flat objective no run improves: each ends on its own history (not pycma's 1e-11 tolerances) and the
    next starts; three dimensions: population 7 (pycma's 4 + floor(3 ln 3)) plus 4 Sobol points, then 14 + 7,
    7 + 4, 28 + 14."""
    sizes = [len(X) for X in _generations("portfolio", lambda x: 1.0, 3, 0, 2000)]
    assert sizes[:2] == [16, 16]
    runs = [size for i, size in enumerate(sizes[2:], 2) if size != sizes[i - 1]]  # each run's generation size
    assert runs[:4] == [11, 21, 11, 42]


def test_the_default_beats_random_search_on_a_thin_band():
    """Five dimensions, failing only where |x0 - 0.37| < 0.002 (0.4 % of the box: random search needs about 170
    candidates at the median): over ten seeds the default's median is well below random search's."""

    def band(x):
        return abs(x[0] - 0.37) - 0.002

    default = [_to_falsify("portfolio", band, 5, seed) for seed in range(10)]
    rand = [_to_falsify("random", band, 5, seed) for seed in range(10)]
    assert max(default) <= 3000 and np.median(default) <= np.median(rand) / 2, (default, rand)


@pytest.mark.parametrize("name", ["portfolio", "nelder-mead", "tpe", "cma"])
def test_the_methods_that_take_starts_fly_them_first(name):
    """Given landings (``--seed-from``) are the first generation, in order, whatever the method."""
    starts = np.array([[0.11, 0.52, 0.93], [0.2, 0.4, 0.6], [0.9, 0.1, 0.5]])
    seen: list[np.ndarray] = []

    def evaluate(X):
        if seen:
            raise SearchOver
        seen.append(np.array(X))
        return [float(np.sum(x)) for x in X]

    optimise(name, evaluate, 3, seed=0, starts=starts)
    assert np.array_equal(seen[0], starts)


@pytest.mark.parametrize("name", ["portfolio", "nelder-mead", "tpe"])
def test_a_seed_asks_the_same_candidates_again(name):
    """What ``--resume`` relies on: the same seed regenerates every candidate (another seed other ones)."""

    def bowl(x):
        return float(np.sum((x - 0.3) ** 2))

    first, again = (_generations(name, bowl, 3, 5, 120) for _ in range(2))
    assert len(first) == len(again) and all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))
    assert not np.array_equal(np.vstack(first), np.vstack(_generations(name, bowl, 3, 6, 120)))


def test_optuna_missing_is_one_line(monkeypatch):
    import sys

    from slopeland.verification.falsify.tpe import tpe_missing

    monkeypatch.setitem(sys.modules, "optuna", None)
    assert tpe_missing().startswith("Optuna is not installed (pip install 'slopeland[falsify-extra]')")
    with pytest.raises(ConfigError, match=r"--optimizer tpe: Optuna is not installed"):
        optimise("tpe", lambda X: [0.0] * len(X), 2, seed=0)


def test_staliro_skip_reason_is_shown_when_it_is_absent(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "staliro", None)  # import staliro raises ImportError
    monkeypatch.setitem(sys.modules, "staliro.optimizers", None)
    reason = staliro_missing()
    assert reason is not None and reason.startswith("PSY-TaLiRo (psy-taliro, imports as staliro) is not installed")
    with pytest.raises(ConfigError, match="--optimizer staliro: PSY-TaLiRo"):
        optimise("staliro", lambda X: [0.0] * len(X), 2, seed=0)


def test_off_a_terminal_a_search_logs_each_tenth_of_its_budget_and_its_end(capsys):
    """300 landings in generations of 13 (the last one 1): a line at each multiple of 30 crossed, 300 the end."""
    from types import SimpleNamespace

    from slopeland.verification.falsify.command import _progress_line

    search = SimpleNamespace(name="LND-TD-001", budget=300, used=0, generations=0, scores=[], first_falsifying=None,
                             generation_size=0, ctx=SimpleNamespace(stop_first=True))  # fmt: skip
    while search.used < search.budget:
        search.generation_size = min(13, search.budget - search.used)
        search.used += search.generation_size
        search.generations += 1
        search.scores.append(1.0 / search.used)
        _progress_line(search)
    lines = capsys.readouterr().err.splitlines()
    logged = [int(line.split(": ")[1].split("/")[0]) for line in lines]
    assert logged == [39, 65, 91, 130, 156, 182, 221, 247, 273, 300]  # the first total at or past 30 k, k = 1..10
