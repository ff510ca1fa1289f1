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

import collections
import contextlib
import math
import signal
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import zenoh

from masc.runtime.bus import Bus, Received
from masc.runtime.core import Core, Inputs
from masc.runtime.heartbeat import Beat
from masc.runtime.ratekeeper import RateKeeper
from masc.runtime.timebase import HostClock
from schemas import TOPICS, ClockTick, ServiceStatus, StepAck, TrialConfig, TrialControl, unstamped
from schemas.system import InputStatus

BASE_DT_S = 0.01  # lockstep/in-process tick: 100 Hz, the fastest service period
STATUS_PERIOD_S = 1.0
LOCKSTEP_WAIT_S = 5.0  # how long a participant waits for inputs the clock says exist
#: a launched process ends at the latest this long after its first stop signal (StopFlag.install;
#: longer than the launcher's own SIGKILL grace, launcher.STOP_GRACE_S)
EXIT_DEADLINE_S = 5.0


class StopFlag:
    """Set by SIGTERM/SIGINT; the loop finishes its frame, publishes shutdown outputs, closes."""

    def __init__(self) -> None:
        self.event = threading.Event()

    def install(self, exit_deadline_s: float | None = None) -> None:
        """``exit_deadline_s``: a process the launcher starts ends at the latest this long after
        the first stop signal, however its shutdown goes (a kernel alarm, SIGALRM with its
        default action: it fires even in a hung interpreter exit). The launcher SIGKILLs what
        outlives its grace, but when the launcher itself is gone (killed with -9, the children
        get SIGTERM from the parent-death signal) nobody else would."""
        if exit_deadline_s is not None:
            signal.signal(signal.SIGALRM, signal.SIG_DFL)

        def handler(signum: int, frame: object) -> None:
            if exit_deadline_s is not None and not self.event.is_set():
                signal.alarm(max(1, math.ceil(exit_deadline_s)))
            self.event.set()

        signal.signal(signal.SIGTERM, handler)
        signal.signal(signal.SIGINT, handler)
        signal.signal(signal.SIGHUP, handler)  # a closed terminal stops cleanly too

    @property
    def set(self) -> bool:
        return self.event.is_set()


def stride_of(core: Core, dt: float = BASE_DT_S) -> int:
    return max(1, round(core.period_s / dt))


