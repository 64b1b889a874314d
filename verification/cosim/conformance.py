"""Conformance rows: the contract's invariants tested on the manoeuvres of :mod:`.manoeuvres` (docs/plant.md).

They test the contract, not the plant's fidelity:

- kinematic (``dphi_dt``, ``dY_dt``, ``dZ_dt``): the change of phi, Y, Z over a manoeuvre equals the integral
  of omega, vY, vZ (Simpson's rule on the samples) within :data:`KINEMATIC_TOL` (catches degrees 57x, cm 100x,
  km/h 3.6x); ``geometry``: height and divergence outputs equal the contract geometry of the states
  (`eq:height`) within :data:`KINEMATIC_TOL`;
- dynamic (``free_fall``, ``thrust_step``, ``torque_step``): after a :data:`SETTLE_S` settle, zero thrust
  accelerates at the bound g, a thrust step upward at u1/m (beyond free fall), a roll-moment step the roll rate
  at u2/Ixx, each with the right sign and within :data:`DYNAMIC_TOL`; a parameter the plant does not bind is
  measured, not compared (a warning says what the plant flies);
- disturbance (``disturbance_Y``, ``disturbance_Z``, ``disturbance_moment``; n/a for an input the plant does not
  bind): from hover, a disturbance force accelerates the body at F/m along its world axis and a disturbance
  moment the roll rate at M/Ixx, with the right sign and within :data:`DYNAMIC_TOL`;
- ``contact``: the plant reports contact (a flag, or by stopping) only with a foot within 1 cm of the terrain,
  and the runner can locate its touchdown (which of the four contact cases the plant is).

A failing row refuses the plant with the variable and the likely cause in words; ``[conformance] skip`` in the
mapping file skips a row with a reason (reported as a warning).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .freeflight import camera_geometry
from .manoeuvres import MANOEUVRE_S, Flight
from .mapping import GEOMETRY, PARAMETERS, ROW_INDEX, STATES, PlantBinding
from .plausibility import CONTACT_TOLERANCE_M
from .units import KNOWN_UNITS

ROW_NAMES = ("dphi_dt", "dY_dt", "dZ_dt", "geometry", "free_fall", "thrust_step", "torque_step",
             "disturbance_Y", "disturbance_Z", "disturbance_moment", "contact")  # fmt: skip
"""The conformance rows, in table order (names of ``[conformance] skip``)."""
CONFORMANCE_VERSION = 2
"""Version of the rows and tolerances: part of the probe cache key (a change re-runs every check)."""
KINEMATIC_TOL = 0.01
DYNAMIC_TOL = 0.2
SETTLE_S = 0.2
PASS, FAIL, SKIPPED, NA, MEASURED = "pass", "fail", "skipped", "n/a", "measured"

CONTACT_CASES = {
    "a": "(a) the plant flies through the terrain; the runner locates the touchdown between two rows",
    "b": "(b) the plant reports contact and every contact-instant value",
    "c": "(c) the plant reports contact only; the runner locates the touchdown on the last free-flight step",
    "d": "(d) the plant stops at its own ground contact; the runner locates the touchdown on the last free-flight step",
}
_UNIT_WORDS = {"deg": "degrees", "deg/s": "degrees per second", "cm": "centimetres", "mm": "millimetres",
               "km": "kilometres", "mN": "millinewtons", "kN": "kilonewtons", "g": "grams"}  # fmt: skip


@dataclass(frozen=True)
class Row:
    """One conformance row: status, what was measured and expected (in ``unit``), what it means, and the likely
    cause of a failure in words."""

    name: str
    status: str
    measured: float | None = None
    expected: float | None = None
    unit: str = ""
    detail: str = ""
    cause: str = ""

    @property
    def problem(self) -> str:
        """The refusal line of a failed row."""
        return f"conformance {self.name}: {self.detail}" + (f": {self.cause}" if self.cause else "")


@dataclass
class ConformanceReport:
    """The rows of one plant, its contact case, the warnings to carry to every report, and the start values."""

    rows: list[Row]
    contact_case: str | None = None
    warnings: list[str] = field(default_factory=list)
    start: str = ""
    """Where the manoeuvres' start values came from (the nominal scenario, or ``--scenario FILE``)."""

    @property
    def failures(self) -> list[Row]:
        return [r for r in self.rows if r.status == FAIL]

    @property
    def skips(self) -> dict[str, str]:
        return {r.name: r.detail for r in self.rows if r.status == SKIPPED}

    def to_dict(self) -> dict[str, Any]:
        return {"rows": [asdict(r) for r in self.rows], "contact_case": self.contact_case,
                "warnings": list(self.warnings), "start": self.start}  # fmt: skip

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> ConformanceReport:
        return cls([Row(**r) for r in doc["rows"]], doc.get("contact_case"), list(doc.get("warnings", [])),
                   str(doc.get("start", "")))  # fmt: skip


