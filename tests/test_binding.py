"""External plants bound correctly: start-up after initialisation, automatic bindings, units, duplicates,
unloadable FMUs refused before any landing, and agreement with the built-in plant over a grid.

The independent plant is AltLander (tests/fixtures/altplant: other names, roll in degrees, states only, its own
integrator), built in the variants that compute their outputs only on leaving initialisation.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from altplant import (
    FROM_PARAMETERS,
    MAPPING,
    STALE_DEFAULTS,
    ZEROS,
    build_altplant,
    corrupt_binary,
    with_model_description,
    wrong_elf_class,
)
from fmu_support import AGREEMENT_TOLERANCES

from slopeland.errors import ConfigError, FMUError
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.mapping import bind_plant, inspect_binding
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import validate_scenario

M_KG, G_MPS2 = 0.7, 3.721  # contract defaults (the controller's model too)
DEG = math.pi / 180.0
REQUIRED = ("u1", "u2", "Y", "Z", "phi", "vY", "vZ", "omega")


@pytest.fixture(scope="module")
def alt_variants(tmp_path_factory) -> dict[int, Path]:
    root = tmp_path_factory.mktemp("altvariants")
    return {
        mode: build_altplant(root / str(mode), init_outputs=mode) for mode in (FROM_PARAMETERS, STALE_DEFAULTS, ZEROS)
    }


def write_map(tmp_path: Path, edits: dict[str, str | None], name: str = "map.toml") -> Path:
    """AltLander's mapping with some entries replaced (value: the TOML right-hand side) or removed (None)."""
    lines = []
    for line in MAPPING.read_text().splitlines():
        key = line.split("=")[0].strip()
        if key in edits:
            if edits[key] is not None:
                lines.append(f"{key} = {edits[key]}")
            continue
        lines.append(line)
    lines += [f"{k} = {v}" for k, v in edits.items() if v is not None and not any(x.startswith(f"{k} ") for x in lines)]
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def scenario(**keys) -> object:
    return validate_scenario({"id": "t", "duration_s": 60.0, **keys})


# ---------------------------------------------------------------- start-up: outputs only after initialisation
@pytest.mark.parametrize("mode", [STALE_DEFAULTS, ZEROS], ids=["stale-defaults", "zeros"])
def test_first_command_comes_from_outputs_read_after_initialisation(alt_variants, mode):
    plant = get_plant(alt_variants[mode], MAPPING)
    trace = run_scenario(scenario(h0_m=5.0, Y0_m=2.0), plant)
    # INDI at rest: u1 = m g + k1 theta* m h0 (y1 = 0, y1_dot = 0, g1 = 1 / (m h0)); from h0 = 5 m: 1.9047 N
    assert trace.columns["u1"][0] == pytest.approx(M_KG * G_MPS2 + 1.0 * (-0.2) * M_KG * 5.0, rel=1e-12)
    assert trace.columns["Y"][0] == 2.0 and trace.columns["h"][0] == pytest.approx(5.0, rel=1e-12)
    assert trace.metrics["end_reason"] == "touchdown"  # not "envelope: |Y - Y0| = 2.0 m"
    assert abs(trace.metrics["y_drift"]) < 1e-9


def test_nominal_command_is_set_during_initialisation(alt_variants):
    """What the FMU saw during initialisation is the controller's nominal command (hover thrust, no moment)."""
    from slopeland.verification.cosim import runner

    seen = []
    plant = get_plant(alt_variants[FROM_PARAMETERS], MAPPING)
    original = plant.set_inputs

    def spy(u1, u2):
        seen.append((plant._instance.initialized, u1, u2))
        original(u1, u2)

    plant.set_inputs = spy
    try:
        runner.run_scenario(scenario(h0_m=5.0, duration_s=0.02), plant)
    finally:
        del plant.set_inputs
    assert seen[0] == (False, M_KG * G_MPS2, 0.0)  # inside initialisation
    assert seen[1][0] is True and seen[1][1] == pytest.approx(M_KG * G_MPS2 - 0.2 * M_KG * 5.0)


