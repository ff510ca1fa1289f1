"""Tuning model of the Foxglove bridge; the values live in config/foxglove_bridge.yaml."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from masc.runtime.config import Params, load_params

Pos = Annotated[float, Field(gt=0.0)]


class BridgeParams(Params):
    host: str
    port: Annotated[int, Field(ge=0, le=65535)]
    scene_period_s: Pos
    vehicle_rate_hz: Pos
    line_step_m: Annotated[float, Field(ge=0.25, le=50.0)]
    vehicle_box_m: Annotated[list[Pos], Field(min_length=3, max_length=3)]
    obstacle_height_m: Pos


def load() -> BridgeParams:
    return load_params("foxglove_bridge", BridgeParams)
