"""One trial in any of the three run modes, logged to DIR/trial.mcap, metrics to DIR/metrics.json.

- inprocess: every core stepped in this process (deterministic, faster than real time);
- lockstep: a router and one process per service; this process is the simulated clock and the
  recorder (deterministic: same metrics as inprocess for a seed);
- realtime: a router and one process per service on the shared monotonic clock; this process
  supervises them (restarts crashed ones), records, and ends the trial at the finish.
"""

from __future__ import annotations

import gc
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import world.track
from masc.lab.metrics import METRIC_TOPICS, compute_metrics
from masc.lab.processes import PROCESSES, build_cores
from masc.runtime.bus import Bus, free_port, open_session
from masc.runtime.inprocess import InProcessRunner
from masc.runtime.launcher import Launcher, load_profile
from masc.runtime.mcaplog import TrialLogWriter, trial_metadata
from masc.runtime.shell import BASE_DT_S
from schemas import (
    TOPICS,
    ClockTick,
    Message,
    StepAck,
    TrialConfig,
    VehicleEvent,
    unstamped,
)
from services.wheel_gateway import sim_wheel
from world.track import load_track

LOGGED = tuple(k for k, s in TOPICS.items() if s.logged)
END_EVENTS = ("finished", "rollover")


@dataclass
class TrialResult:
    out_dir: Path
    metrics: dict
    wall_s: float
    sim_s: float
    stopped_by: str
    cores: list = field(default_factory=list)  # in-process runs: the cores, for post-trial queries

    @property
    def realtime_factor(self) -> float:
        return self.sim_s / self.wall_s if self.wall_s > 0 else float("inf")


def _writer(
    cfg: TrialConfig, out: Path, compressed: bool = False, keep: tuple[str, ...] = ()
) -> TrialLogWriter:
    tr = load_track(cfg.track, cfg.obstacles, cfg.obstacle_count)
    md = trial_metadata(cfg, tr.obstacles_s, tr.length_m)
    return TrialLogWriter(out / "trial.mcap", md, compressed=compressed, keep=keep)


def _finish(
    out: Path,
    cfg: TrialConfig,
    wall: float,
    sim: float,
    stopped: str,
    records: list[tuple[str, bytes, int]] | None = None,
) -> TrialResult:
    """Metrics of the finished log (``records``: its metric records as written, decoded in
    memory rather than read back: the same messages, the same values)."""
    metrics = compute_metrics(out / "trial.mcap", records=records)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True))
    return TrialResult(out, metrics, wall, sim, stopped)


def use_compiled_kernels() -> None:
    """The per-tick kernels of this process compiled (numba): the track projection and the
    simulated wheel's substeps, the same doubles as their Python forms (tests compare them).
    In-process trials run them (a few per cent of a trial each); services in real time keep the
    Python forms, which spare each process numba's import and cache load at start."""
    world.track.use_compiled()
    sim_wheel.use_compiled()


def run_inprocess(
    cfg: TrialConfig,
    out: Path,
    progress: Callable[[float], None] | None = None,
    cores: list | None = None,
) -> TrialResult:
    """In-process trial; `cores` may be given (e.g. a participant carried across trials)."""
    out.mkdir(parents=True, exist_ok=True)
    use_compiled_kernels()
    cores = cores if cores is not None else build_cores(cfg)
    # Everything alive now (modules, trained models, tracks, the cores) outlives the trial: out
    # of the cyclic collector's sight while it runs, a full collection scans only the trial's
    # own objects (two such scans of the imported libraries cost about 0.3 s a trial). Unfrozen
    # after it, so whatever of it becomes garbage later is collected as before.
    gc.freeze()
    try:
        t0 = time.perf_counter()
        # in-process runs are deterministic (re-runnable), so their logs are compressed
        with _writer(cfg, out, compressed=True, keep=METRIC_TOPICS) as log:

            def sink(key: str, msg: Message, t_ns: int) -> None:
                if TOPICS[key].logged:
                    log.write(key, msg, t_ns)

            runner = InProcessRunner(cores, cfg.trial_id, BASE_DT_S, sink)
            res = runner.run(cfg.max_time_s, progress)
        wall = time.perf_counter() - t0
        result = _finish(out, cfg, wall, res.t_end_s, res.stopped_by, log.kept)
    finally:
        gc.unfreeze()
    result.cores = cores
    return result


