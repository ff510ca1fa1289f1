"""The pure-core contract every service follows.

A core is a class that takes inputs and time and returns outputs: no bus, clock or disk inside.
The same cores run in real time (a process each), in lockstep (a simulated clock on the bus) and
in-process (stepped together, deterministic, faster than real time).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Iterable, Mapping
from types import MappingProxyType

from schemas import TOPICS, Message

Output = tuple[str, Message]


class InputTracker:
    """Liveness of one input, as data: alive (last message within its deadline), rate_ok
    (measured rate >= 90% of nominal over the last second), valid (last header.valid)."""

    def __init__(self, key: str, rate_hz: float | None = None, stale_after_s: float | None = None):
        spec = TOPICS[key]
        self.key = key
        self.rate_hz = spec.rate_hz if rate_hz is None else rate_hz
        self.stale_after_s = spec.stale_after_s if stale_after_s is None else stale_after_s
        self.last_t: float | None = None
        self.last_valid = False
        self.count = 0
        self._arrivals: deque[float] = deque(maxlen=max(4, int(self.rate_hz * 2) + 2))

    def update(self, t_recv_s: float, msg: Message) -> None:
        self.last_t = t_recv_s
        self.last_valid = bool(msg.header.valid)
        self.count += 1
        self._arrivals.append(t_recv_s)

    def age(self, t: float) -> float | None:
        return None if self.last_t is None else max(0.0, t - self.last_t)

    def alive(self, t: float) -> bool:
        if self.last_t is None:
            return False
        if self.stale_after_s is None:
            return True
        return (t - self.last_t) <= self.stale_after_s

    def measured_rate(self, t: float, window_s: float = 1.0) -> float:
        n = sum(1 for a in self._arrivals if t - a <= window_s)
        return n / window_s

    def rate_ok(self, t: float) -> bool:
        if self.rate_hz <= 0:
            return self.alive(t) or self.last_t is not None
        if not self.alive(t):
            return False
        # A young input (first second) is judged on its deadline only.
        first = self._arrivals[0] if self._arrivals else t
        if t - first < 1.0 and len(self._arrivals) < self._arrivals.maxlen:  # type: ignore[operator]
            return True
        return self.measured_rate(t) >= 0.9 * self.rate_hz * min(1.0, 1.0)

    def ok(self, t: float) -> bool:
        return self.alive(t) and self.last_valid


class Inputs:
    """Latest value and the queue of new messages per subscribed key, plus their trackers."""

    def __init__(self, keys: Iterable[str], overrides: Mapping[str, float] | None = None) -> None:
        overrides = overrides or {}
        self.trackers = {k: InputTracker(k, stale_after_s=overrides.get(k)) for k in keys}
        self._latest: dict[str, Message | None] = {k: None for k in self.trackers}
        self._queue: dict[str, list[Message]] = {k: [] for k in self.trackers}
        self._times: dict[str, list[float]] = {k: [] for k in self.trackers}

    def deliver(self, key: str, msg: Message, t_recv_s: float) -> None:
        self._latest[key] = msg
        self._queue[key].append(msg)
        self._times[key].append(t_recv_s)
        self.trackers[key].update(t_recv_s, msg)

    def latest(self, key: str) -> Message | None:
        return self._latest[key]

    def fresh(self, key: str, t: float) -> Message | None:
        """Latest message if the input is alive and valid at time t, else None."""
        return self._latest[key] if self.trackers[key].ok(t) else None

    def drain(self, key: str) -> list[Message]:
        q = self._queue[key]
        self._queue[key] = []
        self._times[key] = []
        return q

    def drain_timed(self, key: str) -> list[tuple[Message, float]]:
        """The new messages of `key` with the trial time each was received at."""
        out = list(zip(self._queue[key], self._times[key], strict=True))
        self.drain(key)
        return out

    def clear_queues(self) -> None:
        for k in self._queue:
            self._queue[k] = []
            self._times[k] = []


class Core(ABC):
    """Base of every service core.

    Subclasses set ``name`` (the service name, used as header.source), ``period_s``,
    ``inputs`` (keys subscribed) and ``outputs`` (keys published), and implement ``step``.
    """

    name: str = ""
    period_s: float = 0.01
    inputs: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()
    #: per-input deadline overrides (s), e.g. a consumer that tolerates a slower producer
    deadlines: Mapping[str, float] = MappingProxyType({})

    @abstractmethod
    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        """Advance to time t_s using the inputs; return messages to publish."""

    def standby(self, t_s: float) -> list[Output]:
        """Messages to publish while the attempt is prepared and waits for its start (`t_s` from
        the preparation): the simulated participant presses the pedal that starts a trial."""
        return []

    def shutdown(self, t_s: float) -> list[Output]:
        """Messages to publish when the service stops (e.g. zero torque)."""
        return []

    def done(self) -> bool:
        """True when this core considers the trial over (the vehicle at the finish)."""
        return False
