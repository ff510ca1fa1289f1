"""Benchmarks: commands that print figures (never timed assertions in tests).

masc bench plant     plant speed vs real time (1 kHz internal step, one core)
masc bench trial     one in-process trial, speed vs real time
masc bench bus       client -> router -> client round trip at 100 Hz, p50/p99/max
masc bench arbiter   arbiter loop period jitter at 100 Hz, as a real process shell on the bus
masc bench beta      beta's torque input raw vs low-passed: step response, chatter above 2 Hz
masc bench nmpc      NMPC solve times (--backend ipopt|acados, --solves N)
masc bench workload  workload estimator update latency at 10 Hz
masc bench next-trial  from the experimenter's click to the next attempt's first vehicle state
masc bench estop     emergency stop -> wheel torque at exactly zero
masc bench faults    hung / killed service found and back; supervisor killed: torque zero, no orphan
masc bench display   driver display: vehicle state -> drawn frame latency, achieved refresh rates
masc bench all       plant, trial, bus, arbiter
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np


def _router(port: int) -> subprocess.Popen:
    p = subprocess.Popen(
        [sys.executable, "-m", "masc.runtime.router", "--listen", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    assert p.stdout is not None
    p.stdout.readline()  # "router listening on ..."
    return p


def bench_trial(track: str = "1", seconds: float = 60.0) -> dict:
    from masc.lab.trial import run_inprocess
    from schemas import TrialConfig

    cfg = TrialConfig(
        trial_id="bench",
        track=track,
        driver="preview",
        autonomy="geometric",
        speed="low",
        obstacles=True,
        max_time_s=seconds,
    )
    with tempfile.TemporaryDirectory() as d:
        res = run_inprocess(cfg, Path(d))
    return {
        "trial_sim_s": round(res.sim_s, 2),
        "trial_wall_s": round(res.wall_s, 3),
        "trial_realtime_factor": round(res.realtime_factor, 1),
    }


def bench_bus(n: int = 1000, rate_hz: float = 100.0) -> dict:
    from masc.runtime.bus import BusArgs, free_port, open_session

    port = free_port()
    router = _router(port)
    try:
        args = BusArgs(mode="client", connect=[f"tcp/127.0.0.1:{port}"])
        with open_session(args) as a, open_session(args) as b:
            got = threading.Event()
            # echo service on b: ping -> pong
            pong = b.declare_publisher("bench/pong")
            b.declare_subscriber("bench/ping", lambda s: pong.put(s.payload.to_bytes()))
            a.declare_subscriber("bench/pong", lambda s: got.set())
            ping = a.declare_publisher("bench/ping")
            time.sleep(0.5)
            rtts = []
            period = 1.0 / rate_hz
            payload = b"x" * 400  # about the size of a VehicleState message
            for _ in range(n):
                got.clear()
                t = time.perf_counter_ns()
                ping.put(payload)
                if got.wait(1.0):
                    rtts.append((time.perf_counter_ns() - t) / 1e6)
                time.sleep(max(0.0, period - (time.perf_counter_ns() - t) / 1e9))
    finally:
        router.terminate()
        router.wait(5)
    r = np.asarray(rtts)
    return {
        "bus_rtt_p50_ms": round(float(np.percentile(r, 50)), 3),
        "bus_rtt_p99_ms": round(float(np.percentile(r, 99)), 3),
        "bus_rtt_max_ms": round(float(r.max()), 3),
        "bus_rtt_lost": n - len(r),
    }


def bench_arbiter(seconds: float = 10.0) -> dict:
    """The arbiter core in its real-time shell at 100 Hz on a real router, fed by a wheel and a
    plan publisher; figures: loop period jitter |period - 10 ms| p50/p99 and wake-up lag."""
    from masc.runtime.bus import Bus, BusArgs, free_port, open_session
    from masc.runtime.shell import StopFlag, run_realtime
    from schemas import AutonomyPlan, TrialConfig, WheelState, unstamped
    from services.arbiter.core import ArbiterCore

    port = free_port()
    router = _router(port)
    cfg = TrialConfig(trial_id="bench", consolidation="adaptive")
    try:
        args = BusArgs(mode="client", connect=[f"tcp/127.0.0.1:{port}"])
        with open_session(args) as s_arb, open_session(args) as s_feed:
            t0 = time.monotonic_ns()
            stop = StopFlag()
            wheel_bus = Bus(s_feed, "wheel_gateway", "bench")
            plan_bus = Bus(s_feed, "autonomy", "bench")

            def feed() -> None:
                k = 0
                while not stop.set:
                    t = (time.monotonic_ns() - t0) / 1e9
                    wheel_bus.publish(
                        "wheel/state",
                        WheelState.neutral(
                            angle_rad=0.01 * np.sin(t),
                            tau_h_nm=0.3 * np.sin(2 * t),
                            backend="bench",
                        ),
                        t,
                    )
                    if k % 10 == 0:
                        plan_bus.publish(
                            "autonomy/plan",
                            AutonomyPlan(
                                header=unstamped(),
                                t0_s=t,
                                dt_s=0.05,
                                delta_a_rad=[0.02] * 80,
                                speed_mps=[12.5] * 80,
                                status="ok",
                                solver="bench",
                                solve_time_ms=0.0,
                                iterations=0,
                                cost=0.0,
                            ),
                            t,
                        )
                    k += 1
                    time.sleep(0.01)

            th = threading.Thread(target=feed, daemon=True)
            th.start()
            res = run_realtime(
                ArbiterCore(cfg), Bus(s_arb, "arbiter", "bench"), t0, stop, max_time_s=seconds
            )
            stop.event.set()
            th.join(2)
    finally:
        router.terminate()
        router.wait(5)
    return {
        "arbiter_period_jitter_p99_ms": round(res.lag["jitter_p99_ms"], 3),
        "arbiter_wake_lag_p50_ms": round(res.lag["lag_p50_ms"], 3),
        "arbiter_wake_lag_p99_ms": round(res.lag["lag_p99_ms"], 3),
        "arbiter_loops": int(res.loops),
    }


def bench_next_trial(attempts: int = 5, seconds: float = 4.0) -> dict:
    """Back-to-back attempts on a running all-in-one deployment (long-lived services, the
    recorder), as a session runs them: per attempt, from the runner's prepare (the
    experimenter's click) to every core ready, to the trial epoch, to the first vehicle state in
    the log, and from the end of one attempt to the recorder's report."""
    from masc.lab.processes import PROCESSES
    from masc.lab.realtime import RealtimeExecutor
    from masc.runtime.bus import Bus, free_port, open_session
    from masc.runtime.launcher import Launcher, load_profile
    from masc.runtime.mcaplog import read_log
    from schemas import AttemptInfo, TrialConfig

    prof = load_profile("all-in-one")
    with tempfile.TemporaryDirectory() as d:
        out = Path(d)
        launcher = Launcher(prof, PROCESSES, None, out, "realtime", free_port(),
                            {"recorder": ["--data", str(out)]})  # fmt: skip
        launcher.start()
        ready, first_state, report = [], [], []
        try:
            with open_session(launcher.bus_args) as session:
                bus = Bus(session, "runner", "")
                ex = RealtimeExecutor(bus, prof, PROCESSES, out, supervisor=launcher,
                                      ready_timeout_s=120.0)  # fmt: skip
                for k in range(attempts + 1):  # the first one waits for the processes to start
                    cfg = TrialConfig(trial_id=f"bench-{k}", driver="preview",
                                      autonomy="geometric", max_time_s=seconds)  # fmt: skip
                    res = ex.run(cfg, AttemptInfo(log_dir=f"bench-{k}"))
                    if k == 0:
                        continue
                    tm = res.times
                    t_log = next(
                        t for key, _m, t in read_log(out / f"bench-{k}" / "trial.mcap",
                                                     ["vehicle/state"])
                    )  # fmt: skip
                    ready.append(tm["ready"] - tm["prepare"])
                    first_state.append(tm["start"] + t_log / 1e9 - tm["prepare"])
                    report.append(tm["report"] - tm["end"])
                bus.close()
        finally:
            launcher.stop()
    return {
        "next_trial_ready_s_median": round(float(np.median(ready)), 3),
        "next_trial_first_state_s_median": round(float(np.median(first_state)), 3),
        "next_trial_first_state_s_max": round(float(np.max(first_state)), 3),
        "attempt_end_to_report_s_median": round(float(np.median(report)), 3),
        "attempts": attempts,
    }


