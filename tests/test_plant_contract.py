"""A swapped-in plant is checked, not believed (issue 19): units of inputs, required variables, the four contact
cases, conformance manoeuvres, runtime plausibility, flown values on record, the probe cache.

The plants are ContractLander variants (tests/fixtures/contractplant, an independent C implementation of the
paper's lander with the contract's names), AltLander and FaultLander, each on FMI 2.0 and FMI 3.0. Agreement
is measured against the built-in Lander2D, whose contact instant is an RK4 root inside the FMU: an independent
implementation of the touchdown the runner locates.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from altplant import MAPPING as ALT_MAPPING
from altplant import STALE_DEFAULTS, build_altplant
from contractplant import FIXED_MAPPING, VARIANTS, build_contractplant
from faultplant import MASS_FMI_ERROR, MASS_SEGFAULT, build_faultplant
from fixture_fmu import FMI_VERSIONS
from fmu_support import AGREEMENT_TOLERANCES

from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cli import main
from slopeland.verification.cosim.check import check_plant
from slopeland.verification.cosim.conformance import ROW_NAMES, unit_suspects
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.plausibility import contact_violation, step_violation
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import validate_scenario

M_KG, G_MPS2 = 0.7, 3.721


@pytest.fixture(scope="module")
def plants(tmp_path_factory) -> dict[tuple[str, int], Path]:
    root = tmp_path_factory.mktemp("contract")
    return {(n, v): build_contractplant(root / f"{n}{v}", n, v) for n in VARIANTS for v in FMI_VERSIONS}


@pytest.fixture(scope="module")
def maps(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("maps")
    texts = {
        "milli": 'u1 = { name = "u1", unit = "mN" }\nu2 = { name = "u2", scale = 0.001 }\n',
        "fixed": FIXED_MAPPING,
        "no_m": "m = false\n",
        "skip_contact": '[conformance]\nskip = { contact = "a proximity sensor, not a contact switch" }\n',
        "skip_dphi": '[conformance]\nskip = { dphi_dt = "trust me" }\n',
    }
    out = {}
    for name, text in texts.items():
        out[name] = root / f"{name}.toml"
        out[name].write_text(text)
    return out


class Cut:
    """A user's controller that cuts thrust to half the weight: the vehicle hits the ground at about 2.7 m/s from
    h0 = 2 m (a crash a plant must report as such)."""

    signal_names = ()

    def configure(self, settings):
        pass

    def reset(self, t0_s, measurements):
        pass

    def step(self, t_s, measurements):
        return 0.5 * M_KG * G_MPS2, 0.0

    def signal_values(self):
        return ()


def scenario(**keys):
    return validate_scenario({"id": "t", "duration_s": 60.0, **keys})


AGREEMENT_SCENARIOS = [
    {"h0_m": 5.0},
    {"h0_m": 10.0, "slope_deg": 20.0, "Y0_m": 1.0, "phi0_deg": 3.0},
    {"h0_m": 2.0, "controller": {"name": "test_plant_contract:Cut"}},
]


def _agree(plant_fmu: Path, mapping: Path | None, *, velocity_tol: float) -> list[bool]:
    """Every agreement scenario's metrics against the built-in plant's (docs/plant.md's tolerance table, with
    ``velocity_tol`` for the touchdown velocities); which touchdowns the runner located on its prediction."""
    ref, plant = get_plant(ensure_fmu(2)), get_plant(plant_fmu, mapping)
    predicted = []
    for keys in AGREEMENT_SCENARIOS:
        sc = scenario(**keys)
        a, r = run_scenario(sc, plant).metrics, run_scenario(sc, ref).metrics
        predicted.append(plant.touchdown_predicted)
        assert a["end_reason"] == r["end_reason"] == "touchdown", (keys, a["end_detail"])
        for name, tol in AGREEMENT_TOLERANCES.items():
            tol = velocity_tol if name.startswith("v") and name.endswith("_touchdown") else tol
            assert (a[name] is None) == (r[name] is None), (keys, name)
            if r[name] is not None:
                assert abs(a[name] - r[name]) <= tol, f"{keys}: {name} {a[name]!r} vs {r[name]!r}"
    return predicted


# ---------------------------------------------------------------- agreement: contact cases, input units, fixed
@pytest.mark.parametrize("fmi", FMI_VERSIONS)
@pytest.mark.parametrize(("variant", "case", "located"), [("through", "a", False), ("values", "b", False),
                                                          ("flag", "c", True), ("holds", "d", True)])  # fmt: skip
def test_the_four_contact_cases_agree_with_the_builtin_plant(plants, variant, case, located, fmi):
    tol = 1e-3 if case in "cd" else AGREEMENT_TOLERANCES["vz_touchdown"]  # (c), (d): issue 19's 1e-3 m/s
    assert _agree(plants[variant, fmi], None, velocity_tol=tol) == [located] * len(AGREEMENT_SCENARIOS)
    assert check_plant(plants[variant, fmi]).report.contact_case == case


def test_a_plant_holding_at_its_own_contact_reports_the_crash_speed_not_its_post_contact_state(plants):
    """The issue's case: vz -2.7 m/s at contact, 0 in the plant's own rows after it: never a soft landing."""
    trace = run_scenario(scenario(**AGREEMENT_SCENARIOS[2]), get_plant(plants["holds", 2]))
    v_ref = -math.sqrt(2 * 0.5 * G_MPS2 * (2.0 - 0.1))  # free fall at g/2 from h0 - h_contact
    assert trace.metrics["vz_touchdown"] == pytest.approx(v_ref, rel=1e-6)


def test_a_plant_that_stops_5_mm_above_the_terrain_is_located_on_the_terrain_at_its_free_flight_speed(plants):
    """It stops within 1 cm of the terrain (its own contact): the runner locates the touchdown on its prediction
    of the last free-flight step, where the lower foot meets the contract's terrain."""
    trace = run_scenario(scenario(**AGREEMENT_SCENARIOS[2]), get_plant(plants["holds_high", 2]))
    v_ref = -math.sqrt(2 * 0.5 * G_MPS2 * (2.0 - 0.1))
    assert trace.metrics["end_reason"] == "touchdown" and trace.metrics["vz_touchdown"] == pytest.approx(v_ref, 1e-6)