def _ratio_text(r: float) -> str:
    return f"{abs(r):.3g}x {'faster' if abs(r) > 1 else 'slower'}"


def unit_suspects(r: float, suspects: Sequence[tuple[str, str | None, bool]]) -> str:
    """The likely cause of a measured/expected ratio ``r``: a sign flip, or a variable in a known unit without a
    declared one. ``suspects``: (variable, contract unit, True when ``r`` scales with its unit's factor, False
    when with its inverse); only variables with no declared unit are suspected."""
    if abs(r + 1.0) <= 0.05:
        return "sign flipped?"
    for name, contract_unit, direct in suspects:
        if contract_unit is None:
            continue
        target = KNOWN_UNITS.get(contract_unit)
        for unit in KNOWN_UNITS.values():
            if target is None or unit.exponents != target.exponents or unit.factor == target.factor:
                continue
            f = unit.factor / target.factor
            if abs((r / f if direct else r * f) - 1.0) <= 0.05:
                return f"{_UNIT_WORDS.get(unit.name, unit.name)} without a declared unit ({name} in {unit.name})?"
    return ""


def _suspects(binding: PlantBinding, names: Sequence[tuple[str, bool]]) -> list[tuple[str, str | None, bool]]:
    """(name, contract unit, direct) of the bound ``names`` that declare no unit."""
    from ...fmus.variables import BY_NAME

    out = []
    for name, direct in names:
        b = binding.bindings.get(name)
        if b is not None and b.unit is None and b.is_identity():
            out.append((name, BY_NAME[name].unit or "1", direct))
    return out


def simpson(values: np.ndarray, step: float) -> float:
    """Integral of samples on a uniform grid of ``step`` (at least 3 samples), exact for cubics: composite Simpson,
    with Simpson's 3/8 rule on the last three intervals when their number is odd. (Written out: scipy.integrate
    costs 0.35 s to import in the probe's child, more than the whole cold check otherwise.)"""

    def composite(f: np.ndarray) -> float:
        if len(f) < 3:
            return 0.0
        return step / 3.0 * (f[0] + f[-1] + 4.0 * f[1:-1:2].sum() + 2.0 * f[2:-1:2].sum())

    n = len(values) - 1
    if n % 2 == 0:
        return float(composite(values))
    tail = values[-4:]
    return float(composite(values[: n - 2]) + 3.0 * step / 8.0 * (tail[0] + 3 * tail[1] + 3 * tail[2] + tail[3]))


