"""Tuning model of the driver display; the values live in config/display.yaml."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field

from masc.runtime.config import Params, load_params
from schemas.display import Theme

Pos = Annotated[float, Field(gt=0.0)]
NonNeg = Annotated[float, Field(ge=0.0)]
Keys = Annotated[list[Annotated[str, Field(min_length=1, max_length=16)]], Field(min_length=1)]


class ServerParams(Params):
    host: str
    port: Annotated[int, Field(ge=0, le=65535)]


class CameraParams(Params):
    horizontal_fov_deg: Annotated[float, Field(gt=5.0, lt=170.0)]
    eye_forward_m: float
    eye_left_m: float
    eye_height_m: Pos
    tilt_down_deg: Annotated[float, Field(ge=-30.0, le=30.0)]
    near_m: Pos
    far_m: Pos


class SceneParams(Params):
    centre_dash_m: Pos
    centre_gap_m: NonNeg
    centre_line_width_m: Pos
    dot_spacing_m: Pos
    dot_radius_m: Pos
    obstacle_height_m: Pos
    sample_step_m: Annotated[float, Field(ge=0.25, le=20.0)]
    cue_spacing_m: Annotated[float, Field(ge=1.0)]
    cue_min_offset_m: Pos
    cue_max_offset_m: Pos
    cue_seed: Annotated[int, Field(ge=0)]
    fog_near_m: Pos
    fog_far_m: Pos


class BonnetParams(Params):
    front_m: Pos
    back_m: Pos
    half_width_m: Pos
    drop_m: Pos
    hook_height_m: Pos


class AlertParams(Params):
    hit_alert_s: Pos
    burst_s: Pos
    tone_hz: Annotated[float, Field(ge=50.0, le=8000.0)]
    tone_s: Annotated[float, Field(ge=0.0, le=5.0)]
    tone_gain: Annotated[float, Field(ge=0.0, le=1.0)]


class SteeringParams(Params):
    enabled: bool
    left_keys: Keys
    right_keys: Keys
    key_torque_nm: Annotated[float, Field(ge=0.0, le=5.0)]
    ramp_nm_per_s: Pos
    gamepad_axis: Annotated[int, Field(ge=0, le=15)]
    gamepad_torque_nm: Annotated[float, Field(ge=0.0, le=5.0)]
    gamepad_deadzone: Annotated[float, Field(ge=0.0, lt=1.0)]
    input_stale_s: Annotated[float, Field(gt=0.0, le=1.0)]
    heartbeat_s: Annotated[float, Field(gt=0.0, le=0.5)]


class StatusParams(Params):
    period_s: Pos
    rate_window_s: Pos
    latency_frames: Annotated[int, Field(ge=10, le=100_000)]


class PhotodiodeParams(Params):
    patch_px: Annotated[int, Field(ge=8, le=2000)]


class DisplayParams(Params):
    server: ServerParams
    theme: Theme
    camera: CameraParams
    scene: SceneParams
    bonnet: BonnetParams
    alert: AlertParams
    steering: SteeringParams
    status: StatusParams
    photodiode: PhotodiodeParams


def load(overrides: dict[str, Any] | None = None) -> DisplayParams:
    return load_params("display", DisplayParams, overrides)
