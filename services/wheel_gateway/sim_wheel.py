"""Simulated force-feedback wheel and shaft torque sensor.

Wheel dynamics (one rotational DoF, hand-wheel angle theta, positive to the left):

    J theta'' = tau_h + tau_ff - b theta' - F_c tanh(theta' / v_s) + tau_stop(theta, theta')

tau_c = tau_h + tau_ff is the resultant torque of issue 2 (Eq. 3.1 with tau_ff = beta tau_a).
tau_stop is a one-sided spring/damper beyond the +-90 deg operating range of the reference
testbed's G29 (spec section 1); it only ever pushes back toward the range. The model is integrated
with semi-implicit (symplectic) Euler at internal_rate_hz (1 kHz), torques held over each step.
Parameters and their sources: config/wheel_gateway.yaml (sim_wheel).

A simulated participant's hands (`Hands`, from schemas.HumanTorque) are part of this mechanical
system: their impedance is evaluated at every internal step, as the arm's intrinsic stiffness and
damping act on a real rim without any neural or bus delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from schemas import HumanTorque

from .params import SimWheelParams, TorqueSensorParams

#: Second entry of the seed sequence of the sensor noise: keeps this stream independent of every
#: other stream derived from the same trial seed.
SENSOR_STREAM = 0x57484C53  # "WHLS"


@dataclass(frozen=True)
class Hands:
    """Hands on the rim: tau_h = clip(tau_active + K (theta_set - theta) - B theta', +-strength)
    (schemas.HumanTorque)."""

    stiffness_nm_per_rad: float = 0.0
    damping_nm_s_per_rad: float = 0.0
    setpoint_rad: float = 0.0
    strength_nm: float = 50.0

    @classmethod
    def of(cls, h: HumanTorque) -> Hands:
        k, b = h.arm_stiffness_nm_per_rad, h.arm_damping_nm_s_per_rad
        return cls(k, b, h.arm_setpoint_rad, h.strength_nm)

    def torque(self, tau_active_nm: float, theta: float, omega: float) -> float:
        return _hands_law(
            float(tau_active_nm), float(self.stiffness_nm_per_rad),
            float(self.damping_nm_s_per_rad), float(self.setpoint_rad), float(self.strength_nm),
            float(theta), float(omega),
        )  # fmt: skip


# The wheel's laws as scalar functions, shared by the methods below and by the substep loop, so
# each law is written once; `use_compiled` swaps them for their numba-compiled forms (plain IEEE
# arithmetic: the same doubles).


def _hands_law(tau_active, k, b, setpoint, strength, theta, omega):
    t = tau_active + k * (setpoint - theta) - b * omega
    return min(max(t, -strength), strength)


def _stop_law(theta, omega, stop_rad, k_stop, b_stop):
    pen = abs(theta) - stop_rad
    if pen <= 0.0:
        return 0.0
    s = 1.0 if theta > 0.0 else -1.0
    push = k_stop * pen + b_stop * (omega * s)
    return -s * max(0.0, push)


def _accel_law(theta, omega, tau_h, tau_ff, prm):
    inertia, damping, coulomb, smoothing, stop_rad, k_stop, b_stop = prm
    friction = coulomb * math.tanh(omega / smoothing)
    net = tau_h + tau_ff - damping * omega - friction
    return (net + _stop_law(theta, omega, stop_rad, k_stop, b_stop)) / inertia


def _advance(th, om, n, h, tau_h_nm, tau_ff, hands, arm, prm):
    """n semi-implicit Euler steps; `arm` = (K, B, setpoint, strength) when `hands`."""
    k, b, setpoint, strength = arm
    tau_h = tau_h_nm
    for _ in range(n):
        if hands:
            tau_h = _hands_law(tau_h_nm, k, b, setpoint, strength, th, om)
        om += h * _accel_law(th, om, tau_h, tau_ff, prm)
        th += h * om
    if hands:
        tau_h = _hands_law(tau_h_nm, k, b, setpoint, strength, th, om)
    return th, om, tau_h


_compiled = False


def use_compiled() -> None:
    """Run the laws and the substep loop in this process compiled (numba; the same doubles;
    2.0 instead of 10 us a 10 ms tick). For in-process trials; the wheel gateway in real time
    keeps the Python form, since importing numba and loading the kernels costs a process about
    half a second at start. Compiled, or loaded from numba's cache, here rather than on a tick
    of a running wheel (where the pause would be taken for a hang)."""
    global _compiled, _hands_law, _stop_law, _accel_law, _advance
    if _compiled:
        return
    from numba import njit

    # the callees first: numba resolves a compiled function's globals when it compiles it
    _hands_law = njit(cache=True)(_hands_law)
    _stop_law = njit(cache=True)(_stop_law)
    _accel_law = njit(cache=True)(_accel_law)
    _advance = njit(cache=True)(_advance)
    prm = (1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0)
    _hands_law(0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    _stop_law(0.0, 0.0, 1.0, 0.0, 0.0)
    _accel_law(0.0, 0.0, 0.0, 0.0, prm)
    _advance(0.0, 0.0, 1, 1e-3, 0.0, 0.0, True, (0.0, 0.0, 0.0, 1.0), prm)
    _compiled = True


class SimWheel:
    def __init__(self, p: SimWheelParams, angle_rad: float = 0.0, rate_radps: float = 0.0) -> None:
        self.p = p
        self.theta = float(angle_rad)
        self.omega = float(rate_radps)

    @property
    def p(self) -> SimWheelParams:
        return self._p

    @p.setter
    def p(self, p: SimWheelParams) -> None:
        """The parameters, and the plain floats the laws take built from them once (not on
        every tick)."""
        self._p = p
        self.h = 1.0 / p.internal_rate_hz
        self.stop_rad = math.radians(p.end_stop_deg)
        self._params = (
            float(p.inertia_kg_m2), float(p.damping_nm_s_per_rad), float(p.coulomb_friction_nm),
            float(p.coulomb_smoothing_radps), float(self.stop_rad),
            float(p.end_stop_stiffness_nm_per_rad), float(p.end_stop_damping_nm_s_per_rad),
        )  # fmt: skip

    def _prm(self) -> tuple[float, float, float, float, float, float, float]:
        return self._params

    def stop_torque(self, theta: float, omega: float) -> float:
        """End-stop spring/damper, zero inside the operating range, never pulling outward."""
        _, _, _, _, stop_rad, k_stop, b_stop = self._prm()
        return _stop_law(float(theta), float(omega), stop_rad, k_stop, b_stop)

    def accel(self, theta: float, omega: float, tau_h: float, tau_ff: float) -> float:
        return _accel_law(float(theta), float(omega), float(tau_h), float(tau_ff), self._prm())

    def advance(
        self, n_substeps: int, tau_h_nm: float, tau_ff_nm: float, hands: Hands | None = None
    ) -> float:
        """Integrate n internal steps with the torques held constant (zero-order hold).

        With `hands` the human torque is the hands' impedance law, evaluated at every internal
        step (no delay); returns the human torque of the last step."""
        arm = (
            (float(hands.stiffness_nm_per_rad), float(hands.damping_nm_s_per_rad),
             float(hands.setpoint_rad), float(hands.strength_nm))
            if hands is not None
            else (0.0, 0.0, 0.0, 0.0)
        )  # fmt: skip
        self.theta, self.omega, tau_h = _advance(
            self.theta, self.omega, max(0, int(n_substeps)), self.h, float(tau_h_nm),
            float(tau_ff_nm), hands is not None, arm, self._prm(),
        )  # fmt: skip
        return tau_h

    def energy(self) -> float:
        """Kinetic energy plus the end-stop spring's potential energy (J)."""
        pen = max(0.0, abs(self.theta) - self.stop_rad)
        k = self.p.end_stop_stiffness_nm_per_rad
        return 0.5 * self.p.inertia_kg_m2 * self.omega**2 + 0.5 * k * pen**2


class ShaftTorqueSensor:
    """The rotary torque sensor on the shaft reads the human torque, with white noise (seeded from
    the trial seed) and quantisation to the LSB of the CAN torque frame."""

    def __init__(self, p: TorqueSensorParams, seed: int) -> None:
        self.p = p
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), SENSOR_STREAM]))

    def read(self, tau_h_nm: float) -> float:
        x = float(tau_h_nm)
        if self.p.noise_std_nm > 0.0:
            x += float(self.rng.normal(0.0, self.p.noise_std_nm))
        q = self.p.quantum_nm
        if q > 0.0:
            x = round(x / q) * q
        return float(x)