# ---------------------------------------------------------------- agreement over the grid
TOLERANCES = AGREEMENT_TOLERANCES
GRID = list(itertools.product((2.0, 5.0, 10.0), (0.0, 1.0), (0.0, 3.0), (0.0, 20.0)))


def test_independent_plant_gives_the_builtin_metrics_over_the_grid(alt_variants):
    alt = get_plant(alt_variants[STALE_DEFAULTS], MAPPING)
    ref = get_plant(ensure_fmu(2))
    for h0, Y0, phi0, slope in GRID:
        sc = scenario(h0_m=h0, Y0_m=Y0, phi0_deg=phi0, slope_deg=slope)
        a, r = run_scenario(sc, alt).metrics, run_scenario(sc, ref).metrics
        where = f"h0={h0} Y0={Y0} phi0={phi0} slope={slope}"
        assert a["end_reason"] == r["end_reason"] == "touchdown", where
        for name, tol in TOLERANCES.items():
            assert (a[name] is None) == (r[name] is None), f"{where}: {name}"
            if r[name] is not None:
                assert abs(a[name] - r[name]) <= tol, f"{where}: {name} {a[name]!r} vs {r[name]!r}"


# ---------------------------------------------------------------- binding: automatic, opt-out, units, duplicates
def test_contract_names_bind_without_a_mapping_entry(tmp_path):
    fmi2 = ensure_fmu(2)
    only_required = tmp_path / "required.toml"
    only_required.write_text("".join(f'{n} = "{n}"\n' for n in REQUIRED))
    binding = bind_plant(fmi2, only_required)
    assert binding.bindings["alpha"].automatic and not binding.bindings["u1"].automatic
    sloped = scenario(slope_deg=20.0)
    mapped = run_scenario(sloped, get_plant(fmi2, only_required)).metrics
    direct = run_scenario(sloped, get_plant(fmi2)).metrics
    assert mapped["end_reason"] == "touchdown" and mapped["alpha_deg"] == pytest.approx(20.0)
    assert {k: v for k, v in mapped.items() if k != "wall_s"} == {k: v for k, v in direct.items() if k != "wall_s"}


def test_opting_out_of_an_automatic_binding_refuses_the_scenario_key_the_user_wrote(tmp_path):
    path = tmp_path / "no_alpha.toml"
    path.write_text("alpha = false\nZ0 = false\n")
    binding = bind_plant(ensure_fmu(2), path)
    assert "alpha" not in binding.bindings and "Z0" not in binding.bindings
    with pytest.raises(ConfigError, match=r"cannot take slope_deg \(needs alpha, Z0\); h0_m \(needs Z0\)"):
        run_scenario(scenario(h0_m=10.0, slope_deg=20.0), get_plant(ensure_fmu(2), path))


def test_degree_roll_mapped_without_scale_is_refused(alt_variants, tmp_path):
    path = write_map(tmp_path, {"phi": '"roll_deg"'})
    with pytest.raises(FMUError, match=r"phi -> 'roll_deg': declared unit 'deg' needs scale 0\.01745329251994"):
        bind_plant(alt_variants[FROM_PARAMETERS], path)


def test_stated_unit_derives_the_factor_and_flies_like_the_explicit_scale(alt_variants, tmp_path):
    fmu = alt_variants[FROM_PARAMETERS]
    stated = write_map(tmp_path, {"phi": '{ name = "roll_deg", unit = "deg" }',
                                  "omega": '{ name = "roll_rate_deg_s", unit = "deg/s" }'}, "stated.toml")  # fmt: skip
    binding = bind_plant(fmu, stated)
    assert binding.bindings["phi"].scale == DEG and binding.bindings["omega"].scale == DEG
    sc = scenario(slope_deg=20.0, phi0_deg=3.0)
    a = run_scenario(sc, get_plant(fmu, stated)).metrics
    b = run_scenario(sc, get_plant(fmu, MAPPING)).metrics
    assert {k: v for k, v in a.items() if k != "wall_s"} == {k: v for k, v in b.items() if k != "wall_s"}


