"""In-process run mode: every core stepped together in one process, no bus.

Deterministic and faster than real time (tests, replay, in-silico studies). It follows exactly the
lockstep rules: at tick k (t = k * dt) each core due on its stride sees every message published at
ticks < k, received at t; the messages it publishes at tick k are delivered at tick k + 1.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from masc.runtime.core import Core, Inputs
from masc.runtime.shell import BASE_DT_S, stride_of
from masc.runtime.stamp import stamp
from schemas import Message

Sink = Callable[[str, Message, int], None]


@dataclass
class InProcessResult:
    steps: int
    t_end_s: float
    stopped_by: str
    published: dict[str, int] = field(default_factory=dict)


class InProcessRunner:
    def __init__(
        self, cores: Sequence[Core], trial_id: str, dt: float = BASE_DT_S, sink: Sink | None = None
    ) -> None:
        self.cores = list(cores)
        self.trial_id = trial_id
        self.dt = dt
        self.sink = sink
        self.inputs = {c.name: Inputs(c.inputs, c.deadlines) for c in self.cores}
        self.strides = {c.name: stride_of(c, dt) for c in self.cores}
        self.seq: dict[tuple[str, str], int] = {}
        self.subscribers: dict[str, list[str]] = {}
        for c in self.cores:
            for k in c.inputs:
                self.subscribers.setdefault(k, []).append(c.name)
        self._pending: list[tuple[str, Message]] = []
        self.k = 0

    def _stamp(self, source: str, key: str, msg: Message, t: float) -> Message:
        """The envelope the bus would give it: per (source, key) sequence, simulated times."""
        n = self.seq.get((source, key), 0) + 1
        self.seq[(source, key)] = n
        return stamp(
            msg, seq=n, t_sim_s=t, t_mono_ns=round(t * 1e9), trial_id=self.trial_id, source=source
        )

    def tick(self) -> list[tuple[str, Message]]:
        """Advance one base tick; returns the messages published in it."""
        t = self.k * self.dt
        for key, msg in self._pending:
            for name in self.subscribers.get(key, ()):
                self.inputs[name].deliver(key, msg, t)
        out: list[tuple[str, Message]] = []
        for c in self.cores:
            if self.k % self.strides[c.name]:
                continue
            inp = self.inputs[c.name]
            for key, msg in c.step(t, inp):
                out.append((key, self._stamp(c.name, key, msg, t)))
            inp.clear_queues()
        if self.sink is not None:
            t_ns = round(t * 1e9)
            for key, msg in out:
                self.sink(key, msg, t_ns)
        self._pending = out
        self.k += 1
        return out

    def run(
        self, max_time_s: float, progress: Callable[[float], None] | None = None
    ) -> InProcessResult:
        stopped = "max_time"
        n_max = round(max_time_s / self.dt)
        while self.k <= n_max:
            self.tick()
            if progress is not None and self.k % 100 == 0:
                progress(self.k * self.dt)
            if any(c.done() for c in self.cores):
                stopped = next(c.name for c in self.cores if c.done())
                break
        t_end = (self.k - 1) * self.dt
        for c in self.cores:
            for key, msg in c.shutdown(t_end):
                self._stamp(c.name, key, msg, t_end)
                if self.sink is not None:
                    self.sink(key, msg, round(t_end * 1e9))
        pub = {f"{a}/{b}": v for (a, b), v in self.seq.items()}
        return InProcessResult(self.k, t_end, stopped, pub)
