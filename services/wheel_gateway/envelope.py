"""Torque envelope and watchdog: the safety layer at the lowest level of the torque path.

Whatever the arbiter asks for, the force-feedback torque tau_ff that reaches the motor obeys:

* |tau_ff| <= tau_ff_max (absolute limit);
* rate limits: the magnitude grows by at most rate_up * dt and the value moves by at most
  rate_down * dt per step; when the sign changes, the new side starts from zero at rate_up;
* over any window of window_s, no two outputs differ by more than window_max_change;
* exactly 0.0 while disengaged; not engaged at creation; engagement only on a fresh rising edge
  of the command's `engage` flag (False seen, then True) after creation or any fault;
* watchdog: no command received within command_deadline_s -> fault;
* a non-finite command torque or an unknown/non-finite driver torque -> fault;
* a fault disengages and ramps the output to 0 at rate_down (a release ramp); a command with
  engage False (or header.valid False) releases the same way;
* |tau_h| above driver_allowance -> the output winds down to 0 at rate_down while engaged and
  comes back at rate_up once the driver torque falls below the allowance;
* per frame: the rate limits apply to at most frame_dt_max_s, so a late frame (a stall) moves the
  output by at most one frame's step; a gap longer than output_lapse_s means the device's output
  lapsed (the G29's effect ended): the envelope takes its output as 0 (the last output actually
  applied) and rises again under the rate limits.

The class is pure (time comes in as an argument) and small so that it can be tested exhaustively.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from enum import StrEnum

from .params import EnvelopeParams

#: Slack on window membership (s): outputs this close to the window edge are still compared, which
#: only makes the window rule stricter than stated.
_WINDOW_EPS_S = 1e-6


class Mode(StrEnum):
    DISENGAGED = "disengaged"  # output exactly 0.0
    ENGAGED = "engaged"  # output tracks the command within the limits
    RELEASING = "releasing"  # disengaged, output ramping to 0 at rate_down


class Reason(StrEnum):
    OK = "ok"
    NOT_ENGAGED = "not_engaged"
    RELEASED = "released"  # engage False / invalid command
    WATCHDOG = "watchdog"
    NONFINITE_COMMAND = "nonfinite_command"
    DRIVER_TORQUE_UNKNOWN = "driver_torque_unknown"
    DRIVER_OVERRIDE = "driver_override"


@dataclass(frozen=True)
class EnvelopeStatus:
    tau_ff_nm: float  # what the envelope lets through (a Python float, always finite)
    engaged: bool
    watchdog_tripped: bool
    mode: Mode
    reason: Reason


def _finite(x: float | None) -> bool:
    return x is not None and isinstance(x, (int, float)) and math.isfinite(x)


def rate_bounds(prev: float, up_step: float, down_step: float) -> tuple[float, float]:
    """Interval reachable from `prev` in one step under the rate limits.

    Moving away from zero: at most up_step in magnitude. Moving toward zero: at most down_step.
    Crossing zero: the move stays within down_step and the new side's magnitude within up_step.
    """
    if prev >= 0.0:
        return max(prev - down_step, -up_step), prev + up_step
    return prev - up_step, min(prev + down_step, up_step)


class TorqueEnvelope:
    """Stateful envelope; call :meth:`step` once per control period."""

    def __init__(self, params: EnvelopeParams) -> None:
        self.p = params
        self.reset()

    def reset(self) -> None:
        """Back to the state at creation: disengaged, output 0, no rising edge armed."""
        self.mode = Mode.DISENGAGED
        self.out = 0.0
        # True once a command with the engage request False has been seen since creation or the
        # last fault: the next True is then a fresh rising edge.
        self.armed = False
        self.t_prev: float | None = None
        self.history: deque[tuple[float, float]] = deque()

    def stop(self) -> None:
        """The emergency stop: output exactly 0 at once (not ramped), disengaged, and engaging
        again needs a fresh rising edge."""
        self.mode = Mode.DISENGAGED
        self.out = 0.0
        self.armed = False
        self.history.clear()

    # -- the rules --------------------------------------------------------------------------

    def _disengage(self, fault: bool) -> None:
        if self.mode is Mode.ENGAGED:
            self.mode = Mode.RELEASING
        if fault:
            self.armed = False

    def step(
        self,
        t_s: float,
        tau_cmd_nm: float | None,
        engage: bool,
        cmd_age_s: float | None,
        tau_h_nm: float | None,
    ) -> EnvelopeStatus:
        """One control period.

        tau_cmd_nm, engage: the latest command (None: none ever received); engage already combined
        with header.valid by the caller. cmd_age_s: its age at t_s (None: none received).
        tau_h_nm: the driver torque as the sensor reads it (None: sensor reading unavailable).
        """
        p = self.p
        dt = 0.0
        if self.t_prev is not None and _finite(t_s) and _finite(self.t_prev):
            dt = max(0.0, t_s - self.t_prev)
        if _finite(t_s):
            self.t_prev = t_s
        if dt > p.output_lapse_s:
            # the device stopped applying the last output: what is applied now is 0
            self.out = 0.0
            self.history.clear()
        dt = min(dt, p.frame_dt_max_s)

        watchdog = cmd_age_s is None or not _finite(cmd_age_s) or cmd_age_s > p.command_deadline_s
        reason = Reason.OK
        if watchdog:
            reason = Reason.WATCHDOG
            self._disengage(fault=True)
        elif not _finite(tau_cmd_nm):
            reason = Reason.NONFINITE_COMMAND
            self._disengage(fault=True)
        elif not _finite(tau_h_nm):
            reason = Reason.DRIVER_TORQUE_UNKNOWN
            self._disengage(fault=True)
        elif not engage:
            reason = Reason.RELEASED
            self._disengage(fault=False)
            self.armed = True
        elif self.mode is not Mode.ENGAGED:
            if self.armed:
                self.mode = Mode.ENGAGED  # fresh rising edge
                self.armed = False
            else:
                reason = Reason.NOT_ENGAGED

        target = 0.0
        if self.mode is Mode.ENGAGED:
            # Only reached with a finite command and driver torque (checked above).
            cmd, tau_h = float(tau_cmd_nm or 0.0), float(tau_h_nm or 0.0)
            if abs(tau_h) > p.driver_allowance_nm:
                reason = Reason.DRIVER_OVERRIDE
            else:
                target = min(max(cmd, -p.tau_ff_max_nm), p.tau_ff_max_nm)

        if self.mode is Mode.DISENGAGED:
            new = 0.0
        else:
            new = self._limit(target, dt, t_s)
            if self.mode is Mode.RELEASING and new == 0.0:
                self.mode = Mode.DISENGAGED
        self.out = new
        self._remember(t_s, new)
        return EnvelopeStatus(
            tau_ff_nm=float(new),
            engaged=self.mode is Mode.ENGAGED,
            watchdog_tripped=watchdog,
            mode=self.mode,
            reason=reason,
        )

    def _limit(self, target: float, dt: float, t_s: float) -> float:
        """Clamp target (already within the absolute limit) into the rate and window limits.

        The intersection always contains the previous output (which met every limit), so it is
        never empty; and it always allows a move toward zero (see EnvelopeParams' validator).
        """
        p = self.p
        # The result lies between the previous output and the target, both within +-tau_ff_max.
        lo, hi = rate_bounds(self.out, p.rate_up_nm_per_s * dt, p.rate_down_nm_per_s * dt)
        recent = self._window_values(t_s)
        if recent:
            lo = max(lo, max(recent) - p.window_max_change_nm)
            hi = min(hi, min(recent) + p.window_max_change_nm)
        # Degenerate only through rounding: then hold the previous output.
        if lo > hi:
            return self.out
        return min(max(target, lo), hi)

    def _window_values(self, t_s: float) -> list[float]:
        if not _finite(t_s):
            return [v for _, v in self.history]
        return [v for t, v in self.history if t_s - t <= self.p.window_s + _WINDOW_EPS_S]

    def _remember(self, t_s: float, value: float) -> None:
        if not _finite(t_s):
            return
        self.history.append((t_s, value))
        while self.history and t_s - self.history[0][0] > self.p.window_s + _WINDOW_EPS_S:
            self.history.popleft()
