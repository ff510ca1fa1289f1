"""The thin bus shell: runs any pure Core as its own process, in real time or in lockstep.

Real time: a rate keeper wakes the loop every `core.period_s`; inputs are the samples received
since the last loop; the trial clock is the shared monotonic clock relative to the trial epoch.

Lockstep: a clock (the trial runner) publishes `sim/clock` ticks; at tick k the shell delivers
exactly the messages published at earlier ticks (held back by their header time, after waiting for
the sequence numbers the clock says exist), steps the core if tick k is on its stride, publishes,
and acknowledges with the sequence numbers it published. The in-process stepper follows the same
rules, so both give the same results for a seed.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
from dataclasses import dataclass

from masc.runtime.bus import Bus, Received
from masc.runtime.core import Core, Inputs
from masc.runtime.ratekeeper import RateKeeper
from schemas import TOPICS, ClockTick, ServiceStatus, StepAck, unstamped
from schemas.system import InputStatus

BASE_DT_S = 0.01  # lockstep/in-process tick: 100 Hz, the fastest service period
STATUS_PERIOD_S = 1.0
LOCKSTEP_WAIT_S = 5.0  # how long a participant waits for inputs the clock says exist


class StopFlag:
    """Set by SIGTERM/SIGINT; the loop finishes its frame, publishes shutdown outputs, closes."""

    def __init__(self) -> None:
        self.event = threading.Event()

    def install(self) -> None:
        def handler(signum: int, frame: object) -> None:
            self.event.set()

        signal.signal(signal.SIGTERM, handler)
        signal.signal(signal.SIGINT, handler)

    @property
    def set(self) -> bool:
        return self.event.is_set()


def stride_of(core: Core, dt: float = BASE_DT_S) -> int:
    return max(1, round(core.period_s / dt))


def status_message(
    core: Core,
    bus: Bus,
    inp: Inputs,
    keeper: RateKeeper | None,
    t: float,
    rejected: dict[str, int],
    gaps: dict[str, int],
) -> ServiceStatus:
    st = (
        keeper.stats()
        if keeper
        else {
            "lag_p50_ms": 0.0,
            "lag_p99_ms": 0.0,
            "lag_max_ms": 0.0,
            "loops": 0.0,
            "overruns": 0.0,
        }
    )
    inputs = {}
    for k, tr in inp.trackers.items():
        age = tr.age(t)
        inputs[k] = InputStatus(
            alive=tr.alive(t),
            rate_ok=tr.rate_ok(t),
            valid=tr.last_valid,
            rate_hz=tr.measured_rate(t),
            age_s=age,
        )
    return ServiceStatus(
        header=unstamped(),
        service=core.name,
        period_s=core.period_s,
        loops=int(st["loops"]),
        lag_p50_ms=st["lag_p50_ms"],
        lag_p99_ms=st["lag_p99_ms"],
        lag_max_ms=st["lag_max_ms"],
        overruns=int(st["overruns"]),
        rejected=dict(rejected),
        seq_gaps=dict(gaps),
        inputs=inputs,
    )


@dataclass
class ShellResult:
    loops: int
    lag: dict[str, float]


def run_realtime(
    core: Core, bus: Bus, t0_mono_ns: int, stop: StopFlag, max_time_s: float | None = None
) -> ShellResult:
    """Real-time loop. With `t0_mono_ns == 0` the epoch comes from the runner's start command."""
    inp = Inputs(core.inputs, core.deadlines)
    inbox = bus.inbox(core.inputs) if core.inputs else None
    for key in core.outputs:
        bus.publisher(key)
    if t0_mono_ns == 0:
        ctl = bus.inbox(("trial/control",))
        bus.declare_alive()
        t0_mono_ns = 0
        while not stop.set and t0_mono_ns == 0:
            for r in ctl.poll():
                if r.msg.command == "start" and r.msg.t0_mono_ns > 0:  # type: ignore[attr-defined]
                    t0_mono_ns = int(r.msg.t0_mono_ns)  # type: ignore[attr-defined]
            ctl.arrived.wait(0.05)
        ctl.undeclare()
        if stop.set:
            return ShellResult(0, {})
    else:
        bus.declare_alive()

    def now() -> float:
        return (time.monotonic_ns() - t0_mono_ns) / 1e9

    # wait for the trial epoch (the launcher sets it a little in the future)
    while not stop.set and now() < 0:
        time.sleep(min(0.05, -now()))
    keeper = RateKeeper(core.period_s)
    next_status = 0.0
    t = max(0.0, now())
    try:
        while not stop.set:
            t = now()
            if inbox is not None:
                for r in inbox.poll():
                    inp.deliver(r.key, r.msg, (r.t_recv_mono_ns - t0_mono_ns) / 1e9)
            for key, msg in core.step(t, inp):
                bus.publish(key, msg, t)
            inp.clear_queues()
            if t >= next_status:
                next_status = t + STATUS_PERIOD_S
                rej = dict(inbox.rejected) if inbox else {}
                gaps = dict(inbox.seqs.gaps) if inbox else {}
                bus.publish(
                    "system/status", status_message(core, bus, inp, keeper, t, rej, gaps), t
                )
            if max_time_s is not None and t >= max_time_s:
                break
            keeper.keep_time()
    finally:
        for key, msg in core.shutdown(t):
            with contextlib.suppress(Exception):
                bus.publish(key, msg, t)
        if inbox is not None:
            inbox.undeclare()
    return ShellResult(keeper.loops, keeper.stats())


