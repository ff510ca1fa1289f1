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
#: person (human: a real wheel, or the driver display's keyboard and gamepad; no simulated driver
#: runs, the torque is the wheel's own measurement)
DriverKind = Literal["hands-off", "preview", "model", "human"]
AutonomyKind = Literal["nmpc", "geometric"]
Urgency = Literal["none", "low", "high"]
#: the NMPC's cost function (spec section 3): Eq. 3.3 (Experiment 1, pilot 1), Eq. 3.5
#: (Experiment 2), Eq. 4.1 / 4.4 (Experiments 3-5, pilot 2)
NmpcCost = Literal["exp1", "exp2", "exp3-5"]
#: the workload estimator's evidence (spec section 1): the Bayesian-inference fusion of the four
#: models, or one model alone (Experiment 2 ran the HMM on the gaze trajectory)
WorkloadFusion = Literal["bi", "hmm_gaze", "svm_pupil", "svm_fixation", "gmm_fixation_trajectory"]

_ID = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


def task_urgency(urgency: Urgency, pace_schedule: list[Urgency]) -> Urgency:
    """The trial's urgency when a pace schedule is given without one: a schedule implies that the
    surveillance task runs, and its first level that is not "none" is the trial's urgency (the
    surveillance service stays idle with urgency "none")."""
    if urgency == "none":
        return next((u for u in pace_schedule if u != "none"), "none")
    return urgency


class PupilBaselineMm(Strict):
    """The participant's pupil baseline, from the session's baseline step (spec section 5: the
    pupil recorded twice, about 30 s each, looking at the road with no secondary task): the
    mean diameter per eye over the valid samples of the recordings."""

    left_mm: Annotated[float, Field(ge=0.5, le=12.0)]
    right_mm: Annotated[float, Field(ge=0.5, le=12.0)]
    n_samples: Annotated[int, Field(ge=1)]


class TrialConfig(Strict):
    """What one trial runs: every service builds its core from it (the command line's trial
    flags are generated from these fields and their descriptions)."""

    trial_id: Annotated[
        str, Field(min_length=1, max_length=64, description="trial id (letters, digits, _ . -)")
    ] = "trial"
    track: Annotated[
        str, Field(max_length=32, description="1..6, gen:SEED or gen:SEED:LENGTH_M")
    ] = "1"
    driver: DriverKind = Field(default="preview", description="who steers")
    autonomy: AutonomyKind = Field(default="geometric", description="the autonomy's planner")
    consolidation: Consolidation = Field(
        default="none", description="control consolidation (spec section 2: Eq. 3.1, 3.2, 3.4)"
    )
    speed: SpeedMode = Field(
        default="low", description="speed limit (spec section 4: Eq. 4.2, 4.3)"
    )
    nmpc_cost: NmpcCost | None = Field(
        default=None,
        description="the NMPC's cost: exp1 Eq. 3.3, exp2 Eq. 3.5, exp3-5 Eq. 4.1 "
        "(default: config/nmpc.yaml cost)",
    )
    bias_m: Annotated[
        float, Field(ge=-5.0, le=5.0, description="the autonomy's perception bias, m (left +)")
    ] = 0.0
    workload: Annotated[str, Field(max_length=32, description="known:W (0..100) or estimator")] = (
        "known:50"
    )
    workload_fusion: WorkloadFusion | None = Field(
        default=None,
        description="the estimator's evidence: bi (fusion of the four models) or one model "
        "(default: config/workload.yaml fusion.models)",
    )
    pupil_baseline: PupilBaselineMm | None = Field(
        default=None,
        description="the session's pupil baseline, JSON (none: the estimator measures one over "
        "the trial's first 30 s)",
    )
    obstacles: bool = Field(default=True, description="obstacles on the centre line")
    obstacle_count: Annotated[int, Field(ge=0, le=50, description="obstacles per track")] = 4
    seed: Annotated[int, Field(ge=0, description="the trial's random seed")] = 0
    urgency: Urgency = Field(
        default="none", description="surveillance task pace (1.5 s high, 6.5 s low)"
    )
    pace_schedule: Annotated[
        list[Urgency],
        Field(max_length=8, description="urgency per part of the track, e.g. high,low"),
    ] = Field(default_factory=list)
    refresh_hz: Annotated[
        float, Field(gt=0.0, le=240.0, description="driving display refresh rate, Hz")
    ] = 20.0
    participant_seed: Annotated[
        int, Field(ge=0, description="the simulated participant's seed")
    ] = 0
    population: Annotated[
        str, Field(max_length=32, description="the simulated participant's population")
    ] = "default"
    max_time_s: Annotated[
        float, Field(gt=0.0, le=3600.0, description="the longest a trial runs, s")
    ] = 300.0
    mode: RunMode = Field(default="inprocess", description="run mode")
    #: the surveillance task alone, no vehicle (its training phase): the participant at the
    #: station with the wheel's paddles and the surveillance screen, the schedule over max_time_s
    task_only: bool = Field(default=False, description="the surveillance task alone, no vehicle")
    #: after a torque-path fault (watchdog, wheel or arbiter restart, torque-sensor loss, lost
    #: supervisor, emergency stop) the motor engages again only on a fresh action of this one
    reengage: Literal["button", "experimenter", "either"] = Field(
        default="either", description="who may resume the torque path after a fault"
    )
    #: monotonic epoch (ns) of t_sim = 0 in real-time mode; set by the launcher
    t0_mono_ns: Annotated[int, Field(ge=0, description="real-time epoch, ns (the runner's)")] = 0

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
