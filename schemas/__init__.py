"""The one contract of MASC: message types, the topic table and the codec."""

from .arbiter import ArbiterOutput, Consolidation
from .autonomy import AutonomyPlan, SpeedLimit, SpeedMode
from .base import MAX_PAYLOAD_BYTES, Header, Message, unstamped
from .codec import Rejected, SeqCheck, decode, encode, json_schema
from .display import DisplayStatus
from .surveillance import (
    SurveillanceOutcome,
    SurveillanceResponse,
    SurveillanceScreen,
    SurveillanceSet,
)
from .system import (
    AttemptInfo,
    ClockTick,
    EmergencyStop,
    Heartbeat,
    ProcessInfo,
    ProcessStates,
    RecorderReport,
    ServiceStatus,
    StepAck,
    TrialControl,
)
from .timebase import ClockReply, ClockRequest, ClockStatus, MarkerSeen, SyncMarker
from .topics import TOPICS, TopicSpec, topic
from .trial import PupilBaselineMm, TrialConfig
from .vehicle import VehicleEvent, VehicleState
from .wheel import HumanTorque, WheelCommand, WheelState
from .workload import GazeSample, WorkloadEstimate

__all__ = [
    "MAX_PAYLOAD_BYTES",
    "TOPICS",
    "ArbiterOutput",
    "AttemptInfo",
    "AutonomyPlan",
    "ClockReply",
    "ClockRequest",
    "ClockStatus",
    "ClockTick",
    "Consolidation",
    "DisplayStatus",
    "EmergencyStop",
    "GazeSample",
    "Header",
    "Heartbeat",
    "HumanTorque",
    "MarkerSeen",
    "Message",
    "ProcessInfo",
    "ProcessStates",
    "PupilBaselineMm",
    "RecorderReport",
    "Rejected",
    "SeqCheck",
    "ServiceStatus",
    "SpeedLimit",
    "SpeedMode",
    "StepAck",
    "SurveillanceOutcome",
    "SurveillanceResponse",
    "SurveillanceScreen",
    "SurveillanceSet",
    "SyncMarker",
    "TopicSpec",
    "TrialConfig",
    "TrialControl",
    "VehicleEvent",
    "VehicleState",
    "WheelCommand",
    "WheelState",
    "WorkloadEstimate",
    "decode",
    "encode",
    "json_schema",
    "topic",
    "unstamped",
]
