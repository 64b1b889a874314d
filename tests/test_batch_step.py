"""The batched-stepping shim (verification/cosim/batch_step.c): K FMU instances, one native call per step.

The reference is each instance stepped on its own: the built-in plant through FMPy's own ``FMU2Slave`` /
``FMU3Slave`` wrappers (tests/fmu_support.py's :class:`Lander`), the fault plant through the runner's one-instance
path (``FMUInstance.set_inputs`` / ``do_step`` / ``read``). The same native model code runs either way, so the
outputs must agree bit for bit; an instance that fails must leave the batch alone, with the reason the
one-instance path gives.
"""

from __future__ import annotations

import numpy as np
import pytest
from faultplant import MASS_FMI_ERROR, MASS_OK, build_faultplant
from fmu_support import FMI_VERSIONS, fmi_id, open_lander, parameters

from slopeland.fmus.build import ensure_fmu
from slopeland.fmus.variables import BY_NAME, PARAMETER_DEFAULTS
from slopeland.verification.cosim.batch_step import BatchStep
from slopeland.verification.cosim.plant import get_plant

STEP_S = 0.01
HOVER_N = PARAMETER_DEFAULTS["m"] * 3.721
#: Per instance: parameters that differ (start height, gravity, initial roll) and constant commands (u1 [N], u2 [N.m]);
#: the first hovers (never lands), the others land within the 3 s flown.
CASES = (
    (dict(Z0=10.0, g=3.721), (HOVER_N, 0.0)),
    (dict(Z0=4.0, g=1.62, phi0=0.2), (0.3, 0.002)),
    (dict(Z0=7.5, g=9.81, phi0=-0.1), (2.5, -0.004)),
    (dict(Z0=2.0, g=3.721), (0.0, 0.0)),
)


def started(plant, p: dict[str, float], u: tuple[float, float]):
    """A new instance of ``plant``'s FMU with parameters ``p`` and inputs ``u`` set, initialised and read."""
    inst = plant.make_instance()
    inst.begin({BY_NAME[name].value_reference: value for name, value in p.items()}, 0.0)
    inst.set_inputs(*u)
    inst.end_initialization()
    inst.read()
    return inst


@pytest.mark.parametrize("version", FMI_VERSIONS, ids=fmi_id)
def test_a_batch_steps_every_instance_as_fmpy_steps_it_alone(version):
    plant = get_plant(ensure_fmu(version))
    instances = [started(plant, parameters(**p), u) for p, u in CASES]
    batch = BatchStep(instances)
    batch.inputs[:, :2] = [u for _, u in CASES]
    names = {v.value_reference: v.name for v in BY_NAME.values()}
    read = [names[vr] for vr in instances[0].entry_points().read_vrs]
    n = 300  # through touchdown for the lower, faster-falling cases
    rows = np.empty((n, len(CASES), len(read)))
    contact = np.empty((n, len(CASES)), dtype=bool)
    for k in range(n):
        assert step(batch, k) == 0
        rows[k], contact[k] = batch.reals, batch.bools[:, 0] != 0
    assert contact[-1].any() and not contact[-1].all()  # some landed, some still flying: both paths compared
    for i, (p, u) in enumerate(CASES):
        with open_lander(version, f"alone-{i}") as alone:
            alone.initialize(parameters(**p), *u)
            expected = alone.trajectory(STEP_S, n, tuple(read))[1:]
            np.testing.assert_array_equal(rows[:, i], expected)
            assert contact[-1, i] == alone.contact
    for inst in instances:
        inst.free()


@pytest.mark.parametrize("version", FMI_VERSIONS, ids=fmi_id)
def test_an_inactive_instance_is_left_where_it_was(version):
    plant = get_plant(ensure_fmu(version))
    instances = [started(plant, parameters(**p), u) for p, u in CASES[:2]]
    batch = BatchStep(instances)
    batch.inputs[:, :2] = [u for _, u in CASES[:2]]
    for k in range(10):
        step(batch, k)
    batch.active[1] = 0
    held = batch.reals[1].copy()
    for k in range(10, 20):
        step(batch, k)
    np.testing.assert_array_equal(batch.reals[1], held)
    instances[1].read()  # the instance itself did not move either: its own read gives the held row
    np.testing.assert_array_equal(np.frombuffer(instances[1].reals), held)
    assert batch.error(1) is None
    for inst in instances:
        inst.free()


