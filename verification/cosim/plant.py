"""A plant FMU seen through the plant contract: contract units, full output set, touchdown.

For the built-in Lander2D (every contract output present, identity units) the FMU's read buffer *is* the
contract row: nothing is computed per step. For an external plant, missing pieces are filled in here:
- unit conversion (contract = FMU * scale + offset) for mapped outputs;
- camera geometry and divergences from the states with the exact `eq:height` geometry and the scenario's
  b_c and slope, when the FMU does not provide all of them (the camera model of the sensor layer);
- applied inputs taken equal to the commands when the FMU does not report them;
- touchdown from the foot heights when the FMU has no ``contact`` output (:mod:`.touchdown`).
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from slopeland.errors import FMUError
from slopeland.verification.cosim.fmi import FMUInstance
from slopeland.verification.cosim.mapping import (
    CONTACT_VALUES,
    GEOMETRY,
    REAL_OUTPUTS,
    ROW_INDEX,
    STATES,
    PlantBinding,
    bind_plant,
)
from slopeland.verification.cosim.touchdown import TouchdownLocator

_N = len(REAL_OUTPUTS)


def camera_geometry(states: Sequence[float], alpha: float, b_c: float) -> tuple[float, ...]:
    """Exact `eq:height` geometry and ideal divergences of the states (Y, Z, phi, vY, vZ, omega):
    (h, h_L, h_R, hdot, hdot_L, hdot_R, div_L, div_R, ventral)."""
    Y, Z, phi, vY, vZ, omega = states
    ta = math.tan(alpha)
    h = Z - Y * ta
    dh = b_c * math.sin(phi) - b_c * math.cos(phi) * ta
    h_L, h_R = h - dh, h + dh
    hdot = vZ - vY * ta
    dhdot = b_c * omega * math.cos(phi - alpha) / math.cos(alpha)
    hdot_L, hdot_R = hdot - dhdot, hdot + dhdot
    return h, h_L, h_R, hdot, hdot_L, hdot_R, hdot_L / h_L, hdot_R / h_R, vY / h


class Plant:
    """One FMU instance bound to the contract; reused across runs of one process."""

    def __init__(self, binding: PlantBinding) -> None:
        self.binding = binding
        b = binding.bindings
        self._read_names = binding.real_outputs
        real_contact = "contact" in b and not b["contact"].boolean
        self._direct = (
            len(self._read_names) == _N and all(b[n].is_identity() for n in self._read_names) and not real_contact
        )
        self._own_row = (ctypes.c_double * _N)()
        self._start_instance()
        self._conv = [(ROW_INDEX[n], i, b[n].scale, b[n].offset) for i, n in enumerate(self._read_names)]
        self._states_idx = [ROW_INDEX[n] for n in STATES]
        self._geometry_missing = [n for n in GEOMETRY if n not in b]
        self._applied_missing = [n for n in ("u1_applied", "u2_applied") if n not in b]
        self._contact_vrs = [b[n].value_reference for n in CONTACT_VALUES if n in b]
        self.alpha = 0.0
        self.b_c = 0.0
        self._u = (0.0, 0.0)
        self._locator = TouchdownLocator(self._refill_geometry if self._geometry_missing else None)
        self._t_read = 0.0

    def _start_instance(self) -> None:
        """Instantiate the FMU and bind :attr:`values`, the contract row of the last read (REAL_OUTPUTS order):
        the FMU's own read buffer for the built-in plant, else a row this object fills."""
        self._instance = self._make_instance()
        self.values = self._instance.reals if self._direct else self._own_row
        self.values_np = np.frombuffer(self.values, dtype=np.float64)

    def _make_instance(self) -> FMUInstance:
        b = self.binding.bindings
        bool_vrs = (b["contact"].value_reference,) if "contact" in b and b["contact"].boolean else ()
        reads = tuple(b[n].value_reference for n in self._read_names)
        if "contact" in b and not b["contact"].boolean:
            reads = (*reads, b["contact"].value_reference)
        return FMUInstance(self.binding.identity, self.binding.input_vrs, reads, bool_vrs)

    # ---------------------------------------------------------------- lifecycle
    def begin(self, parameters: dict[str, float], alpha: float, b_c: float, h_contact: float, t0: float) -> None:
        """Start a run: set the mappable contract parameters (SI) and enter initialisation mode."""
        b = self.binding.bindings
        fmu_params = {b[n].value_reference: b[n].to_fmu(v) for n, v in parameters.items() if n in b}
        self.alpha, self.b_c = alpha, b_c
        self._locator.start(h_contact)
        try:
            self._instance.begin(fmu_params, t0)
        except FMUError:
            self._instance.free()  # an FMU left in error state by a failed run: start afresh
            self._start_instance()
            self._instance.begin(fmu_params, t0)

    def end_initialization(self) -> None:
        self._instance.end_initialization()

    def set_inputs(self, u1: float, u2: float) -> None:
        self._u = (u1, u2)
        self._instance.set_inputs(u1, u2)

    def do_step(self, t: float, h: float) -> None:
        self._instance.do_step(t, h)

    def terminate(self) -> None:
        self._instance.terminate()

    def messages(self) -> list[str]:
        return list(self._instance.messages)

    # ---------------------------------------------------------------- outputs
    def read(self, t: float) -> bool:
        """Read the outputs at time ``t`` into :attr:`values`; return True from touchdown on."""
        inst = self._instance
        inst.read()
        self._t_read = t
        if self._direct:
            return bool(inst.bools[0]) if self.binding.has_contact else self._locator.check(t, self.values)
        self._fill_from_fmu()
        if self.binding.has_contact:
            b = self.binding.bindings["contact"]
            return bool(inst.bools[0]) if b.boolean else inst.reals[len(self._read_names)] * b.scale + b.offset > 0.5
        return self._locator.check(t, self.values)

    def _fill_from_fmu(self) -> None:
        raw, vals = self._instance.reals, self.values
        for i_contract, i_raw, scale, offset in self._conv:
            vals[i_contract] = raw[i_raw] * scale + offset
        if self._geometry_missing:
            self._refill_geometry(vals)
        for name, u in zip(("u1_applied", "u2_applied"), self._u, strict=True):
            if name in self._applied_missing:
                vals[ROW_INDEX[name]] = u

    def _refill_geometry(self, row: list[float]) -> None:
        """Camera geometry and divergences the FMU lacks, from the row's states (exact `eq:height`)."""
        geom = camera_geometry([row[i] for i in self._states_idx], self.alpha, self.b_c)
        for name, value in zip(GEOMETRY, geom, strict=True):
            if name in self._geometry_missing:
                row[ROW_INDEX[name]] = value

    def contact_values(self) -> dict[str, float]:
        """Touchdown instant and state: from the FMU's ``*_contact`` outputs when it has them all; else the
        interpolated contact (runner-detected touchdown) or the touchdown row (FMU contact flag only)."""
        if self.binding.has_contact and len(self._contact_vrs) == len(CONTACT_VALUES):
            b = self.binding.bindings
            raw = self._instance.get_reals(self._contact_vrs)
            return {n: b[n].scale * v + b[n].offset for n, v in zip(CONTACT_VALUES, raw, strict=True)}
        vals = self.values
        t_c = self._t_read if self.binding.has_contact else self._locator.t_contact
        return {
            "t_contact": float("nan") if t_c is None else t_c,
            **{f"{n}_contact": vals[ROW_INDEX[n]] for n in STATES},
        }


_PLANTS: dict[tuple, Plant] = {}


def get_plant(fmu_path: str | Path, mapping_path: str | Path | None = None) -> Plant:
    """The process-wide plant for this FMU and mapping: checked, extracted and instantiated once, then reused."""
    from slopeland.verification.cosim.archive import file_key

    fmu_path = Path(fmu_path).resolve()
    stamp = file_key(fmu_path) if fmu_path.exists() else (str(fmu_path), None, None)
    key = (*stamp, str(mapping_path) if mapping_path else None)
    if key not in _PLANTS:
        _PLANTS[key] = Plant(bind_plant(fmu_path, mapping_path))
    return _PLANTS[key]
