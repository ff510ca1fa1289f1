"""Screen layout: maps gaze points (px on the layout canvas) to areas of interest.

Loaded from config/screen_layout.yaml. Shared by the estimator (AOI of tracker samples) and the
simulated participant's eye model (where the screens are): it describes the physical station,
not any service's internal state.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from masc.runtime.config import Params, load_params
from schemas.workload import AOI

#: AOI codes used in feature arrays; order fixed (it is part of the feature-config hash).
AOI_NAMES: tuple[str, ...] = ("driving", "surveillance", "elsewhere", "unknown")
AOI_CODE: dict[str, int] = {n: i for i, n in enumerate(AOI_NAMES)}
DRIVING, SURVEILLANCE, ELSEWHERE, UNKNOWN = 0, 1, 2, 3
N_VALID_AOIS = 3


class AoiRect(Params):
    name: Literal["driving", "surveillance"]
    x_min_px: float
    x_max_px: float
    y_min_px: float
    y_max_px: float

    @property
    def center(self) -> tuple[float, float]:
        return 0.5 * (self.x_min_px + self.x_max_px), 0.5 * (self.y_min_px + self.y_max_px)

    @property
    def size(self) -> tuple[float, float]:
        return self.x_max_px - self.x_min_px, self.y_max_px - self.y_min_px

    def contains(self, x: float, y: float) -> bool:
        return self.x_min_px <= x < self.x_max_px and self.y_min_px <= y < self.y_max_px


class ScreenLayout(Params):
    canvas_width_px: Annotated[float, Field(gt=0.0)]
    canvas_height_px: Annotated[float, Field(gt=0.0)]
    px_per_deg: Annotated[float, Field(gt=0.0)]
    aois: Annotated[list[AoiRect], Field(min_length=1)]

    def rect(self, name: str) -> AoiRect:
        for r in self.aois:
            if r.name == name:
                return r
        raise KeyError(f"no AOI {name!r} in the screen layout")

    def aoi_of(self, x: float, y: float, valid: bool = True) -> AOI:
        if not valid:
            return "unknown"
        for r in self.aois:
            if r.contains(x, y):
                return r.name
        return "elsewhere"

    def aoi_codes(self, x: np.ndarray, y: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """Vectorised `aoi_of` as AOI codes (first matching rectangle wins)."""
        out = np.full(x.shape, ELSEWHERE, dtype=np.int64)
        free = np.ones(x.shape, dtype=bool)
        for r in self.aois:
            inside = free & (x >= r.x_min_px) & (x < r.x_max_px)
            inside &= (y >= r.y_min_px) & (y < r.y_max_px)
            out[inside] = AOI_CODE[r.name]
            free &= ~inside
        out[~valid] = UNKNOWN
        return out


def load_layout(overrides: dict | None = None) -> ScreenLayout:
    return load_params("screen_layout", ScreenLayout, overrides)