def step(batch: BatchStep, k: int) -> int:
    """Step k of every instance of ``batch`` (all at t = k * STEP_S)."""
    batch.times_s[:] = k * STEP_S
    return batch.step(STEP_S)


@pytest.mark.parametrize("version", FMI_VERSIONS, ids=fmi_id)
def test_each_instance_steps_from_its_own_time(version, tmp_path):
    plant = get_plant(build_faultplant(tmp_path, version))
    instances = [started(plant, {"m": MASS_FMI_ERROR}, (1.0, 0.0)) for _ in range(2)]
    batch = BatchStep(instances)
    batch.inputs[:] = 1.0, 0.0
    batch.times_s[:] = 0.0, 0.03  # the second landing started three steps earlier
    failed = []
    for _ in range(8):
        failed.append(batch.step(STEP_S))
        batch.times_s += STEP_S
    assert failed == [0, 0, 1, 0, 0, 1, 0, 0]  # each instance's fault in its own doStep from t = 0.05 s
    assert "0.05" in str(batch.error(0)) and "0.05" in str(batch.error(1))
    for inst in instances:
        inst.free()


@pytest.mark.parametrize("version", FMI_VERSIONS, ids=fmi_id)
def test_a_failing_instance_leaves_the_batch_with_its_reason_and_the_others_fly_on(version, tmp_path):
    plant = get_plant(build_faultplant(tmp_path, version))
    masses = (MASS_OK, MASS_FMI_ERROR, MASS_OK)
    inputs = ((1.0, 0.0), (1.0, 0.0), (2.0, 0.001))
    instances = [started(plant, {"m": m}, u) for m, u in zip(masses, inputs, strict=True)]
    batch = BatchStep(instances)
    batch.inputs[:] = inputs
    failed = [step(batch, k) for k in range(20)]
    assert failed == [0] * 5 + [1] + [0] * 14  # the fault strikes in the doStep starting at t = 0.05 s
    assert batch.active.tolist() == [1, 0, 1]
    assert batch.error(0) is None and batch.error(2) is None
    reason = str(batch.error(1))
    assert reason.startswith("doStep at t = 0.05 s returned Error"), reason
    for i in (0, 2):  # the survivors: as the one-instance path flies them
        alone = started(plant, {"m": masses[i]}, inputs[i])
        for k in range(20):
            alone.set_inputs(*inputs[i])
            alone.do_step(k * STEP_S, STEP_S)
        alone.read()
        np.testing.assert_array_equal(batch.reals[i], np.frombuffer(alone.reals))
        alone.free()
    for inst in instances:
        inst.free()


def test_instances_of_different_fmi_versions_are_not_batched():
    a = started(get_plant(ensure_fmu(3)), parameters(), (0.0, 0.0))
    b = started(get_plant(ensure_fmu(2)), parameters(), (0.0, 0.0))
    with pytest.raises(ValueError, match="one FMI version"):
        BatchStep([a, b])
    a.free()
    b.free()


def test_the_shim_without_a_compiler_is_one_error_line(tmp_path, monkeypatch):
    from slopeland.errors import FMUError
    from slopeland.verification.cosim.batch_step import native_library

    monkeypatch.setenv("SLOPELAND_BUILD_DIR", str(tmp_path / "build"))
    monkeypatch.setenv("CC", str(tmp_path / "no-such-cc"))
    native_library.cache_clear()
    try:
        with pytest.raises(FMUError, match=r"^C compiler '.*no-such-cc' not found \(set \$CC\)"):
            native_library()
    finally:
        native_library.cache_clear()  # the next test loads the real shim again
    assert not list((tmp_path / "build").rglob("*.so"))