def kinematic_row(name: str, flight: Flight, x: str, v: str, unit: str, binding: PlantBinding) -> Row:
    """``x`` changes over the manoeuvre as ``v`` integrates (:func:`simpson`), within :data:`KINEMATIC_TOL`."""
    pos, rate, t = flight.column(x), flight.column(v), flight.t_free
    if len(t) < 3:
        return Row(name, NA, unit=unit, detail=f"the {flight.name} manoeuvre has fewer than 3 free-flight rows")
    change, integral = float(pos[-1] - pos[0]), simpson(rate, float(t[1] - t[0]))
    detail = f"{x} changes by {change:.6g} {unit} while {v} integrates to {integral:.6g} {unit} ({flight.name})"
    size = max(abs(change), abs(integral))
    if not math.isfinite(size):
        return Row(name, FAIL, change, integral, unit, detail, f"non-finite {x} or {v}")
    if size < 1e-9:
        return Row(name, NA, change, integral, unit, f"{detail}: not exercised")
    if abs(change - integral) <= KINEMATIC_TOL * size:
        return Row(name, PASS, change, integral, unit, detail)
    r = change / integral if integral else math.inf
    cause = unit_suspects(r, _suspects(binding, [(x, False), (v, True)]))
    head = f"{x} changes {_ratio_text(r)} than {v} integrates ({change:.4g} vs {integral:.4g} {unit})"
    return Row(name, FAIL, change, integral, unit, head, cause or f"{x} is not the integral of {v}")


def _acceleration(flight: Flight, rate: str) -> float | None:
    """Mean d(rate)/dt over [SETTLE_S, MANOEUVRE_S] of the manoeuvre (None when it is shorter)."""
    t, values = flight.t_free, flight.column(rate)
    i1, i2 = int(np.searchsorted(t, SETTLE_S - 1e-9)), int(np.searchsorted(t, MANOEUVRE_S - 1e-9))
    if i2 >= len(t) or i2 <= i1:
        return None
    return float((values[i2] - values[i1]) / (t[i2] - t[i1]))


def dynamic_row(name: str, measured: float | None, expected: float | None, unit: str, what: str,
                suspects: list[tuple[str, str | None, bool]]) -> Row:  # fmt: skip
    """``measured`` against ``expected`` (both signed): right sign and within :data:`DYNAMIC_TOL`. ``expected``
    None: a parameter is not bound; only the sign is checked."""
    if measured is None:
        return Row(name, NA, unit=unit, detail="the manoeuvre ended before the measurement window")
    if not math.isfinite(measured):
        return Row(name, FAIL, measured, expected, unit, f"{what}: non-finite response")
    if expected is None:
        return Row(name, MEASURED, measured, None, unit, f"{what}: {measured:.4g} {unit} (not compared: unbound)")
    r = measured / expected if expected else math.inf
    detail = f"{what}: {measured:.4g} {unit}, expected {expected:.4g} {unit} ({r:.3g}x)"
    if r > 0 and abs(r - 1.0) <= DYNAMIC_TOL:
        return Row(name, PASS, measured, expected, unit, detail)
    return Row(name, FAIL, measured, expected, unit, detail, unit_suspects(r, suspects) or "")


def geometry_row(flights: Sequence[Flight], binding: PlantBinding, alpha: float, b_c: float) -> Row:
    """The plant's own height and divergence outputs against the contract geometry of its states."""
    names = [n for n in GEOMETRY if binding.has(n)]
    if not names:
        return Row("geometry", NA, detail="the plant has no height or divergence output (the runner computes them)")
    worst = (0.0, "", 0.0, 0.0)
    for flight in flights:
        states = np.column_stack([flight.column(n) for n in STATES])
        geometry = np.array([camera_geometry(s, alpha, b_c) for s in states]).reshape(len(states), len(GEOMETRY))
        for n in names:
            own, ref = flight.column(n), geometry[:, GEOMETRY.index(n)]
            excess = np.abs(own - ref) - KINEMATIC_TOL * np.abs(ref) - 1e-9
            k = int(np.argmax(excess)) if len(excess) else 0
            if len(excess) and excess[k] > worst[0]:
                worst = (float(excess[k]), n, float(own[k]), float(ref[k]))
    if not worst[1]:
        return Row("geometry", PASS, detail=f"{', '.join(names)} agree with the contract geometry of the states")
    _, n, own, ref = worst
    detail = f"{n} = {own:.6g} where the contract geometry of the states gives {ref:.6g}"
    return Row("geometry", FAIL, own, ref, "", detail, "the plant's slope or camera offset is not the scenario's?")


