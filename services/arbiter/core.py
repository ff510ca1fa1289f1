"""Arbiter: consolidates the human's and the autonomy's steering (spec section 2).

Each 10 ms: delta_a(t) from the autonomy's plan at the current time, delta_c from the wheel angle
(hand-wheel angle / steering ratio), tau_a from the PID of the spec on delta_a - delta_c, beta from
the consolidation mode, and tau_ff = beta * tau_a sent to the wheel gateway (Eq. 3.1:
tau_c = tau_h + tau_ff on the wheel). Fallbacks, as data: stale/unknown workload -> beta = 1 and the
flag `workload-unknown`; stale plan -> tau_a ramps to 0 (the PID is reset) and `plan-stale`;
stale wheel -> no command is engaged (`wheel-stale`).
"""

from __future__ import annotations

import math

from masc.runtime.config import load_params
from masc.runtime.core import Core, Inputs, Output
from masc.runtime.heartbeat import SupervisorWatch
from schemas import (
    TOPICS,
    ArbiterOutput,
    AutonomyPlan,
    EmergencyStop,
    TrialConfig,
    TrialControl,
    WheelCommand,
    WheelState,
    WorkloadEstimate,
    unstamped,
)
from services.arbiter.consolidation import beta_for
from services.arbiter.params import ArbiterParams
from world.steering import SteeringParams


def plan_sample(plan: AutonomyPlan, t_s: float) -> tuple[float, bool]:
    """(delta_a, within_horizon) of a plan message at time t_s (linear interpolation)."""
    n = len(plan.delta_a_rad)
    k = (t_s - plan.t0_s) / plan.dt_s
    inside = -1e-9 <= k <= n - 1 + 1e-9
    k = min(max(k, 0.0), n - 1.0)
    i = min(int(k), n - 2) if n > 1 else 0
    f = k - i if n > 1 else 0.0
    d = plan.delta_a_rad[i] + (plan.delta_a_rad[min(i + 1, n - 1)] - plan.delta_a_rad[i]) * f
    return float(d), inside


class SteeringPid:
    """PID on the steering-angle error (rad) -> torque (Nm), gains of the spec."""

    def __init__(self, p: ArbiterParams) -> None:
        self.p = p.pid
        self.limit = p.tau_a_limit_nm
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0
        self.prev_err: float | None = None
        self.d_filt = 0.0

    def update(self, err: float, dt: float) -> float:
        p = self.p
        if p.integral_reset == "zero-crossing" and err * self.integral < 0.0:
            self.integral = 0.0
        self.integral = min(
            max(self.integral + err * dt, -p.integral_limit_rad_s), p.integral_limit_rad_s
        )
        if self.prev_err is not None and dt > 0:
            raw = (err - self.prev_err) / dt
            a = dt / (p.derivative_filter_s + dt)
            self.d_filt += a * (raw - self.d_filt)
        self.prev_err = err
        tau = (
            p.kp_nm_per_rad * err
            + p.ki_nm_per_rad_s * self.integral
            + p.kd_nm_s_per_rad * self.d_filt
        )
        return min(max(tau, -self.limit), self.limit)


class TorqueLowPass:
    """First-order low-pass of the torque that enters beta (config/arbiter.yaml tau_h_filter):
    x += (1 - exp(-dt / T)) (u - x); `raw` passes u through (the printed formula)."""

    def __init__(self, mode: str, time_constant_s: float) -> None:
        self.mode = mode
        self.tc = time_constant_s
        self.x: float | None = None

    def update(self, u: float, dt: float) -> float:
        if self.mode == "raw":
            return u
        if self.x is None:
            self.x = u
        else:
            self.x += (1.0 - math.exp(-dt / self.tc)) * (u - self.x)
        return self.x


