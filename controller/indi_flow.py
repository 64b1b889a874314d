"""``indi-flow``: :mod:`.indi_soft` flown on the vehicle's own height and slope, never the oracle's (issue 23).

Each step the controller replaces the oracle inputs of the measurements (``h``, ``alpha``) with its estimates
from the flows, the IMU and its own thrust (:mod:`.flow_scale`, which ``indi-soft`` already records as
``h_est`` / ``alpha_est``), so the descent, the final-phase trigger, the touchdown plan and the effectiveness all
run on them. Until the flows identify the height (its sigma under ``h_identified_rel`` of it) the controller
assumes ``h_prior_m`` carried along the divergence's integral; until they identify the slope (sigma under
``alpha_identified_deg``) it assumes ``alpha_prior_deg``. The estimates come from the frames before this step's
(the height carried on to the step from the last of them at its divergence). Whatever the scenario's oracle
sources are, it reads neither.
"""

from __future__ import annotations

import math
from typing import ClassVar

from .base import Measurements
from .config import IndiFlowConfig
from .indi_soft import IndiSoftController


class IndiFlowController(IndiSoftController):
    """``indi-soft`` on its own height and slope estimates."""

    config_type: ClassVar[type[IndiFlowConfig]] = IndiFlowConfig
    config: IndiFlowConfig

    def reset(self, t0_s: float, measurements: Measurements) -> None:
        """Start on the priors."""
        self._m = Measurements()
        super().reset(t0_s, self._own(measurements, self.config.h_prior_m, math.radians(self.config.alpha_prior_deg)))

    def step(self, t_s: float, measurements: Measurements) -> tuple[float, float]:
        return super().step(t_s, self._own(measurements, *self._estimates(t_s)))

    def _estimates(self, t_s: float) -> tuple[float, float]:
        """(height [m], slope [rad]) to fly on at ``t_s``: the estimates once identified (the height carried on
        from the last frame at its divergence), else the priors."""
        cfg, scale, slope = self.config, self._scale, self._slope
        h, sigma_h = scale.predicted(t_s)
        if not (math.isfinite(h) and sigma_h < cfg.h_identified_rel * h):
            h = cfg.h_prior_m * scale.shape(t_s)
        identified = math.isfinite(slope.alpha_rad) and slope.sigma_rad < math.radians(cfg.alpha_identified_deg)
        return h, slope.alpha_rad if identified else math.radians(cfg.alpha_prior_deg)

    def _own(self, m: Measurements, h_m: float, alpha_rad: float) -> Measurements:
        """``m`` with the oracle inputs replaced (one object, refilled)."""
        own = self._m
        for name in Measurements.__slots__:
            setattr(own, name, getattr(m, name))
        own.h, own.alpha = h_m, alpha_rad
        return own
