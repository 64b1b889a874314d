"""What two downward cameras and an IMU tell about the height and the slope without an oracle (issue 23).

**Height.** The mean divergence y1 = hdot/h (`eq:output`, exact for b_c << h) has no scale: it is the same for
every height at the same time to contact. Its integral fixes the height's *shape*, h(t) = h(0) E(t) with
E(t) = exp(int_0^t y1), so the vertical speed is v(t) = y1 h = h(0) E(t) y1(t), and its change over [0, t] is the
integral of the vertical acceleration, which the controller models from its own thrust:

    h(0) (E(t) y1(t) - y1(0)) = dv_model(t) + b t

(``dv_model`` the model's velocity change from the start, the integral of its thrust over its mass along the
terrain normal less g: :meth:`~.estimator.FlowEstimator.model_velocity_change`; each camera frame at its capture
instant, and the estimate carried on to the control instant at the frame's divergence: the camera delay would
otherwise bias the height by the divergence times the delay). ``b`` is a constant error of that model: a
thrust-factor error, the slope's share of the thrust while phi is held near 0. A mass error scales with the
thrust, so it is a constant only near a steady thrust (docs/controller.md measures what is left of it). The
relation is linear in (h(0), b): :class:`HeightScale` solves it by least squares over the frames (six running
sums: no differentiation of the divergence, O(1) per frame) and reports the covariance from the residuals.
What excites it is a change of the time to contact under a known thrust: a descent at constant divergence does
(v = h y1 changes as h does), a hover does not (y1 = 0, nothing to scale), and then the sigma stays unbounded.
Its residuals are correlated in time (the left side is an integral), so the sigma understates the error; the
tests measure the error itself.

**Slope.** The divergence difference y2 = div_R - div_L carries the slope through the camera baseline b_c over
the height (`eq:observation`, exact camera heights `eq:height`). From h_{R,L} = h +- dh, dh = b_c sin(phi -
alpha)/cos(alpha) and their rates (the roll rate term b_c omega cos(phi - alpha)/cos(alpha)), exactly:

    tan(alpha) = (h y2 / 2 + b_c (y1 sin(phi) - omega cos(phi))) / (b_c (omega sin(phi) + y1 cos(phi)))

so a height error is a slope error of the same ratio in tan(alpha) (phi = omega = 0), and the slope is
unobservable without descent (y1 = 0). :func:`slope_terms` are its two sides at one instant; :class:`SlopeFit`
fits the one slope of a landing to all its instants by weighted least squares on the same relation (its noise
grows with the height: weights 1/h; 1/h^2 let the last few instants decide). With divergence noise of 0.05 1/s
the difference y2 of a 20 deg slope is about 1 % of the noise at 10 m (y2 = 2 b_c y1 tan(alpha)/h): then the
fit is not a measurement, and its sigma says so (tens of degrees).
"""

from __future__ import annotations

import math

__all__ = ["HeightScale", "SlopeFit", "slope_terms"]


class HeightScale:
    """Least squares of (h(0), b) from the divergence and the modelled vertical velocity change, frame by frame.

    :meth:`update` takes each camera frame's capture time, its mean divergence y1 [1/s] (noise in y1 biases the
    fit towards 0) and the model's vertical velocity change from the start to that instant [m/s];
    :attr:`h_m` and :attr:`sigma_h_m` are the height estimate at the last frame and its standard deviation (inf
    until the motion identifies the scale), :meth:`predicted` carries them to a later instant.
    ``estimate_bias=False`` trusts the model (b = 0): then a free fall from rest, whose psi is proportional to t,
    identifies h(0) too (with b it cannot: h(0) and b trade off exactly).
    """

    def __init__(self, estimate_bias: bool = True) -> None:
        self.estimate_bias = estimate_bias
        self.reset(0.0, 0.0)

    def reset(self, t0_s: float, y1_per_s: float) -> None:
        """Start at ``t0_s`` with the first divergence (the integrals start there)."""
        self._t0_s, self._t_prev_s, self._y1_0, self._y1_prev = t0_s, t0_s, y1_per_s, y1_per_s
        self.log_e = 0.0
        """log E at the last frame, the divergence's integral since the start: h = h(0) exp(log_e)."""
        self._n = 0
        self._sums = [0.0] * 6  # S_pp, S_pt, S_tt, S_pv, S_tv, S_vv (p = psi, t = -time, v = dv)
        self.h0_m, self.b_mps2 = math.nan, math.nan
        self.sigma_h0_m = math.inf
        self.h_m, self.sigma_h_m = math.nan, math.inf

    def update(self, t_s: float, y1_per_s: float, dv_mps: float, fit: bool = True) -> None:
        """Take the frame captured at ``t_s``: its y1, the model's velocity change since the start to then;
        ``fit=False``: the fit is kept as it is and only carried along the divergence's integral."""
        dt = t_s - self._t_prev_s
        if dt <= 0.0:
            return
        self.log_e += 0.5 * (y1_per_s + self._y1_prev) * dt  # trapezoid: y1 is sampled
        self._t_prev_s, self._y1_prev = t_s, y1_per_s
        e = math.exp(self.log_e)
        if not fit:
            self.h_m, self.sigma_h_m = self.h0_m * e, self.sigma_h0_m * e
            return
        psi, tau, dv = e * y1_per_s - self._y1_0, -(t_s - self._t0_s), dv_mps
        s = self._sums
        s[0] += psi * psi
        s[1] += psi * tau
        s[2] += tau * tau
        s[3] += psi * dv
        s[4] += tau * dv
        s[5] += dv * dv
        self._n += 1
        self._solve(e)

    def shape(self, t_s: float) -> float:
        """E at ``t_s`` (the last frame's, carried on at its divergence): h(t) = h(0) E(t)."""
        return math.exp(self.log_e + self._y1_prev * (t_s - self._t_prev_s))

    def predicted(self, t_s: float) -> tuple[float, float]:
        """(height [m], sigma [m]) at ``t_s``, after the last frame (the camera delay): carried on at its
        divergence."""
        e = self.shape(t_s)
        return self.h0_m * e, self.sigma_h0_m * e

    def _solve(self, e: float) -> None:
        s_pp, s_pt, s_tt, s_pv, s_tv, s_vv = self._sums
        if not self.estimate_bias:
            if self._n < 2 or not s_pp > 0.0:
                return
            h0, b = s_pv / s_pp, 0.0
            spread = 1.0 / s_pp  # (A^-1 of the one regressor)
        else:
            det = s_pp * s_tt - s_pt * s_pt
            if self._n < 3 or not det > 1e-9 * s_pp * s_tt:
                return  # not identified (yet): the two regressors are (nearly) proportional
            h0 = (s_tt * s_pv - s_pt * s_tv) / det
            b = (s_pp * s_tv - s_pt * s_pv) / det
            spread = s_tt / det
        rss = max(s_vv - 2.0 * (h0 * s_pv + b * s_tv) + h0 * h0 * s_pp + 2.0 * h0 * b * s_pt + b * b * s_tt, 0.0)
        variance = rss / (self._n - (2 if self.estimate_bias else 1))
        self.h0_m, self.b_mps2 = h0, b
        self.sigma_h0_m = math.sqrt(variance * spread)
        self.h_m, self.sigma_h_m = h0 * e, self.sigma_h0_m * e


