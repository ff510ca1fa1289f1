"""Speed limit of the autonomy: fixed settings and the workload-adaptive maximum speed.

Eq. 4.2 and 4.3 of the dissertation (spec section 4)::

    u_x,max = max(f2(w), u_bar(w, tau_h) - du(w, gamma_hat))

where ``tau_h`` is the magnitude of the human torque (Nm) and ``gamma_hat`` the normalised
steering rate (|gamma| over its bound, clipped to [0, 1]). Decisions on what the text leaves open:

* ``tau_h > tau_max``: the torque is clamped to ``tau_max``, so ``u_bar`` stays at ``f2`` instead
  of rising again along the parabola of Eq. 4.2.
* unknown (``None``) or non-finite workload in ``adaptive`` mode: the configured conservative
  ``fallback_mps`` (12.5 m/s, the low setting) with ``fallback=True``. A non-finite torque or
  steering rate falls back the same way in both adaptive modes. Staleness is judged by the caller
  (it passes ``None`` when the workload input is not alive).

The class is pure: no clock, no bus; all constants come from ``config/speed_limit.yaml``.
"""

from __future__ import annotations

import math
from typing import Annotated, get_args

from pydantic import BaseModel, ConfigDict, Field

from masc.runtime.config import load_params
from schemas.autonomy import SpeedMode

MODES: tuple[str, ...] = get_args(SpeedMode)

Pos = Annotated[float, Field(gt=0.0)]


class SpeedLimitParams(BaseModel):
    """Constants of Eq. 4.2 / 4.3 and the fixed settings (config/speed_limit.yaml)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    mode: SpeedMode
    low_mps: Pos
    high_mps: Pos
    constant_mps: Pos
    f1_peak_mps: Pos
    f1_coef: float
    f2_peak_mps: Pos
    f2_coef: float
    w_mid: Annotated[float, Field(ge=0.0, le=100.0)]
    tau_thr_m_nm: Pos
    tau_thr_h_nm: Pos
    g_den: Pos
    tau_max_nm: Pos
    du_gain_mps: Annotated[float, Field(ge=0.0)]
    du_base: Pos
    du_w_scale: Pos
    torque_adaptive_w: Annotated[float, Field(ge=0.0, le=100.0)]
    fallback_mps: Pos


def load_speed_limit_params(overrides: dict | None = None) -> SpeedLimitParams:
    return load_params("speed_limit", SpeedLimitParams, overrides)


class SpeedLimiter:
    """``limit(w, tau_h_nm, gamma_hat) -> (speed_max_mps, fallback)`` for one mode."""

    def __init__(self, mode: str | None = None, params: SpeedLimitParams | None = None):
        self.p = params if params is not None else load_speed_limit_params()
        self.mode = mode if mode is not None else self.p.mode
        if self.mode not in MODES:
            raise ValueError(f"unknown speed mode {self.mode!r}; expected one of {MODES}")

    # --- Eq. 4.2 -------------------------------------------------------------------------------
    def f1(self, w: float) -> float:
        """Limit with no human torque: 22.5 m/s at w = 50, 15 m/s at w = 0 and 100."""
        return self.p.f1_coef * (w - self.p.w_mid) ** 2 + self.p.f1_peak_mps

    def f2(self, w: float) -> float:
        """Limit at maximum torque and the floor of u_x,max: 12.5 at w = 50, 10 at w = 0, 100."""
        return self.p.f2_coef * (w - self.p.w_mid) ** 2 + self.p.f2_peak_mps

    def g(self, w: float) -> float:
        """Torque threshold below which the human torque leaves the limit at f1 (Nm)."""
        p = self.p
        return (p.tau_thr_h_nm - p.tau_thr_m_nm) * (w - p.w_mid) ** 2 / p.g_den + p.tau_thr_m_nm

    def u_bar(self, w: float, tau_h_nm: float) -> float:
        tau = min(abs(tau_h_nm), self.p.tau_max_nm)  # clamp: u_bar stays at f2 above tau_max
        g = self.g(w)
        f1, f2 = self.f1(w), self.f2(w)
        if tau < g:
            return f1
        return (f1 - f2) * (self.p.tau_max_nm - tau) ** 2 / (self.p.tau_max_nm - g) ** 2 + f2

    # --- Eq. 4.3 -------------------------------------------------------------------------------
    def du(self, w: float, gamma_hat: float) -> float:
        """Speed reduction for steering activity: 0 at gamma_hat 0; at gamma_hat 1, 2 m/s at
        w = 50 and 0.4 m/s at w = 0 and 100."""
        p = self.p
        gh = min(max(gamma_hat, 0.0), 1.0)
        base = p.du_base - abs(w - p.w_mid) / p.du_w_scale
        return p.du_gain_mps * base ** (2.0 * gh) - p.du_gain_mps

    def adaptive(self, w: float, tau_h_nm: float, gamma_hat: float) -> float:
        """Eq. 4.2 + 4.3: u_x,max = max(f2, u_bar - du)."""
        return max(self.f2(w), self.u_bar(w, tau_h_nm) - self.du(w, gamma_hat))

    # --- mode dispatch -------------------------------------------------------------------------
    def limit(self, w: float | None, tau_h_nm: float, gamma_hat: float) -> tuple[float, bool]:
        """Speed limit in force (m/s) and whether it is the conservative fallback."""
        p = self.p
        if self.mode == "low":
            return p.low_mps, False
        if self.mode == "high":
            return p.high_mps, False
        if self.mode == "constant":
            return p.constant_mps, False
        if not (math.isfinite(tau_h_nm) and math.isfinite(gamma_hat)):
            return p.fallback_mps, True
        if self.mode == "torque-adaptive":
            return self.adaptive(p.torque_adaptive_w, tau_h_nm, gamma_hat), False
        if w is None or not math.isfinite(w):
            return p.fallback_mps, True
        return self.adaptive(min(max(w, 0.0), 100.0), tau_h_nm, gamma_hat), False
