"""The real-time executor: one attempt on a running deployment (long-lived services, a recorder),
driven over the bus. The same executor runs `masc trial --mode realtime`, the demo and every
attempt of a session with a person (the experimenter service).

An attempt: `trial/control` prepare (the attempt's configuration, which processes take part, the
recorder's folder) repeated until every core reports ready; then the start: at once, when the
pedal is pressed (`wheel/state.pedal`), or when the experimenter says so; then it runs until the
vehicle finishes (or rolls over), an obstacle is hit where the restart rule applies, the
experimenter restarts, stops or aborts it, or `max_time_s`; then stop/restart/abort, and the
recorder's report (its metrics) closes it. Nothing is started per attempt.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from masc.lab.session import Outcome, TrialDue
from masc.runtime.bus import Bus
from masc.runtime.launcher import Launcher
from masc.runtime.processes import ProcessEntry, Profile
from masc.runtime.timebase import HostClock
from schemas import (
    AttemptInfo,
    ProcessStates,
    RecorderReport,
    ServiceStatus,
    TrialConfig,
    TrialControl,
    VehicleEvent,
    WheelState,
    unstamped,
)

StartOn = Literal["auto", "pedal", "experimenter"]
Command = Literal["start", "restart", "abort", "stop"]
END_EVENTS = ("finished", "rollover")
#: why an attempt ended that makes it interrupted (kept, flagged, run again)
INTERRUPTED = ("not-ready", "recorder-lost", "vehicle-lost", "process-lost")
#: no vehicle state for this long during an attempt: the vehicle or the router is lost
VEHICLE_LOST_S = 2.0
#: ... counted from this far into the attempt (its first states take a moment)
VEHICLE_GRACE_S = 3.0
PEDAL_PRESSED = 0.5


class AttemptControl:
    """The experimenter's requests during an attempt (thread-safe: the web service's threads
    put, the executor takes)."""

    def __init__(self) -> None:
        self._q: queue.Queue[tuple[Command, str]] = queue.Queue()

    def request(self, command: Command, reason: str = "") -> None:
        self._q.put((command, reason))

    def poll(self) -> tuple[Command, str] | None:
        try:
            return self._q.get_nowait()
        except queue.Empty:
            return None


@dataclass
class RealtimeResult:
    outcome: Outcome
    #: finished, rollover, hit, max_time, restart, abort, stop, not-ready, no-report
    ended_by: str
    reason: str = ""
    report: RecorderReport | None = None
    trial_dir: Path | None = None
    sim_s: float = 0.0
    wall_s: float = 0.0
    #: when each phase began (monotonic s): prepare, ready, start (epoch), end, report
    times: dict[str, float] = field(default_factory=dict)


class RealtimeExecutor:
    def __init__(
        self,
        bus: Bus,
        profile: Profile,
        table: Sequence[ProcessEntry],
        data: Path | None = None,
        *,
        start_on: StartOn = "auto",
        start_delay_s: float = 1.0,
        ready_timeout_s: float = 60.0,
        result_timeout_s: float = 30.0,
        supervisor: Launcher | None = None,
        on_tick: Callable[[Launcher | None, float], None] | None = None,
        progress: Callable[[float], None] | None = None,
    ) -> None:
        self.bus = bus
        self.profile = profile
        self.table = list(table)
        self.data = Path(data) if data is not None else None
        self.start_on = start_on
        self.start_delay_s = start_delay_s
        self.ready_timeout_s = ready_timeout_s
        self.result_timeout_s = result_timeout_s
        self.supervisor = supervisor
        self.on_tick = on_tick
        self.progress = progress
        self._next_states = 0.0
        # the attempt's epoch is announced on the lab's time base (the sim host's clock)
        self.clock = HostClock(bus)
        if supervisor is not None:
            supervisor.attach(bus)  # heartbeats: hung processes found, the supervisor's own sent

    def processes(self, cfg: TrialConfig) -> tuple[list[str], list[str]]:
        """(every process that takes part, those that must report ready before the start: the
        cores and the awaited programs, the recorder among them)."""
        entries = self.profile.select(self.table, cfg)
        return [e.name for e in entries], [e.name for e in entries if e.kind == "core" or e.awaited]

    def _exited(self, names: list[str]) -> list[str]:
        """Which of `names` the local supervisor saw exit and not come back (out of restarts or
        never restarted)."""
        if self.supervisor is None:
            return []
        states = {p.name: p for p in self.supervisor.states()}
        return [
            f"{n} (exit code {states[n].exit_code})"
            for n in names
            if n in states and states[n].state in ("crashed", "exited")
        ]

    def _restarts(self, name: str) -> int:
        if self.supervisor is None:
            return 0
        return next((p.restarts + p.hangs for p in self.supervisor.states() if p.name == name), 0)

    def _remote_exited(self, inbox: Any, names: list[str]) -> list[str]:
        """Processes of `names` that another host's supervisor reports out of restarts."""
        out = []
        for r in inbox.poll():
            if isinstance(r.msg, ProcessStates):
                out += [p.name for p in r.msg.processes
                        if p.name in names and p.state in ("crashed", "exited")]  # fmt: skip
        return out

    def _publish_states(self) -> None:
        if self.supervisor is None:
            return
        states = self.supervisor.poll()
        now = time.monotonic()
        if now >= self._next_states:
            self._next_states = now + 1.0
            msg = ProcessStates(header=unstamped(), profile=self.profile.name, processes=states)
            self.bus.publish("system/processes", msg, 0.0)

    def run(
        self,
        due: TrialDue | TrialConfig,
        info: AttemptInfo | None = None,
        control: AttemptControl | None = None,
        stop_on_hit: bool | None = None,
    ) -> RealtimeResult:
        cfg = due.config if isinstance(due, TrialDue) else due
        hit_ends = due.stop_on_hit if isinstance(due, TrialDue) else bool(stop_on_hit)
        cfg = cfg.model_copy(update={"mode": "realtime", "t0_mono_ns": 0})
        info = info or AttemptInfo()
        names, cores = self.processes(cfg)
        trial = cfg.trial_id
        bus = self.bus
        bus.trial_id = trial
        status = bus.inbox(("system/status",), any_trial=True)
        wheel = bus.inbox(("wheel/state",), any_trial=True)
        events = bus.inbox(("vehicle/event",))
        report_in = bus.inbox(("recorder/attempt",))
        vehicle = bus.inbox(("vehicle/state",), maxlen=64)
        processes = bus.inbox(("system/processes",), any_trial=True)
        times = {"prepare": time.monotonic()}
        prepare = TrialControl(
            header=unstamped(), command="prepare", config=cfg, processes=names, attempt=info
        )

        def say(msg: TrialControl) -> None:
            bus.publish("trial/control", msg, 0.0)

        def request() -> tuple[Command, str] | None:
            return control.poll() if control is not None else None

        try:
            # -- prepare until every core is ready -----------------------------------------
            ready: set[str] = set()
            next_say = 0.0
            ended: tuple[str, str] | None = None
            pedal_seen = False
            go = self.start_on == "auto"
            while ended is None:
                now = time.monotonic()
                if now >= next_say:
                    next_say = now + 1.0
                    say(prepare)
                for r in status.poll():
                    st = r.msg
                    if (
                        isinstance(st, ServiceStatus)
                        and st.header.trial_id == trial
                        and st.state in ("ready", "running")
                    ):
                        ready.add(st.process)
                for r in wheel.poll():
                    if isinstance(r.msg, WheelState) and r.msg.pedal >= PEDAL_PRESSED:
                        pedal_seen = True
                req = request()
                if req is not None:
                    if req[0] == "start":
                        go = True
                    else:
                        ended = (req[0], req[1])
                        break
                self._publish_states()
                started = go or (self.start_on == "pedal" and pedal_seen)
                if set(cores) <= ready and started and self.clock.known:
                    break
                if not set(cores) <= ready:
                    missing = sorted(set(cores) - ready)
                    gone = self._exited(missing)
                    if gone:
                        ended = ("not-ready", f"processes exited before the start: {gone}")
                        break
                    if now - times["prepare"] > self.ready_timeout_s:
                        wait = f"{self.ready_timeout_s:.0f} s"
                        ended = ("not-ready", f"not ready after {wait}: {missing}")
                        break
                time.sleep(0.01)
            if ended is not None:
                return self._close(trial, ended, times, info, 0.0, report_in)
            times["ready"] = time.monotonic()
            # -- run -----------------------------------------------------------------------------
            t0_ns = self.clock.now_ref_ns() + int(self.start_delay_s * 1e9)
            start = TrialControl(
                header=unstamped(), command="start", t0_mono_ns=t0_ns, config=cfg,
                processes=names, attempt=info,
            )  # fmt: skip
            times["start"] = self.clock.to_local_ns(t0_ns) / 1e9  # this host's clock
            next_say = 0.0
            hit = False
            lost: RecorderReport | None = None
            t = 0.0
            last_state: float | None = None
            drives = not cfg.task_only
            vehicle_runs = self._restarts("vehicle")
            while True:
                now = time.monotonic()
                t = (self.clock.now_ref_ns() - t0_ns) / 1e9
                if now >= next_say:  # repeated so that a restarted service rejoins the epoch
                    next_say = now + 1.0
                    say(start)
                for r in events.poll():
                    ev = r.msg
                    if isinstance(ev, VehicleEvent):
                        if ev.kind in END_EVENTS:
                            ended = (ev.kind, "")
                        elif ev.kind == "obstacle_hit":
                            hit = True
                            if hit_ends:
                                ended = ("hit", f"obstacle {ev.obstacle_index}")
                for r in report_in.poll():
                    rep = r.msg
                    if isinstance(rep, RecorderReport) and rep.state == "failed":
                        lost = rep  # the attempt is not being recorded: end it, rerun it
                        ended = ("recorder-lost", rep.error)
                if vehicle.poll():
                    last_state = now
                if (
                    drives
                    and t > VEHICLE_GRACE_S
                    and (last_state is None or now - last_state > VEHICLE_LOST_S)
                ):
                    # the vehicle (or the router, which carries everything) is gone: the
                    # attempt cannot go on; it is kept, flagged and run again
                    ended = ("vehicle-lost", f"no vehicle state for {VEHICLE_LOST_S:g} s")
                if drives and self._restarts("vehicle") != vehicle_runs:
                    # a restarted vehicle starts the track again: this attempt is over
                    ended = ("vehicle-lost", "the vehicle's process restarted")
                gone = self._exited(cores) + self._remote_exited(processes, cores)
                if gone:
                    ended = ("process-lost", f"out of restarts: {sorted(set(gone))}")
                req = request()
                if req is not None and req[0] != "start":
                    ended = (req[0], req[1])
                self._publish_states()
                if self.on_tick is not None:
                    self.on_tick(self.supervisor, t)
                if ended is None and t >= cfg.max_time_s:
                    ended = ("max_time", "")
                if ended is not None:
                    break
                if self.progress is not None:
                    self.progress(max(0.0, t))
                time.sleep(0.01)
            res = self._close(trial, ended, times, info, max(0.0, t), report_in, lost)
            res.outcome = Outcome(res.outcome.metrics, obstacle_hit=hit or ended[0] == "hit",
                                  interrupted=res.outcome.interrupted)  # fmt: skip
            return res
        finally:
            for ib in (status, wheel, events, report_in, vehicle, processes):
                ib.undeclare()

    def _close(
        self,
        trial: str,
        ended: tuple[str, str],
        times: dict[str, float],
        info: AttemptInfo,
        sim_s: float,
        report_in: Any,
        report: RecorderReport | None = None,
    ) -> RealtimeResult:
        why, reason = ended
        command: Literal["stop", "restart", "abort"] = (
            "restart" if why == "restart" else "abort" if why == "abort" else "stop"
        )
        times["end"] = time.monotonic()
        msg = TrialControl(header=unstamped(), command=command, reason=(reason or why)[:256])
        started = "start" in times
        deadline = time.monotonic() + (self.result_timeout_s if started else 2.0)
        next_say = 0.0
        while time.monotonic() < deadline:
            if time.monotonic() >= next_say:
                next_say = time.monotonic() + 0.5
                self.bus.publish("trial/control", msg, 0.0)
            for r in report_in.poll():
                if isinstance(r.msg, RecorderReport) and r.msg.state in ("finished", "failed"):
                    report = r.msg
            if report is not None or not started:
                if not started:
                    time.sleep(0.3)  # the stop repeated a few times, no log to wait for
                break
            self._publish_states()
            time.sleep(0.02)
        times["report"] = time.monotonic()
        metrics = dict(report.metrics) if report is not None else {}
        interrupted = why in INTERRUPTED or (started and report is None)
        if report is not None and report.state == "failed":
            interrupted = True
        trial_dir = None
        if self.data is not None:
            trial_dir = self.data / info.log_dir if info.log_dir else self.data
        return RealtimeResult(
            Outcome(metrics, interrupted=interrupted),
            "no-report" if started and report is None else why,
            reason or (report.error if report is not None else ""),
            report,
            trial_dir,
            sim_s,
            times["end"] - times["prepare"],
            times,
        )
