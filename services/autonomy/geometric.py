"""Geometric fallback planner: pure pursuit on the perceived centre line with a speed profile.

Publishes the same plan as the NMPC (delta_a(t), u(t) over a horizon), obtained by rolling a
kinematic bicycle forward under pure-pursuit steering. The perceived centre line is the real one
offset by the perception bias (left +); obstacles are invisible to it.
"""

from __future__ import annotations

import math
import time

import numpy as np
from pydantic import Field

from masc.runtime.config import Params
from services.autonomy.planner import PlanRequest, PlanResult
from world.track import Track


class GeometricParams(Params):
    wheelbase_m: float = Field(gt=0)
    lookahead_time_s: float = Field(gt=0)
    lookahead_min_m: float = Field(gt=0)
    lat_accel_max_mps2: float = Field(gt=0)
    accel_max_mps2: float = Field(gt=0)
    decel_max_mps2: float = Field(gt=0)
    preview_m: float = Field(gt=0)
    road_wheel_limit_deg: float = Field(gt=0)


class GeometricPlanner:
    def __init__(
        self, track: Track, bias_m: float, params: GeometricParams, horizon_s: float, dt_s: float
    ) -> None:
        self.track = track
        self.bias = bias_m
        self.p = params
        self.horizon_s = horizon_s
        self.dt = dt_s
        # perceived centre line, sampled once (offset by the bias along the normal)
        s = track.s
        self._s = s
        self._px = track.x - bias_m * np.sin(track.psi)
        self._py = track.y + bias_m * np.cos(track.psi)
        k = np.abs(track.kappa)
        # curvature of the offset line: kappa / (1 - bias * kappa)
        self._k = k / np.maximum(1e-3, 1.0 - bias_m * track.kappa)
        vcurve = np.sqrt(params.lat_accel_max_mps2 / np.maximum(self._k, 1e-6))
        # Largest speed at each station that still allows slowing down, at decel_max, for every
        # curve within the preview: V_i = min_j sqrt(vc_j^2 + 2 a (s_j - s_i)), j in the preview.
        # Computed once; the speed limit in force is applied on top (min with speed_max).
        n = len(s)
        w = max(1, int(params.preview_m / max(track.s[1] - track.s[0], 1e-6)))
        v = vcurve.copy()
        for lag in range(1, w + 1):
            cand = np.sqrt(vcurve[lag:] ** 2 + 2.0 * params.decel_max_mps2 * (s[lag:] - s[:-lag]))
            np.minimum(v[: n - lag], cand, out=v[: n - lag])
        self._vallow = v

    def _target_speed(self, s: float, speed_max: float) -> float:
        """Largest speed at s that allows slowing for every curve within the preview."""
        return min(speed_max, float(np.interp(s, self._s, self._vallow)))

    def _point(self, s: float) -> tuple[float, float]:
        s = min(max(s, 0.0), self.track.length_m)
        return float(np.interp(s, self._s, self._px)), float(np.interp(s, self._s, self._py))

    def plan(self, req: PlanRequest) -> PlanResult:
        t_start = time.perf_counter()
        p = self.p
        L = p.wheelbase_m
        dmax = math.radians(p.road_wheel_limit_deg)
        n = round(self.horizon_s / self.dt) + 1
        x, y, psi, u = req.x_m, req.y_m, req.yaw_rad, max(0.0, req.u_mps)
        s_hint = req.s_m
        deltas = np.empty(n)
        speeds = np.empty(n)
        s, _, _ = self.track.project(x, y, s_hint)
        for k in range(n):
            if k:
                # advance the station along the rollout (re-projected every 10 samples)
                s = self.track.project(x, y, s)[0] if k % 10 == 0 else s + u * self.dt
            ld = max(p.lookahead_min_m, p.lookahead_time_s * u)
            tx, ty = self._point(s + ld)
            alpha = math.atan2(ty - y, tx - x) - psi
            alpha = math.atan2(math.sin(alpha), math.cos(alpha))
            delta = math.atan2(2.0 * L * math.sin(alpha), ld)
            delta = min(max(delta, -dmax), dmax)
            v_t = self._target_speed(s, req.speed_max_mps)
            if v_t > u:
                u_next = min(v_t, u + p.accel_max_mps2 * self.dt)
            else:
                u_next = max(v_t, u - p.decel_max_mps2 * self.dt)
            deltas[k] = delta
            speeds[k] = u_next
            # kinematic bicycle, rear-axle reference is close enough for a 4 s preview
            x += u * math.cos(psi) * self.dt
            y += u * math.sin(psi) * self.dt
            psi += u / L * math.tan(delta) * self.dt
            u = u_next
        ms = (time.perf_counter() - t_start) * 1000.0
        return PlanResult(req.t_s, self.dt, deltas, speeds, "ok", "geometric", ms, 0, 0.0)