@pytest.mark.parametrize("fmi", FMI_VERSIONS)
@pytest.mark.parametrize("variant", ["milli", "fixed"])
def test_input_units_and_a_fixed_parameter_agree_with_the_builtin_plant(plants, maps, variant, fmi):
    _agree(plants[variant, fmi], maps[variant], velocity_tol=AGREEMENT_TOLERANCES["vz_touchdown"])


@pytest.mark.parametrize("fmi", FMI_VERSIONS)
def test_outputs_valid_only_after_initialisation_agree_with_the_builtin_plant(tmp_path_factory, fmi):
    alt = build_altplant(tmp_path_factory.mktemp(f"late{fmi}"), init_outputs=STALE_DEFAULTS, fmi_version=fmi)
    _agree(alt, ALT_MAPPING, velocity_tol=AGREEMENT_TOLERANCES["vz_touchdown"])
    report = check_plant(alt, ALT_MAPPING).report  # AltLander passes every row it has (no geometry outputs and
    no_rows = ("geometry", "disturbance_Y", "disturbance_Z", "disturbance_moment")  # no disturbance inputs)
    assert {r.name: r.status for r in report.rows} == {
        **dict.fromkeys(ROW_NAMES, "pass"),
        **dict.fromkeys(no_rows, "n/a"),
    }


def test_input_conversion_is_shown_in_both_directions_by_fmu_check(plants, maps, capsys):
    assert main(["fmu", "check", str(plants["milli", 3]), "--map", str(maps["milli"])]) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if line.startswith("  ")}
    assert "-> u1 [vr 1] (set: FMU = contract x 1000 + 0), unit mN" in rows["u1"]
    assert "-> u2 [vr 2] (set: FMU = contract x 1000 + 0), unit N.mm" in rows["u2"]