def slope_terms(h_m: float, y1_per_s: float, y2_per_s: float, phi_rad: float, omega_rad_s: float,
                b_c_m: float) -> tuple[float, float]:  # fmt: skip
    """(numerator, denominator) of the module docstring's tan(alpha) at height ``h_m``: the slope the divergences
    show is atan of their ratio (unobservable where the denominator is 0: no descent and no roll rate)."""
    s, c = math.sin(phi_rad), math.cos(phi_rad)
    return 0.5 * h_m * y2_per_s + b_c_m * (y1_per_s * s - omega_rad_s * c), b_c_m * (omega_rad_s * s + y1_per_s * c)


class SlopeFit:
    """The landing's slope from every instant's divergences, height estimate and IMU: tan(alpha) by weighted least
    squares of ``h y2 / 2 + b_c (y1 sin(phi) - omega cos(phi)) = tan(alpha) b_c (omega sin(phi) + y1 cos(phi))``
    (weights 1/h); :attr:`alpha_rad` and :attr:`sigma_rad` are NaN until two instants are in. The sigma is the
    scatter of one instant's tan(alpha) about the fit, not divided by their number: their errors are not
    independent (a camera delay against the IMU, a height error, noise held over frames), so it bounds the
    error rather than estimates it."""

    def __init__(self, b_c_m: float) -> None:
        self.b_c_m = b_c_m
        self.reset()

    def reset(self) -> None:
        self._sums = [0.0, 0.0, 0.0]  # S_w.across^2, S_w.across.lhs, S_w.lhs^2
        self._n = 0
        self.alpha_rad = self.sigma_rad = math.nan
        self.tan_alpha = self.sigma_tan = math.nan
        """The fit in tan(alpha), where its errors are Gaussian (the sigma in angle is its linearisation, which
        squeezes the interval of a steep fit: bounds are atan of tan_alpha +- k sigma_tan)."""

    @property
    def instants(self) -> int:
        """The instants in the fit."""
        return self._n

    def update(self, h_m: float, y1_per_s: float, y2_per_s: float, phi_rad: float, omega_rad_s: float) -> None:
        """Take one instant (skipped while the height is not known)."""
        if not (math.isfinite(h_m) and h_m > 0.0):
            return
        lhs, across = slope_terms(h_m, y1_per_s, y2_per_s, phi_rad, omega_rad_s, self.b_c_m)
        w = 1.0 / h_m
        sums = self._sums
        sums[0] += w * across * across
        sums[1] += w * across * lhs
        sums[2] += w * lhs * lhs
        self._n += 1
        if self._n < 2 or not sums[0] > 0.0:
            return
        tan = sums[1] / sums[0]
        rss = max(sums[2] - tan * sums[1], 0.0)
        sigma_tan = math.sqrt(rss / sums[0])  # one instant's scatter about the fit (module docstring)
        self.tan_alpha, self.sigma_tan = tan, sigma_tan
        self.alpha_rad = math.atan(tan)
        self.sigma_rad = sigma_tan / (1.0 + tan * tan)
