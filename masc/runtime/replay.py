"""Replay of recorded inputs through one core: the fourth way to run a core, for process-replay
tests and for debugging a service against a trial log.

The core steps at its own period on the log's clock (base ticks of ``BASE_DT_S``, its stride as in
the in-process runner). The recorded messages of its input keys are delivered by the in-process
runner's rule: a message received before tick k (``log_time < t_k``) is delivered at tick k, in
file (arrival) order. Its receive time, which the input trackers see, is

* ``log_time`` for a real-time log (when the recorder received it: the core runs on the real
  arrival times of the trial);
* the base tick after ``log_time`` for an in-process or lockstep log (``log_time`` is the tick
  it was published in, and those runners deliver at the next tick), so that replaying a core on
  a log it was recorded with reproduces its logged outputs message for message.

Outputs are stamped like the in-process runner stamps them (per-key sequence, simulated times).
After the last base tick the core's ``shutdown`` outputs follow, at that tick's time.

`frozen` windows replay the core's own process frozen (as SIGSTOP then SIGCONT): it is not
stepped from `start` to `end`, its inputs queue up meanwhile and are delivered at its first step
after `end`, with the times they were received at. A core that asks its process to end
(``exit_requested``, as the real-time shell reads it) ends the replay like ``done()``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal

from masc.runtime.core import Core, Inputs
from masc.runtime.shell import BASE_DT_S, stride_of
from masc.runtime.stamp import stamp
from schemas import Message

ReceiveRule = Literal["log_time", "next_tick"]


@dataclass(frozen=True)
class Recorded:
    """One logged message: key, message, when the recorder received it (ns on the trial clock)."""

    key: str
    msg: Message
    log_time_ns: int


@dataclass(frozen=True)
class Published:
    """One output of the replayed core: the tick time it was published at."""

    t_s: float
    key: str
    msg: Message
    shutdown: bool = False


def receive_rule(mode: str) -> ReceiveRule:
    """The receive-time rule of a log written in run mode `mode` (TrialConfig.mode)."""
    return "log_time" if mode == "realtime" else "next_tick"


def replay(
    core: Core,
    recorded: Sequence[Recorded],
    t_end_s: float,
    *,
    trial_id: str,
    rule: ReceiveRule = "log_time",
    dt: float = BASE_DT_S,
    stop_when_done: bool = True,
    frozen: Sequence[tuple[float, float]] = (),
) -> list[Published]:
    """Step `core` from t = 0 to `t_end_s` on the recorded messages of its input keys.

    `recorded` is in file order; messages of other keys are ignored. With `stop_when_done` the
    replay ends after the tick at which ``core.done()`` becomes true (as the runners end a trial)
    or the core requests its process's exit. No tick inside a `frozen` window [start, end) runs.
    """
    wanted = set(core.inputs)
    queue = [r for r in recorded if r.key in wanted]
    inp = Inputs(core.inputs, core.deadlines)
    stride = stride_of(core, dt)
    dt_ns = round(dt * 1e9)
    seq: dict[str, int] = {}
    out: list[Published] = []

    def emit(t: float, items: Iterable[tuple[str, Message]], shutdown: bool = False) -> None:
        for key, msg in items:
            n = seq.get(key, 0) + 1
            seq[key] = n
            stamped = stamp(
                msg, seq=n, t_sim_s=t, t_mono_ns=round(t * 1e9), trial_id=trial_id, source=core.name
            )
            # a snapshot: a core may publish one object again (a re-sent state), and stamping
            # it anew must not rewrite what was published before
            out.append(Published(t, key, stamped.model_copy(deep=True), shutdown))

    i = 0
    n_base = 0
    t = 0.0
    n_last = int(t_end_s / dt + 1e-6)
    while n_base <= n_last:
        t = n_base * dt  # the in-process runner's tick time, bit for bit
        t_ns = round(t * 1e9)
        if any(a <= t < b for a, b in frozen):
            n_base += stride
            continue
        while i < len(queue) and queue[i].log_time_ns < t_ns:
            r = queue[i]
            if rule == "log_time":
                t_recv = r.log_time_ns / 1e9
            else:
                t_recv = (r.log_time_ns // dt_ns + 1) * dt
            inp.deliver(r.key, r.msg, t_recv)
            i += 1
        emit(t, core.step(t, inp))
        inp.clear_queues()
        if stop_when_done and (core.done() or getattr(core, "exit_requested", False)):
            break
        n_base += stride
    else:
        t = n_last * dt  # the runners shut down at their last base tick, stepped or not
    emit(t, core.shutdown(t), shutdown=True)
    return out


__all__ = ["Published", "ReceiveRule", "Recorded", "receive_rule", "replay"]
