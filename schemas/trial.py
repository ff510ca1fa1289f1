"""Trial configuration: what one trial runs (not a bus message; passed to every service)."""

from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import Field, field_validator

from .arbiter import Consolidation
from .autonomy import SpeedMode
from .base import Strict

RunMode = Literal["inprocess", "lockstep", "realtime"]
#: who steers: scripted drivers (hands-off, preview), the simulated participant (model), or a
#: person (a real wheel, or the driver display's keyboard and gamepad; no simulated driver runs)
DriverKind = Literal["hands-off", "preview", "model", "person"]
AutonomyKind = Literal["nmpc", "geometric"]
Urgency = Literal["none", "low", "high"]

_ID = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def task_urgency(urgency: Urgency, pace_schedule: list[Urgency]) -> Urgency:
    """The trial's urgency when a pace schedule is given without one: a schedule implies that the
    surveillance task runs, and its first level that is not "none" is the trial's urgency (the
    surveillance service stays idle with urgency "none")."""
    if urgency == "none":
        return next((u for u in pace_schedule if u != "none"), "none")
    return urgency


class TrialConfig(Strict):
    trial_id: Annotated[str, Field(min_length=1, max_length=64)] = "trial"
    track: Annotated[str, Field(max_length=32)] = "1"
    driver: DriverKind = "preview"
    autonomy: AutonomyKind = "geometric"
    consolidation: Consolidation = "none"
    speed: SpeedMode = "low"
    bias_m: Annotated[float, Field(ge=-5.0, le=5.0)] = 0.0
    workload: Annotated[str, Field(max_length=32)] = "known:50"
    obstacles: bool = True
    obstacle_count: Annotated[int, Field(ge=0, le=50)] = 4
    seed: Annotated[int, Field(ge=0)] = 0
    urgency: Urgency = "none"
    pace_schedule: Annotated[list[Urgency], Field(max_length=8)] = Field(default_factory=list)
    refresh_hz: Annotated[float, Field(gt=0.0, le=240.0)] = 20.0
    participant_seed: Annotated[int, Field(ge=0)] = 0
    population: Annotated[str, Field(max_length=32)] = "default"
    max_time_s: Annotated[float, Field(gt=0.0, le=3600.0)] = 300.0
    mode: RunMode = "inprocess"
    #: monotonic epoch (ns) of t_sim = 0 in real-time mode; set by the launcher
    t0_mono_ns: Annotated[int, Field(ge=0)] = 0

    @field_validator("trial_id")
    @classmethod
    def _id_ok(cls, v: str) -> str:
        if not _ID.match(v):
            raise ValueError("trial_id: letters, digits, '_', '.', '-' only")
        return v

    @field_validator("workload")
    @classmethod
    def _workload_ok(cls, v: str) -> str:
        if v == "estimator":
            return v
        m = re.fullmatch(r"known:(\d+(?:\.\d+)?)", v)
        if not m or not (0.0 <= float(m.group(1)) <= 100.0):
            raise ValueError("workload: 'known:W' with W in 0..100, or 'estimator'")
        return v

    def known_workload(self) -> float | None:
        return float(self.workload.split(":", 1)[1]) if self.workload.startswith("known:") else None