def contact_row(drop: Flight, binding: PlantBinding, h_contact_m: float) -> tuple[Row, str | None]:
    """How the plant meets the terrain in the drop, and its contact case (None when it never touches down)."""
    if not drop.touchdown:
        last = drop.rows[-1]
        gap = min(float(last[ROW_INDEX["h_L"]]), float(last[ROW_INDEX["h_R"]])) - h_contact_m
        detail = f"no touchdown in {drop.t[-1]:.3g} s of free fall: the lower foot ends {gap:.4g} m above the terrain"
        cause = ("its contact flag never rose" if binding.has_contact
                 else "it stops above the contract's terrain: its own terrain or foot offset differs?")  # fmt: skip
        return Row("contact", FAIL, gap, 0.0, "m", detail, cause), None
    if binding.has_contact:
        case = "b" if binding.has_contact_values else "c"
        gap = drop.flag_gap_m if drop.flag_gap_m is not None else math.nan
        if not gap <= CONTACT_TOLERANCE_M:
            return Row("contact", FAIL, gap, CONTACT_TOLERANCE_M, "m",
                       f"contact raised with the lower foot {gap:.4g} m above the terrain (at most "
                       f"{CONTACT_TOLERANCE_M:g} m)", "latched before touching the ground?"), case  # fmt: skip
        return Row("contact", PASS, gap, CONTACT_TOLERANCE_M, "m", CONTACT_CASES[case]), case
    case = "d" if drop.predicted else "a"
    return Row("contact", PASS, detail=CONTACT_CASES[case]), case


def _dynamic_rows(flights: Mapping[str, Flight], binding: PlantBinding, values: Mapping[str, float]) -> list[Row]:
    """free_fall, thrust_step, torque_step: measured against the plant's bound g, m, Ixx (unbound: measured)."""
    bound = {n: values[n] if binding.has(n) else None for n in ("g", "m", "Ixx")}
    a_fall = _acceleration(flights["drop"], "vZ")
    a_thrust = _acceleration(flights["thrust"], "vZ")
    net = None if a_fall is None or a_thrust is None else a_thrust - a_fall
    u1, u2 = flights["thrust"].u[0], flights["torque"].u[1]
    cos_phi0 = math.cos(values["phi0"])
    return [
        dynamic_row("free_fall", a_fall, None if bound["g"] is None else -bound["g"], "m/s2",
                    "vertical acceleration with zero thrust", _suspects(binding, [("vZ", False)])),
        dynamic_row("thrust_step", net, None if bound["m"] is None else u1 * cos_phi0 / bound["m"], "m/s2",
                    f"upward acceleration of a {u1:.3g} N thrust beyond free fall",
                    _suspects(binding, [("u1", True), ("vZ", False)])),
        dynamic_row("torque_step", _acceleration(flights["torque"], "omega"),
                    None if bound["Ixx"] is None else u2 / bound["Ixx"], "rad/s2",
                    f"roll acceleration of a {u2:.3g} N.m moment",
                    _suspects(binding, [("u2", True), ("omega", False)])),
    ]  # fmt: skip


