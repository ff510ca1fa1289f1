"""Vehicle plant messages (services/vehicle)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field

from .base import Message, NonNeg

Angle = Annotated[float, Field(ge=-10.0, le=10.0)]


class VehicleState(Message):
    """Ego vehicle state at 100 Hz. Positions in the track's ENU frame (x east, y north)."""

    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    pitch_rad: Angle
    roll_rad: Angle
    u_mps: float = Field(description="longitudinal speed in the body frame")
    v_mps: float = Field(description="lateral speed in the body frame")
    r_radps: float = Field(description="yaw rate")
    ax_mps2: float
    ay_mps2: float
    road_wheel_angle_rad: Angle = Field(description="front road-wheel steering angle delta")
    s_m: float = Field(description="station along the track centre line")
    lateral_error_m: float = Field(description="signed deviation from the centre line, left +")
    heading_error_rad: float
    wheel_loads_n: Annotated[list[float], Field(min_length=4, max_length=4)] = Field(
        description="vertical tyre loads fl, fr, rl, rr"
    )
    liftoff: bool
    rollover: bool
    on_road: bool
    finished: bool
    distance_m: NonNeg = Field(description="distance travelled since the start")

    @classmethod
    def neutral(cls, **fields: Any) -> VehicleState:
        """A state on the road, level, with no slip, acceleration, steering or tyre loads,
        unstamped; `fields` set what matters (pose, speed, station...). For scripted inputs of
        harnesses, benchmarks and tests; validated like any message."""
        base = cls.zeroed_fields()
        base.update(wheel_loads_n=[0.0] * 4, on_road=True)
        base.update(fields)
        return cls.model_validate(base)


VehicleEventKind = Literal[
    "started",
    "obstacle_hit",
    "off_road",
    "back_on_road",
    "liftoff",
    "rollover",
    "finished",
    "diverged",
]


class VehicleEvent(Message):
    """Aperiodic trial event raised by the plant."""

    kind: VehicleEventKind
    s_m: float
    x_m: float
    y_m: float
    obstacle_index: Annotated[int, Field(ge=0)] | None = None
    detail: Annotated[str, Field(max_length=256)] = ""
