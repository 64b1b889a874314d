"""A plant FMU seen through the plant contract: contract units both ways, full output set, touchdown, flown values.

For the built-in Lander2D (every contract output present, identity units, contact and contact-instant values)
the FMU's read buffer *is* the contract row and the inputs go to the FMU as they are: nothing is computed per
step. For an external plant, missing pieces are filled in here:
- unit conversion, in one place (the binding's ``contract = fmu * scale + offset``): inputs converted to the
  FMU's units with a factor and offset computed once per plant, outputs and parameters read back to the
  contract's;
- camera geometry and divergences from the states with the exact `eq:height` geometry and the plant's slope
  and camera offset, when the FMU does not provide all of them (the camera model of the sensor layer);
- applied inputs taken equal to the commands when the FMU does not report them;
- touchdown (:mod:`.touchdown`): from the FMU's contact-instant outputs when it has them all (contact case (b)),
  else located by the runner on the last free-flight step (cases (a), (c), (d) of docs/plant.md).

After initialisation the plant's parameter values are read back (:attr:`Plant.flown`): what the landing flew.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .fmi import FMUInstance
from .freeflight import FreeFlight, camera_geometry
from .mapfile import DISTURBANCE_INPUTS
from .mapping import (
    APPLIED,
    CONTACT_VALUES,
    GEOMETRY,
    PARAMETERS,
    REAL_OUTPUTS,
    ROW_INDEX,
    STATES,
    PlantBinding,
    bind_plant,
)
from .touchdown import TouchdownLocator, foot_gap

__all__ = ["Plant", "camera_geometry", "get_plant", "get_plants"]

_N = len(REAL_OUTPUTS)
CONTACT_NONE, CONTACT_FLAG, CONTACT_VALUES_MODE = 0, 1, 2
"""How a plant reports touchdown: not at all (cases a, d), a flag only (c), a flag and every contact value (b)."""


class Plant:
    """One FMU instance bound to the contract; reused across runs of one process."""

    def __init__(self, binding: PlantBinding) -> None:
        self.binding = binding
        b = binding.bindings
        self._read_names = binding.real_outputs
        self._real_contact = "contact" in b and not b["contact"].boolean
        self._direct = (
            len(self._read_names) == _N and all(b[n].is_identity() for n in self._read_names)
            and not self._real_contact
        )  # fmt: skip
        self._contact_mode = (CONTACT_VALUES_MODE if binding.has_contact_values
                              else CONTACT_FLAG if binding.has_contact else CONTACT_NONE)  # fmt: skip
        self._builtin_like = self._direct and self._contact_mode == CONTACT_VALUES_MODE
        """The FMU's buffer is the row and its Boolean flag and contact values tell the touchdown (Lander2D)."""
        self._inputs_identity = all(b[n].is_identity() for n in ("u1", "u2", *binding.disturbances))
        (self._a1, self._b1), (self._a2, self._b2) = b["u1"].to_fmu_affine(), b["u2"].to_fmu_affine()
        self._own_row = (ctypes.c_double * _N)()
        self._conv = [(ROW_INDEX[n], i, b[n].scale, b[n].offset) for i, n in enumerate(self._read_names)]
        self._batch_conversion = tuple(np.array(column) for column in zip(*self._conv, strict=True)) if self._conv \
            else (np.zeros(0, dtype=int), np.zeros(0, dtype=int), np.zeros(0), np.zeros(0))  # fmt: skip
        self._states_idx = [ROW_INDEX[n] for n in STATES]
        self._geometry_missing = [n for n in GEOMETRY if n not in b]
        self._applied_missing = [ROW_INDEX[n] for n in APPLIED if n not in b]
        self._contact_vrs = [b[n].value_reference for n in CONTACT_VALUES if n in b]
        self._parameters = [b[n] for n in PARAMETERS if n in b]
        self._disturbances = [(DISTURBANCE_INPUTS.index(n), *b[n].to_fmu_affine()) for n in binding.disturbances]
        """(index in a contract disturbance row, a, b) of each bound disturbance input: fmu = a x contract + b."""
        self.alpha = 0.0
        self.b_c = 0.0
        self._h_contact = 0.0
        self._u = (0.0, 0.0)
        self._requested: dict[str, float] = {}
        self.flown: dict[str, float] = {}
        """The bound parameters' values read back after initialisation, in contract units (what the run flew)."""
        self.flag_gap_m: float | None = None
        """Height of the lower foot above the terrain in the row at which the plant raised ``contact`` [m]."""
        self._locator = TouchdownLocator(self._refill_geometry if self._geometry_missing else None)
        self._start_instance()

    def _start_instance(self) -> None:
        """Instantiate the FMU and bind :attr:`values`, the contract row of the last read (REAL_OUTPUTS order):
        the FMU's own read buffer for the built-in plant, else a row this object fills. The built-in plant's
        inputs go straight to the FMU (:meth:`set_inputs` is then the instance's own)."""
        self._instance = self.make_instance()
        self.values = self._instance.reals if self._direct else self._own_row
        self.values_np = np.frombuffer(self.values, dtype=np.float64)
        if self._inputs_identity and self._contact_mode == CONTACT_VALUES_MODE and not self._applied_missing:
            self.set_inputs = self._instance.set_inputs  # nothing to convert or remember: the fastest path
        else:
            self.__dict__.pop("set_inputs", None)

    def make_instance(self) -> FMUInstance:
        """A new instance of this plant's FMU reading what this binding reads (the Real outputs bound, a Real
        contact flag after them, a Boolean one apart)."""
        b = self.binding.bindings
        bool_vrs = (b["contact"].value_reference,) if "contact" in b and b["contact"].boolean else ()
        reads = tuple(b[n].value_reference for n in self._read_names)
        if self._real_contact:
            reads = (*reads, b["contact"].value_reference)
        return FMUInstance(self.binding.identity, self.binding.input_vrs, reads, bool_vrs)

    # ---------------------------------------------------------------- lifecycle
    def begin(self, parameters: Mapping[str, float], t0: float) -> None:
        """Start a run with these contract parameter values (SI, the scenario's): set those the plant binds and
        does not keep ``fixed``, and enter initialisation mode."""
        from slopeland.errors import FMUError

        b = self.binding.bindings
        fmu_params = {b[n].value_reference: b[n].to_fmu(v) for n, v in parameters.items() if self.binding.settable(n)}
        self._requested = dict(parameters)
        self.flag_gap_m = None
        try:
            self._instance.begin(fmu_params, t0)
        except FMUError:
            self._instance.free()  # an FMU left in error state by a failed run: start afresh
            self._start_instance()
            self._instance.begin(fmu_params, t0)

    def end_initialization(self) -> None:
        """Leave initialisation, read the parameters back (:attr:`flown`) and set up the runner's geometry and
        touchdown location with the plant's values (the scenario's where the plant has none)."""
        self._instance.end_initialization()
        self.flown = self.read_parameters()
        values = {**self._requested, **self.flown}
        self.alpha, self.b_c, self._h_contact = values["alpha"], values["b_c"], values["h_contact"]
        self._locator.start(self._h_contact, FreeFlight.of(values), self.alpha, self.b_c)

    def read_parameters(self) -> dict[str, float]:
        """The bound parameters' current values, read from the FMU, in contract units."""
        if not self._parameters:
            return {}
        raw = self._instance.get_reals([p.value_reference for p in self._parameters])
        return {p.contract: p.from_fmu(v) for p, v in zip(self._parameters, raw, strict=True)}

    def set_inputs(self, u1: float, u2: float) -> None:
        """Set the commands (contract units: N, N.m), converted to the FMU's units by the binding."""
        self._u = (u1, u2)
        self._instance.set_inputs(u1 * self._a1 + self._b1, u2 * self._a2 + self._b2)

    def set_disturbances(self, row: np.ndarray) -> None:
        """The disturbance inputs (contract units, :data:`~.mapfile.DISTURBANCE_INPUTS` order) for the steps
        from the next :meth:`set_inputs` on; the plant's unbound ones are not set (a scenario setting one
        non-zero is refused before it flies, :func:`~.runner.check_plant_reaches`)."""
        self._instance.set_disturbances([float(row[j]) * a + b for j, a, b in self._disturbances])

    def do_step(self, t: float, h: float) -> None:
        self._instance.do_step(t, h)

    def terminate(self) -> None:
        self._instance.terminate()

    def messages(self) -> list[str]:
        return list(self._instance.messages)

    # ---------------------------------------------------------------- outputs
    def read_outputs(self) -> bool | None:
        """Read the outputs into :attr:`values` (contract units, derived values filled in); the plant's contact
        flag (None when it has none). No touchdown logic: what the plant itself reports."""
        inst = self._instance
        inst.read()
        if not self._direct:
            self._fill_from_fmu()
        if self._contact_mode == CONTACT_NONE:
            return None
        if not self._real_contact:
            return bool(inst.bools[0])
        b = self.binding.bindings["contact"]
        return b.from_fmu(inst.reals[len(self._read_names)]) > 0.5

    def read(self, t: float) -> bool:
        """Read the outputs at time ``t`` into :attr:`values`; return True from touchdown on (then :attr:`values`
        is the contact row, never a post-contact state the runner did not locate itself)."""
        if self._builtin_like:  # the per-step path of the built-in plant: one FMI read, one flag test
            inst = self._instance
            inst.read()
            if not inst.bools[0]:
                return False
            self.flag_gap_m = foot_gap(self.values, self._h_contact)
            return True
        flag = self.read_outputs()
        if flag is None:
            return self._locator.check(t, self.values, self._u)
        if not flag:
            if self._contact_mode == CONTACT_FLAG:
                self._locator.remember(t, self.values)
            return False
        self.flag_gap_m = foot_gap(self.values, self._h_contact)
        if self._contact_mode == CONTACT_FLAG:
            self._locator.locate(t, self.values, self._u)
        return True

    # ---------------------------------------------------------------- batched stepping
    @property
    def batchable(self) -> bool:
        """Whether landings on this plant may fly in lockstep batches: its flag and every contact-instant value
        tell the touchdown (contact case (b): a batch locates no touchdown per landing, :mod:`.lockstep`), and
        the FMU may be instantiated more than once. Unit conversion, camera geometry and applied inputs the FMU
        lacks are done for the whole batch (:meth:`batch_rows`, :meth:`batch_inputs`)."""
        return self._contact_mode == CONTACT_VALUES_MODE and not self.binding.once_per_process

    def batch_inputs(self) -> tuple[np.ndarray, np.ndarray]:
        """(a, b) per FMU input (u1, u2, then the bound disturbances) with ``fmu = a * contract + b``: what a
        batch writes into the FMU's units."""
        pairs = [self.binding.bindings[n].to_fmu_affine() for n in ("u1", "u2", *self.binding.disturbances)]
        return np.array([a for a, _ in pairs]), np.array([b for _, b in pairs])

    def batch_rows(self, reals: np.ndarray, u: tuple[np.ndarray, np.ndarray], alpha_rad: np.ndarray,
                   b_c_m: np.ndarray) -> np.ndarray:  # fmt: skip
        """The contract rows (K x :data:`REAL_OUTPUTS`) of a batch's instances from their Real outputs ``reals``
        (K x reads, the FMU's units), as :meth:`read_outputs` makes one: converted, the camera geometry the FMU
        lacks from the states at each landing's ``alpha_rad`` and ``b_c_m``, the applied inputs it does not
        report taken equal to the commands ``u`` (u1 [N], u2 [N.m], arrays over the landings) held over the
        step. The built-in plant's outputs are the rows (returned as they are)."""
        if self._direct:
            return reals
        contract, raw, scale, offset = self._batch_conversion
        rows = np.zeros((reals.shape[0], _N))
        rows[:, contract] = reals[:, raw] * scale + offset
        if self._geometry_missing:
            geometry = camera_geometry(rows[:, self._states_idx].T, alpha_rad, b_c_m, xp=np)
            for name, values in zip(GEOMETRY, geometry, strict=True):
                if name in self._geometry_missing:
                    rows[:, ROW_INDEX[name]] = values
        for j, i in enumerate((ROW_INDEX["u1_applied"], ROW_INDEX["u2_applied"])):
            if i in self._applied_missing:
                rows[:, i] = u[j]
        return rows

    def batch_contact(self, reals: np.ndarray, bools: np.ndarray) -> np.ndarray:
        """Each instance's contact flag from a batch's last read (a Boolean output, or a Real one after the
        bound Real outputs)."""
        if not self._real_contact:
            return bools[:, 0] != 0
        b = self.binding.bindings["contact"]
        return reals[:, len(self._read_names)] * b.scale + b.offset > 0.5

    @property
    def instance(self) -> FMUInstance:
        """The FMU instance this plant steps (a new one after a failed run)."""
        return self._instance

    def contact_row(self, row: np.ndarray) -> None:
        """The batched path saw this plant's contact flag raised in the contract row ``row``: remember the foot
        gap there, as :meth:`read` does."""
        self.flag_gap_m = foot_gap(row, self._h_contact)

    def _fill_from_fmu(self) -> None:
        raw, vals = self._instance.reals, self.values
        for i_contract, i_raw, scale, offset in self._conv:
            vals[i_contract] = raw[i_raw] * scale + offset
        if self._geometry_missing:
            self._refill_geometry(vals)
        for i, u in zip((ROW_INDEX["u1_applied"], ROW_INDEX["u2_applied"]), self._u, strict=True):
            if i in self._applied_missing:
                vals[i] = u

    def _refill_geometry(self, row: list[float]) -> None:
        """Camera geometry and divergences the FMU lacks, from the row's states (exact `eq:height`)."""
        geom = camera_geometry([row[i] for i in self._states_idx], self.alpha, self.b_c)
        for name, value in zip(GEOMETRY, geom, strict=True):
            if name in self._geometry_missing:
                row[ROW_INDEX[name]] = value

    @property
    def touchdown_predicted(self) -> bool:
        """The last touchdown was located on the runner's prediction (the plant's row was post-contact)."""
        return self._contact_mode != CONTACT_VALUES_MODE and self._locator.predicted

    def contact_values(self) -> dict[str, float]:
        """Touchdown instant and state: from the FMU's ``*_contact`` outputs when it has them all (case (b)); else
        the runner's located contact (the touchdown row it made)."""
        if self._contact_mode == CONTACT_VALUES_MODE:
            b = self.binding.bindings
            raw = self._instance.get_reals(self._contact_vrs)
            return {n: b[n].from_fmu(v) for n, v in zip(CONTACT_VALUES, raw, strict=True)}
        t_c = self._locator.t_contact
        return {
            "t_contact": float("nan") if t_c is None else t_c,
            **{f"{n}_contact": self.values[ROW_INDEX[n]] for n in STATES},
        }


