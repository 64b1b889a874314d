"""Scenario validation: TOML files and plain dicts, ranges named with file and key, unknown keys, scenario sets."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from slopeland.errors import ConfigError
from slopeland.fmus.variables import PARAMETER_DEFAULTS
from slopeland.verification.cosim.scenario import MAX_STEPS, load_scenario, load_scenario_set, validate_scenario


def write(tmp_path: Path, text: str, name: str = "sc.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_defaults_and_derived_values():
    sc = validate_scenario({})
    assert (sc.setpoint_per_s, sc.slope_deg, sc.h0_m, sc.step_s, sc.duration_s) == (-0.2, 0.0, 10.0, 0.01, 120.0)
    assert sc.controller_name == "indi" and sc.seed == 0 and sc.n_steps == 12000
    assert sc.sensors["div_noise_std_per_s"] == 0.0 and sc.limits["max_abs_phi_deg"] == 90.0


def test_plant_parameters_put_h0_above_the_terrain_below_the_body():
    sc = validate_scenario({"slope_deg": 20.0, "h0_m": 8.0, "Y0_m": 3.0, "phi0_deg": 5.0, "omega0_dps": -10.0,
                            "plant": {"m": 1.5}})  # fmt: skip
    p = sc.plant_parameters()
    alpha = math.radians(20.0)
    assert p["alpha"] == alpha and p["Y0"] == 3.0
    assert p["Z0"] - p["Y0"] * math.tan(alpha) == pytest.approx(8.0, rel=1e-15)
    assert p["phi0"] == math.radians(5.0) and p["omega0"] == math.radians(-10.0)
    assert p["m"] == 1.5 and p["Ixx"] == PARAMETER_DEFAULTS["Ixx"]


def test_toml_file_and_dict_give_the_same_scenario(tmp_path):
    text = """
id = "slope20"
setpoint_per_s = -0.3
slope_deg = 20
seed = 5
tags = ["slope"]
[plant]
m = 0.8
[sensors]
div_noise_std_per_s = 0.01
[controller]
name = "pid"
[limits]
max_abs_phi_deg = 60
"""
    from_file = load_scenario(write(tmp_path, text))
    from_dict = validate_scenario({"id": "slope20", "setpoint_per_s": -0.3, "slope_deg": 20, "seed": 5,
                                   "tags": ["slope"], "plant": {"m": 0.8}, "sensors": {"div_noise_std_per_s": 0.01},
                                   "controller": {"name": "pid"}, "limits": {"max_abs_phi_deg": 60}})  # fmt: skip
    assert from_file == from_dict
    assert from_file.controller_name == "pid" and from_file.limits["max_abs_phi_deg"] == 60.0


def test_file_name_is_the_default_id(tmp_path):
    assert load_scenario(write(tmp_path, "slope_deg = 5\n", "my_case.toml")).id == "my_case"


@pytest.mark.parametrize(
    ("raw", "match"),
    [
        ({"h0_m": 0.0}, r"h0_m: must be in \(0, inf\) \(got 0\)"),
        ({"h0_m": -1.0}, r"h0_m: must be in \(0, inf\) \(got -1\)"),
        ({"slope_deg": 89.0}, r"slope_deg: must be in \(-89, 89\) \(got 89\)"),
        ({"slope_deg": -89.5}, r"slope_deg: must be in \(-89, 89\) \(got -89\.5\)"),
        ({"step_s": 0.0}, r"step_s: must be in \(0, inf\) \(got 0\)"),
        ({"duration_s": -1}, r"duration_s: must be in \(0, inf\)"),
        ({"setpoint_per_s": 0.1}, r"setpoint_per_s: must be in \(-inf, 0\) \(got 0\.1\)"),
        ({"phi0_deg": 90}, r"phi0_deg: must be in \(-90, 90\)"),
        ({"h0_m": "ten"}, r"h0_m: must be a finite number \(got 'ten'\)"),
        ({"h0_m": True}, r"h0_m: must be a finite number \(got True\)"),
        ({"h0_m": math.nan}, r"h0_m: must be a finite number \(got nan\)"),
        ({"plant": {"m": 0.0}}, r"plant\.m: must be in \(0, inf\) \(got 0\)"),
        ({"plant": {"Ixx": -0.01}}, r"plant\.Ixx: must be in \(0, inf\)"),
        ({"plant": {"g": -1.0}}, r"plant\.g: must be >= 0 \(got -1\)"),
        ({"plant": {"alpha": 0.1}}, r"plant\.alpha: set the initial state and slope with the top-level keys"),
        ({"plant": {"mass": 1.0}}, r"plant\.mass: unknown key \(allowed: .*\bm\b"),
        ({"limits": {"max_abs_phi_deg": 0}}, r"limits\.max_abs_phi_deg: must be in \(0, inf\)"),
        ({"limits": {"max_roll": 10}}, r"limits\.max_roll: unknown key \(allowed: max_abs_drift_m"),
        ({"sensors": {"noise": 1}}, r"sensors\.noise: unknown key"),
        ({"slope": 20}, r"slope: unknown key \(allowed: .*slope_deg"),
        ({"seed": -1}, r"seed: must be an integer >= 0 \(got -1\)"),
        ({"seed": 1.5}, r"seed: must be an integer >= 0"),
        ({"id": ""}, r"id: must be a non-empty string"),
        ({"tags": "a"}, r"tags: must be a list of strings"),
        ({"controller": {"name": ""}}, r"controller\.name: must be a controller name or 'module:Class'"),
        ({"controller": {"setpoint_per_s": -0.1}}, r"controller\.setpoint_per_s: set the setpoint at the top level"),
        ({"plant": 3}, r"plant: must be a table \(got 3\)"),
    ],
    ids=lambda v: str(v) if isinstance(v, dict) else None,
)
def test_out_of_range_and_unknown_keys_are_named_with_their_source(raw, match):
    with pytest.raises(ConfigError, match=r"^case\.toml: " + match):
        validate_scenario(raw, "case.toml")


def test_values_inside_the_open_ranges_are_accepted():
    sc = validate_scenario({"h0_m": 1e-3, "slope_deg": 88.9, "step_s": 1e-4, "phi0_deg": -89.9,
                            "setpoint_per_s": -1e-6, "plant": {"m": 1e-3, "g": 0.0}})  # fmt: skip
    assert sc.slope_deg == 88.9 and sc.plant["g"] == 0.0


def test_error_without_source_names_the_key_only():
    with pytest.raises(ConfigError, match=r"^h0_m: must be in"):
        validate_scenario({"h0_m": 0})


def test_scenario_must_be_a_table():
    with pytest.raises(ConfigError, match=r"^x: must be a table \(got list\)"):
        validate_scenario([1, 2], "x")


def test_toml_syntax_error_names_the_file(tmp_path):
    path = write(tmp_path, "slope_deg = = 3\n")
    with pytest.raises(ConfigError, match=rf"^{path}: TOML syntax error: .*line 1"):
        load_scenario(path)


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match=r"nope\.toml: file not found"):
        load_scenario(tmp_path / "nope.toml")


def test_range_error_in_a_file_names_the_file(tmp_path):
    path = write(tmp_path, "[plant]\nm = 0\n")
    with pytest.raises(ConfigError, match=rf"^{path}: plant\.m: must be in \(0, inf\) \(got 0\)"):
        load_scenario(path)


def test_scenario_set_merges_defaults_and_rejects_duplicates(tmp_path):
    path = write(tmp_path, """
