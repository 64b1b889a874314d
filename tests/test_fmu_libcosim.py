"""The FMI 2.0 plant runs under a second, independent master: libcosim (Open Simulation Platform, via libcosimpy).

Closed forms as reference: a tilted constant thrust (quadratic Y, Z) and a free fall onto the terrain whose
touchdown instant and latched state are known exactly.
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip(
    "libcosimpy", reason="libcosimpy (the independent libcosim master) is not installed here", exc_type=ImportError
)
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from slopeland.fmus.build import ensure_fmu
from slopeland.fmus.variables import BY_NAME

NS = 1_000_000_000
STEP_NS = 10_000_000  # 10 ms communication step
G, M = BY_NAME["g"].start, BY_NAME["m"].start


def vr(name: str) -> int:
    return BY_NAME[name].value_reference


def simulate(initial: dict[str, float], inputs: dict[str, float], until_s: float, outputs: list[str]) -> list[float]:
    """Run Lander2D_fmi2.fmu in libcosim until ``until_s`` and return the last values of ``outputs``."""
    execution = CosimExecution.from_step_size(STEP_NS)
    slave = execution.add_local_slave(CosimLocalSlave(fmu_path=str(ensure_fmu(2)), instance_name="lander"))
    assert slave >= 0
    for name, value in initial.items():
        assert execution.real_initial_value(slave, vr(name), value)
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    assert execution.add_manipulator(manipulator) and execution.add_observer(observer)
    assert manipulator.slave_real_values(slave, [vr(n) for n in inputs], list(inputs.values()))
    assert execution.simulate_until(round(until_s * NS))
    return observer.last_real_values(slave, [vr(n) for n in outputs])


def test_tilted_constant_thrust_matches_the_closed_form() -> None:
    phi0, u1, t = 0.1, 3.0, 2.0
    y, z, vy, vz = simulate({"phi0": phi0, "Z0": 20.0}, {"u1": u1, "u2": 0.0}, t, ["Y", "Z", "vY", "vZ"])
    ay, az = -u1 / M * math.sin(phi0), u1 / M * math.cos(phi0) - G
    assert y == pytest.approx(0.5 * ay * t * t, abs=1e-9)
    assert z == pytest.approx(20.0 + 0.5 * az * t * t, abs=1e-9)
    assert (vy, vz) == pytest.approx((ay * t, az * t), abs=1e-9)


def test_free_fall_touchdown_is_located_and_latched_under_libcosim() -> None:
    z0, h_contact = 5.0, BY_NAME["h_contact"].start
    t_contact = math.sqrt(2.0 * (z0 - h_contact) / G)  # level vehicle, flat terrain: h_L = h_R = Z
    values = simulate({"Z0": z0}, {"u1": 0.0, "u2": 0.0}, t_contact + 0.5, ["t_contact", "Z", "vZ", "vZ_contact"])
    t_c, z, vz, vz_contact = values
    assert t_c == pytest.approx(t_contact, abs=1e-9)
    assert z == pytest.approx(h_contact, abs=1e-9)  # held at the contact instant, no penetration
    assert vz == vz_contact == pytest.approx(-G * t_contact, abs=1e-9)