def _wait_alive(bus: Bus, names: list[str], timeout_s: float, launcher: Launcher) -> None:
    present: set[str] = set()
    sub = bus.watch_alive(lambda n, up: present.add(n) if up else present.discard(n))
    deadline = time.monotonic() + timeout_s
    try:
        while not set(names) <= present:
            launcher.poll()
            crashed = [p.name for p in launcher.states() if p.state in ("crashed", "exited")]
            if crashed:
                raise RuntimeError(f"services exited at start: {crashed}; see {launcher.logs}")
            if time.monotonic() > deadline:
                raise TimeoutError(
                    f"services not up after {timeout_s}s: {sorted(set(names) - present)}"
                )
            time.sleep(0.05)
    finally:
        sub.undeclare()


def run_lockstep(
    cfg: TrialConfig,
    out: Path,
    progress: Callable[[float], None] | None = None,
    profile: str = "all-in-one",
    port: int | None = None,
) -> TrialResult:
    out.mkdir(parents=True, exist_ok=True)
    port = port or free_port()
    launcher = Launcher(load_profile(profile), PROCESSES, cfg, out, "lockstep", port)
    names = launcher.core_names
    launcher.start()
    try:
        with open_session(launcher.bus_args) as session:
            bus = Bus(session, "clock", cfg.trial_id)
            acks = bus.inbox(("sim/ack",))
            rec = bus.inbox(LOGGED)
            _wait_alive(bus, names, 60.0, launcher)
            t0 = time.perf_counter()
            expected: dict[str, int] = {}
            n_max = round(cfg.max_time_s / BASE_DT_S)
            stopped = "max_time"
            k = 0
            with _writer(cfg, out) as log:

                def record() -> bool:
                    end = False
                    for r in rec.poll():
                        log.write(r.key, r.msg, round(r.msg.header.t_sim_s * 1e9))
                        if isinstance(r.msg, VehicleEvent) and r.msg.kind in END_EVENTS:
                            end = True
                    return end

                def complete() -> bool:
                    have = {f"{s}/{kk}": v for (kk, s), v in rec.seqs.last.items()}
                    return all(
                        have.get(key, 0) >= v
                        for key, v in expected.items()
                        if key.split("/", 1)[1] in LOGGED
                    )

                end = False
                while k <= n_max:
                    t = k * BASE_DT_S
                    bus.publish(
                        "sim/clock",
                        ClockTick(header=unstamped(), step=k, t_sim_s=t, expected=dict(expected)),
                        t,
                    )
                    waiting = set(names)
                    deadline = time.monotonic() + 30.0
                    while waiting:
                        for r in acks.poll():
                            a: StepAck = r.msg  # type: ignore[assignment]
                            if a.step == k:
                                waiting.discard(a.service)
                                expected.update(a.published)
                        if waiting:
                            if time.monotonic() > deadline:
                                raise TimeoutError(f"no ack for step {k} from {sorted(waiting)}")
                            acks.arrived.wait(0.005)
                    # every logged message of this tick must be recorded before deciding to stop
                    # (subscriptions are not ordered with respect to each other)
                    end = record() or end
                    wait_until = time.monotonic() + 5.0
                    while not complete() and time.monotonic() < wait_until:
                        rec.arrived.wait(0.002)
                        end = record() or end
                    k += 1
                    if progress is not None and k % 100 == 0:
                        progress(k * BASE_DT_S)
                    if end:
                        stopped = "vehicle"
                        break
                # drain: wait for every logged message the acks announced
                deadline = time.monotonic() + 5.0
                while time.monotonic() < deadline and not complete():
                    record()
                    time.sleep(0.01)
                bus.publish(
                    "sim/clock",
                    ClockTick(
                        header=unstamped(), step=k, t_sim_s=k * BASE_DT_S, expected={}, stop=True
                    ),
                    k * BASE_DT_S,
                )
                time.sleep(0.2)
            wall = time.perf_counter() - t0
            bus.close()
    finally:
        launcher.stop()
    return _finish(out, cfg, wall, (k - 1) * BASE_DT_S, stopped)