def test_stated_unit_that_contradicts_the_declared_one_is_refused(alt_variants, tmp_path):
    path = write_map(tmp_path, {"phi": '{ name = "roll_deg", unit = "rad" }'})
    with pytest.raises(FMUError, match=r"phi -> 'roll_deg': the mapping says unit 'rad' but the FMU declares 'deg'"):
        bind_plant(alt_variants[FROM_PARAMETERS], path)


def test_unit_of_another_dimension_is_refused(alt_variants, tmp_path):
    path = write_map(tmp_path, {"Z": '"vel_z"'})
    with pytest.raises(FMUError, match=r"Z -> 'vel_z': unit 'm/s' \(m s\^-1\) does not convert to the contract's 'm'"):
        bind_plant(alt_variants[FROM_PARAMETERS], path)


def test_undeclared_unit_is_accepted_with_a_warning(alt_variants, tmp_path):
    bare = with_model_description(alt_variants[FROM_PARAMETERS], tmp_path / "bare.fmu",
                                  lambda text: text.replace('<Real unit="m"/></ScalarVariable>',
                                                            "<Real/></ScalarVariable>", 1))  # fmt: skip
    binding, problems = inspect_binding(bare, MAPPING)
    assert problems == [] and binding.bindings["Y"].unit is None
    assert binding.notes == ("Y -> 'pos_y': no unit declared; taken as m",)


def test_two_contract_names_on_one_variable_are_refused(alt_variants, tmp_path):
    path = write_map(tmp_path, {"Z": '"pos_y"'})
    with pytest.raises(FMUError, match=r"Y and Z -> 'pos_y': one FMU variable cannot play two contract roles"):
        bind_plant(alt_variants[FROM_PARAMETERS], path)


# ---------------------------------------------------------------- unloadable FMUs: exit 2 before any landing
@pytest.fixture(scope="module")
def broken(tmp_path_factory, alt_variants) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("broken")
    good = alt_variants[FROM_PARAMETERS]
    return {
        "corrupt-member": corrupt_binary(good, d / "corrupt.fmu"),
        "wrong-elf-class": wrong_elf_class(good, d / "elfclass.fmu"),
        "missing-symbol": build_altplant(d / "nodostep", omit_do_step=True),
        "guid-mismatch": with_model_description(
            good, d / "guid.fmu", lambda t: t.replace("0c7e4d2a-91f3-4b6e-8d05-3a9b71e2f4c8", "deadbeef-0000-0000")
        ),
    }


REASONS = {
    "corrupt-member": r"cannot extract FMU: ",
    "wrong-elf-class": r"cannot load/instantiate the FMU: .*wrong ELF class",
    "missing-symbol": r"cannot load/instantiate the FMU: .*undefined symbol: fmi2DoStep",
    "guid-mismatch": r"Failed to instantiate model \(FMU says: AltLander: co-simulation only, GUID",
}