# ---------------------------------------------------------------- refusals
@pytest.mark.parametrize("name", ["Y", "omega", "u1", "u2"])
@pytest.mark.parametrize("command", ["fmu check", "run", "verify", "campaign", "falsify"])
def test_a_required_variable_cannot_be_opted_out(tmp_path, capsys, name, command):
    mapping = tmp_path / "map.toml"
    mapping.write_text(f"{name} = false\n")
    fmu, map_words = str(ensure_fmu(3)), ["--map", str(mapping)]
    argv = {"fmu check": ["fmu", "check", fmu, *map_words], "run": ["run", "--plant", fmu, *map_words],
            "verify": ["verify", "--plant", fmu, *map_words, "--out", str(tmp_path / "out")],
            "campaign": ["campaign", "dispersed", "--samples", "2", "--plant", fmu, *map_words, "--out",
                         str(tmp_path / "out")],
            "falsify": ["falsify", "dispersed", "--budget", "2", "--plant", fmu, *map_words, "--out",
                        str(tmp_path / "out")]}[command]  # fmt: skip
    assert main(argv) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line == (f"slopeland: error: {mapping}: {name}: = false: {name} is a required contract variable and "
                    "cannot be opted out (inputs u1 u2, states Y Z phi vY vZ omega; docs/plant.md)")  # fmt: skip
    assert not (tmp_path / "out").exists()


REFUSED = {
    "flipped": r"conformance thrust_step: upward acceleration of a 5\.21 N thrust beyond free fall: -7\.442 m/s2, "
    r"expected 7\.442 m/s2 \(-1x\): sign flipped\?",
    "roll_deg": r"conformance dphi_dt: phi changes 57\.3x faster than omega integrates \(22\.92 vs 0\.4 rad\): "
    r"degrees without a declared unit \(phi in deg\)\?",
    "latched": r"conformance contact: contact raised with the lower foot 0\.895\d m above the terrain \(at most "
    r"0\.01 m\): latched before touching the ground\?",
}


@pytest.mark.parametrize("fmi", FMI_VERSIONS)
@pytest.mark.parametrize("variant", list(REFUSED))
def test_a_faulty_plant_is_refused_by_fmu_check_naming_the_cause(plants, capsys, variant, fmi):
    assert main(["fmu", "check", str(plants[variant, fmi])]) == 2
    out, err = capsys.readouterr()
    (line,) = err.splitlines()
    assert re.search(r"ContractLander\.fmu: not usable as a plant: " + REFUSED[variant] + "$", line), line
    assert len(line) <= 300 and "contract satisfied" not in out
    assert re.search(r"\n  \w+ +fail +the error below says why\n", out)  # the measurement and cause once, there