def run_realtime(
    cfg: TrialConfig,
    out: Path,
    progress: Callable[[float], None] | None = None,
    profile: str = "all-in-one",
    port: int | None = None,
    start_delay_s: float = 1.0,
    on_tick: Callable[[Launcher | None, float], None] | None = None,
    process_args: dict[str, list[str]] | None = None,
    host: str | None = None,
    pki: Path | None = None,
) -> TrialResult:
    """Real-time trial: a supervisor (this process) starts the router and every process the
    trial needs (the recorder writing DIR/trial.mcap and DIR/metrics.json among them), and the
    real-time executor runs one attempt over the bus, as it runs every attempt of a session.
    `host`: run only that profile host's share (the router too only if it sits there).
    `pki`: a lab PKI folder (`masc certs`): mutual TLS and the router's access control.
    `on_tick(launcher, t_sim)` lets tests inject faults (kill a service)."""
    from masc.lab.realtime import RealtimeExecutor

    out.mkdir(parents=True, exist_ok=True)
    port = port or free_port()
    cfg = cfg.model_copy(update={"mode": "realtime", "t0_mono_ns": 0})
    args = {"recorder": ["--data", str(out)], **(process_args or {})}
    prof = load_profile(profile)
    launcher = Launcher(prof, PROCESSES, cfg, out, "realtime", port, args, host=host, pki=pki)
    launcher.start()
    restore = signals_interrupt()
    try:
        with open_session(launcher.bus_args) as session:
            bus = Bus(session, "runner", cfg.trial_id)
            ex = RealtimeExecutor(
                bus,
                prof,
                PROCESSES,
                out,
                start_on="auto",
                start_delay_s=start_delay_s,
                ready_timeout_s=120.0,
                supervisor=launcher,
                on_tick=on_tick,
                progress=progress,
            )
            res = ex.run(cfg, stop_on_hit=False)
            bus.close()
    finally:
        # torque to zero (the services' shutdown), the log finished, the router's port free
        launcher.stop()
        restore()
    if res.ended_by == "not-ready":
        raise RuntimeError(f"{res.reason}; see {launcher.logs}")
    metrics = res.outcome.metrics
    if not metrics:
        metrics = compute_metrics(out / "trial.mcap")
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2, sort_keys=True))
    stopped = "vehicle" if res.ended_by in END_EVENTS else res.ended_by
    return TrialResult(out, metrics, res.wall_s, res.sim_s, stopped)


def signals_interrupt() -> Callable[[], None]:
    """SIGTERM and SIGHUP (a closed terminal) stop a supervising runner like Ctrl-C does: its
    `finally` stops every process it started. Returns the function that restores the handlers."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt(signal.Signals(signum).name)

    old = {s: signal.signal(s, interrupt) for s in (signal.SIGTERM, signal.SIGHUP)}

    def restore() -> None:
        for s, h in old.items():
            signal.signal(s, h)

    return restore


def run_trial(
    cfg: TrialConfig,
    out: Path,
    progress: Callable[[float], None] | None = None,
    profile: str = "all-in-one",
) -> TrialResult:
    """One trial in the configuration's run mode (`profile`: the deployment of a real-time or
    lockstep trial, e.g. lab-g29 for a person on the G29 with `driver=human`)."""
    if cfg.mode == "inprocess":
        return run_inprocess(cfg, out, progress)
    if cfg.mode == "lockstep":
        return run_lockstep(cfg, out, progress, profile=profile)
    return run_realtime(cfg, out, progress, profile=profile)


__all__ = ["TrialResult", "free_port", "run_inprocess", "run_lockstep", "run_realtime", "run_trial"]