def status_message(
    core: Core | None,
    inp: Inputs | None,
    keeper: RateKeeper | None,
    t: float,
    rejected: dict[str, int],
    gaps: dict[str, int],
    process: str = "",
    state: str = "running",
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
    for k, tr in inp.trackers.items() if inp is not None else ():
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
        service=core.name if core is not None else process,
        process=process or (core.name if core is not None else ""),
        state=state,  # type: ignore[arg-type]
        period_s=core.period_s if core is not None else 0.0,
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
    ended_by: str = "stop"


def run_realtime(
    core: Core,
    bus: Bus,
    t0_mono_ns: int,
    stop: StopFlag,
    max_time_s: float | None = None,
    end: Callable[[], str | None] | None = None,
    process: str = "",
    status_bus: Bus | None = None,
    beat: Callable[[], None] | None = None,
    clock_offset: Callable[[int], int] | None = None,
) -> ShellResult:
    """Real-time loop of one core from the trial epoch `t0_mono_ns` until the process stops,
    `max_time_s`, or `end()` returns a reason. Inputs are the samples received since the last
    loop; `system/status` is published at 1 Hz (on `status_bus` when given: the process's own
    identity).

    The epoch is on the lab's time base (masc.runtime.timebase): `clock_offset(local_ns)` is
    this host's offset to it (None: this host is the reference), so the trial time of every
    host is the same number at the same instant."""
    inp = Inputs(core.inputs, core.deadlines)
    inbox = bus.inbox(core.inputs) if core.inputs else None
    for key in core.outputs:
        bus.publisher(key)
    sbus = status_bus or bus

    def on_time_base(local_ns: int) -> int:
        return local_ns + clock_offset(local_ns) if clock_offset is not None else local_ns

    def now() -> float:
        return (on_time_base(time.monotonic_ns()) - t0_mono_ns) / 1e9

    ended_by = "stop"
    # wait for the trial epoch (the runner sets it a little in the future)
    while not stop.set and now() < 0:
        if beat is not None:
            beat()
        if end is not None and (why := end()) is not None:
            if inbox is not None:
                inbox.undeclare()
            return ShellResult(0, {}, why)
        time.sleep(min(0.02, max(0.0, -now())))  # now() may have passed 0 since the check
    keeper = RateKeeper(core.period_s)
    next_status = 0.0
    t = max(0.0, now())
    try:
        while not stop.set:
            t = now()
            if inbox is not None:
                for r in inbox.poll():
                    t_recv = (on_time_base(r.t_recv_mono_ns) - t0_mono_ns) / 1e9
                    inp.deliver(r.key, r.msg, t_recv)
            for key, msg in core.step(t, inp):
                bus.publish(key, msg, t)
            inp.clear_queues()
            if t >= next_status:
                next_status = t + STATUS_PERIOD_S
                rej = dict(inbox.rejected) if inbox else {}
                gaps = dict(inbox.seqs.gaps) if inbox else {}
                status = status_message(core, inp, keeper, t, rej, gaps, process)
                sbus.publish("system/status", status, t, trial_id=bus.trial_id)
            if max_time_s is not None and t >= max_time_s:
                ended_by = "max_time"
                break
            if end is not None and (why := end()) is not None:
                ended_by = why
                break
            if beat is not None:
                beat()
            if getattr(core, "exit_requested", False):
                ended_by = "exit"
                break
            keeper.keep_time()
    finally:
        for key, msg in core.shutdown(t):
            with contextlib.suppress(Exception):
                bus.publish(key, msg, t)
        if inbox is not None:
            inbox.undeclare()
    return ShellResult(keeper.loops, keeper.stats(), ended_by)


Factory = Callable[[TrialConfig, Sequence[str]], Core]


def joins(msg: TrialControl, current_trial: str, name: str | None = None) -> TrialConfig | None:
    """The attempt a long-lived program (a page, the display, a bridge) takes up from a
    `trial/control` message, as the cores do: the prepare of an attempt it is not on, or the
    start of one it has not seen prepared (it started, or restarted, after the runner's last
    prepare: the runner says the start again every second, with the configuration). None when
    the message changes nothing, or names processes without `name`."""
    if msg.command not in ("prepare", "start") or msg.config is None:
        return None
    if name is not None and msg.processes and name not in msg.processes:
        return None
    return msg.config if msg.header.trial_id != current_trial else None


class _Attempts:
    """A long-lived service's view of the runner's `trial/control` commands: the attempt it is
    prepared for (its core built), the start that runs it, the end of it."""

    def __init__(
        self,
        factory: Factory,
        argv: Sequence[str],
        session: zenoh.Session,
        ns: str,
        name: str,
        identity: str,
    ) -> None:
        self.factory, self.argv, self.session, self.ns, self.name = factory, argv, session, ns, name
        self.clock: HostClock | None = None
        # one Bus per identity for the life of the process: its publishers' sequence numbers
        # run on from attempt to attempt (a second publisher of the same key and source would
        # start again at 1 and its messages be refused as old)
        self.buses: dict[str, Bus] = {}
        self.ctl_bus = self.bus(name)
        # this host's offset to the lab's time base: an attempt's epoch is on it
        self.clock = HostClock(self.ctl_bus)
        if not self.clock.reference:
            self.ctl_bus.clock_offset = self.clock.offset_ns
        self.inbox = self.ctl_bus.inbox(("trial/control",), any_trial=True)
        # presence for the life of the process, under the identity its cores publish as
        self.presence = self.bus(identity)
        self.presence.declare_alive(name)
        self.beat = Beat(self.ctl_bus, name)
        self.pending: list[TrialControl] = []
        # an attempt that ended stays ended: late repeats of its commands are ignored
        self.finished: collections.OrderedDict[str, None] = collections.OrderedDict()
        self.prepared: tuple[str, Core, Bus] | None = None
        self.prepared_at = 0.0
        self.start: TrialControl | None = None
        self.next_status = 0.0

    def bus(self, identity: str, trial: str | None = None) -> Bus:
        """The process's Bus for `identity`; `trial` sets the attempt its data belongs to."""
        b = self.buses.get(identity)
        if b is None:
            b = self.buses[identity] = Bus(self.session, identity, "", self.ns)
            if self.clock is not None and not self.clock.reference:
                b.clock_offset = self.clock.offset_ns
        if trial is not None:
            b.trial_id = trial
        return b

    def pull(self) -> None:
        for r in self.inbox.poll():
            msg = r.msg
            if isinstance(msg, TrialControl) and msg.header.trial_id not in self.finished:
                self.pending.append(msg)

    def take(self, trial: str | None, commands: tuple[str, ...]) -> TrialControl | None:
        self.pull()
        for i, m in enumerate(self.pending):
            if m.command in commands and (trial is None or m.header.trial_id == trial):
                del self.pending[i]
                return m
        return None

    def finish(self, trial: str) -> None:
        self.finished[trial] = None
        while len(self.finished) > 64:
            self.finished.popitem(last=False)
        self.pending[:] = [m for m in self.pending if m.header.trial_id != trial]

    def _drop_prepared(self) -> None:
        if self.prepared is not None:
            trial, core, bus = self.prepared
            for key, msg in core.shutdown(0.0):
                with contextlib.suppress(Exception):
                    bus.publish(key, msg, 0.0, trial_id=trial)
            self.finish(trial)
            self.prepared = None

    def step(self, state: str) -> bool:
        """Handle what arrived while not running an attempt; True once the prepared attempt's
        start is here (self.start)."""
        self.beat()
        # a prepare builds the attempt's core; so does a start of an attempt this process has
        # not seen prepared (it was restarted while the attempt ran: it rejoins the epoch)
        while (prep := self.take(None, ("prepare", "start"))) is not None:
            trial = prep.header.trial_id
            if self.prepared is not None and self.prepared[0] == trial:
                if prep.command == "start":
                    self.pending.insert(0, prep)
                    break
                continue  # a repeat
            if not (not prep.processes or self.name in prep.processes) or prep.config is None:
                self.finish(trial)
                continue
            self._drop_prepared()
            self.beat.busy()  # building a core can block for seconds (the NMPC's solver)
            core = self.factory(prep.config, self.argv)
            self.beat.busy(0.0)
            self.prepared = (trial, core, self.bus(core.name))
            self.prepared_at = time.monotonic()
            self.next_status = 0.0
            if prep.command == "start":
                self.pending.insert(0, prep)
                break
        if self.prepared is not None:
            trial, core, bus = self.prepared
            if self.take(trial, ("stop", "restart", "abort")) is not None:
                self._drop_prepared()
            else:
                self.start = self.take(trial, ("start",))
                if self.start is not None:
                    return True
                t = time.monotonic() - self.prepared_at
                for key, msg in core.standby(t):
                    bus.publish(key, msg, 0.0, trial_id=trial)
        now = time.monotonic()
        if now >= self.next_status:
            self.next_status = now + STATUS_PERIOD_S
            ready = self.prepared[1] if self.prepared is not None else None
            trial = self.prepared[0] if self.prepared is not None else ""
            if self.clock is not None and not self.clock.known:
                ready = None  # not ready before this host knows the time base
            st = status_message(
                ready, None, None, 0.0, {}, {}, self.name, "ready" if ready else state
            )
            self.ctl_bus.publish("system/status", st, 0.0, trial_id=trial)
        return False

    def end_of(self, trial: str) -> Callable[[], str | None]:
        """The end condition of the attempt under way."""

        def end() -> str | None:
            m = self.take(trial, ("stop", "restart", "abort"))
            if m is not None:
                return m.command
            newer = self.take(None, ("prepare",))
            if newer is not None:
                self.pending.insert(0, newer)
                if newer.header.trial_id != trial:
                    return "superseded"
            return None

        return end

    @property
    def clock_offset(self) -> Callable[[int], int] | None:
        if self.clock is None or self.clock.reference:
            return None
        return self.clock.offset_ns

    def close(self) -> None:
        self._drop_prepared()
        self.inbox.undeclare()
        if self.clock is not None:
            self.clock.close()
        for b in self.buses.values():
            b.close()


def serve(
    factory: Factory,
    argv: Sequence[str],
    session: zenoh.Session,
    namespace: str,
    process: str,
    stop: StopFlag,
    between: TrialConfig | None = None,
    identity: str | None = None,
) -> None:
    """A long-lived service: idle between attempts, a fresh core for each attempt it takes part
    in (`trial/control` prepare with the attempt's configuration; it reports `ready`), run from
    the attempt's epoch (start) until the runner ends it (stop, restart, abort), a newer
    attempt is prepared, or the process stops. Nothing is started per trial, so the next
    attempt starts within a second of the runner's command.

    `between`: a configuration to run a core with between attempts, until the prepared
    attempt's start (the wheel gateway keeps reading the wheel: the pedal that starts a trial,
    the set-up checks)."""
    att = _Attempts(factory, argv, session, namespace, process, identity or process)
    try:
        while not stop.set:
            # between attempts, or prepared and waiting for the start
            if between is not None:
                att.beat.busy()
                idle = factory(between, argv)
                att.beat.busy(0.0)

                def until_start() -> str | None:
                    return "start" if att.step("idle") else None

                r = run_realtime(idle, att.bus(idle.name, ""), time.monotonic_ns(), stop,
                                 end=until_start, process=process, status_bus=att.ctl_bus,
                                 beat=att.beat)  # fmt: skip
                if r.ended_by == "exit":
                    break
            else:
                while not stop.set and not att.step("idle"):
                    att.inbox.arrived.wait(0.02)
            if stop.set or att.prepared is None or att.start is None:
                continue
            trial, core, _ = att.prepared
            start, att.start, att.prepared = att.start, None, None
            try:
                run_realtime(core, att.bus(core.name, trial), start.t0_mono_ns, stop,
                             end=att.end_of(trial), process=process,
                             status_bus=att.ctl_bus, beat=att.beat,
                             clock_offset=att.clock_offset)  # fmt: skip
                if getattr(core, "exit_requested", False):
                    break  # the torque path lost its supervisor: stopped, now the process ends
            finally:
                att.finish(trial)
    finally:
        att.close()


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


__all__ = [
    "BASE_DT_S",
    "TOPICS",
    "ShellResult",
    "StopFlag",
    "run_lockstep",
    "run_realtime",
    "serve",
]
