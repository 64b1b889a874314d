"""The stepped controller component interface, used by every controller (ours and users' own).

The runner (``slopeland.verification``) calls, per landing:

1. ``configure(settings)`` once with the scenario's ``[controller]`` table (minus ``name``); unknown keys and bad
   values raise :class:`slopeland.errors.ConfigError` naming the key;
2. ``reset(t0_s, measurements)`` before the first step (the first measurement of the landing);
3. ``step(t_s, measurements) -> (u1_N, u2_Nm)`` once per control period; the commands are applied over
   [t_s, t_s + step_s); after each step ``signal_values()`` returns the internal signals of that step, in the
   order of ``signal_names`` (plain floats; mode flags as 0.0/1.0).

Optional: a class attribute ``event_names`` (e.g. ``("final_phase",)``) names signals that are 0/1 flags; the
trace event of each is the first time its signal is 1 (``roll_engaged`` and ``drift_engaged`` always are). A
controller that declares an ``abort`` event has given up the landing when it raises it: a flight that then runs
out its time ends with ``end_reason`` ``abort`` instead of ``time_limit`` (``indi-flow``'s safe envelope).

A controller knows nothing of FMUs, files or logging; it is deterministic and cheap per step (plain floats,
no per-step numpy on scalars). The runner reuses one :class:`Measurements` object and mutates it in place.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol, runtime_checkable


class Measurements:
    """What the vehicle measures at one control instant (after the sensor layer), plus the oracle inputs.

    Cameras: ``div_L``, ``div_R`` (local flow divergences, `eq:observation`) and ``ventral_flow``
    (`eq:observation2`) [1/s]. IMU: ``phi`` [rad], ``omega`` [rad/s].
    Oracle inputs the paper's INDI assumes known (filled from plant truth by default; the scenario says so):
    ``h`` height source [m] (body centre above terrain), ``alpha`` slope source [rad].
    Camera frame: ``frame_time_s`` the instant the held camera values were captured [s] (the step's own time
    with ideal sensing; earlier by the camera delay, and held between frames, with a real camera) and
    ``new_frame`` whether this step brought a new frame (True every step with ideal sensing).
    """

    __slots__ = ("alpha", "div_L", "div_R", "frame_time_s", "h", "new_frame", "omega", "phi", "ventral_flow")

    def __init__(
        self,
        *,
        div_L: float = 0.0,
        div_R: float = 0.0,
        ventral_flow: float = 0.0,
        phi: float = 0.0,
        omega: float = 0.0,
        h: float = 1.0,
        alpha: float = 0.0,
        frame_time_s: float = 0.0,
        new_frame: bool = True,
    ) -> None:
        self.div_L = div_L
        self.div_R = div_R
        self.ventral_flow = ventral_flow
        self.phi = phi
        self.omega = omega
        self.h = h
        self.alpha = alpha
        self.frame_time_s = frame_time_s
        self.new_frame = new_frame

    def __repr__(self) -> str:
        fields = ", ".join(f"{name}={getattr(self, name)!r}" for name in self.__slots__)
        return f"Measurements({fields})"


@runtime_checkable
class Controller(Protocol):
    """A stepped landing controller (see the module docstring for the call sequence)."""

    #: Names of the internal signals returned by :meth:`signal_values`, e.g. ``("y1", "y2", "nu1", ...)``.
    signal_names: tuple[str, ...]

    def configure(self, settings: Mapping[str, Any]) -> None:
        """Validate and apply settings (gains, thresholds, own model parameters); unknown keys are errors."""
        ...

    def reset(self, t0_s: float, measurements: Measurements) -> None:
        """Clear all internal state for a new landing starting at ``t0_s``."""
        ...

    def step(self, t_s: float, measurements: Measurements) -> tuple[float, float]:
        """Return the commands (u1 [N], u2 [N.m]) for the period starting at ``t_s``."""
        ...

    def signal_values(self) -> tuple[float, ...]:
        """The internal signals of the last step, aligned with :attr:`signal_names`."""
        ...
