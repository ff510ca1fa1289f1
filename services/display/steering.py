"""Steering torque from a page's keyboard or gamepad (pure: the shell gives time and input).

A key held puts ``key_torque_nm`` on the wheel, reached and released at ``ramp_nm_per_s`` (a
step would jolt the simulated wheel); a gamepad axis maps linearly to ``gamepad_torque_nm`` at
full deflection past a dead zone, with no ramp (the hand is continuous already). Left is
positive (the hand-wheel angle's sign, schemas.WheelState). Input older than ``input_stale_s``
(the page closed, hidden or frozen) is hands off at once: zero torque, no ramp.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from .params import SteeringParams

Source = Literal["keyboard", "gamepad"]


@dataclass(frozen=True)
class SteeringOutput:
    torque_nm: float
    hands_on: bool  # some page holds fresh input
    source: Literal["idle", "keyboard", "gamepad"]


class SteeringInput:
    def __init__(self, p: SteeringParams) -> None:
        self.p = p
        self._left = False
        self._right = False
        self._axis: float | None = None
        self._last_input_s: float | None = None
        self._torque = 0.0
        self._t: float | None = None

    def update(self, t_s: float, left: bool, right: bool, axis: float | None) -> None:
        """The page's input state at t_s (keys held, gamepad axis in [-1, 1] or None)."""
        self._left, self._right = bool(left), bool(right)
        self._axis = None if axis is None else min(max(float(axis), -1.0), 1.0)
        self._last_input_s = t_s

    def release(self) -> None:
        """The page that steered went away: hands off at once."""
        self._last_input_s = None

    def fresh(self, t_s: float) -> bool:
        return self._last_input_s is not None and t_s - self._last_input_s <= self.p.input_stale_s

    def step(self, t_s: float) -> SteeringOutput:
        dt = 0.0 if self._t is None else max(0.0, t_s - self._t)
        self._t = t_s
        if not self.fresh(t_s):
            self._torque = 0.0
            return SteeringOutput(0.0, False, "idle")
        keys = int(self._left) - int(self._right)
        if keys == 0 and self._axis is not None and not (self._left or self._right):
            a = self._axis
            dz = self.p.gamepad_deadzone
            mag = 0.0 if abs(a) <= dz else (abs(a) - dz) / (1.0 - dz)
            # the stick or wheel to the right (axis > 0) turns right: negative torque
            self._torque = -self.p.gamepad_torque_nm * mag * (1.0 if a > 0 else -1.0)
            return SteeringOutput(self._torque, True, "gamepad")
        target = self.p.key_torque_nm * keys
        step = self.p.ramp_nm_per_s * dt
        self._torque += min(max(target - self._torque, -step), step)
        return SteeringOutput(self._torque, True, "keyboard")
