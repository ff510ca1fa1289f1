"""Tuning model of the surveillance task; the values live in config/surveillance.yaml."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field

from masc.runtime.config import load_params
from schemas.base import Strict

Pos = Annotated[float, Field(gt=0.0)]
NonNeg = Annotated[float, Field(ge=0.0)]
Unit = Annotated[float, Field(ge=0.0, le=1.0)]
RGB = Annotated[list[Annotated[int, Field(ge=0, le=255)]], Field(min_length=3, max_length=3)]


class DifficultyEnd(Strict):
    """Stimulus terms at one end of the difficulty range."""

    ground_m_per_px: Annotated[float, Field(gt=0.01, le=2.0)]
    threat_contrast: Unit
    clutter: Annotated[float, Field(ge=0.0, le=5.0)]


class StimulusParams(Strict):
    tile_width_px: Annotated[int, Field(ge=64, le=2048)]
    tile_height_px: Annotated[int, Field(ge=64, le=2048)]
    gap_px: Annotated[int, Field(ge=0, le=64)]
    gap_rgb: RGB
    easy: DifficultyEnd
    hard: DifficultyEnd
    trees_per_ha: NonNeg
    buildings_per_ha: NonNeg
    vehicles_per_ha: NonNeg
    threat_hull_m: Annotated[list[Pos], Field(min_length=2, max_length=2)]
    threat_barrel_m: Pos


class PageParams(Strict):
    host: str
    port: Annotated[int, Field(ge=0, le=65535)]
    danger_keys: Annotated[list[str], Field(min_length=1)]
    clear_keys: Annotated[list[str], Field(min_length=1)]
    fullscreen_key: str
    alert_tone_hz: Annotated[float, Field(ge=50.0, le=8000.0)]
    alert_tone_s: Annotated[float, Field(ge=0.0, le=2.0)]
    alert_gain: Unit
    alert_flash_s: Annotated[float, Field(ge=0.0, le=2.0)]
    poll_s: Annotated[float, Field(gt=0.0, le=1.0)]
    stimulus_cache_sets: Annotated[int, Field(ge=1, le=1024)]


class SurveillanceParams(Strict):
    pace_high_s: Annotated[float, Field(gt=0.0, le=60.0)]
    pace_low_s: Annotated[float, Field(gt=0.0, le=60.0)]
    transition_s: Annotated[float, Field(ge=0.0, le=10.0)]
    first_set_delay_s: Annotated[float, Field(ge=0.0, le=60.0)]
    danger_fraction: Unit
    truth_block_sets: Annotated[int, Field(ge=1, le=1000)]
    difficulty: Unit
    republish_s: Pos
    idle_republish_s: Pos
    stimuli: StimulusParams
    page: PageParams


def load(overrides: dict[str, Any] | None = None) -> SurveillanceParams:
    """config/surveillance.yaml with optional (nested) overrides."""
    return load_params("surveillance", SurveillanceParams, overrides)


def resolve(params: SurveillanceParams | dict[str, Any] | None) -> SurveillanceParams:
    """Accept a params model, a dict of overrides, or None (the YAML defaults)."""
    if isinstance(params, SurveillanceParams):
        return params
    return load(params)