def run_lockstep(core: Core, bus: Bus, stop: StopFlag, dt: float = BASE_DT_S) -> ShellResult:
    inp = Inputs(core.inputs, core.deadlines)
    inbox = bus.inbox((*core.inputs, "sim/clock"))
    for key in core.outputs:
        bus.publisher(key)
    bus.declare_alive()
    stride = stride_of(core, dt)
    pending: list[Received] = []
    ticks: list[ClockTick] = []
    loops = 0
    t = 0.0
    seen: dict[str, int] = {}

    def pull() -> None:
        for r in inbox.poll():
            if r.key == "sim/clock":
                ticks.append(r.msg)  # type: ignore[arg-type]
            else:
                seen[f"{r.msg.header.source}/{r.key}"] = r.msg.header.seq
                pending.append(r)

    try:
        while not stop.set:
            pull()
            if not ticks:
                inbox.arrived.wait(0.05)
                continue
            tick = ticks.pop(0)
            if tick.stop:
                break
            t = tick.t_sim_s
            # wait until every input the clock says was published before this tick has arrived
            deadline = time.monotonic() + LOCKSTEP_WAIT_S
            wanted = {k: v for k, v in tick.expected.items() if k.split("/", 1)[1] in core.inputs}
            while any(seen.get(k, 0) < v for k, v in wanted.items()):
                if time.monotonic() > deadline or stop.set:
                    break
                inbox.arrived.wait(0.01)
                pull()
            keep = []
            for r in pending:
                if r.msg.header.t_sim_s < t - 1e-9:
                    inp.deliver(r.key, r.msg, t)
                else:
                    keep.append(r)
            pending = keep
            if tick.step % stride == 0:
                for key, msg in core.step(t, inp):
                    bus.publish(key, msg, t)
                inp.clear_queues()
                loops += 1
            ack = StepAck(
                header=unstamped(),
                service=core.name,
                step=tick.step,
                published={f"{core.name}/{k}": v for k, v in bus.published_seqs().items()},
            )
            bus.publish("sim/ack", ack, t)
    finally:
        for key, msg in core.shutdown(t):
            with contextlib.suppress(Exception):
                bus.publish(key, msg, t)
        inbox.undeclare()
    return ShellResult(loops, {})


__all__ = ["BASE_DT_S", "TOPICS", "ShellResult", "StopFlag", "run_lockstep", "run_realtime"]