def bench_estop(repeats: int = 5) -> dict:
    """The emergency stop during running attempts on the all-in-one deployment: from its publish
    (as `masc estop` or the experimenter service sends it) to the first wheel state that shows
    the torque at exactly zero, against the watchdog budget (wheel/command's deadline)."""
    from masc.lab.estop import publish
    from masc.lab.processes import PROCESSES
    from masc.lab.realtime import AttemptControl, RealtimeExecutor
    from masc.runtime.bus import Bus, free_port, open_session
    from masc.runtime.launcher import Launcher, load_profile
    from schemas import TOPICS, AttemptInfo, TrialConfig, WheelState

    prof = load_profile("all-in-one")
    lat: list[float] = []
    with tempfile.TemporaryDirectory() as d:
        out = Path(d)
        launcher = Launcher(prof, PROCESSES, None, out, "realtime", free_port(),
                            {"recorder": ["--data", str(out)]})  # fmt: skip
        launcher.start()
        try:
            with open_session(launcher.bus_args) as session:
                ex = RealtimeExecutor(Bus(session, "runner", ""), prof, PROCESSES, out,
                                      supervisor=None, ready_timeout_s=120.0)  # fmt: skip
                stop_bus = Bus(session, "estop", "")
                wheel = stop_bus.inbox(("wheel/state",), any_trial=True)
                for k in range(repeats):
                    ctl = AttemptControl()
                    cfg = TrialConfig(trial_id=f"estop-{k}", driver="preview",
                                      autonomy="geometric", max_time_s=60.0)  # fmt: skip
                    th = threading.Thread(
                        target=ex.run, args=(cfg, AttemptInfo(log_dir=f"estop-{k}"), ctl)
                    )
                    th.start()
                    # wait until the motor is engaged and pushing
                    deadline = time.monotonic() + 120.0
                    pushing = False
                    while not pushing and time.monotonic() < deadline:
                        for r in wheel.poll():
                            m = r.msg
                            if isinstance(m, WheelState) and m.header.trial_id == cfg.trial_id:
                                pushing = m.engaged and abs(m.tau_ff_applied_nm) > 0.02
                        time.sleep(0.005)
                    time.sleep(2.0)
                    wheel.poll()
                    t_pub = time.monotonic_ns()
                    publish(stop_bus, True, "benchmark")
                    zero = None
                    while zero is None and time.monotonic_ns() - t_pub < 2e9:
                        for r in wheel.poll():
                            m = r.msg
                            if isinstance(m, WheelState) and m.estop and m.tau_ff_applied_nm == 0:
                                zero = r.t_recv_mono_ns
                                break
                        time.sleep(0.001)
                    if zero is not None:
                        lat.append((zero - t_pub) / 1e6)
                    publish(stop_bus, False)
                    ctl.request("stop", "benchmark")
                    th.join(60)
                stop_bus.close()
        finally:
            launcher.stop()
    budget = TOPICS["wheel/command"].deadline_s or 0.0
    return {
        "estop_to_zero_torque_ms_median": round(float(np.median(lat)), 2) if lat else None,
        "estop_to_zero_torque_ms_max": round(float(np.max(lat)), 2) if lat else None,
        "estop_watchdog_budget_ms": round(budget * 1000.0, 1),
        "estop_stops_measured": len(lat),
    }


def run_bench(name: str, a) -> dict:
    if name == "plant":
        from services.vehicle.bench import bench_plant

        return bench_plant()
    if name == "trial":
        return bench_trial()
    if name == "bus":
        return bench_bus()
    if name == "arbiter":
        return bench_arbiter()
    if name == "beta":
        from masc.lab.beta_bench import bench_beta

        return bench_beta()
    if name == "nmpc":
        from services.autonomy.nmpc_bench import bench_nmpc

        return bench_nmpc(backend=a.backend, solves=a.solves)
    if name == "workload":
        from masc.lab.workload_cli import bench

        return bench()
    if name == "next-trial":
        return bench_next_trial()
    if name == "estop":
        return bench_estop()
    if name == "faults":
        from masc.lab.fault_bench import bench_faults

        return bench_faults()
    if name == "display":
        from services.display.bench import bench_display

        return bench_display()
    if name == "all":
        out: dict = {}
        for n in ("plant", "trial", "bus", "arbiter"):
            out.update(run_bench(n, a))
        return out
    raise SystemExit(f"unknown benchmark {name!r}; see `masc bench --help`")
