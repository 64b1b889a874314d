"""Batched lockstep landings (verification/cosim/lockstep.py) against the same landings flown one at a time.

The reference is the runner's one-landing path (``run_scenario``, the scalar sensor layer and controllers). Every
landing of a batch must end for the same reason with the same events, verdicts and metrics (to 1e-9 relative:
numpy's trigonometric and exponential functions may differ from :mod:`math` in the last bit), over the default
verification set's INDI, PID, indi-soft and indi-flow scenarios and dispersed campaign draws (sensor noise,
camera delay and rate, plant dispersions, every end reason the draws reach).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from slopeland.fmus.build import ensure_fmu
from slopeland.verification.campaign.spec import load_campaign, resolve_spec_path
from slopeland.verification.cosim import lockstep
from slopeland.verification.cosim.lockstep import fly_lockstep, group_key
from slopeland.verification.cosim.plant import get_plant, get_plants
from slopeland.verification.cosim.runner import run_scenario
from slopeland.verification.cosim.scenario import load_scenario_set, validate_scenario
from slopeland.verification.engine import Keep, LandingTask, RunInputs
from slopeland.verification.engine.fly import fly_batch
from slopeland.verification.engine.plan import default_scenarios_path
from slopeland.verification.monitors.sources import BUILTIN, as_sources

RTOL = 1e-9
DURATION_S = 8.0
"""The dispersed draws' time limit here (the campaign's is 60 s): the landings that hover end at 800 steps."""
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


@pytest.fixture
def whole_batches(monkeypatch):
    """Batches fly until their last landing ends (no stragglers flown again alone)."""
    monkeypatch.setattr(lockstep, "STRAGGLERS", 0)


pytestmark = pytest.mark.xdist_group("default-verify")
"""Beside the session's one ``slopeland verify`` of the default set (its landings flew one at a time)."""


def test_the_default_sets_batchable_scenarios_land_as_they_landed_alone(default_verify, whole_batches):
    """The engine's worker function on the default set's groups (a whole batch each, no landing left to fly
    alone; a verify set is too small to batch by default, so ``slopeland verify`` flew them one at a time): the
    same end reasons, metrics, events and verdicts as in its results.json. Left out are the one landing that
    hovers to its 120 s limit (sense-delay-slope20-indi, 12,000 steps; landings ending at their limit in a batch
    are the dispersed draws' test) and the two slowest descents (-0.1 1/s from 10 m, INDI and PID, 4,600-4,700
    steps): a batch lasts as long as its longest landing (the default set's 8 INDI landings took 1.77 s in one
    batch with them, 0.33 s one at a time)."""
    _, out = default_verify
    verified = {s["id"]: s for s in json.loads((out / "results.json").read_text())["scenarios"]}
    inputs = RunInputs.of(ensure_fmu(3), None, as_sources(BUILTIN))
    hovering = {sid for sid, s in verified.items() if s["metrics"]["end_reason"] == "time_limit"}
    assert len(hovering) == 1
    slowest = {sid for sid, s in verified.items() if s["metrics"]["steps"] > 3500}  # (see the docstring)
    groups = grouped(s for s in load_scenario_set(default_scenarios_path()) if s.id not in hovering | slowest)
    assert sum(len(g) for g in groups) >= 30 and len(groups) >= 4  # INDI, PID, indi-soft and indi-flow variants
    reasons = set()
    for group in groups:
        for landing in fly_batch(tuple(LandingTask(k, s, Keep(), inputs) for k, s in enumerate(group))):
            record, alone = landing.record, verified[landing.scenario_id]
            reasons.add(record["metrics"]["end_reason"])
            assert record["error"] == alone["error"] and record["events"].keys() == alone["events"].keys()
            assert record["metrics"]["end_reason"] == alone["metrics"]["end_reason"], landing.scenario_id
            for name, value in alone["metrics"].items():
                if name not in TIMING:
                    assert close(record["metrics"][name], value), (landing.scenario_id, name)
            assert [(v["requirement_id"], v["passed"]) for v in record["verdicts"]] == [
                (v["requirement_id"], v["passed"]) for v in alone["verdicts"]], landing.scenario_id  # fmt: skip
    assert {"touchdown", "abort"} <= reasons  # (indi-flow aborts the default set's steepest slopes)


