"""The topic table: every key expression, its message type, expected rate, whether it is logged,
and which services may publish on it.

Liveness checks, the recorder, the bus ACL generator and the tests all read this table. Keys are
relative; the bus prefixes them with the namespace (default ``masc``).
"""

from __future__ import annotations

from dataclasses import dataclass

from .arbiter import ArbiterOutput
from .autonomy import AutonomyPlan, SpeedLimit
from .base import Message
from .display import DisplayStatus
from .surveillance import (
    SurveillanceOutcome,
    SurveillanceResponse,
    SurveillanceScreen,
    SurveillanceSet,
)
from .survey import ParticipantReport
from .system import (
    ClockTick,
    EmergencyStop,
    Heartbeat,
    ProcessStates,
    RecorderReport,
    ServiceStatus,
    StepAck,
    TrialControl,
)
from .timebase import ClockReply, ClockRequest, ClockStatus, MarkerSeen, SyncMarker
from .vehicle import VehicleEvent, VehicleState
from .wheel import HumanTorque, WheelCommand, WheelState
from .workload import EyeTrackerStatus, GazeSample, WorkloadEstimate


@dataclass(frozen=True)
class TopicSpec:
    key: str
    type: type[Message]
    rate_hz: float  # expected rate; 0 for aperiodic (events)
    logged: bool
    #: services allowed to publish; "*" = any; "name_*" = every identity with that prefix (one
    #: per host: the time base's followers)
    publishers: tuple[str, ...]
    deadline_s: float | None = None  # input considered stale after this; default 10 periods
    #: a message for every trial (the emergency stop, process states): every inbox takes it
    #: whatever trial it is about
    any_trial: bool = False

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz if self.rate_hz > 0 else 0.0

    @property
    def stale_after_s(self) -> float | None:
        if self.deadline_s is not None:
            return self.deadline_s
        return 10.0 / self.rate_hz if self.rate_hz > 0 else None

    def may_publish(self, source: str) -> bool:
        if "*" in self.publishers or source in self.publishers:
            return True
        return any(p.endswith("_*") and source.startswith(p[:-1]) for p in self.publishers)


_T = TopicSpec
TOPICS: dict[str, TopicSpec] = {
    t.key: t
    for t in [
        _T("vehicle/state", VehicleState, 100.0, True, ("vehicle",)),
        _T("vehicle/event", VehicleEvent, 0.0, True, ("vehicle",)),
        _T("wheel/state", WheelState, 100.0, True, ("wheel_gateway",), deadline_s=0.05),
        _T("wheel/command", WheelCommand, 100.0, True, ("arbiter",), deadline_s=0.05),
        _T("driver/torque", HumanTorque, 100.0, True, ("driver", "display"), deadline_s=0.05),
        _T("arbiter/output", ArbiterOutput, 100.0, True, ("arbiter",)),
        _T("autonomy/plan", AutonomyPlan, 10.0, True, ("autonomy",), deadline_s=3.0),
        _T("autonomy/speed_limit", SpeedLimit, 10.0, True, ("autonomy",)),
        _T("eyes/gaze", GazeSample, 30.0, True, ("eyes", "driver")),
        _T("eyes/marker", MarkerSeen, 0.0, True, ("eyes",)),
        _T("sync/marker", SyncMarker, 0.0, True, ("runner", "experimenter_api", "vehicle")),
        _T("eyes/status", EyeTrackerStatus, 1.0, True, ("eyes",), deadline_s=3.0),
        _T("workload/estimate", WorkloadEstimate, 10.0, True, ("workload",), deadline_s=1.0),
        _T("surveillance/set", SurveillanceSet, 0.0, True, ("surveillance",)),
        _T("surveillance/screen", SurveillanceScreen, 0.0, True, ("surveillance",)),
        _T("surveillance/response", SurveillanceResponse, 0.0, True, ("*",)),
        _T("surveillance/outcome", SurveillanceOutcome, 0.0, True, ("surveillance",)),
        _T("display/status", DisplayStatus, 1.0, True, ("display",)),
        _T("sim/clock", ClockTick, 0.0, False, ("clock",)),
        _T("sim/ack", StepAck, 0.0, False, ("*",)),
        _T("system/processes", ProcessStates, 1.0, True, ("launcher", "runner"), any_trial=True),
        _T("system/status", ServiceStatus, 1.0, True, ("*",)),
        _T("system/heartbeat", Heartbeat, 5.0, False, ("*",), deadline_s=1.0, any_trial=True),
        _T("system/clock_request", ClockRequest, 4.0, False, ("timesync_*",), any_trial=True),
        _T("system/clock_reply", ClockReply, 4.0, False, ("timebase",), any_trial=True),
        _T(
            "system/clock",
            ClockStatus,
            0.5,
            True,
            ("timebase", "timesync_*"),
            deadline_s=10.0,
            any_trial=True,
        ),
        _T("trial/control", TrialControl, 0.0, True, ("runner", "experimenter_api", "launcher")),
        _T("recorder/attempt", RecorderReport, 0.0, False, ("recorder",)),
        _T(
            "system/estop",
            EmergencyStop,
            0.0,
            True,
            ("experimenter_api", "runner", "launcher", "estop"),
            any_trial=True,
        ),
        _T("participant/report", ParticipantReport, 0.0, False, ("driver",)),
    ]
}


def topic(key: str) -> TopicSpec:
    try:
        return TOPICS[key]
    except KeyError:
        raise KeyError(f"unknown topic {key!r}; known: {sorted(TOPICS)}") from None
