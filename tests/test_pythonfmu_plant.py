"""A plant made with pythonfmu (the test extra installs it; a missing package fails here, it is never skipped):
it binds by its contract names, passes the conformance rows, is contact case (c) (a Boolean contact flag, its own
ground contact, no contact-instant values) and gives the built-in plant's touchdown within 1e-3 m/s."""

from __future__ import annotations

import math

import pytest
from pyplant import build_pyplant

from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.check import check_plant
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import validate_scenario


@pytest.fixture(scope="module")
def pyfmu(tmp_path_factory):
    return build_pyplant(tmp_path_factory.mktemp("pythonfmu"))


def test_a_pythonfmu_plant_passes_the_contract_as_case_c(pyfmu):
    result = check_plant(pyfmu)
    assert result.problems == [] and result.report.contact_case == "c"
    assert {r.status for r in result.report.rows} == {"pass", "n/a"}  # n/a: no geometry outputs
    assert "phi -> 'phi': no unit declared; taken as rad" in result.warnings  # pythonfmu declares none


@pytest.mark.parametrize("keys", [{"h0_m": 3.0}, {"h0_m": 4.0, "slope_deg": 15.0, "phi0_deg": 2.0}])
def test_a_pythonfmu_plant_lands_like_the_builtin_plant(pyfmu, keys):
    sc = validate_scenario({"id": "py", "duration_s": 60.0, **keys})
    plant = get_plant(pyfmu)
    a, r = run_scenario(sc, plant).metrics, run_scenario(sc, get_plant(ensure_fmu(2))).metrics
    assert a["end_reason"] == r["end_reason"] == "touchdown" and plant.touchdown_predicted
    for name in ("vz_touchdown", "vy_touchdown"):
        assert abs(a[name] - r[name]) <= 1e-3, (name, a[name], r[name])
    assert math.isclose(a["t_touchdown"], r["t_touchdown"], abs_tol=1e-6)
