"""Wheel gateway core: the torque envelope and watchdog between the arbiter and the wheel.

Each 10 ms step: hand the simulated participant's input to the backend (a no-op for hardware),
read the wheel at t_s, run the envelope on the latest command (its age from the input tracker),
apply what the envelope lets through from t_s on, and publish the wheel state. The resultant
torque on the wheel is tau_c = tau_h + tau_ff (Eq. 3.1, tau_ff = beta tau_a from the arbiter).

The envelope holds whatever the arbiter sends: a command that stops arriving, carries a
non-finite torque, or arrives with engage True right after a restart never drives the motor
(envelope.py).
"""

from __future__ import annotations

import math
from typing import Any

from masc.runtime.config import load_params
from masc.runtime.core import Core, Inputs, Output
from masc.runtime.heartbeat import SupervisorWatch
from schemas import (
    TOPICS,
    EmergencyStop,
    HumanTorque,
    TrialConfig,
    WheelCommand,
    WheelState,
    unstamped,
)

from .backends import SimulatedWheelBackend, WheelBackend, WheelReading
from .envelope import EnvelopeStatus, TorqueEnvelope
from .params import WheelGatewayParams

# Bounds of WheelState's fields (schemas/wheel.py): a reading outside them is saturated (and
# flagged invalid) so that the state message always validates.
_ANGLE_MAX_RAD = 4.0
_RATE_MAX_RADPS = 100.0
_TORQUE_MAX_NM = 50.0


def _bounded(x: float, lim: float) -> tuple[float, bool]:
    """(value saturated to +-lim, was it finite and inside)."""
    if not math.isfinite(x):
        return 0.0, False
    return float(min(max(x, -lim), lim)), abs(x) <= lim


class WheelGatewayCore(Core):
    name = "wheel_gateway"
    period_s = TOPICS["wheel/state"].period_s  # the rate of its output (topic table)
    inputs = ("wheel/command", "driver/torque", "system/estop", "system/heartbeat")
    outputs = ("wheel/state",)

    def __init__(
        self,
        cfg: TrialConfig,
        backend: WheelBackend | None = None,
        params: WheelGatewayParams | dict[str, Any] | None = None,
    ) -> None:
        self.cfg = cfg
        if isinstance(params, WheelGatewayParams):
            self.p = params
        else:
            self.p = load_params("wheel_gateway", WheelGatewayParams, params)
        self.backend = backend if backend is not None else SimulatedWheelBackend(self.p, cfg.seed)
        self.envelope = TorqueEnvelope(self.p.envelope)
        # The shell builds the input trackers from this: the same deadline as the watchdog.
        self.deadlines = {"wheel/command": self.p.envelope.command_deadline_s}
        self.status: EnvelopeStatus | None = None
        self.closed = False
        self.estop = False
        self.supervisor = SupervisorWatch()
        self.lost_at: float | None = None
        self.exit_requested = False

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        if self.closed:
            return []
        human = inp.fresh("driver/torque", t_s)
        self.backend.set_driver_input(human if isinstance(human, HumanTorque) else None)
        reading = self.backend.read(t_s)

        cmd = inp.latest("wheel/command")
        if isinstance(cmd, WheelCommand):
            tau_cmd: float | None = cmd.tau_ff_nm
            # A command its publisher does not vouch for is a request to release.
            engage = bool(cmd.engage and cmd.header.valid)
            age = inp.trackers["wheel/command"].age(t_s)
        else:
            tau_cmd, engage, age = None, False, None
        tau_h = reading.tau_h_nm if (reading.ok and reading.tau_h_ok) else None
        stop = inp.latest("system/estop")
        self.estop = isinstance(stop, EmergencyStop) and stop.active
        lost = self.supervisor.update(t_s, inp.drain("system/heartbeat"))
        if lost:
            # the supervisor is hung or gone: torque to zero now, then this process ends (a
            # torque path nobody supervises must not run on)
            self.envelope.stop()
            engage = False
            if self.lost_at is None:
                self.lost_at = t_s
            elif t_s - self.lost_at >= 0.2:
                self.exit_requested = True
        if self.estop:
            # the emergency stop: exactly zero now, and a fresh rising edge after its release
            self.envelope.stop()
            engage = False

        st = self.envelope.step(t_s, tau_cmd, engage, age, tau_h)
        if self.estop:
            self.envelope.stop()  # not even armed: a fresh edge after the release
        self.status = st
        self.backend.apply(st.tau_ff_nm, t_s)
        state = self._state(reading, st.tau_ff_nm, st.engaged, st.watchdog_tripped)
        return [("wheel/state", state)]

    def _state(self, r: WheelReading, tau_ff: float, engaged: bool, tripped: bool) -> WheelState:
        angle, ok_a = _bounded(r.angle_rad, _ANGLE_MAX_RAD)
        rate, ok_r = _bounded(r.rate_radps, _RATE_MAX_RADPS)
        tau_h, ok_t = _bounded(r.tau_h_nm, _TORQUE_MAX_NM)
        pedal = float(min(max(r.pedal, 0.0), 1.0)) if math.isfinite(r.pedal) else 0.0
        valid = r.ok and r.tau_h_ok and ok_a and ok_r and ok_t
        return WheelState(
            header=unstamped(valid=bool(valid)),
            angle_rad=angle,
            rate_radps=rate,
            tau_h_nm=tau_h,
            tau_ff_applied_nm=float(tau_ff),
            engaged=bool(engaged),
            watchdog_tripped=bool(tripped),
            paddle_left=bool(r.paddle_left),
            paddle_right=bool(r.paddle_right),
            pedal=pedal,
            backend=self.backend.name[:32],
            resume_button=bool(r.resume),
            estop=self.estop,
        )

    def shutdown(self, t_s: float) -> list[Output]:
        """Zero the motor, release the device, publish a last state with tau_ff 0."""
        if self.closed:
            return []
        self.closed = True
        tripped = self.status.watchdog_tripped if self.status is not None else True
        self.envelope.reset()
        try:
            self.backend.apply(0.0, t_s)
            reading = self.backend.read(t_s)
        finally:
            self.backend.close()
        return [("wheel/state", self._state(reading, 0.0, False, tripped))]
