"""Batched lockstep landings (verification/cosim/lockstep.py) against the same landings flown one at a time.

The reference is the runner's one-landing path (``run_scenario``, the scalar sensor layer and controllers). Every
landing of a batch must end for the same reason with the same events, verdicts and metrics (to 1e-9 relative:
numpy's trigonometric and exponential functions may differ from :mod:`math` in the last bit), over the default
verification set's INDI and PID scenarios and dispersed campaign draws (sensor noise, camera delay and rate,
plant dispersions, every end reason the draws reach).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from slopeland.fmus.build import ensure_fmu
from slopeland.verification.campaign.spec import load_campaign, resolve_spec_path
from slopeland.verification.cosim.lockstep import fly_lockstep, group_key
from slopeland.verification.cosim.plant import get_plant, get_plants
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import load_scenario_set
from slopeland.verification.engine.plan import default_scenarios_path
from slopeland.verification.monitors.requirements import evaluate_all, load_requirements
from slopeland.verification.monitors.sources import BUILTIN, as_sources

RTOL = 1e-9
TIMING = {"wall_s"}


def close(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=RTOL, abs_tol=1e-12)
    return a == b


def assert_same_landing(batched, alone) -> None:
    sid = alone.info.scenario_id
    assert batched.metrics["end_reason"] == alone.metrics["end_reason"], sid
    for name, value in alone.metrics.items():
        if name not in TIMING:
            assert close(batched.metrics[name], value), (sid, name, batched.metrics[name], value)
    assert batched.events.keys() == alone.events.keys()
    for name, value in alone.events.items():
        assert (value is None) == (batched.events[name] is None) and (
            value is None or close(batched.events[name], value)
        ), (sid, name)
    assert batched.columns.keys() == alone.columns.keys(), sid
    for name, column in alone.columns.items():
        np.testing.assert_allclose(batched.columns[name], column, rtol=RTOL, atol=1e-9, err_msg=f"{sid}: {name}")
    assert batched.scenario["plant_parameters_flown"] == alone.scenario["plant_parameters_flown"]


def fly_both(scenarios, version=3):
    fmu = ensure_fmu(version)
    alone = [run_scenario(s, get_plant(fmu)) for s in scenarios]
    batched = fly_lockstep(scenarios, get_plants(fmu, None, len(scenarios)))
    return batched, alone


def grouped(scenarios):
    groups: dict = {}
    for s in scenarios:
        key = group_key(s)
        if key is not None:
            groups.setdefault(key, []).append(s)
    return list(groups.values())


def test_the_default_sets_indi_and_pid_scenarios_land_as_they_land_alone():
    requirements = load_requirements(as_sources(BUILTIN))
    groups = grouped(load_scenario_set(default_scenarios_path()))
    assert sum(len(g) for g in groups) >= 15 and len(groups) >= 2  # INDI and PID variants, more than one group
    for group in groups:
        batched, alone = fly_both(group)
        for b, a, s in zip(batched, alone, group, strict=True):
            assert_same_landing(b, a)
            va, vb = (evaluate_all(requirements, t, s.id, s.tags) for t in (a, b))
            assert [(v.requirement_id, v.passed) for v in vb] == [(v.requirement_id, v.passed) for v in va]


@pytest.mark.parametrize("version", [3, 2])
def test_dispersed_draws_land_as_they_land_alone(version):
    spec = load_campaign(resolve_spec_path("dispersed"))
    scenarios = [spec.scenario(k) for k in range(100 if version == 3 else 30)]
    (group,) = grouped(scenarios)
    batched, alone = fly_both(group, version)
    reasons = {a.metrics["end_reason"] for a in alone}
    assert len(reasons) >= 2, reasons  # landings end differently within one batch
    for b, a in zip(batched, alone, strict=True):
        assert_same_landing(b, a)