def dispersed(count: int) -> list:
    """The first ``count`` draws of the dispersed campaign, each with the time limit :data:`DURATION_S`."""
    spec = load_campaign(resolve_spec_path("dispersed"))
    return [validate_scenario({**spec.scenario_data(k), "duration_s": DURATION_S}, f"scenario {k}")
            for k in range(count)]  # fmt: skip


@pytest.fixture(scope="module")
def dispersed_alone() -> tuple[list, list]:
    """200 dispersed draws and their landings flown one at a time (the FMI 3 plant), once for the module."""
    (group,) = grouped(dispersed(200))
    return group, [run_scenario(s, get_plant(ensure_fmu(3))) for s in group]


@pytest.mark.parametrize("version", [3, 2])
def test_dispersed_draws_land_as_they_land_alone(version, whole_batches, dispersed_alone):
    if version == 3:
        group, alone = dispersed_alone
        batched = fly_lockstep(group, get_plants(ensure_fmu(3), None, len(group)))
    else:
        (group,) = grouped(dispersed(16))
        batched, alone = fly_both(group, version)
    reasons = {a.metrics["end_reason"] for a in alone}
    assert len(reasons) >= 2, reasons  # landings end differently within one batch
    for b, a in zip(batched, alone, strict=True):
        assert_same_landing(b, a)


@pytest.mark.parametrize("campaign", ["dispersed-soft", "dispersed-flow"])
def test_dispersed_soft_and_flow_draws_land_as_they_land_alone(campaign, whole_batches):
    """The batched indi-soft and indi-flow (controller/lockstep_soft.py, lockstep_flow.py) on 8 draws each in 6
    refilled slots: late, noisy frames at each landing's own camera rate and delay, slopes to 30 deg, each
    landing's own plan, roll and terminal law (indi-flow: its own height and slope fits); every landing as it
    flies alone (the default set's indi-soft and indi-flow scenarios, aborts included, are in the test of the
    default set above)."""
    spec = load_campaign(resolve_spec_path(campaign))
    group = [validate_scenario(spec.scenario_data(k), f"scenario {k}") for k in range(8)]
    assert len(grouped(group)) == 1
    alone = [run_scenario(s, get_plant(ensure_fmu(3))) for s in group]
    batched = fly_lockstep(group, get_plants(ensure_fmu(3), None, 6))
    assert {a.events["final_phase"] is not None for a in alone} == {True}
    for b, a in zip(batched, alone, strict=True):
        assert_same_landing(b, a)


@pytest.mark.parametrize(("variant", "version"), [("values", 2), ("values_milli", 3)])
def test_an_external_plant_reporting_contact_values_flies_in_batches_as_alone(variant, version, tmp_path,
                                                                              whole_batches):  # fmt: skip
    """ContractLander (tests/contractplant.py) binds without the built-in's outputs: only its states and contact
    values, its inputs in N and N.m or in mN and N.mm. In a batch its rows are converted and completed for all
    slots at once (camera geometry from the states at each landing's slope, applied inputs from the commands);
    every landing as it flies alone."""
    from contractplant import build_contractplant

    fmu = build_contractplant(tmp_path / variant, variant, version)
    mapping = None
    if variant == "values_milli":
        mapping = tmp_path / "milli.toml"
        mapping.write_text('u1 = { name = "u1", unit = "mN" }\nu2 = { name = "u2", scale = 0.001 }\n')
    plant = get_plant(fmu, mapping)
    assert plant.batchable and not plant._direct  # (the converting path, not the built-in's)
    spec = load_campaign(resolve_spec_path("dispersed"))
    draws = [spec.scenario_data(k) for k in range(10)]
    for data in draws:  # (ContractLander has no thrust lag: the draws keep their mass and inertia)
        data["plant"].pop("tau_u1", None)
    (group,) = grouped([validate_scenario({**d, "duration_s": 30.0}, d["id"]) for d in draws])
    alone = [run_scenario(s, plant) for s in group]
    batched = fly_lockstep(group, get_plants(fmu, mapping, 4))
    assert {a.metrics["end_reason"] for a in alone} == {"touchdown", "envelope"}
    for a in alone:  # the applied inputs it does not report: each row's the command held over the step before it
        assert a.columns["u2_applied"][0] == 0.0  # (row 0: the command set at initialisation, u2 = 0)
        np.testing.assert_array_equal(a.columns["u1_applied"][1:], a.columns["u1"][:-1])
        np.testing.assert_array_equal(a.columns["u2_applied"][1:], a.columns["u2"][:-1])
    for b, a in zip(batched, alone, strict=True):
        assert_same_landing(b, a)


