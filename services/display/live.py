"""The driver display as a process on the bus (the process table's `display`):

    python -m services.display [--trial-config FILE] [bus flags] [--host H] [--port P]
                               [--theme road|offroad] [--no-steering]

Long-lived like every real-time process: each attempt's configuration (its track, refresh rate,
whether a person steers) comes with the runner's `trial/control` prepare; the pages then load the
new attempt's view.

It subscribes to the vehicle state and events (and the surveillance set, for the combined page),
turns the states into frames at the trial's refresh rate, streams them to the pages, publishes
`display/status` once a second and, in a trial a person drives, the pages' steering torque on
`driver/torque` at the topic's rate (100 Hz; zero when no page holds fresh input).

A busy port is reported and the process keeps its bus side (status, zero torque): a view that
cannot be served must not take the trial down.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

from masc.runtime.bus import Bus, BusArgs, add_bus_args, open_session
from masc.runtime.heartbeat import Beat
from masc.runtime.shell import StopFlag, joins
from schemas import (
    TOPICS,
    Message,
    SurveillanceResponse,
    SurveillanceSet,
    TrialConfig,
    TrialControl,
    VehicleEvent,
    VehicleState,
)
from world.track import load_track

from . import params as display_params
from . import surveillance_page, url
from .core import DisplayCore, steering_allowed
from .server import Engine, bind, create_app, make_server

SERVICE = "display"
TORQUE_PERIOD_S = TOPICS["driver/torque"].period_s


def add_view_args(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--host", default=None, help="page address (default: config server.host)")
    ap.add_argument("--port", type=int, default=None, help="page port (default: server.port)")
    ap.add_argument("--theme", choices=["road", "offroad"], default=None)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc-display", description=__doc__)
    ap.add_argument("--trial-config", default=None, help="a first trial's configuration")
    ap.add_argument("--no-steering", action="store_true", help="never publish driver/torque")
    add_view_args(ap)
    add_bus_args(ap)
    a = ap.parse_args(argv)
    cfg = (
        TrialConfig.model_validate_json(Path(a.trial_config).read_text())
        if a.trial_config
        else TrialConfig()
    )
    p = display_params.load()
    host = a.host or p.server.host
    port = a.port if a.port is not None else p.server.port
    track = load_track(cfg.track, cfg.obstacles, cfg.obstacle_count)
    steering = steering_allowed(cfg, p) and not a.no_steering
    surv_url, surv_keys = surveillance_page()
    core = DisplayCore(
        cfg,
        p,
        track,
        mode="live",
        steering=steering,
        theme=a.theme,
        surveillance_url=surv_url,
        surveillance_keys=surv_keys,
    )
    stop = threading.Event()
    bus_args = BusArgs.from_namespace(a)
    with open_session(bus_args) as session:
        bus = Bus(session, SERVICE, cfg.trial_id if a.trial_config else "", bus_args.namespace)
        pub_lock = threading.Lock()
        t0 = {"ns": cfg.t0_mono_ns}
        last_sim = {"t": 0.0}

        def trial_time() -> float:
            """Trial time of what this process publishes: the shared epoch once known (real
            time), else the last vehicle state's time (lockstep)."""
            if t0["ns"]:
                return max(0.0, (time.monotonic_ns() - t0["ns"]) / 1e9)
            return last_sim["t"]

        def publish(key: str, msg: Message) -> None:
            with pub_lock:  # the pump thread and the web server's thread both publish
                bus.publish(key, msg, trial_time())

        def on_answer(resp: SurveillanceResponse) -> None:
            publish("surveillance/response", resp)

        engine = Engine(core, answer=on_answer)
        for key in ("display/status", "surveillance/response", "driver/torque"):
            bus.publisher(key)
        inbox = bus.inbox(("vehicle/state", "vehicle/event", "surveillance/set"))
        control = bus.inbox(("trial/control",), any_trial=True)
        state = {"steering": steering}

        def on_control(msg: TrialControl) -> None:
            trial = msg.header.trial_id
            new = joins(msg, bus.trial_id, SERVICE)
            if new is not None:
                steer = steering_allowed(new, p) and not a.no_steering
                with engine.lock:
                    core.new_trial(
                        new, load_track(new.track, new.obstacles, new.obstacle_count), steer
                    )
                state["steering"] = steer
                bus.trial_id = trial
                t0["ns"] = 0
                engine.hub.broadcast({"type": "trial", "trial_id": trial})
            if msg.command == "start" and trial == bus.trial_id and msg.t0_mono_ns:
                t0["ns"] = msg.t0_mono_ns

        beat = Beat(bus, SERVICE)

        def pump() -> None:
            lock, hub = engine.lock, engine.hub
            next_tick = time.monotonic()
            next_status = time.monotonic() + p.status.period_s
            while not stop.is_set():
                now = time.monotonic()
                steering = state["steering"]
                until = min(next_status, next_tick) if steering else next_status
                inbox.arrived.wait(max(0.0, min(until - now, 0.02)))
                with pub_lock:
                    beat()
                for r in control.poll():
                    if isinstance(r.msg, TrialControl):
                        on_control(r.msg)
                for r in inbox.poll():
                    msg = r.msg
                    if isinstance(msg, VehicleState):
                        last_sim["t"] = msg.header.t_sim_s
                        with lock:
                            frame = core.on_state(msg, r.t_recv_mono_ns)
                        if frame is not None:
                            hub.broadcast(frame)
                    elif isinstance(msg, VehicleEvent):
                        with lock:
                            core.on_event(msg)
                    elif isinstance(msg, SurveillanceSet):
                        with lock:
                            core.on_surveillance_set(msg)
                now = time.monotonic()
                if steering and now >= next_tick:
                    with lock:
                        hands = core.torque(now)
                    if hands is not None:
                        publish("driver/torque", hands)
                    next_tick += TORQUE_PERIOD_S
                    if now - next_tick > 0.1:  # fell behind (a stall): resume the rate from now
                        next_tick = now + TORQUE_PERIOD_S
                if now >= next_status:
                    next_status = now + p.status.period_s
                    with lock:
                        status = core.status(len(hub.pages))
                    publish("display/status", status)

        th = threading.Thread(target=pump, name="display-pump", daemon=True)
        th.start()
        bus.declare_alive()
        try:
            serve(engine, host, port, stop)
        finally:
            stop.set()
            th.join(2.0)
            if state["steering"]:
                with engine.lock:
                    core.release_input()
                    hands = core.torque(time.monotonic())
                if hands is not None:
                    publish("driver/torque", hands)  # hands off
            inbox.undeclare()
            control.undeclare()
            bus.close()
    return 0


def serve(engine: Engine, host: str, port: int, stop: threading.Event) -> None:
    """Serve the pages until SIGTERM/SIGINT; with the port taken, wait for the signal alone."""
    try:
        sock = bind(host, port)
    except OSError as exc:
        print(
            f"display: cannot serve {url(host, port)} ({exc}); the bus side keeps running",
            file=sys.stderr,
            flush=True,
        )
        flag = StopFlag()
        flag.install()
        flag.event.wait()
        return
    server = make_server(create_app(engine))
    print(f"driver display on {url(host, port)}", file=sys.stderr, flush=True)
    server.run(sockets=[sock])  # uvicorn handles SIGTERM/SIGINT and returns


if __name__ == "__main__":
    raise SystemExit(main())
