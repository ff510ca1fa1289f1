"""The planner interface shared by the NMPC and the geometric fallback.

A planner turns the measured vehicle state into a timestamped plan (road-wheel angle delta_a(t) and
speed u(t) at t0 + k*dt). It knows only the *perceived* centre line (the real one offset by the
perception bias) and never sees obstacles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class PlanRequest:
    t_s: float  # time the state was measured
    x_m: float
    y_m: float
    yaw_rad: float
    u_mps: float
    v_mps: float
    r_radps: float
    ax_mps2: float
    delta_rad: float  # current road-wheel angle
    s_m: float  # station on the track (projection hint)
    speed_max_mps: float  # speed limit in force


@dataclass
class PlanResult:
    t0_s: float
    dt_s: float
    delta_a_rad: np.ndarray
    speed_mps: np.ndarray
    status: str  # "ok" | "failed" | "buffered" | "safe-stop"
    solver: str
    solve_time_ms: float
    iterations: int
    cost: float

    def finite(self) -> bool:
        return bool(
            np.all(np.isfinite(self.delta_a_rad))
            and np.all(np.isfinite(self.speed_mps))
            and np.isfinite(self.cost)
            and len(self.delta_a_rad) == len(self.speed_mps) > 0
        )

    def sample(self, t_s: float) -> tuple[float, float]:
        """(delta_a, u) of the plan at time t_s (linear interpolation, held at the ends)."""
        k = (t_s - self.t0_s) / self.dt_s
        n = len(self.delta_a_rad)
        tk = np.arange(n)
        return float(np.interp(k, tk, self.delta_a_rad)), float(np.interp(k, tk, self.speed_mps))

    def samples(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``sample`` at each of the times ``t_s`` (the same values, in one call)."""
        k = (np.asarray(t_s, dtype=float) - self.t0_s) / self.dt_s
        tk = np.arange(len(self.delta_a_rad))
        return np.interp(k, tk, self.delta_a_rad), np.interp(k, tk, self.speed_mps)

    @property
    def t_end_s(self) -> float:
        return self.t0_s + self.dt_s * (len(self.delta_a_rad) - 1)


class Planner(Protocol):
    def plan(self, req: PlanRequest) -> PlanResult: ...