class ArbiterCore(Core):
    name = "arbiter"
    period_s = TOPICS["wheel/command"].period_s  # the rate of its output (topic table)
    inputs = (
        "wheel/state",
        "autonomy/plan",
        "workload/estimate",
        "system/estop",
        "trial/control",
        "system/heartbeat",
    )
    outputs = ("wheel/command", "arbiter/output")

    def __init__(
        self,
        cfg: TrialConfig,
        params: ArbiterParams | None = None,
        steering: SteeringParams | None = None,
    ) -> None:
        self.cfg = cfg
        self.mode = cfg.consolidation
        self.p = params or load_params("arbiter", ArbiterParams)
        self.steer = steering or load_params("steering", SteeringParams)
        self.pid = SteeringPid(self.p)
        f = self.p.tau_h_filter
        self.tau_filter = TorqueLowPass(f.mode, f.time_constant_s)
        self.t_prev: float | None = None
        self.healthy_since: float | None = None
        self.was_engaged = False
        self.permitted = True  # the permission to actuate (lost on a torque-path fault)
        self.lost_because = ""
        self.button_prev = False
        self.engage_prev = False
        self.t_first: float | None = None
        self.supervisor = SupervisorWatch()
        self.exit_requested = False

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        dt = self.period_s if self.t_prev is None else max(0.0, t_s - self.t_prev)
        self.t_prev = t_s
        flags: list[str] = []
        wheel = inp.fresh("wheel/state", t_s)
        plan = inp.fresh("autonomy/plan", t_s)
        est = inp.fresh("workload/estimate", t_s)
        wheel_ok = isinstance(wheel, WheelState)
        if not wheel_ok:
            flags.append("wheel-stale")
            wheel = inp.latest("wheel/state")
        angle = wheel.angle_rad if isinstance(wheel, WheelState) else 0.0
        tau_h = wheel.tau_h_nm if isinstance(wheel, WheelState) else 0.0
        delta_c = angle / self.steer.steering_ratio

        plan_ok = False
        delta_a = delta_c
        if isinstance(plan, AutonomyPlan):
            delta_a, inside = plan_sample(plan, t_s)
            plan_ok = inside and plan.status in ("ok", "buffered")
            if not inside:
                flags.append("plan-expired")
            if plan.status == "safe-stop":
                flags.append("autonomy-safe-stop")
        else:
            flags.append("plan-stale")
        if plan_ok and wheel_ok:
            tau_a = self.pid.update(delta_a - delta_c, dt)
        else:
            # autonomy gone: no authority; the wheel gateway ramps its torque down
            self.pid.reset()
            tau_a = 0.0

        w = e = None
        workload_ok = isinstance(est, WorkloadEstimate) and est.state == "ok"
        if workload_ok:
            w, e = est.w, est.e  # type: ignore[union-attr]
        elif self.mode in ("adaptive", "modified"):
            flags.append("workload-unknown")
        tau_hat = tau_h / self.p.tau_h_max_nm
        # Eq. 3.2 / 3.4 with the torque magnitude low-passed (the one deviation from the printed
        # formula: fed the raw torque the steep sigmoid closes a loop of gain above one through
        # the wheel and the arm, and beta chatters; docs/autonomy.md)
        tau_beta = self.tau_filter.update(abs(tau_h) if self.p.use_torque_magnitude else tau_h, dt)
        t_in = tau_beta / self.p.tau_h_max_nm
        beta, fell_back = beta_for(self.mode, w, t_in, e)
        if fell_back and "workload-unknown" not in flags:
            flags.append("workload-unknown")
        beta = min(max(beta, 0.0), self.p.beta_max)
        tau_ff = beta * tau_a
        if not math.isfinite(tau_ff):
            tau_ff, tau_a, flags = 0.0, 0.0, [*flags, "non-finite"]
        engage = self._engagement(t_s, inp, wheel, flags)
        valid = engage and not fell_back
        cmd = WheelCommand(header=unstamped(valid=engage), tau_ff_nm=float(tau_ff), engage=engage)
        out = ArbiterOutput(
            header=unstamped(valid=valid),
            consolidation=self.mode,
            beta=float(beta),
            tau_a_nm=float(tau_a),
            tau_h_nm=float(tau_h),
            tau_hat=float(tau_hat),
            tau_h_beta_nm=float(tau_beta),
            tau_ff_nm=float(tau_ff),
            delta_a_rad=float(delta_a),
            delta_c_rad=float(delta_c),
            w=None if w is None else float(w),
            e=None if e is None else float(e),
            workload_ok=workload_ok,
            plan_ok=plan_ok,
            wheel_ok=wheel_ok,
            flags=flags,
        )
        return [("wheel/command", cmd), ("arbiter/output", out)]

    def _engagement(
        self,
        t_s: float,
        inp: Inputs,
        wheel: WheelState | object | None,
        flags: list[str],
    ) -> bool:
        """Whether to ask the wheel gateway to engage the motor.

        Engagement is requested only after the wheel has been present for a settle time, so the
        wheel gateway sees released (engage=False) commands first and then one rising edge (its
        envelope engages only on one). A torque-path fault takes away the permission to actuate
        (opendbc/panda's rule: a fault clears it and only a fresh human action gives it back):
        the wheel disengaged by itself (its watchdog tripped, it restarted, its torque sensor was
        lost), the wheel lost for longer than `wheel_lost_after_s`, the emergency stop, this
        arbiter restarted in the middle of a trial. The permission comes back on a fresh press
        of the driver's resume button or the experimenter's resume (`TrialConfig.reengage`), and
        the settle time runs again. Data fallbacks (workload unknown, plan stale) only flag:
        tau_a is 0 meanwhile and the motor stays engaged."""
        p = self.p
        ws = wheel if isinstance(wheel, WheelState) else None
        if self.t_first is None:
            self.t_first = t_s
            if t_s > p.restart_grace_s:  # started in the middle of a trial: a restart
                self._lose("arbiter-restarted")
        stop = inp.latest("system/estop")
        estop = isinstance(stop, EmergencyStop) and stop.active
        if estop:
            self._lose("estop")
        if self.supervisor.update(t_s, inp.drain("system/heartbeat")):
            self._lose("supervisor-lost")
            self.exit_requested = True  # nothing may actuate unsupervised: this process ends
            return False
        age = inp.trackers["wheel/state"].age(t_s)
        present = ws is not None and age is not None and age <= p.wheel_lost_after_s
        if self.was_engaged and not present:
            self._lose("wheel-lost")
        if ws is not None and ws.engaged:
            self.was_engaged = True
        # the wheel let go while we asked for it: its watchdog tripped, it restarted, or its
        # envelope saw a fault (the torque sensor)
        dropped = self.was_engaged and ws is not None and not ws.engaged and self.engage_prev
        if dropped:
            flags.append("wheel-disengaged")
            self._lose("wheel-disengaged")
            self.was_engaged = False
        elif self.was_engaged and present and ws is not None and not ws.header.valid:
            # the wheel is there but vouches for none of its readings: its torque sensor (an
            # invalid state is never fresh, so `ws` is the latest one received)
            self._lose("torque-sensor-lost")
        # the fresh actions that give the permission back
        pressed = ws is not None and ws.resume_button
        rising = pressed and not self.button_prev
        self.button_prev = pressed
        controls = inp.drain("trial/control")
        resumed = any(isinstance(c, TrialControl) and c.command == "resume" for c in controls)
        allowed = self.cfg.reengage
        by_button = rising and allowed in ("button", "either")
        by_experimenter = resumed and allowed in ("experimenter", "either")
        if not self.permitted and not estop and (by_button or by_experimenter):
            self.permitted = True
            self.lost_because = ""
            self.healthy_since = None
            self.was_engaged = False
        if not self.permitted:
            flags.append("awaiting-resume")
            if self.lost_because and self.lost_because not in flags:
                flags.append(self.lost_because)
        ready = self.permitted and present
        if ready and self.healthy_since is None:
            self.healthy_since = t_s
        elif not ready:
            self.healthy_since = None
        engage = (
            ready
            and self.healthy_since is not None
            and t_s - self.healthy_since >= p.engage_settle_s - 1e-9
        )
        self.engage_prev = engage
        return engage

    def _lose(self, why: str) -> None:
        if self.permitted:
            self.permitted = False
            self.lost_because = why
        self.healthy_since = None

    def shutdown(self, t_s: float) -> list[Output]:
        return [
            (
                "wheel/command",
                WheelCommand(header=unstamped(valid=False), tau_ff_nm=0.0, engage=False),
            )
        ]
