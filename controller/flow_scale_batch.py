"""The height-scale and slope fits of :mod:`.flow_scale` over K landings flown in lockstep (``indi-flow`` batched).

The same running sums and solutions per landing (the module docstring of :mod:`.flow_scale` derives them); each
landing takes a frame when its own camera brings one (a mask), and a landing started afresh clears only its own
sums. Only the form the controller uses is here: :class:`HeightScaleBatch` always estimates the model bias b.
"""

from __future__ import annotations

import numpy as np

__all__ = ["HeightScaleBatch", "SlopeFitBatch"]


class HeightScaleBatch:
    """:class:`~.flow_scale.HeightScale` (with the bias) of K landings: (h(0), b) by least squares per landing."""

    def __init__(self, k: int) -> None:
        zeros = np.zeros(k)
        self._t0_s = self._t_prev_s = self._y1_0 = self._y1_prev = self.log_e = zeros
        self._n = np.zeros(k, dtype=np.int64)
        self._sums = np.zeros((6, k))  # S_pp, S_pt, S_tt, S_pv, S_tv, S_vv (p = psi, t = -time, v = dv)
        self.h0_m = self.b_mps2 = self.h_m = np.full(k, np.nan)
        self.sigma_h0_m = self.sigma_h_m = np.full(k, np.inf)

    def reset_where(self, starting: np.ndarray, t0_s: np.ndarray, y1_per_s: np.ndarray) -> None:
        """Start the landings ``starting`` at ``t0_s`` with their first divergence."""
        self._t0_s, self._t_prev_s = (np.where(starting, t0_s, x) for x in (self._t0_s, self._t_prev_s))
        self._y1_0, self._y1_prev = (np.where(starting, y1_per_s, x) for x in (self._y1_0, self._y1_prev))
        self.log_e = np.where(starting, 0.0, self.log_e)
        self._n = np.where(starting, 0, self._n)
        self._sums = np.where(starting, 0.0, self._sums)
        self.h0_m, self.b_mps2 = np.where(starting, np.nan, self.h0_m), np.where(starting, np.nan, self.b_mps2)
        self.h_m, self.sigma_h_m = np.where(starting, np.nan, self.h_m), np.where(starting, np.inf, self.sigma_h_m)
        self.sigma_h0_m = np.where(starting, np.inf, self.sigma_h0_m)

    def update_where(self, taking: np.ndarray, t_s: np.ndarray, y1_per_s: np.ndarray, dv_mps: np.ndarray,
                     fit: np.ndarray) -> None:  # fmt: skip
        """The landings ``taking`` take their frame captured at ``t_s`` (its y1, the model's velocity change
        since the start to then); where ``fit`` is False the fit is only carried along the divergence's integral."""
        dt = t_s - self._t_prev_s
        taking = taking & (dt > 0.0)
        self.log_e = np.where(taking, self.log_e + 0.5 * (y1_per_s + self._y1_prev) * dt, self.log_e)  # trapezoid
        self._t_prev_s, self._y1_prev = np.where(taking, t_s, self._t_prev_s), np.where(taking, y1_per_s, self._y1_prev)
        e = np.exp(self.log_e)
        carried = taking & ~fit
        self.h_m = np.where(carried, self.h0_m * e, self.h_m)
        self.sigma_h_m = np.where(carried, self.sigma_h0_m * e, self.sigma_h_m)
        fitting = taking & fit
        if not fitting.any():
            return
        psi, tau, dv = e * y1_per_s - self._y1_0, -(t_s - self._t0_s), dv_mps
        terms = np.stack((psi * psi, psi * tau, tau * tau, psi * dv, tau * dv, dv * dv))
        self._sums = np.where(fitting, self._sums + terms, self._sums)
        self._n = self._n + fitting
        self._solve(fitting, e)

    def _solve(self, fitting: np.ndarray, e: np.ndarray) -> None:
        s_pp, s_pt, s_tt, s_pv, s_tv, s_vv = self._sums
        det = s_pp * s_tt - s_pt * s_pt
        solved = fitting & (self._n >= 3) & (det > 1e-9 * s_pp * s_tt)  # else not identified (yet)
        if not solved.any():
            return
        with np.errstate(divide="ignore", invalid="ignore"):
            h0 = (s_tt * s_pv - s_pt * s_tv) / det
            b = (s_pp * s_tv - s_pt * s_pv) / det
            spread = s_tt / det
            rss = np.maximum(s_vv - 2.0 * (h0 * s_pv + b * s_tv) + h0 * h0 * s_pp + 2.0 * h0 * b * s_pt + b * b * s_tt,
                             0.0)  # fmt: skip
            sigma_h0 = np.sqrt(rss / (self._n - 2) * spread)
        self.h0_m, self.b_mps2 = np.where(solved, h0, self.h0_m), np.where(solved, b, self.b_mps2)
        self.sigma_h0_m = np.where(solved, sigma_h0, self.sigma_h0_m)
        self.h_m, self.sigma_h_m = np.where(solved, h0 * e, self.h_m), np.where(solved, sigma_h0 * e, self.sigma_h_m)

    def shape(self, t_s: np.ndarray) -> np.ndarray:
        """E at ``t_s`` (each landing's last frame's, carried on at its divergence): h(t) = h(0) E(t)."""
        return np.exp(self.log_e + self._y1_prev * (t_s - self._t_prev_s))

    def predicted(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(height [m], sigma [m]) at ``t_s``, carried on from each last frame at its divergence."""
        e = self.shape(t_s)
        return self.h0_m * e, self.sigma_h0_m * e


class SlopeFitBatch:
    """:class:`~.flow_scale.SlopeFit` of K landings: tan(alpha) by weighted least squares per landing."""

    def __init__(self, b_c_m: np.ndarray) -> None:
        self.b_c_m = b_c_m  # (the controller's array: a landing put in a slot changes it)
        k = b_c_m.shape[0]
        self._sums = np.zeros((3, k))  # S_w.across^2, S_w.across.lhs, S_w.lhs^2
        self.instants = np.zeros(k, dtype=np.int64)
        self.alpha_rad = self.sigma_rad = self.tan_alpha = self.sigma_tan = np.full(k, np.nan)

    def reset_where(self, starting: np.ndarray) -> None:
        self._sums = np.where(starting, 0.0, self._sums)
        self.instants = np.where(starting, 0, self.instants)
        self.alpha_rad, self.sigma_rad, self.tan_alpha, self.sigma_tan = (
            np.where(starting, np.nan, x) for x in (self.alpha_rad, self.sigma_rad, self.tan_alpha, self.sigma_tan)
        )

    def update_where(self, taking: np.ndarray, h_m: np.ndarray, y1_per_s: np.ndarray, y2_per_s: np.ndarray,
                     phi_rad: np.ndarray, omega_rad_s: np.ndarray) -> None:  # fmt: skip
        """The landings ``taking`` take one instant each (skipped where the height is not known)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            taking = taking & np.isfinite(h_m) & (h_m > 0.0)
            s, c = np.sin(phi_rad), np.cos(phi_rad)
            lhs = 0.5 * h_m * y2_per_s + self.b_c_m * (y1_per_s * s - omega_rad_s * c)
            across = self.b_c_m * (omega_rad_s * s + y1_per_s * c)
            w = 1.0 / h_m
            terms = np.stack((w * across * across, w * across * lhs, w * lhs * lhs))
            self._sums = np.where(taking, self._sums + terms, self._sums)
            self.instants = self.instants + taking
            sums = self._sums
            solved = taking & (self.instants >= 2) & (sums[0] > 0.0)
            tan = sums[1] / sums[0]
            sigma_tan = np.sqrt(np.maximum(sums[2] - tan * sums[1], 0.0) / sums[0])  # one instant's scatter
        self.tan_alpha, self.sigma_tan = (
            np.where(solved, tan, self.tan_alpha),
            np.where(solved, sigma_tan, self.sigma_tan),
        )
        self.alpha_rad = np.where(solved, np.arctan(tan), self.alpha_rad)
        self.sigma_rad = np.where(solved, sigma_tan / (1.0 + tan * tan), self.sigma_rad)
