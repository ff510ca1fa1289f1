"""Autonomy service core: perceives the (biased) centre line, sets the speed limit, plans.

Inputs: the vehicle state (the autonomy's own sensors), the wheel state (human torque and steering
rate for the adaptive speed limit, Eq. 4.2/4.3) and the workload estimate. Outputs: a timestamped
plan (delta_a(t), u(t)) and the speed limit in force with the inputs it came from.
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np
from pydantic import Field

from masc.runtime.config import Params, load_params
from masc.runtime.core import Core, Inputs, Output
from schemas import (
    TOPICS,
    AutonomyPlan,
    SpeedLimit,
    TrialConfig,
    VehicleState,
    WheelState,
    WorkloadEstimate,
    unstamped,
)
from schemas.autonomy import PlanStatus
from schemas.trial import AutonomyKind
from services.autonomy.geometric import GeometricParams, GeometricPlanner
from services.autonomy.planner import Planner, PlanRequest, PlanResult
from services.autonomy.speed_limit import SpeedLimiter
from world.steering import SteeringParams
from world.track import Track, load_track

#: the speed limit's publication period (the topic table's rate)
LIMIT_PERIOD_S = TOPICS["autonomy/speed_limit"].period_s
_TIME_EPS_S = 1e-6  # step times are sums of periods: k * 0.02 may fall just short of k * 0.1


class AutonomyParams(Params):
    default: AutonomyKind
    replan_period_s: float = Field(gt=0)
    plan_dt_s: float = Field(gt=0)
    horizon_s: float = Field(gt=0)
    gamma_max_deg_s: float = Field(gt=0)
    nmpc_tick_s: float = Field(gt=0)
    nmpc_latency_compensation_s: float
    nmpc_predict_step_s: float = Field(gt=0)
    geometric: GeometricParams


def _plan_status(status: str) -> PlanStatus:
    if status in ("ok", "buffered", "safe-stop", "failed"):
        return status  # type: ignore[return-value]
    return "failed"


def plan_message(res: PlanResult) -> AutonomyPlan:
    return AutonomyPlan(
        header=unstamped(valid=res.status in ("ok", "buffered")),
        t0_s=float(max(0.0, res.t0_s)),
        dt_s=float(res.dt_s),
        delta_a_rad=[float(v) for v in res.delta_a_rad],
        speed_mps=[float(v) for v in res.speed_mps],
        status=_plan_status(res.status),
        solver=res.solver[:32],
        solve_time_ms=float(max(0.0, res.solve_time_ms)),
        iterations=int(res.iterations),
        cost=float(res.cost) if math.isfinite(res.cost) else 0.0,
    )


class AutonomyCore(Core):
    name = "autonomy"
    inputs = ("vehicle/state", "wheel/state", "workload/estimate")
    outputs = ("autonomy/plan", "autonomy/speed_limit")

    def __init__(
        self, cfg: TrialConfig, params: AutonomyParams | None = None, track: Track | None = None
    ) -> None:
        self.cfg = cfg
        self.p = params or load_params("autonomy", AutonomyParams)
        self.steer = load_params("steering", SteeringParams)
        self.track = track or load_track(cfg.track, obstacles=False)  # obstacles are invisible
        self.limiter = SpeedLimiter(cfg.speed)
        self.period_s = self.p.replan_period_s
        self.planner = self._make_planner(cfg)
        self._limit_due_s = -math.inf  # next time the speed limit is published

    def _make_planner(self, cfg: TrialConfig) -> Planner:
        if cfg.autonomy == "geometric":
            self.receding = None
            return GeometricPlanner(
                self.track, cfg.bias_m, self.p.geometric, self.p.horizon_s, self.p.plan_dt_s
            )
        # NMPC (spec section 3) through the dissertation's receding-horizon executor: solves run
        # asynchronously while the buffered plan executes. In real time the solve runs in a
        # worker thread; in lockstep and in-process runs its latency is emulated (deterministic).
        from services.autonomy.nmpc import NmpcPlanner
        from services.autonomy.nmpc_bench import Plant
        from services.autonomy.nmpc_model import load_nmpc_params
        from services.autonomy.receding import RecedingHorizon

        mode = "threaded" if cfg.mode == "realtime" else "emulated"
        over: dict[str, object] = {"receding": {"latency_mode": mode}}
        if cfg.nmpc_cost is not None:  # the experiment's cost (spec section 3), else the config's
            over["cost"] = cfg.nmpc_cost
        np_ = load_nmpc_params(over)
        planner = NmpcPlanner(self.track, cfg.bias_m, np_)
        self.receding = RecedingHorizon(planner, np_.receding, np_)
        self.period_s = self.p.nmpc_tick_s
        # latency compensation: plan from the state predicted at the time the plan takes effect
        self.latency_s = self.p.nmpc_latency_compensation_s
        # the predictor: the NMPC's own model (3-DoF + steering servo) under the plan in force
        self.plant = Plant(np_, dt_s=self.p.nmpc_predict_step_s)
        return planner

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        veh = inp.fresh("vehicle/state", t_s)
        wheel = inp.fresh("wheel/state", t_s)
        est = inp.fresh("workload/estimate", t_s)
        w = est.w if isinstance(est, WorkloadEstimate) and est.state == "ok" else None
        tau_h = abs(wheel.tau_h_nm) if isinstance(wheel, WheelState) else 0.0
        gamma = (
            abs(wheel.rate_radps) / self.steer.steering_ratio
            if isinstance(wheel, WheelState)
            else 0.0
        )
        gamma_hat = min(1.0, gamma / math.radians(self.p.gamma_max_deg_s))
        vmax, fallback = self.limiter.limit(w, tau_h, gamma_hat)
        out: list[Output] = []
        # The limit is computed every step (the planner uses it) but published at its topic's
        # rate: the NMPC's executor steps at 50 Hz, the topic is 10 Hz.
        if t_s + _TIME_EPS_S >= self._limit_due_s:
            self._limit_due_s += LIMIT_PERIOD_S
            if self._limit_due_s <= t_s:  # the first one, or a period missed: resynchronise
                self._limit_due_s = t_s + LIMIT_PERIOD_S
            out.append(
                (
                    "autonomy/speed_limit",
                    SpeedLimit(
                        header=unstamped(valid=not fallback),
                        mode=self.cfg.speed,
                        speed_max_mps=float(vmax),
                        w=None if w is None else float(w),
                        tau_h_nm=float(tau_h),
                        gamma_hat=float(gamma_hat),
                        fallback=fallback,
                    ),
                )
            )
        if not isinstance(veh, VehicleState):
            return out  # no perception: publish no plan (the vehicle safe-stops on a stale plan)
        req = PlanRequest(
            t_s=t_s,
            x_m=veh.x_m,
            y_m=veh.y_m,
            yaw_rad=veh.yaw_rad,
            u_mps=veh.u_mps,
            v_mps=veh.v_mps,
            r_radps=veh.r_radps,
            ax_mps2=veh.ax_mps2,
            delta_rad=veh.road_wheel_angle_rad,
            s_m=veh.s_m,
            speed_max_mps=float(vmax),
        )
        if self.receding is not None:
            # the state is that of the vehicle's last step (its header time), the solve's plan
            # takes effect latency_s from now: predict across both
            t_meas = veh.header.t_sim_s
            if not (t_s - 0.2 <= t_meas <= t_s):
                t_meas = t_s
            rate = 0.0
            if isinstance(wheel, WheelState):  # road-wheel rate = hand-wheel rate / ratio
                rate = wheel.rate_radps / self.steer.steering_ratio
            t_eff = t_s + self._latency_ahead()
            req = replace(req, t_s=t_meas)

            def prepare(r: PlanRequest, plan: PlanResult | None) -> PlanRequest:
                return self._predict(r, plan, t_eff, rate)

            res = self.receding.tick(t_s, req, prepare)
            if res is None:
                return out  # no new plan this tick: the buffered one stays in force
        else:
            res = self.planner.plan(req)
        if not res.finite():
            return out
        out.append(("autonomy/plan", plan_message(res)))
        return out

    def _latency_ahead(self) -> float:
        """How long from now until the solve started now is published (its plan's t0).

        Configured (``nmpc_latency_compensation_s >= 0``) or, with -1, the executor's: the fixed
        emulated latency, the shortest recorded sample, or (measured / threaded latency, not
        known in advance) the shortest of the last 20 measured latencies. A lower estimate on
        purpose: a plan that arrives later than its t0 starts inside its buffer, one stamped in
        the future would leave the arbiter without a plan sample ("plan-expired") until then."""
        if self.latency_s >= 0:
            return self.latency_s
        assert self.receding is not None  # called for the NMPC's executor only
        rp = self.receding.p
        if rp.latency_mode == "emulated" and rp.latency_source == "fixed":
            return rp.latency_s
        if rp.latency_mode == "emulated" and rp.latency_source == "samples":
            return min(rp.latency_samples_s)
        recent = self.receding.latencies_s[-20:]
        return max(0.0, min(recent)) if recent else 0.0

    def _predict(
        self, req: PlanRequest, plan: PlanResult | None, t_eff_s: float, rate_radps: float
    ) -> PlanRequest:
        """The NMPC's request: the state at ``t_eff_s`` (when the new plan takes effect) predicted
        from the measured one under ``plan`` (the plan in force, which the arbiter executes
        meanwhile) with the NMPC's own model including the steering servo, and the servo's
        state: the command of ``plan`` at ``t_eff_s`` (so the new plan continues it) and the
        predicted road-wheel rate. Before the first plan: the measured state, command = angle."""
        from services.autonomy.nmpc import NmpcRequest
        from services.autonomy.nmpc_bench import request as model_request
        from services.autonomy.nmpc_model import IAX, IDA, IDD, IDELTA, IPSI, IR, IU, IV, IX, IY, NX

        base = NmpcRequest(**{f.name: getattr(req, f.name) for f in fields(PlanRequest)})
        if plan is None:
            return replace(base, delta_rate_radps=rate_radps)
        x = np.zeros(NX)
        x[IX], x[IY], x[IPSI] = req.x_m, req.y_m, req.yaw_rad
        x[IV], x[IR], x[IDELTA] = req.v_mps, req.r_radps, req.delta_rad
        x[IU], x[IAX] = max(req.u_mps, self.plant.p.limits.u_min_mps), req.ax_mps2
        x[IDA], x[IDD] = plan.sample(req.t_s)[0], rate_radps
        t = req.t_s
        n = max(0, math.ceil((t_eff_s - t) / self.plant.dt_s - 1e-9))
        s = req.s_m
        x, t = self.plant.predict(x, plan, t, n)
        if not np.all(np.isfinite(x)):
            return replace(base, delta_rate_radps=rate_radps)
        if n:
            s = self.track.project(float(x[IX]), float(x[IY]), s)[0]
        out = model_request(t, x, s, req.speed_max_mps)
        return NmpcRequest(
            **{f.name: getattr(out, f.name) for f in fields(PlanRequest)},
            delta_cmd_rad=float(plan.sample(t)[0]),
            delta_rate_radps=float(x[IDD]),
        )

    def shutdown(self, t_s: float) -> list[Output]:
        if self.receding is not None:
            self.receding.close()
        return []


__all__ = ["AutonomyCore", "AutonomyParams"]