def test_a_batch_stops_when_a_few_still_fly_and_leaves_those_to_fly_alone(dispersed_alone):
    """40 draws that touch down (each at its own step; landings that fly to the time limit all end on the same
    step): the batch stops when a few are left, the longest, and those fly alone."""
    touching = [i for i, a in enumerate(dispersed_alone[1]) if a.metrics["end_reason"] == "touchdown"][:40]
    group, alone = ([x[i] for i in touching] for x in dispersed_alone)
    batched = fly_lockstep(group, get_plants(ensure_fmu(3), None, len(group)))
    steps = np.array([len(a) for a in alone])
    left = [i for i, b in enumerate(batched) if b is None]
    assert 0 < len(left) <= min(lockstep.STRAGGLERS, len(group) // 8)  # the batch stopped with these few flying
    assert steps[left].min() >= np.delete(steps, left).max()  # those were the longest landings
    for b, a in zip(batched, alone, strict=True):
        if b is not None:
            assert_same_landing(b, a)


def test_slots_refilled_as_landings_end_fly_each_landing_as_it_flies_alone(dispersed_alone):
    """80 landings through 16 slots: each landing that ends gives its slot to the next (its own settings, noise,
    delays, parameters and step count from step 0), and every landing flies as it flies alone."""
    group, alone = (x[:80] for x in dispersed_alone)
    batched = fly_lockstep(group, get_plants(ensure_fmu(3), None, 16))
    left = [i for i, b in enumerate(batched) if b is None]
    assert len(left) <= min(lockstep.STRAGGLERS, 16 // 8)  # only those still flying when none waited
    for b, a in zip(batched, alone, strict=True):
        if b is not None:
            assert_same_landing(b, a)


def test_a_batch_beyond_the_maximum_is_capped_with_a_note(capsys):
    from slopeland.verification.engine.run import MAX_BATCH, executor_for
    from slopeland.verification.options import Where

    with executor_for(Where(serial=True, batch=MAX_BATCH + 1), 10, None) as executor:
        assert executor.batch == MAX_BATCH
    assert f"--batch {MAX_BATCH + 1} capped at {MAX_BATCH}" in capsys.readouterr().err
    with executor_for(Where(serial=True, batch=7), 10, None) as executor:
        assert executor.batch == 7
    assert capsys.readouterr().err == ""


def test_a_plan_smaller_than_the_batch_flies_in_shares_or_alone():
    """--batch K gives no batch more than each worker's share of the plan (one batch of a falsification
    generation left the other worker idle and flew 1.6x slower than one at a time), and a share below
    SHARED_BATCH_MIN flies one landing at a time (a batch of few slots costs more than its landings alone)."""
    from types import SimpleNamespace

    from slopeland.verification.engine.run import BATCH, SHARED_BATCH_MIN, _batch_size

    two = SimpleNamespace(workers=2, batch=64)
    assert _batch_size(two, 1000) == 64 and _batch_size(two, 128) == 64  # every worker gets a full batch
    assert _batch_size(two, 100) == 50 and _batch_size(two, 2 * SHARED_BATCH_MIN) == SHARED_BATCH_MIN
    assert _batch_size(two, 12) == 1 and _batch_size(two, 2 * SHARED_BATCH_MIN - 2) == 1  # a generation
    assert _batch_size(SimpleNamespace(workers=2, batch=5), 10) == 5  # an explicit small batch that fits
    assert _batch_size(SimpleNamespace(workers=1, batch=64), None) == 64  # (a plan of unknown size)
    default = SimpleNamespace(workers=2, batch=None)
    assert _batch_size(default, 4 * BATCH) == BATCH and _batch_size(default, 4 * BATCH - 1) == 1
