"""Steering of the simulated participant: two-point visual control through a neuromuscular arm.

Two-point visual control (Salvucci & Gray 2004; discrete form of Salvucci 2006, Eq. 1): the
visual directions theta_near (a point ``near_point_m`` ahead on the intended path) and theta_far
(a point ``far_point_time_s`` ahead) drive the intended steering-wheel angle phi:

    d(phi) = k_far d(theta_far) + k_near d(theta_near) + k_I min(theta_near, theta_nmax) dt

The changes d(theta) come from successive percepts (perception.py): with a choppy display they
arrive in steps, while looking away they are zero and the integral term is held (no new road
information); on the first percept after a glance away the accumulated change arrives at once.
phi is a passenger-car steering-wheel angle; it is mapped to a road-wheel angle with
``reference_steering_ratio`` and to this wheel's hand-wheel angle with the testbed's ratio.

The gains adapt as the crossover model says (McRuer & Jex 1967): inversely to speed (the vehicle's
yaw gain grows with it) and lower when half a display frame adds to the delay.

The intended path is the centre line plus an avoidance offset around the obstacles the
participant has seen on the display (the preview driver's lane-change shape,
world.track.lane_change_offset).

Arm (neuromuscular impedance, Pick & Cole 2008; about a moving equilibrium, Hogan 1984):
tau_h = K (theta_eq - theta) + B (theta_eq' - theta') + noise, theta_eq the intended angle after
the muscle activation lags; the wheel evaluates the impedance itself, without delay (class Arm).
The torque results from the intended minus the actual wheel angle: against an autonomy that turns
the wheel elsewhere it grows (fights), with an autonomy that turns it where the participant wants
it stays small (yields). Motor noise is signal-dependent (Harris & Wolpert 1998) and grows with
load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from world.steering import SteeringParams
from world.track import Track, lane_change_offset

from .params import DriverModelParams, Individual
from .perception import Frame


def _wrap(a: float) -> float:
    return math.atan2(math.sin(a), math.cos(a))


class TwoPointSteering:
    """Intended hand-wheel angle from what the participant sees."""

    def __init__(
        self, p: DriverModelParams, ind: Individual, track: Track, steer: SteeringParams
    ) -> None:
        self.p = p
        self.track = track
        self.steer = steer
        self.gain = ind.steering_gain_scale
        self.range_rad = math.radians(steer.wheel_range_deg)
        # passenger-car steering-wheel angle -> road-wheel angle -> this wheel's angle
        self.phi_to_wheel = steer.steering_ratio / p.reference_steering_ratio
        self.theta_int = 0.0  # intended hand-wheel angle (rad, left +)
        self._prev: tuple[float, float] | None = None
        self.seen_obstacles: list[float] = []
        self.theta_near = 0.0
        self.theta_far = 0.0
        self.evasive = False  # inside the lane change around a seen obstacle at the last update

    def path_offset(self, s: float, s_car: float | None = None) -> float:
        """Intended lateral offset at station s, as planned from the car at s_car.

        The lane change around an obstacle is a change of the lane the participant steers for
        (Salvucci & Gray 2004 model a lane change by moving the far point to the target lane):
        until the car itself has passed the obstacle by `avoid_hold_after_m`, every point ahead
        beyond the obstacle lies on the offset lane; the return ramp starts from where the car
        is once it is clear. Without this, a far point 1.8 s ahead would already see the return
        to the centre line and the car would cut back in front of the barrel."""
        p = self.p
        if s_car is not None and any(
            so <= s and s_car < so + p.avoid_hold_after_m for so in self.seen_obstacles
        ):
            return p.avoid_offset_m  # not yet past it: hold the offset lane
        return lane_change_offset(s, self.seen_obstacles, p)

    def visual_angles(self, f: Frame) -> tuple[float, float]:
        """(theta_near, theta_far): directions of the near and far points from the heading."""
        p = self.p
        d_far = max(p.far_point_min_m, p.far_point_time_s * max(f.speed_mps, 0.0))
        out = []
        for d in (p.near_point_m, d_far):
            s = f.s_m + d
            px, py = self.track.offset_point(s, self.path_offset(s, f.s_m))
            out.append(_wrap(math.atan2(py - f.y_m, px - f.x_m) - f.yaw_rad))
        return out[0], out[1]

    def avoiding(self, s: float) -> bool:
        """Inside the lane change around a seen obstacle (from its start to its hold end)."""
        p = self.p
        return any(
            so - p.avoid_ramp_in_m <= s <= so + p.avoid_hold_after_m for so in self.seen_obstacles
        )

    def notice_obstacles(self, f: Frame) -> None:
        """Obstacles on the display within the preview distance join the avoidance plan."""
        for so in self.track.obstacles_s:
            if so not in self.seen_obstacles and 0.0 <= so - f.s_m <= self.p.obstacle_preview_m:
                self.seen_obstacles.append(so)

    def adapted_gain(self, speed_mps: float, delay_s: float, frame_interval_s: float) -> float:
        """Crossover-model gain adaptation: inverse to speed, lower with a choppy display."""
        p = self.p
        u = max(speed_mps, p.gain_min_speed_mps)
        choppy = delay_s / (delay_s + 0.5 * frame_interval_s) if delay_s > 0 else 1.0
        return p.gain_scale * self.gain * (p.gain_ref_speed_mps / u) * choppy

    def update(
        self,
        dt: float,
        percept: Frame | None,
        new: bool,
        watching: bool,
        wheel_angle: float,
        delay_s: float = 0.2,
        frame_interval_s: float = 0.0,
    ) -> float:
        """Advance the intended wheel angle by one step; returns it (rad)."""
        p = self.p
        speed = percept.speed_mps if percept is not None else 0.0
        dphi = 0.0
        if percept is not None and new:
            self.notice_obstacles(percept)
            tn, tf = self.visual_angles(percept)
            if self._prev is not None:
                dphi += p.k_far * (tf - self._prev[1]) + p.k_near * (tn - self._prev[0])
            self._prev = (tn, tf)
            self.theta_near, self.theta_far = tn, tf
        if watching and self._prev is not None:
            tn = self._prev[0]
            lim = p.theta_near_max_rad
            dphi += p.k_integral_per_s * min(max(tn, -lim), lim) * dt
        gain = self.adapted_gain(speed, delay_s, frame_interval_s)
        avoiding = self.evasive = percept is not None and self.avoiding(percept.s_m)
        if avoiding:
            gain *= p.avoid_gain_boost
        # Human steering rate is bounded (evasive manoeuvres, Breuer 1998): the change of the
        # intended angle per step is limited, so the correction after a glance away is spread out.
        lim_step = p.max_road_wheel_rate_radps * self.steer.steering_ratio * dt
        self.theta_int += min(max(gain * self.phi_to_wheel * dphi, -lim_step), lim_step)
        # The set point follows the felt wheel where it is not being corrected; during an
        # avoidance the participant holds its plan against the wheel.
        if not avoiding:
            self.theta_int += (wheel_angle - self.theta_int) * min(1.0, dt / p.intention_relax_s)
        self.theta_int = min(max(self.theta_int, -self.range_rad), self.range_rad)
        return self.theta_int


@dataclass(frozen=True)
class ArmCommand:
    """What the arm puts on the rim (schemas.HumanTorque): an active torque and an impedance about
    the intended angle, evaluated by the wheel itself (see Arm)."""

    active_nm: float
    stiffness_nm_per_rad: float
    damping_nm_s_per_rad: float
    setpoint_rad: float
    strength_nm: float


class Arm:
    """Visco-elastic arm about the intended angle, with signal-dependent, load-dependent motor
    noise (Ornstein-Uhlenbeck).

    The arm's intrinsic stiffness and damping act through the grip without neural delay (the
    intrinsic muscle response, as opposed to the delayed reflex response, Pick & Cole 2008), so
    they are handed to the wheel as an impedance (K, B, set point theta_eq) that the wheel
    evaluates at its own rate; only the set point and the active torque (B theta_eq' and the
    noise) come from this step. Fed back through the ~20 ms of the bus loop instead, the same
    spring would act as negative damping (about K x delay) on the wheel-arm mode and make it
    chatter."""

    def __init__(self, p: DriverModelParams, ind: Individual, rng: np.random.Generator) -> None:
        self.p = p
        self.k = p.arm_stiffness_nm_per_rad * ind.arm_stiffness_scale
        self.noise_scale = ind.motor_noise_scale
        self.rng = rng
        self.noise = 0.0
        self.spring_nm = 0.0  # K (theta_int - theta): the torque it holds against the wheel
        self.felt_nm = 0.0  # the whole torque of its hands at the last felt wheel state
        self._eq: list[float] | None = None  # the arm's equilibrium through two activation lags
        self.equilibrium_rate = 0.0  # its rate (rad/s)
        self.brace = 0.0  # co-contraction of an evasive manoeuvre, 0..1
        self.slack = 0.0  # the grip eased while the eyes are off the road, 0..1

    def command(
        self,
        dt: float,
        theta_int: float,
        theta: float,
        rate: float,
        load: float,
        evasive: bool = False,
        eyes_on_road: bool = True,
    ) -> ArmCommand:
        p = self.p
        # Co-contraction (bracing) during an evasive manoeuvre stiffens the arm; its damping grows
        # with the square root of the stiffness, which keeps the wheel-arm mode's damping ratio.
        # With the eyes off the road (and no evasive manoeuvre) the grip eases by
        # off_road_stiffness_scale (1: it does not), through the same lag.
        self.brace += (float(evasive) - self.brace) * min(1.0, dt / p.brace_lag_s)
        brace = 1.0 + (p.evasive_stiffness_scale - 1.0) * self.brace
        slack = float(not eyes_on_road and not evasive)
        self.slack += (slack - self.slack) * min(1.0, dt / p.brace_lag_s)
        brace *= 1.0 + (p.off_road_stiffness_scale - 1.0) * self.slack
        k = min(
            self.k * (1.0 + p.arm_stiffness_load_gain * load) * brace,
            p.arm_stiffness_max_nm_per_rad,
        )
        b = p.arm_damping_nm_s_per_rad * math.sqrt(brace)
        # The intended angle changes in steps (one per percept); the arm's equilibrium follows it
        # smoothly through the muscle's excitation and activation lags (two first-order lags).
        if self._eq is None:
            self._eq = [theta_int, theta_int]
        a_lag = min(1.0, dt / p.activation_lag_s)
        prev = self._eq[1]
        self._eq[0] += (theta_int - self._eq[0]) * a_lag
        self._eq[1] += (self._eq[0] - self._eq[1]) * a_lag
        eq = self._eq[1]
        self.equilibrium_rate = (eq - prev) / dt if dt > 0.0 else 0.0
        # Impedance about a moving equilibrium (Hogan 1984): the damping acts on the wheel's rate
        # relative to the equilibrium's, so the arm does not brake its own steering.
        ff = b * self.equilibrium_rate
        self.spring_nm = k * (eq - theta)
        cmd = self.spring_nm + ff - b * rate
        sd = (p.motor_noise_nm + p.motor_noise_fraction * abs(cmd)) * self.noise_scale
        sd *= 1.0 + p.motor_noise_load_gain * load
        a = math.exp(-dt / p.motor_noise_tau_s)
        self.noise = a * self.noise + sd * math.sqrt(1.0 - a * a) * float(
            self.rng.standard_normal()
        )
        lim = p.torque_max_nm
        self.felt_nm = min(max(cmd + self.noise, -lim), lim)
        return ArmCommand(ff + self.noise, k, b, eq, lim)
