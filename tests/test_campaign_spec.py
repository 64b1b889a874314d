"""Campaign specs: deterministic scenario k (independent draws per field), grids, factors, validation."""

from __future__ import annotations

import itertools
import textwrap
import zlib
from pathlib import Path

import numpy as np
import pytest

from slopeland.errors import ConfigError
from slopeland.verification.campaign.spec import load_campaign, with_samples
from slopeland.verification.cosim.runner import controller_for
from slopeland.verification.run import RunOptions, scenario_from_args

SPEC = """
[campaign]
name = "unit"
samples = 6
seed = 42

[base]
h0_m = 5.0
controller = { name = "indi" }

[[dispersion]]
field = "slope_deg"
kind = "uniform"
low = 0.0
high = 30.0

[[dispersion]]
field = "plant.m"
kind = "normal"
apply = "factor"
mean = 1.0
std = 0.1

[[dispersion]]
field = "sensors.camera_delay_s"
kind = "choice"
values = [0.0, 0.033, 0.067]
weights = [1, 1, 2]

[[dispersion]]
field = "setpoint_per_s"
kind = "grid"
values = [-0.1, -0.2]

[[dispersion]]
field = "controller.k1_per_s"
kind = "grid"
values = [1.0, 2.0, 3.0]
"""


def write(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture
def spec(tmp_path):
    return load_campaign(write(tmp_path, SPEC))


def rng(seed: int, k: int, field: str) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, k, zlib.crc32(field.encode())]))


def test_total_is_samples_times_grid_points(spec):
    assert spec.grid_points == 6
    assert spec.total == 36


@pytest.mark.parametrize("k", [0, 1, 7, 35, 1000], ids=str)
def test_draws_follow_the_documented_streams(spec, k):
    values = spec.values(k)
    assert values["slope_deg"] == rng(42, k, "slope_deg").uniform(0.0, 30.0)
    assert values["plant.m"] == rng(42, k, "plant.m").normal(1.0, 0.1) * 0.7  # factor on the 0.7 kg default
    choice = rng(42, k, "sensors.camera_delay_s").choice(3, p=np.array([1, 1, 2]) / 4)
    assert values["sensors.camera_delay_s"] == [0.0, 0.033, 0.067][choice]


def test_kept_draws_are_the_draws_and_cannot_be_changed_through_a_result(spec, monkeypatch):
    import slopeland.verification.campaign.spec as spec_module

    first = [spec.scenario_data(k) for k in range(8)]  # drawn once, then kept
    spec.raw_values(3)["slope_deg"] = 99.0  # a caller's copy, not the kept draw
    first[3]["slope_deg"] = 98.0
    monkeypatch.setattr(spec_module, "DRAWS_KEPT", 2)  # forgotten every two indices: drawn again
    fresh = load_campaign(spec.source)
    assert [spec.scenario_data(k) for k in range(8)] == [fresh.scenario_data(k) for k in range(8)]
    assert spec.scenario_data(3) != first[3]
    assert spec.values(3)["slope_deg"] == rng(42, 3, "slope_deg").uniform(0.0, 30.0)


def test_grid_points_cycle_in_product_order(spec):
    expected = list(itertools.product([-0.1, -0.2], [1.0, 2.0, 3.0]))
    for k in range(spec.total):
        v = spec.values(k)
        assert (v["setpoint_per_s"], v["controller.k1_per_s"]) == expected[k % 6]


def test_scenario_k_is_the_same_whatever_the_sample_count_and_load(spec, tmp_path):
    again = with_samples(load_campaign(write(tmp_path, SPEC, "copy.toml")), 1)
    for k in (0, 5, 17):
        a, b = spec.scenario_data(k), again.scenario_data(k)
        assert a == b
        assert a["seed"] == b["seed"]
    assert len({spec.scenario_data(k)["seed"] for k in range(spec.total)}) == spec.total


def test_removing_a_dispersion_leaves_the_other_draws_unchanged(tmp_path, spec):
    text = SPEC.replace('[[dispersion]]\nfield = "plant.m"', '[[dispersion]]\nfield = "plant.Ixx"')
    other = load_campaign(write(tmp_path, text, "other.toml"))
    assert [other.values(k)["slope_deg"] for k in range(10)] == [spec.values(k)["slope_deg"] for k in range(10)]


def test_plant_dispersion_leaves_the_controller_model_nominal(spec):
    scenario = spec.scenario(3)
    assert scenario.plant["m"] != 0.7
    assert "m_kg" not in scenario.controller_settings
    assert controller_for(scenario).config.m_kg == 0.7


def test_also_gives_the_controller_the_same_value(tmp_path):
    text = SPEC.replace('apply = "factor"\nmean', 'apply = "factor"\nalso = ["controller.m_kg"]\nmean')
    spec = load_campaign(write(tmp_path, text))
    scenario = spec.scenario(3)
    assert controller_for(scenario).config.m_kg == scenario.plant["m"]


