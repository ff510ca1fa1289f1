"""Steering geometry of the station (config/steering.yaml): one source for the vehicle plant, the
arbiter, the autonomy and the drivers."""

from __future__ import annotations

from pydantic import Field

from masc.runtime.config import Params


class SteeringParams(Params):
    """Hand-wheel to road-wheel geometry."""

    steering_ratio: float = Field(gt=0, description="hand-wheel angle / road-wheel angle")
    wheel_range_deg: float = Field(gt=0, description="usable hand-wheel range, +-deg")
    road_wheel_limit_deg: float = Field(gt=0, description="road-wheel angle limit, +-deg")