@pytest.mark.parametrize("case", list(REASONS))
def test_unloadable_fmu_fails_fmu_check_and_verify_with_exit_2(broken, tmp_path, capsys, case):
    from slopeland.verification.cli import main

    assert main(["fmu", "check", str(broken[case]), "--map", str(MAPPING)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith("slopeland: error: ") and "not usable as a plant" in line
    assert re.search(REASONS[case], line), line
    scenarios = tmp_path / "one.toml"
    scenarios.write_text('[[scenario]]\nid = "flat"\ntags = ["indi"]\nduration_s = 1.0\n')
    out = tmp_path / "out"
    argv = ["verify", "--plant", str(broken[case]), "--map", str(MAPPING), "--scenarios", str(scenarios),
            "--out", str(out), "--no-plots", "--no-rrd"]  # fmt: skip
    assert main(argv) == 2
    assert len(capsys.readouterr().err.splitlines()) == 1
    assert not (out / "results.json").exists()


def test_empty_requirement_file_is_refused(slopeland, tmp_path):
    empty = tmp_path / "empty.toml"
    empty.write_text("# nothing here\n")
    proc = slopeland("verify", "--requirements", empty, "--out", tmp_path / "out")
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [f"slopeland: error: {empty}: no requirements to verify (empty)"]


# ---------------------------------------------------------------- a controller without the signals a requirement needs
class Hover:
    """A user's controller: hover thrust with a slow descent, no roll control and no ``roll_engaged`` signal."""

    signal_names = ("k",)

    def configure(self, settings):
        self.k = 0

    def reset(self, t0_s, measurements):
        self.k = 0

    def step(self, t_s, measurements):
        self.k += 1
        return M_KG * G_MPS2 * (0.98 if measurements.h > 0.6 else 1.0), 0.0

    def signal_values(self):
        return (float(self.k),)


def test_requirement_needing_a_missing_signal_is_unverifiable_not_a_crash(slopeland, tmp_path):
    scenarios = tmp_path / "mine.toml"
    scenarios.write_text('[[scenario]]\nid = "mine"\ntags = ["indi"]\nh0_m = 2.0\nduration_s = 30.0\n'
                         'controller = { name = "test_binding:Hover" }\n')  # fmt: skip
    out = tmp_path / "out"
    proc = slopeland("verify", "--scenarios", scenarios, "--out", out, "--no-plots", "--no-rrd")
    assert proc.returncode in (0, 1), proc.stderr
    doc = json.loads((out / "results.json").read_text())
    (verdict,) = [v for v in doc["scenarios"][0]["verdicts"] if v["requirement_id"] == "LND-ATT-002"]
    assert verdict["unverifiable"] is True and verdict["passed"] is False
    assert verdict["reason"] == "controller test_binding:Hover has no signal roll_engaged"
    assert doc["scenarios"][0]["cells"]["LND-ATT-002"].startswith("unverifiable")
    # a "should": reported, not gating (a passing JUnit case that says so); a "must" would be an <error>
    case = next(c for c in ET.parse(out / "junit.xml").iter("testcase") if c.get("name") == "LND-ATT-002")
    props = {p.get("name"): p.get("value") for p in case.iter("property")}
    assert props["verdict"] == "unverifiable" and props["gating"] == "false" and case.find("error") is None
    assert "unverifiable" in proc.stdout


def test_an_unverifiable_must_requirement_gates_like_an_error(slopeland, tmp_path):
    """A "must" requirement needing roll_engaged: unverifiable on a controller without it, JUnit <error>, exit 1."""
    spec = tmp_path / "needs.toml"
    spec.write_text('[LND-X-001]\ntitle = "t"\ntext = "x"\nrationale = "r"\nseverity = "must"\napplies_to = ["all"]\n'
                    'unit = "m"\nformula = "always (h * roll_engaged <= 2)"\n')  # fmt: skip
    scenarios = tmp_path / "mine.toml"
    scenarios.write_text('[[scenario]]\nid = "mine"\nh0_m = 2.0\nduration_s = 30.0\n'
                         'controller = { name = "test_binding:Hover" }\n')  # fmt: skip
    out = tmp_path / "out"
    proc = slopeland("verify", "--requirements", spec, "--scenarios", scenarios, "--out", out, "--no-plots",
                     "--no-rrd")  # fmt: skip
    assert proc.returncode == 1, proc.stderr
    case = next(c for c in ET.parse(out / "junit.xml").iter("testcase") if c.get("name") == "LND-X-001")
    error = case.find("error")
    assert error.get("type") == "Unverifiable" and "has no signal roll_engaged" in error.get("message")
