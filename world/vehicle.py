"""The vehicle's footprint (config/vehicle.yaml body.length_m, width_m): what the plant uses for
obstacle hits, and what a driver knows of its own car's size."""

from __future__ import annotations

from dataclasses import dataclass

from masc.runtime.config import raw_config


@dataclass(frozen=True)
class Footprint:
    length_m: float
    width_m: float


def vehicle_footprint() -> Footprint:
    body = raw_config("vehicle")["body"]
    return Footprint(float(body["length_m"]), float(body["width_m"]))