_PLANTS: dict[tuple, Plant] = {}


_MORE_PLANTS: dict[tuple, list[Plant]] = {}


def _plant_key(fmu_path: Path, mapping_path: str | Path | None) -> tuple:
    from .archive import file_key

    stamp = file_key(fmu_path) if fmu_path.exists() else (str(fmu_path), None, None)
    return (*stamp, str(mapping_path) if mapping_path else None)


def get_plant(fmu_path: str | Path, mapping_path: str | Path | None = None) -> Plant:
    """The process-wide plant for this FMU and mapping: checked, extracted and instantiated once, then reused."""
    fmu_path = Path(fmu_path).resolve()
    key = _plant_key(fmu_path, mapping_path)
    if key not in _PLANTS:
        _PLANTS[key] = Plant(bind_plant(fmu_path, mapping_path))
    return _PLANTS[key]


def get_plants(fmu_path: str | Path, mapping_path: str | Path | None, k: int) -> list[Plant]:
    """``k`` process-wide plants of this FMU and mapping for a batch (:func:`get_plant`'s first, then more
    instances of the same binding, each created once and reused)."""
    first = get_plant(fmu_path, mapping_path)
    more = _MORE_PLANTS.setdefault(_plant_key(Path(fmu_path).resolve(), mapping_path), [])
    while len(more) < k - 1:
        more.append(Plant(first.binding))
    return [first, *more[: k - 1]]
