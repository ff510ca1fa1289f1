"""Basic simulated drivers: `hands-off` (tau_h = 0) and `preview`.

The preview driver uses only what a person could perceive: the road on the display (its own
position and heading relative to the visible road, the road geometry and obstacles ahead) and the
wheel's motion under its hands. It steers toward its own intended path with torque through a
spring-damper arm: tau_h = K (theta_intended - theta) - B theta', so it fights an autonomy that
disagrees and yields to one that agrees. It sees obstacles on the centre line within a preview
distance and shifts its intended path around them.
"""

from __future__ import annotations

import math

from pydantic import Field

from masc.runtime.config import Params, load_params
from masc.runtime.core import Core, Inputs, Output
from schemas import TOPICS, HumanTorque, TrialConfig, VehicleState, WheelState, unstamped
from world.station import ResumePress
from world.steering import SteeringParams
from world.track import Track, lane_change_offset, load_track


class PreviewParams(Params):
    lookahead_time_s: float = Field(gt=0)
    lookahead_min_m: float = Field(gt=0)
    wheelbase_m: float = Field(gt=0)
    arm_stiffness_nm_per_rad: float = Field(ge=0)
    arm_damping_nm_s_per_rad: float = Field(ge=0)
    torque_max_nm: float = Field(gt=0)
    obstacle_preview_m: float = Field(gt=0)
    avoid_offset_m: float
    avoid_ramp_in_m: float = Field(gt=0)
    avoid_hold_after_m: float = Field(ge=0)
    avoid_ramp_out_m: float = Field(gt=0)


class DriverParams(Params):
    preview: PreviewParams


class DriverCore(Core):
    name = "driver"
    period_s = TOPICS["driver/torque"].period_s  # the rate of its output (topic table)
    inputs = ("vehicle/state", "wheel/state")
    outputs = ("driver/torque",)

    def __init__(
        self, cfg: TrialConfig, params: DriverParams | None = None, track: Track | None = None
    ) -> None:
        self.kind = cfg.driver
        self.resume = ResumePress()
        if self.kind not in ("hands-off", "preview"):
            raise ValueError(f"DriverCore handles hands-off and preview, not {self.kind!r}")
        self.p = (params or load_params("driver", DriverParams)).preview
        self.steer = load_params("steering", SteeringParams)
        self.track = track or load_track(cfg.track, cfg.obstacles, cfg.obstacle_count)
        self.seen: list[float] = []  # obstacles noticed so far (stations)

    def intended_road_wheel_angle(self, veh: VehicleState) -> float:
        p = self.p
        for so in self.track.obstacles_s:
            if so not in self.seen and 0.0 <= so - veh.s_m <= p.obstacle_preview_m:
                self.seen.append(so)
        u = max(veh.u_mps, 0.0)
        ld = max(p.lookahead_min_m, p.lookahead_time_s * u)
        s_t = veh.s_m + ld
        off_t = lane_change_offset(s_t, self.seen, p)
        # the preview point in the vehicle frame, from what the display shows
        tx, ty = self.track.offset_point(s_t, off_t)
        dx, dy = tx - veh.x_m, ty - veh.y_m
        alpha = math.atan2(dy, dx) - veh.yaw_rad
        alpha = math.atan2(math.sin(alpha), math.cos(alpha))
        delta = math.atan2(2.0 * p.wheelbase_m * math.sin(alpha), ld)
        lim = math.radians(self.steer.road_wheel_limit_deg)
        return min(max(delta, -lim), lim)

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        veh = inp.fresh("vehicle/state", t_s)
        wheel = inp.fresh("wheel/state", t_s)
        # a person at the wheel presses resume when it has stopped assisting (after a fault)
        resume = self.resume.step(t_s, isinstance(wheel, WheelState) and wheel.engaged)
        if (
            self.kind == "hands-off"
            or not isinstance(veh, VehicleState)
            or not isinstance(wheel, WheelState)
        ):
            return [
                (
                    "driver/torque",
                    HumanTorque(
                        header=unstamped(),
                        tau_h_nm=0.0,
                        hands_on=self.kind != "hands-off",
                        resume=resume,
                    ),
                )
            ]
        p = self.p
        theta_i = self.intended_road_wheel_angle(veh) * self.steer.steering_ratio
        tau = (
            p.arm_stiffness_nm_per_rad * (theta_i - wheel.angle_rad)
            - p.arm_damping_nm_s_per_rad * wheel.rate_radps
        )
        tau = min(max(tau, -p.torque_max_nm), p.torque_max_nm)
        msg = HumanTorque(header=unstamped(), tau_h_nm=float(tau), hands_on=True, resume=resume)
        return [("driver/torque", msg)]
