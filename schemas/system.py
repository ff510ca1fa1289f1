"""System messages: lockstep clock, process states, service health, trial control."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .base import Message, NonNeg, Strict
from .trial import TrialConfig

Name = Annotated[str, Field(max_length=64)]


class ClockTick(Message):
    """Lockstep clock: step k at t_sim_s; every participant must have seen `expected` seqs."""

    step: Annotated[int, Field(ge=0)]
    t_sim_s: NonNeg
    expected: dict[Name, Annotated[int, Field(ge=0)]]
    stop: bool = False


class StepAck(Message):
    """A lockstep participant finished step k and published these (key -> last seq)."""

    service: Name
    step: Annotated[int, Field(ge=0)]
    published: dict[Name, Annotated[int, Field(ge=0)]]


class ProcessInfo(Strict):
    name: Name
    pid: Annotated[int, Field(ge=0)] | None
    state: Literal["starting", "running", "exited", "crashed", "restarting", "stopped"]
    restarts: Annotated[int, Field(ge=0)]
    exit_code: int | None
    #: times the supervisor found it hung (no heartbeat) and killed it
    hangs: Annotated[int, Field(ge=0)] = 0


class Heartbeat(Message):
    """A process's main loop is turning (5 Hz). The supervisor kills a process whose heartbeat
    stops (hung: SIGSTOP, a deadlock) and restarts it; the wheel gateway and the arbiter put the
    torque to zero and exit when the supervisor's own heartbeat stops."""

    process: Name
    pid: Annotated[int, Field(ge=0)]
    #: the next beat may come this much later: the process is about to block on a bounded step
    #: (building an attempt's core: the NMPC's solver). 0 in the turning loop.
    busy_s: Annotated[float, Field(ge=0.0, le=120.0)] = 0.0


class ProcessStates(Message):
    """Launcher's view of every process of the profile (1 Hz)."""

    profile: Name
    processes: Annotated[list[ProcessInfo], Field(max_length=64)]


class InputStatus(Strict):
    alive: bool
    rate_ok: bool
    valid: bool
    rate_hz: NonNeg
    age_s: NonNeg | None


class ServiceStatus(Message):
    """Health of one service (1 Hz): loop lag and its inputs' liveness. Long-lived services
    report between trials too (`state` idle, then ready once an attempt is prepared, running
    while it runs); `header.trial_id` is the attempt they serve."""

    service: Name
    #: the process-table name of the process (several processes may share a bus identity)
    process: Name = ""
    state: Literal["idle", "ready", "running"] = "running"
    period_s: NonNeg
    loops: Annotated[int, Field(ge=0)]
    lag_p50_ms: NonNeg
    lag_p99_ms: NonNeg
    lag_max_ms: NonNeg
    overruns: Annotated[int, Field(ge=0)]
    rejected: dict[Name, Annotated[int, Field(ge=0)]]
    seq_gaps: dict[Name, Annotated[int, Field(ge=0)]]
    inputs: dict[Name, InputStatus]
    #: this host's clock against the lab's time base (system/clock): offset to the reference
    #: clock, the round trip it was measured with, its drift (None where not measured)
    clock_offset_ms: Annotated[float, Field(ge=-1e10, le=1e10)] | None = None
    clock_rtt_ms: NonNeg | None = None
    clock_drift_ppm: Annotated[float, Field(ge=-1e4, le=1e4)] | None = None


#: A relative folder under the recorder's data folder: ``logs/<participant>/<trial id>`` or a
#: trial id, or "" (the data folder itself). No absolute paths, no "..".
LogDir = Annotated[
    str,
    Field(
        max_length=160,
        pattern=r"^$|^(logs/sub-[0-9]{1,4}[a-z]{0,4}/)?[A-Za-z0-9_][A-Za-z0-9_.-]{0,63}$",
    ),
]
Label = Annotated[str, Field(max_length=64, pattern=r"^[A-Za-z0-9_.:-]{0,64}$")]


class AttemptInfo(Strict):
    """What the recorder writes into an attempt's metadata (pseudonymous only)."""

    study: Label = ""
    condition: Label = ""
    participant: Annotated[str, Field(max_length=16, pattern=r"^$|^sub-[0-9]{1,4}[a-z]{0,4}$")] = ""
    phase: Literal["", "training", "trial"] = ""
    position: Annotated[int, Field(ge=0, le=1000)] = 0
    attempt: Annotated[int, Field(ge=0, le=1000)] = 0
    log_dir: LogDir = ""


class TrialControl(Message):
    """Commands of the trial runner (the session's executor, `masc trial`) to the long-lived
    services, repeated at 1 Hz while they hold:

    - ``prepare``: build your core for this attempt (``config``) if you are one of
      ``processes`` (empty: every process), report ``ready``;
    - ``start``: run from the trial epoch ``t0_mono_ns`` (on the lab's time base: the sim host's
      monotonic clock; each host adds its offset, schemas/timebase.py);
    - ``stop`` / ``restart`` / ``abort``: end the attempt now (zero torque, logs finished) and
      go back to idle; the reason is logged. Only ``header.trial_id``'s attempt is concerned;
    - ``resume``: the experimenter lets the torque path engage again after a fault."""

    command: Literal["prepare", "start", "stop", "restart", "abort", "resume"]
    reason: Annotated[str, Field(max_length=256)] = ""
    #: with `start` in real time: the monotonic epoch (ns) of trial time 0 on the runner's host
    t0_mono_ns: Annotated[int, Field(ge=0, le=2**63 - 1)] = 0
    config: TrialConfig | None = None
    #: process-table names that take part (empty: all)
    processes: Annotated[list[Name], Field(max_length=64)] = Field(default_factory=list)
    attempt: AttemptInfo = AttemptInfo()


class EmergencyStop(Message):
    """The experimenter's emergency stop, independent of the session engine: while `active`, the
    wheel gateway holds the force-feedback torque at exactly zero and nothing engages it; repeated
    at 1 Hz while active so that a process started later learns it. Released only explicitly,
    and then the torque path needs a fresh driver action (the resume button) or the
    experimenter's resume."""

    active: bool
    reason: Annotated[str, Field(max_length=256)] = ""


MetricValue = float | int | bool | str | None


class RecorderReport(Message):
    """The recorder's account of one attempt's log (when it starts and when it is finished)."""

    state: Literal["recording", "finished", "failed"]
    log_dir: LogDir
    messages: Annotated[int, Field(ge=0)]
    #: messages refused or dropped, by reason (invalid, other-trial, overflow, write-error ...)
    refused: dict[Name, Annotated[int, Field(ge=0)]] = Field(default_factory=dict)
    metrics: dict[Name, MetricValue] = Field(default_factory=dict)
    error: Annotated[str, Field(max_length=512)] = ""
