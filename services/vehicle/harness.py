"""Drive a :class:`VehicleCore` with scripted inputs, without the bus (tests and benchmarks).

The inputs are real messages (``WheelState``, ``AutonomyPlan``) delivered into a real
:class:`masc.runtime.core.Inputs`, exactly as the bus shell would deliver them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import schemas
from masc.runtime.core import Inputs
from schemas import AutonomyPlan, VehicleEvent, VehicleState, WheelState

from .core import VehicleCore


def wheel_state(angle_rad: float, valid: bool = True) -> WheelState:
    """A wheel-gateway reading with the given hand-wheel angle (positive = left)."""
    return WheelState.neutral(
        header=schemas.unstamped(valid=valid), angle_rad=float(angle_rad), backend="scripted"
    )


def speed_plan(
    t0_s: float,
    speed_fn: Callable[[float], float],
    horizon_s: float = 3.0,
    dt_s: float = 0.1,
    status: str = "ok",
) -> AutonomyPlan:
    """A plan whose speed is speed_fn(t) sampled from t0 over the horizon; zero steering."""
    n = round(horizon_s / dt_s) + 1
    speeds = [float(max(0.0, speed_fn(t0_s + k * dt_s))) for k in range(n)]
    return AutonomyPlan(
        header=schemas.unstamped(valid=True),
        t0_s=float(t0_s),
        dt_s=float(dt_s),
        delta_a_rad=[0.0] * n,
        speed_mps=speeds,
        status=status,  # type: ignore[arg-type]
        solver="scripted",
        solve_time_ms=0.0,
        iterations=0,
        cost=0.0,
    )


@dataclass
class Run:
    states: list[VehicleState] = field(default_factory=list)
    events: list[VehicleEvent] = field(default_factory=list)
    times: list[float] = field(default_factory=list)

    def kinds(self) -> list[str]:
        return [e.kind for e in self.events]


def drive(
    core: VehicleCore,
    t_end_s: float,
    wheel_angle: Callable[[float], float | None] | None = None,
    speed: Callable[[float], float] | None = None,
    plan_until_s: float | None = None,
    plan_period_s: float = 0.1,
    plan_horizon_s: float = 3.0,
    t_start_s: float = 0.0,
    inputs: Inputs | None = None,
    stop_when_done: bool = False,
) -> Run:
    """Step `core` from t_start to t_end at its period.

    wheel_angle(t) -> hand-wheel angle, or None to withhold the wheel state at t (stale wheel);
    speed(t) -> plan speed, republished every plan_period_s until plan_until_s (then the plan
    goes stale). Returns every published state and event.
    """
    inp = inputs if inputs is not None else Inputs(core.inputs)
    run = Run()
    n = round((t_end_s - t_start_s) / core.period_s)
    next_plan = t_start_s
    for k in range(n + 1):
        t = t_start_s + k * core.period_s
        if wheel_angle is not None:
            a = wheel_angle(t)
            if a is not None:
                inp.deliver("wheel/state", wheel_state(a), t)
        plan_on = speed is not None and (plan_until_s is None or t <= plan_until_s)
        if plan_on and speed is not None and t >= next_plan - 1e-9:
            inp.deliver("autonomy/plan", speed_plan(t, speed, plan_horizon_s), t)
            next_plan += plan_period_s
        for key, msg in core.step(t, inp):
            if key == "vehicle/state":
                run.states.append(msg)  # type: ignore[arg-type]
                run.times.append(t)
            else:
                run.events.append(msg)  # type: ignore[arg-type]
        inp.clear_queues()
        if stop_when_done and core.done():
            break
    return run
