"""The conformance manoeuvres: short open-loop flights of a plant from the nominal start (docs/plant.md).

Each manoeuvre starts afresh from the given start values (the nominal scenario's, or ``fmu check --scenario``'s),
holds one command from initialisation on and records the contract rows the runner would see (through the same
:class:`~.plant.Plant`: the same conversions, derived values and touchdown location as a landing):

- ``drop``: zero thrust and moment until touchdown (at most :data:`DROP_MARGIN_S` past the free-fall time to
  the terrain): free fall, the vertical kinematics and how the plant meets the terrain;
- ``thrust``: a thrust of :data:`THRUST_WEIGHTS` x the weight (at most 90 % of u1_max) for
  :data:`MANOEUVRE_S`;
- ``torque``: hover thrust and a quarter of u2_max as roll moment for :data:`MANOEUVRE_S`: the roll and lateral
  kinematics and the roll response;
- for a plant with disturbance inputs: ``push``, hover thrust with lateral and vertical disturbance forces of
  :data:`PUSH_WEIGHTS` x the weight each, and ``twist``, hover thrust with a disturbance moment of a quarter of
  u2_max (each input it binds; :data:`MANOEUVRE_S` each): their sign and size.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .mapping import ROW_INDEX
from .plant import Plant

MANOEUVRE_S = 0.4
"""Length of the thrust and torque manoeuvres [s]: a 0.2 s settle and a 0.2 s measurement."""
THRUST_WEIGHTS = 2.0
"""The thrust step in weights (m g)."""
TORQUE_FRACTION = 0.25
"""The roll-moment step as a fraction of u2_max."""
PUSH_WEIGHTS = 0.05
"""The disturbance forces of the ``push`` manoeuvre in weights (the benchmark bound on disturbances)."""
DROP_MARGIN_S = 1.0
"""How long past the free-fall time to the terrain the drop may last before it counts as no touchdown [s]."""


@dataclass
class Flight:
    """One manoeuvre as flown: times, contract rows (the last one the located contact row when it touched down),
    the command held, and how the touchdown came about."""

    name: str
    t: np.ndarray
    rows: np.ndarray
    u: tuple[float, float]
    touchdown: bool
    predicted: bool
    """The touchdown was located on the runner's prediction (the plant's row after it was post-contact)."""
    flag_gap_m: float | None
    contact: dict[str, float] | None

    def column(self, name: str, free: bool = True) -> np.ndarray:
        """A contract column; ``free``: without the touchdown row (free flight only)."""
        column = self.rows[:, ROW_INDEX[name]]
        return column[:-1] if free and self.touchdown else column

    @property
    def t_free(self) -> np.ndarray:
        return self.t[:-1] if self.touchdown else self.t


def fly(plant: Plant, name: str, params: Mapping[str, float], u: tuple[float, float], step_s: float,
        duration_s: float, *, disturbance: Sequence[float] | None = None) -> Flight:  # fmt: skip
    """Fly ``plant`` from ``params`` with the command ``u`` (and the ``disturbance`` inputs, contract order) held,
    also during initialisation, for ``duration_s`` or until touchdown; raises FMIStepError when the FMU fails."""
    n_max = max(1, math.ceil(duration_s / step_s - 1e-9))
    plant.begin(params, 0.0)
    if disturbance is not None:
        plant.set_disturbances(np.asarray(disturbance, dtype=float))
    plant.set_inputs(*u)
    plant.end_initialization()
    rows = np.empty((n_max + 1, len(ROW_INDEX)))
    touched = plant.read(0.0)
    rows[0] = plant.values_np
    k = 0
    while not touched and k < n_max:
        plant.do_step(k * step_s, step_s)
        k += 1
        touched = plant.read(k * step_s)
        rows[k] = plant.values_np
    contact = plant.contact_values() if touched else None
    flight = Flight(name, np.arange(k + 1) * step_s, rows[: k + 1].copy(), u, touched, plant.touchdown_predicted,
                    plant.flag_gap_m, contact)  # fmt: skip
    plant.terminate()
    return flight


def commands(values: Mapping[str, float]) -> dict[str, tuple[float, float]]:
    """The command each manoeuvre holds, from the plant's (else the scenario's) m, g, u1_max, u2_max."""
    weight = values["m"] * values["g"]
    return {
        "drop": (0.0, 0.0),
        "thrust": (min(THRUST_WEIGHTS * weight, 0.9 * values["u1_max"]), 0.0),
        "torque": (weight, TORQUE_FRACTION * values["u2_max"]),
    }


def drop_duration_s(values: Mapping[str, float]) -> float:
    """Free-fall time of the nominal start to the terrain plus :data:`DROP_MARGIN_S` [s]."""
    gap = max(values["Z0"] - values["Y0"] * math.tan(values["alpha"]) - values["h_contact"], 0.0) + values["b_c"]
    return math.sqrt(2.0 * gap / max(values["g"], 0.1)) + DROP_MARGIN_S


def initialise(plant: Plant, params: Mapping[str, float]) -> dict[str, float]:
    """Run ``plant`` through initialisation with ``params``; the parameter values it flies (read back where
    bound, else the scenario's)."""
    plant.begin(params, 0.0)
    plant.set_inputs(0.0, 0.0)
    plant.end_initialization()
    values = {**params, **plant.flown}
    plant.terminate()
    return values


def fly_manoeuvres(plant: Plant, params: Mapping[str, float], step_s: float,
                   values: Mapping[str, float]) -> dict[str, Flight]:  # fmt: skip
    """Every manoeuvre from the start values ``params``; ``values`` (:func:`initialise`) size the commands."""
    u = commands(values)
    flights = {
        "drop": fly(plant, "drop", params, u["drop"], step_s, drop_duration_s(values)),
        "thrust": fly(plant, "thrust", params, u["thrust"], step_s, MANOEUVRE_S),
        "torque": fly(plant, "torque", params, u["torque"], step_s, MANOEUVRE_S),
    }
    if plant.binding.disturbances:  # (each input set even if unbound: Plant sets the bound ones only)
        hover = (values["m"] * values["g"], 0.0)
        for name, disturbance in disturbances(values).items():
            flights[name] = fly(plant, name, params, hover, step_s, MANOEUVRE_S, disturbance=disturbance)
    return flights


def disturbances(values: Mapping[str, float]) -> dict[str, tuple[float, float, float]]:
    """The disturbance inputs (F_dist_Y [N], F_dist_Z [N], M_dist [N.m]) of the ``push`` and ``twist``
    manoeuvres, from the plant's (else the scenario's) m, g, u2_max."""
    force = PUSH_WEIGHTS * values["m"] * values["g"]
    return {"push": (force, force, 0.0), "twist": (0.0, 0.0, TORQUE_FRACTION * values["u2_max"])}
