"""A small closed loop for studying the participant model alone (tests, tuning, docs).

The participant core steers the simulated G29 wheel (services.wheel_gateway.sim_wheel) whose angle
sets the road-wheel angle of a linear single-track ("bicycle") model of the HMMWV with the
published 3-DoF parameters (spec section 3: m, Izz, la, lb, linear cornering stiffness) at a
constant speed on a track. An optional ``autonomy(t, theta, rate, lateral_error) -> tau_ff`` adds a
motor torque on the wheel (tau_c = tau_h + tau_ff, Eq. 3.1), e.g. a spring to another angle to
create disagreement. Surveillance sets can be fed from a script of (time, SurveillanceSet).

This is no substitute for the full trial (masc.lab.trial.run_inprocess with the 14-DoF plant); it
exists so the steering, attention and eye sub-models can be checked with hand-built inputs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from masc.runtime.config import load_params
from masc.runtime.core import Inputs
from schemas import (
    HumanTorque,
    SurveillanceSet,
    TrialConfig,
    VehicleState,
    WheelState,
)
from services.participant.core import ParticipantCore
from services.participant.params import Individual, ParticipantParams
from services.wheel_gateway.params import WheelGatewayParams
from services.wheel_gateway.sim_wheel import Hands, SimWheel
from world.steering import SteeringParams
from world.track import Track, load_track

# Spec section 3 (VehicleModels.jl 3-DoF HMMWV): mass, yaw inertia, CoG to axles, linear cornering
# stiffness (front, rear; N/rad, magnitude).
M_KG, IZZ, LA, LB = 2688.7, 4110.1, 1.5775, 1.7245
CF, CR = 84138.0, 78126.0

Autonomy = Callable[[float, float, float, float], float]


@dataclass
class LoopResult:
    t_s: np.ndarray
    lateral_error_m: np.ndarray
    tau_h_nm: np.ndarray
    wheel_angle_rad: np.ndarray
    target: list[str]
    pupil_mm: np.ndarray  # mean of both eyes, NaN when invalid
    gaze_aoi: list[str]
    responses: list[tuple[float, int, str]] = field(default_factory=list)

    def road_share(self) -> float:
        """Fraction of steps the participant attended the road."""
        return sum(1 for g in self.target if g == "driving") / max(1, len(self.target))


def _state(
    t: float,
    x: float,
    y: float,
    psi: float,
    u: float,
    v: float,
    r: float,
    delta: float,
    track: Track,
    s_hint: float,
) -> tuple[VehicleState, float]:
    s, lat, psi_c = track.project(x, y, s_hint)
    he = math.atan2(math.sin(psi - psi_c), math.cos(psi - psi_c))
    return VehicleState.neutral(
        x_m=x,
        y_m=y,
        yaw_rad=psi,
        u_mps=u,
        v_mps=v,
        r_radps=r,
        ay_mps2=u * r,
        road_wheel_angle_rad=delta,
        s_m=s,
        lateral_error_m=lat,
        heading_error_rad=he,
        wheel_loads_n=[6000.0] * 4,
        on_road=abs(lat) < track.half_width_m,
        distance_m=u * t,
    ), s


def run_loop(
    cfg: TrialConfig,
    duration_s: float,
    speed_mps: float = 12.5,
    autonomy: Autonomy | None = None,
    sets: Sequence[tuple[float, SurveillanceSet]] = (),
    params: ParticipantParams | None = None,
    individual: Individual | None = None,
    start_offset_m: float = 0.0,
) -> LoopResult:
    """Drive `duration_s` seconds at a constant speed; returns the traces."""
    track = load_track(cfg.track, cfg.obstacles, cfg.obstacle_count)
    core = ParticipantCore(cfg, params, individual, track=track)
    steer = load_params("steering", SteeringParams)
    wheel = SimWheel(load_params("wheel_gateway", WheelGatewayParams).sim_wheel)
    inp = Inputs(core.inputs)
    dt = 0.01
    _x0, _y0, psi0, _ = track.at(0.0)
    x, y = track.offset_point(0.0, start_offset_m)
    psi, u, v, r = psi0, speed_mps, 0.0, 0.0
    s_hint = 0.0
    script = sorted(sets, key=lambda e: e[0])
    k_set = 0
    tau_h = tau_active = 0.0
    hands: Hands | None = None
    lim = math.radians(steer.road_wheel_limit_deg)
    res = LoopResult(np.empty(0), np.empty(0), np.empty(0), np.empty(0), [], np.empty(0), [])
    ts, lats, taus, ths, pupils = [], [], [], [], []
    n = round(duration_s / dt)
    for k in range(n):
        t = k * dt
        delta = min(max(wheel.theta / steer.steering_ratio, -lim), lim)
        vs, s_hint = _state(t, x, y, psi, u, v, r, delta, track, s_hint)
        ws = WheelState.neutral(
            angle_rad=max(-4.0, min(4.0, wheel.theta)),
            rate_radps=max(-100.0, min(100.0, wheel.omega)),
            tau_h_nm=tau_h,
            backend="harness",
        )
        inp.deliver("vehicle/state", vs, t)
        inp.deliver("wheel/state", ws, t)
        while k_set < len(script) and script[k_set][0] <= t + 1e-9:
            inp.deliver("surveillance/set", script[k_set][1], t)
            k_set += 1
        outs = core.step(t, inp)
        inp.clear_queues()
        for key, msg in outs:
            if key == "driver/torque":
                ht: HumanTorque = msg  # type: ignore[assignment]
                tau_active, hands = ht.tau_h_nm, Hands.of(ht)
            elif key == "eyes/gaze":
                g = msg  # GazeSample
                pl, pr = g.pupil_left_mm, g.pupil_right_mm  # type: ignore[attr-defined]
                pupils.append(0.5 * (pl + pr) if (pl is not None and pr is not None) else np.nan)
                res.gaze_aoi.append(g.aoi)  # type: ignore[attr-defined]
            elif key == "surveillance/response":
                res.responses.append((t, msg.set_id, msg.answer))  # type: ignore[attr-defined]
        tau_ff = autonomy(t, wheel.theta, wheel.omega, vs.lateral_error_m) if autonomy else 0.0
        tau_h = wheel.advance(round(dt * wheel.p.internal_rate_hz), tau_active, tau_ff, hands)
        # Linear single-track model, semi-implicit Euler at 1 kHz.
        h = dt / 10
        for _ in range(10):
            uu = max(u, 1.0)
            fyf = CF * (delta - (v + LA * r) / uu)
            fyr = CR * (-(v - LB * r) / uu)
            v += h * ((fyf + fyr) / M_KG - r * u)
            r += h * ((LA * fyf - LB * fyr) / IZZ)
            psi += h * r
            x += h * (u * math.cos(psi) - v * math.sin(psi))
            y += h * (u * math.sin(psi) + v * math.cos(psi))
        ts.append(t)
        lats.append(vs.lateral_error_m)
        taus.append(tau_h)
        ths.append(wheel.theta)
        res.target.append(core.attention.target)
    res.t_s = np.asarray(ts)
    res.lateral_error_m = np.asarray(lats)
    res.tau_h_nm = np.asarray(taus)
    res.wheel_angle_rad = np.asarray(ths)
    res.pupil_mm = np.asarray(pupils)
    res.core = core  # type: ignore[attr-defined]
    return res