[defaults]
slope_deg = 10
[defaults.plant]
m = 0.8
Ixx = 0.02

[[scenario]]
id = "a"

[[scenario]]
id = "b"
slope_deg = 20
[scenario.plant]
m = 0.9
""", "set.toml")  # fmt: skip
    a, b = load_scenario_set(path)
    assert (a.id, a.slope_deg, a.plant) == ("a", 10.0, {"m": 0.8, "Ixx": 0.02})
    assert (b.id, b.slope_deg, b.plant) == ("b", 20.0, {"m": 0.9, "Ixx": 0.02})  # tables merge key by key

    dup = write(tmp_path, '[[scenario]]\nid = "a"\n[[scenario]]\nid = "a"\n', "dup.toml")
    with pytest.raises(ConfigError, match=r"dup\.toml \[\[scenario\]\] #2 \(a\): duplicate scenario id 'a'"):
        load_scenario_set(dup)
    bad = write(tmp_path, '[[scenario]]\nid = "x"\nh0_m = 0\n', "bad.toml")
    with pytest.raises(ConfigError, match=r"bad\.toml \[\[scenario\]\] #1 \(x\): h0_m: must be in"):
        load_scenario_set(bad)
    with pytest.raises(ConfigError, match=r"needs at least one \[\[scenario\]\]"):
        load_scenario_set(write(tmp_path, "[defaults]\nslope_deg = 1\n", "empty.toml"))
    with pytest.raises(ConfigError, match=r"id is required"):
        load_scenario_set(write(tmp_path, "[[scenario]]\nslope_deg = 1\n", "noid.toml"))


def test_scenario_data_is_plain_and_round_trips():
    sc = validate_scenario({"id": "x", "slope_deg": 15, "controller": {"name": "pid"}})
    again = validate_scenario(sc.data)
    assert again == sc


@pytest.mark.parametrize(
    "sid", ["/tmp/x", "../../../../tmp/x", "a/b", "..", "...", "a\\b", "tab\there", "x" * 201, "é" * 101]
)
def test_ids_that_cannot_be_one_file_name_are_refused(sid):
    with pytest.raises(ConfigError, match=r"^case\.toml: id: must be a name without '/', '\\', control characters"):
        validate_scenario({"id": sid}, "case.toml")


@pytest.mark.parametrize("sid", ["flat-indi", "slope 20, PID", "a.b", "..x", "x" * 200, "é" * 100, "Größe"])
def test_ordinary_ids_are_kept_as_written(sid):
    assert validate_scenario({"id": sid}).id == sid


def test_the_step_count_is_bounded_before_anything_is_allocated(monkeypatch):
    assert validate_scenario({"duration_s": 100.0, "step_s": 1e-5}).n_steps == MAX_STEPS  # exactly at the limit
    for raw in ({"duration_s": 100.0, "step_s": 9.99e-6}, {"duration_s": 1e300}, {"step_s": 1e-300}):
        with pytest.raises(ConfigError, match=r"^s: duration_s: duration_s / step_s = .* control steps, more than "
                                              r"the limit of 10000000 \(SLOPELAND_MAX_STEPS\); shorten"):  # fmt: skip
            validate_scenario(raw, "s")
    monkeypatch.setenv("SLOPELAND_MAX_STEPS", "1000")
    with pytest.raises(ConfigError, match="more than the limit of 1000"):
        validate_scenario({"duration_s": 10.01, "step_s": 0.01})