def _disturbance_rows(flights: Mapping[str, Flight], binding: PlantBinding, values: Mapping[str, float]) -> list[Row]:
    """disturbance_Y, disturbance_Z, disturbance_moment: the response to each bound disturbance input from hover
    (n/a where the plant does not bind it)."""
    from .manoeuvres import disturbances

    applied = disturbances(values)
    checks = (("disturbance_Y", "F_dist_Y", "push", "vY", applied["push"][0], "m", "m/s2", "lateral acceleration"),
              ("disturbance_Z", "F_dist_Z", "push", "vZ", applied["push"][1], "m", "m/s2", "vertical acceleration"),
              ("disturbance_moment", "M_dist", "twist", "omega", applied["twist"][2], "Ixx", "rad/s2",
               "roll acceleration"))  # fmt: skip
    rows = []
    for row, name, flight, rate, size, inertia, unit, what in checks:
        if not binding.has(name):
            rows.append(Row(row, NA, unit=unit, detail=f"the plant has no {name} input"))
            continue
        expected = size / values[inertia] if binding.has(inertia) else None
        rows.append(dynamic_row(row, _acceleration(flights[flight], rate), expected, unit,
                                f"{what} from hover of a {size:.3g} {'N.m' if name == 'M_dist' else 'N'} {name}",
                                _suspects(binding, [(name, True), (rate, False)])))  # fmt: skip
    return rows


def _unbound_notes(rows: Sequence[Row], flights: Mapping[str, Flight], requested: Mapping[str, float]) -> list[str]:
    """What the plant flies where a dynamic parameter is not bound (measured rows)."""
    by_name = {r.name: r for r in rows}
    notes = []
    fall, thrust, torque = (by_name.get(n) for n in ("free_fall", "thrust_step", "torque_step"))
    if fall is not None and fall.status == MEASURED:
        notes.append(f"g is not bound: with zero thrust the plant falls at {-fall.measured:.4g} m/s2 (the "
                     f"scenarios' g is {requested['g']:g} m/s2, used by the runner's touchdown model)")  # fmt: skip
    if thrust is not None and thrust.status == MEASURED and thrust.measured:
        m = flights["thrust"].u[0] / thrust.measured
        notes.append(f"m is not bound: the plant's thrust response implies m = {m:.4g} kg (the scenarios' m is "
                     f"{requested['m']:g} kg)")  # fmt: skip
    if torque is not None and torque.status == MEASURED and torque.measured:
        ixx = flights["torque"].u[1] / torque.measured
        notes.append(f"Ixx is not bound: the plant's roll response implies Ixx = {ixx:.4g} kg.m2 (the scenarios' "
                     f"Ixx is {requested['Ixx']:g} kg.m2)")  # fmt: skip
    return notes


def _read_back_notes(binding: PlantBinding, requested: Mapping[str, float], values: Mapping[str, float]) -> list[str]:
    """A parameter the plant reads back other than it was set (results record what it reads back)."""
    return [f"{n}: set to {requested[n]:.6g}, the plant reads back {values[n]:.6g} (results record the latter)"
            for n in PARAMETERS if binding.settable(n) and n in requested
            and not math.isclose(values[n], requested[n], rel_tol=1e-9, abs_tol=1e-12)]  # fmt: skip


def evaluate(flights: Mapping[str, Flight], binding: PlantBinding, requested: Mapping[str, float],
             values: Mapping[str, float], start: str) -> ConformanceReport:  # fmt: skip
    """Every row on the manoeuvres (``requested``: the start values set; ``values``: the plant's, read back where
    bound), the skips of the mapping applied, the warnings collected."""
    drop, torque = flights["drop"], flights["torque"]
    contact, case = contact_row(drop, binding, values["h_contact"])
    rows = [
        kinematic_row("dphi_dt", torque, "phi", "omega", "rad", binding),
        kinematic_row("dY_dt", torque, "Y", "vY", "m", binding),
        kinematic_row("dZ_dt", drop, "Z", "vZ", "m", binding),
        geometry_row(list(flights.values()), binding, values["alpha"], values["b_c"]),
        *_dynamic_rows(flights, binding, values),
        *_disturbance_rows(flights, binding, values),
        contact,
    ]
    warnings = _unbound_notes(rows, flights, requested) + _read_back_notes(binding, requested, values)
    skips = binding.skips
    rows = [Row(r.name, SKIPPED, detail=skips[r.name]) if r.name in skips else r for r in rows]
    warnings += [f"conformance row {name} skipped by the mapping: {why}" for name, why in skips.items()]
    return ConformanceReport(rows, case, warnings, start)
