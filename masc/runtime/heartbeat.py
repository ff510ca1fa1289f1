"""Heartbeats: a process's main loop says it is turning (`system/heartbeat`, 5 Hz). Liveliness
tokens are presence only (a frozen process keeps its token until its lease runs out, ~10 s); the
heartbeat is what the supervisor checks to find a hung process within a second, and what the
torque path checks to find a hung or lost supervisor."""

from __future__ import annotations

import os
import time

from masc.runtime.bus import Bus
from schemas import TOPICS, Heartbeat, Message, unstamped

PERIOD_S = TOPICS["system/heartbeat"].period_s
#: a heartbeat older than this means the process is hung
HUNG_AFTER_S = 0.8
#: the supervisor's heartbeat older than this: the torque path stops and exits
SUPERVISOR_LOST_AFTER_S = 1.0
SUPERVISOR = "supervisor"
#: what a process announces before building an attempt's core (the runner waits 60 s for ready)
BUSY_S = 60.0


def late_after(busy_s: float) -> float:
    """How long after a beat announcing `busy_s` its process counts as hung."""
    return HUNG_AFTER_S + busy_s


class Beat:
    """Publishes the heartbeat of `process` on `bus` at most every PERIOD_S."""

    def __init__(self, bus: Bus, process: str) -> None:
        self.bus = bus
        self.msg = Heartbeat(header=unstamped(), process=process, pid=os.getpid())
        self.next = 0.0

    def __call__(self) -> None:
        now = time.monotonic()
        if now >= self.next:
            self.next = now + PERIOD_S
            self.msg.header = unstamped()
            self.msg.busy_s = 0.0
            self.bus.publish("system/heartbeat", self.msg, 0.0, trial_id="")

    def busy(self, seconds: float = BUSY_S) -> None:
        """Beat now, announcing that the next beat may come `seconds` late (a blocking step)."""
        self.next = time.monotonic() + PERIOD_S
        self.msg.header = unstamped()
        self.msg.busy_s = seconds
        self.bus.publish("system/heartbeat", self.msg, 0.0, trial_id="")


class SupervisorWatch:
    """For the cores of the torque path (wheel gateway, arbiter): once the supervisor's heartbeat
    has been seen, its absence for SUPERVISOR_LOST_AFTER_S means it is hung or gone."""

    def __init__(self) -> None:
        self.last: float | None = None

    def update(self, t_s: float, beats: list[Message]) -> bool:
        """Whether the supervisor is lost at t_s (`beats`: the heartbeats received since)."""
        if any(isinstance(b, Heartbeat) and b.process == SUPERVISOR for b in beats):
            self.last = t_s
        return self.last is not None and t_s - self.last > SUPERVISOR_LOST_AFTER_S