@pytest.mark.parametrize("variant", list(REFUSED))
def test_a_faulty_plant_is_refused_before_any_landing(plants, tmp_path, capsys, variant):
    assert main(["run", "--plant", str(plants[variant, 2]), "--out", str(tmp_path / "out")]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert "fails the plant contract's conformance checks" in line and re.search(REFUSED[variant], line), line
    assert not (tmp_path / "out").exists()


def test_a_parameter_a_scenario_or_a_dispersion_names_but_the_plant_lacks_is_refused(plants, tmp_path, capsys):
    spec = tmp_path / "camp.toml"
    spec.write_text('[campaign]\nname = "lag"\nsamples = 2\nseed = 1\n[base]\nduration_s = 1.0\n'
                    '[[dispersion]]\nfield = "plant.tau_u1"\nkind = "uniform"\nlow = 0.0\nhigh = 0.04\n')  # fmt: skip
    single = tmp_path / "s.toml"
    single.write_text("[plant]\ntau_u1 = 0.04\n")
    fmu = str(plants["through", 2])
    for argv in (["run", str(single), "--plant", fmu], ["campaign", str(spec), "--plant", fmu, "--out", str(tmp_path)]):
        assert main(argv) == 2
        (line,) = capsys.readouterr().err.splitlines()
        assert re.search(r"the plant ContractLander\.fmu cannot take plant\.tau_u1 \(needs tau_u1\)", line), line


def test_a_fixed_parameter_is_read_back_and_naming_it_is_refused(plants, maps, tmp_path, capsys):
    plant = get_plant(plants["fixed", 3], maps["fixed"])
    flown = run_scenario(scenario(h0_m=2.0), plant).scenario["plant_parameters_flown"]
    assert flown["m"] == {"value": 0.7, "source": "mapping (fixed: the plant's own value)"}
    heavier = tmp_path / "m.toml"
    heavier.write_text("[plant]\nm = 0.8\n")
    assert main(["run", str(heavier), "--plant", str(plants["fixed", 3]), "--map", str(maps["fixed"])]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert f"plant.m (sets m): fixed in the mapping {maps['fixed']} (the plant keeps its own value)" in line


# ---------------------------------------------------------------- runtime plausibility: ERR, never a verdict
def test_a_skipped_contact_row_still_ends_a_latched_landing_as_err(plants, maps, tmp_path, capsys):
    scenarios = tmp_path / "set.toml"
    scenarios.write_text('[[scenario]]\nid = "one"\ntags = ["indi"]\nh0_m = 3.0\nduration_s = 30.0\n')
    out = tmp_path / "out"
    argv = ["verify", "--plant", str(plants["latched", 3]), "--map", str(maps["skip_contact"]), "--scenarios",
            str(scenarios), "--out", str(out), "--no-plots", "--no-rrd"]  # fmt: skip
    assert main(argv) == 1
    stdout, stderr = capsys.readouterr()
    note = "conformance row contact skipped by the mapping: a proximity sensor, not a contact switch"
    assert stderr.count(note) == 1  # printed once, by the preflight
    doc = json.loads((out / "results.json").read_text())
    assert doc["schema_version"] == "1.4" and note in doc["plant_warnings"]
    assert doc["conformance"]["skipped"] == {"contact": "a proximity sensor, not a contact switch"}
    (s,) = doc["scenarios"]
    assert re.match(
        r"plant contract violated: contact flag raised at t = [\d.]+ s with both feet clear of the "
        r"terrain \(the lower foot 0\.8\d+ m above it, more than 0\.01 m\)",
        s["error"],
    ), s["error"]
    assert set(s["cells"].values()) <= {"ERR"} and "ERR" in stdout
    assert note in (out / "report.html").read_text()


def test_a_skipped_kinematic_row_still_ends_a_degree_roll_landing_as_err(plants, maps, capsys):
    plant = get_plant(plants["roll_deg", 2], maps["skip_dphi"])
    trace = run_scenario(scenario(h0_m=5.0, slope_deg=10.0), plant)
    assert trace.metrics["end_reason"] == "plant_contract"
    assert re.match(r"phi changes by -?[\d.e-]+ rad from t = [\d.]+ to [\d.]+ s while omega integrates to",
                    trace.metrics["end_detail"])  # fmt: skip


def test_step_plausibility_against_closed_forms():
    t = np.arange(101) * 0.01
    columns = {"t": t, "Y": 0.5 * 2.0 * t**2, "vY": 2.0 * t, "Z": 10 - t, "vZ": -np.ones_like(t),
               "phi": 0.1 * t, "omega": np.full_like(t, 0.1)}  # fmt: skip
    assert step_violation(columns, 0.01, len(t)) is None  # the trapezoid is exact for these
    columns["Z"] = np.where(t > 0.5, columns["Z"] + 0.002, columns["Z"])  # a 2 mm jump between two rows
    assert step_violation(columns, 0.01, len(t)).startswith("Z changes by -0.008 m from t = 0.5 to 0.51 s")
    assert step_violation(columns, 0.01, 50) is None  # the rows before it
    assert contact_violation(0.0099, 1.0) is None and "0.02 m above it" in contact_violation(0.02, 1.0)


@pytest.mark.parametrize("n", [3, 6, 7])
def test_simpson_is_exact_for_cubics_on_even_and_odd_interval_counts(n):
    from slopeland.verification.cosim.conformance import simpson

    t = np.linspace(0.0, 0.6, n + 1)
    assert simpson(1 + 2 * t - 3 * t**2 + 4 * t**3, t[1]) == pytest.approx(0.6 + 0.36 - 0.216 + 0.1296, rel=1e-13)


def test_likely_causes_from_the_measured_ratio():
    assert unit_suspects(57.2958, [("phi", "rad", False)]) == "degrees without a declared unit (phi in deg)?"
    assert unit_suspects(1 / 3.6, [("vZ", "m/s", True)]) == "km/h without a declared unit (vZ in km/h)?"
    assert unit_suspects(100.0, [("Z", "m", False)]) == "centimetres without a declared unit (Z in cm)?"
    assert unit_suspects(1e-3, [("u1", "N", True)]) == "millinewtons without a declared unit (u1 in mN)?"
    assert unit_suspects(-1.0, []) == "sign flipped?" and unit_suspects(1.7, [("phi", "rad", False)]) == ""


# ---------------------------------------------------------------- flown values and warnings on record
def test_flown_values_name_their_source_and_an_unbound_parameter_is_measured(plants, maps, capsys):
    assert main(["run", "--plant", str(plants["through", 3]), "--map", str(maps["no_m"]), "--h0", "3", "--json"]) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    flown = doc["plant_parameters_flown"]
    assert flown["m"] == {"value": None, "source": "plant (unbound)"}
    assert flown["Z0"] == {"value": 3.0, "source": "scenario"} and flown["g"] == {"value": 3.721, "source": "default"}
    assert doc["plant"]["fmu"] == str(plants["through", 3]) and doc["plant"]["fmi_version"] == 3
    (warning,) = [w for w in doc["plant_warnings"] if w.startswith("m is not bound")]
    implied = float(re.search(r"implies m = ([\d.]+) kg", warning).group(1))
    assert implied == pytest.approx(M_KG, rel=1e-3) and err.count(warning) == 1  # the plant's own m (0.7)


def test_runner_applied_and_unbound_parameters_of_a_states_only_plant(tmp_path_factory):
    alt = build_altplant(tmp_path_factory.mktemp("alt"))
    flown = run_scenario(scenario(slope_deg=20.0, h0_m=2.0), get_plant(alt, ALT_MAPPING)).scenario
    flown = flown["plant_parameters_flown"]
    assert flown["alpha"] == {"value": pytest.approx(math.radians(20.0)), "source": "runner"}
    assert flown["tau_u1"] == {"value": None, "source": "plant (unbound)"}
    assert flown["m"] == {"value": 0.7, "source": "default"}  # read back from AltLander's own "mass"


# ---------------------------------------------------------------- the built-in plant and the probe
@pytest.mark.parametrize("fmi", FMI_VERSIONS)
def test_builtin_plant_passes_every_row_with_a_lag_and_a_fine_internal_step(tmp_path, fmi):
    lagged = tmp_path / "lag.toml"
    lagged.write_text("[plant]\ntau_u1 = 0.04\ninternal_step = 1e-4\n")
    for path in (None, lagged):
        result = check_plant(ensure_fmu(fmi), scenario_path=path)
        assert result.problems == [] and [r.name for r in result.report.rows] == list(ROW_NAMES)
        assert {r.status for r in result.report.rows} == {"pass"}, result.text()


def test_initialisation_failure_names_the_start_values_used(plants, tmp_path, capsys):
    low = tmp_path / "low.toml"
    low.write_text("h0_m = 0.05\n")
    assert main(["fmu", "check", str(plants["through", 2]), "--scenario", str(low)]) == 2
    text = capsys.readouterr().err
    assert f"initialisation failed with the start values of scenario {low} (alpha = 0, Y0 = 0, Z0 = 0.05, " in text
    assert text.rstrip().endswith("(FMU says: ContractLander: a foot starts below the terrain.)")
    assert max(map(len, text.splitlines())) <= 300


def test_fmu_check_json(plants, capsys):
    assert main(["fmu", "check", str(plants["flag", 3]), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["satisfied"] is True and doc["problems"] == [] and doc["fmi_version"] == 3
    assert doc["variables"]["contact"]["boolean"] is True and doc["variables"]["t_contact"] is None
    assert [r["name"] for r in doc["conformance"]["rows"]] == list(ROW_NAMES)
    assert doc["conformance"]["contact_case"] == "c"


def test_the_probe_cache_skips_the_child_only_for_the_same_fmu_mapping_and_start(plants, tmp_path, monkeypatch):
    from slopeland.verification import executors
    from slopeland.verification.cosim import probe
    from slopeland.verification.cosim.mapping import bind_plant

    monkeypatch.setenv("SLOPELAND_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(probe, "_REPORTS", {})
    binding = bind_plant(plants["holds", 2])
    cold = probe.probe_fmu(binding)
    (cached,) = (tmp_path / "cache" / "probe").glob("*.json")
    monkeypatch.setattr(probe, "_REPORTS", {})
    monkeypatch.setattr(executors, "supervise_one", None)  # a warm cache starts no child
    assert probe.probe_fmu(binding).to_dict() == cold.to_dict()
    mapping = tmp_path / "map.toml"
    mapping.write_text("# a mapping file of its own\n")
    with pytest.raises(TypeError):  # another mapping: another key, so the check runs (and needs a child)
        probe.probe_fmu(bind_plant(plants["holds", 2], mapping))
    with pytest.raises(TypeError):  # other start values: another key
        probe.probe_fmu(binding, scenario(h0_m=4.0))
    cached.write_text("{not json")
    monkeypatch.setattr(probe, "_REPORTS", {})
    with pytest.raises(TypeError):  # an unreadable entry is checked again
        probe.probe_fmu(binding)


def test_a_failing_report_is_never_cached(plants, tmp_path, monkeypatch):
    from slopeland.errors import FMUError
    from slopeland.verification.cosim import probe
    from slopeland.verification.cosim.mapping import bind_plant

    monkeypatch.setenv("SLOPELAND_CACHE_DIR", str(tmp_path / "cache"))
    with pytest.raises(FMUError, match="sign flipped"):
        probe.probe_fmu(bind_plant(plants["flipped", 3]))
    assert not list((tmp_path / "cache").rglob("*.json"))


# ---------------------------------------------------------------- FaultLander on FMI 3
@pytest.mark.parametrize(("mass", "reason"), [(MASS_SEGFAULT, r"worker crashed \(signal 11, SIGSEGV\)"),
                                              (MASS_FMI_ERROR, r"end: fmi_error")])  # fmt: skip
def test_a_faulty_fmi3_fixture_costs_only_its_own_landing(tmp_path_factory, tmp_path, capsys, mass, reason):
    fmu = build_faultplant(tmp_path_factory.mktemp("fault3"), fmi_version=3)
    sc = tmp_path / "s.toml"
    sc.write_text(f"h0_m = 2.0\nduration_s = 1.0\n[plant]\nm = {mass}\n")
    code = main(["run", str(sc), "--plant", str(fmu)])
    out, err = capsys.readouterr()
    assert (code, re.search(reason, out + err) is not None) == (1 if mass == MASS_SEGFAULT else 0, True), out + err


def test_a_disturbance_input_acting_the_wrong_way_or_in_millinewtons_fails_its_row():
    from dataclasses import replace

    from slopeland.verification.cosim.conformance import _disturbance_rows
    from slopeland.verification.cosim.manoeuvres import Flight
    from slopeland.verification.cosim.mapping import ROW_INDEX, bind_plant

    binding = bind_plant(ensure_fmu(3))
    values = {"m": 0.7, "g": 3.721, "Ixx": 0.01, "u2_max": 0.2}
    t = np.arange(41) * 0.01

    def flight(name: str, rate: str, accel: float) -> Flight:
        rows = np.zeros((len(t), len(ROW_INDEX)))
        rows[:, ROW_INDEX[rate]] = accel * t
        return Flight(name, t, rows, (2.6, 0.0), False, False, None, None)

    push_a = 0.05 * 3.721  # F / m with F = 0.05 m g
    flights = {"push": flight("push", "vY", -push_a), "twist": flight("twist", "omega", 5.0)}
    flights["push"].rows[:, ROW_INDEX["vZ"]] = push_a * 1e-3 * t  # as if the plant took newtons for millinewtons
    rows = {r.name: r for r in _disturbance_rows(flights, binding, values)}
    assert rows["disturbance_Y"].status == "fail" and rows["disturbance_Y"].cause == "sign flipped?"
    assert rows["disturbance_Z"].status == "fail" and "0.001x" in rows["disturbance_Z"].detail
    assert rows["disturbance_moment"].status == "pass"
    unbound = replace(binding, bindings={k: v for k, v in binding.bindings.items() if k != "M_dist"})
    assert {r.name: r.status for r in _disturbance_rows(flights, unbound, values)}["disturbance_moment"] == "n/a"
