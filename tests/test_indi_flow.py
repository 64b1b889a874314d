"""``indi-flow`` (controller/indi_flow.py): ``indi-soft`` on its own height and slope estimates, both oracles off.

The default set's four flow cases (the paper's flat and 10/20/30 deg slopes, ideal sensing) land within every
must, the strict limits and the estimator requirements; and the controller reads no oracle: whatever the height
and slope sources give it, its commands are the same.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from slopeland.errors import ConfigError
from slopeland.fmus.build import ensure_fmu
from slopeland.verification.cosim.plant import get_plant
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import validate_scenario

pytestmark = pytest.mark.xdist_group("default-verify")
"""Beside the session's one ``slopeland verify`` of the default set, which flies the flow cases."""

FLOW_CASES = ("flow-flat", "flow-slope10", "flow-slope20", "flow-slope30")


def test_the_paper_matrix_lands_on_the_flows_alone_within_every_limit(default_verify):
    _, out = default_verify
    scenarios = {s["id"]: s for s in json.loads((out / "results.json").read_text())["scenarios"]}
    for sid in FLOW_CASES:
        verdicts = {v["requirement_id"]: v for v in scenarios[sid]["verdicts"]}
        assert {"EST-H-001", "EST-A-001", "STR-TD-003"} <= set(verdicts), sid  # the estimators' and the strict
        failed = [rid for rid, v in verdicts.items() if not v["passed"]]
        assert failed == [], (sid, failed)
        assert scenarios[sid]["scenario"]["sensors"]["height_source"] == "none"
        assert scenarios[sid]["scenario"]["sensors"]["slope_source"] == "none"


@pytest.mark.parametrize("sources", [{"height_source": "truth", "slope_source": "truth"},
                                     {"height_source": "scaled", "height_scale": 1.5, "slope_source": "assumed",
                                      "slope_assumed_deg": -7.0}])  # fmt: skip
def test_it_reads_no_oracle(sources):
    """The same landing with both oracles off and with them on (true, or biased): the same commands, step by step."""

    def fly(sensors: dict) -> object:
        scenario = {"id": "flow", "slope_deg": 20.0, "controller": {"name": "indi-flow"}, "sensors": sensors}
        return run_scenario(validate_scenario(scenario, "test"), get_plant(ensure_fmu(3)))

    traces = [fly(given) for given in ({"height_source": "none", "slope_source": "none"}, sources)]
    off, on = traces
    assert len(off) == len(on) > 100 and off.metrics["end_reason"] == "touchdown"
    for name in ("u1", "u2", "h_est", "alpha_est"):
        np.testing.assert_array_equal(off.columns[name], on.columns[name], err_msg=name)
    assert not np.array_equal(off.columns["meas_h"], on.columns["meas_h"], equal_nan=True)  # it was given them


@pytest.mark.parametrize("key", ["height_source", "slope_source"])
def test_the_oracle_flown_controllers_still_refuse_to_fly_without_them(key):
    validate_scenario({"controller": {"name": "indi-flow"}, "sensors": {key: "none"}}, "my.toml")  # accepted
    with pytest.raises(ConfigError, match=rf'^my.toml: sensors.{key} = "none": the controller \'indi-soft\''):
        validate_scenario({"controller": {"name": "indi-soft"}, "sensors": {key: "none"}}, "my.toml")