def test_builtin_campaign_stays_inside_its_ranges():
    spec = load_campaign("dispersed")
    assert spec.total == 1000
    draws = [spec.scenario(k) for k in range(200)]
    assert all(0.0 <= s.slope_deg <= 30.0 and 2.0 <= s.h0_m <= 10.0 for s in draws)
    assert all(0.005 <= s.plant["tau_u1"] <= 0.04 and 0.7 * 0.7 <= s.plant["m"] <= 1.3 * 0.7 for s in draws)
    assert all(0.0 <= s.sensors["camera_delay_s"] <= 0.1 for s in draws)


def test_run_replays_scenario_k(spec):
    args = RunOptions(campaign=spec.source, index=9)
    assert scenario_from_args(args).data == spec.scenario(9).data
    args = RunOptions(campaign=spec.source, index=9, slope=3.0)  # flags still override
    assert scenario_from_args(args).slope_deg == 3.0


BAD = {
    "unknown-kind": ('kind = "uniform"\nlow', 'kind = "triangular"\nlow', "kind: must be one of"),
    "missing-key": ("low = 0.0\nhigh = 30.0", "low = 0.0", "high: required for kind 'uniform'"),
    "low-above-high": ("low = 0.0\nhigh = 30.0", "low = 40.0\nhigh = 30.0", "need low <= high"),
    "bad-field": ('field = "slope_deg"', 'field = "slope"', "not a dispersible scenario key"),
    "bad-table": ('field = "plant.m"', 'field = "vehicle.m"', "tables are plant, sensors"),
    "unknown-plant-key": ('field = "plant.m"', 'field = "plant.mass"', "plant.mass: unknown key"),
    "duplicate": ('field = "plant.m"', 'field = "slope_deg"', "dispersed twice"),
    "negative-std": ("std = 0.1", "std = -0.1", "std: must be >= 0"),
    "base-seed": ("h0_m = 5.0", "h0_m = 5.0\nseed = 3", "base.seed: set by the campaign"),
    "unknown-key": ("seed = 42", "seed = 42\nsample = 3", "campaign.sample: unknown key"),
    "weights": ("weights = [1, 1, 2]", "weights = [1, 2]", "weights: must be 3 numbers"),
    # every dimension over its whole range against the scenario bounds, at load (not draw by draw)
    "uniform-past-bound": ("high = 30.0", "high = 120.0",
                           r"dispersion #1 \(slope_deg\) at its high \(120\.0\): slope_deg: must be in"),
    "normal-6-std-past-bound": ("std = 0.1", "std = 0.2",
                                r"dispersion #2 \(plant\.m\) at its mean - 6 std \(-0\.1\d*\): plant\.m: must be"),
    "grid-value-past-bound": ("values = [-0.1, -0.2]", "values = [-0.1, 0.2]",
                              r"dispersion #4 \(setpoint_per_s\) at its values\[1\] \(0\.2\): setpoint_per_s: must"),
}  # fmt: skip


@pytest.mark.parametrize(("old", "new", "message"), BAD.values(), ids=BAD.keys())
def test_bad_specs_name_file_and_key(tmp_path, old, new, message):
    assert old in SPEC
    path = write(tmp_path, SPEC.replace(old, new, 1))
    with pytest.raises(ConfigError, match=message) as info:
        load_campaign(path)
    assert str(path) in str(info.value)


def test_a_range_up_to_the_bound_loads_and_reaches_it(tmp_path):
    """The range check refuses only what leaves the bounds: a slope up to 80 deg and a mass factor normal whose
    6 std stay positive load, and their extreme draws validate."""
    spec = load_campaign(write(tmp_path, SPEC.replace("high = 30.0", "high = 80.0").replace("std = 0.1", "std = 0.15")))
    assert spec.scenario_with({"slope_deg": 80.0}, "x", 0, "edge")["slope_deg"] == 80.0
    assert max(spec.values(k)["slope_deg"] for k in range(spec.total)) <= 80.0


def test_the_scenario_count_is_bounded(tmp_path, spec, monkeypatch):
    huge = write(tmp_path, SPEC.replace("samples = 6", "samples = 1000000000000"), "huge.toml")
    message = r"huge\.toml: samples x grid points = 1000000000000 x 6 = 6000000000000 scenarios, more than the limit"
    with pytest.raises(ConfigError, match=message + r" of 10000000 \(SLOPELAND_MAX_SCENARIOS\)"):
        load_campaign(huge)
    with pytest.raises(ConfigError, match="more than the limit of 10000000"):
        with_samples(spec, 2_000_000)
    with pytest.raises(ConfigError, match=r"^--samples: must be an integer >= 1 \(got 0\)"):
        with_samples(spec, 0)
    monkeypatch.setenv("SLOPELAND_MAX_SCENARIOS", "12")
    assert with_samples(spec, 2).total == 12
    with pytest.raises(ConfigError, match="more than the limit of 12"):
        with_samples(spec, 3)
