"""The surveillance screen fed over the bus: a process of its own (the secondary monitor may hang
off another host). It subscribes to `surveillance/set`, serves the page on loopback (or the
configured address), and publishes the keyboard answers on `surveillance/response`.

    python -m services.surveillance.bus_page [--trial-config FILE] --connect tcp/127.0.0.1:7447

Long-lived like every real-time process: each attempt's configuration (the seed of its image
sets) and epoch come with the runner's `trial/control` prepare and start.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

from masc.runtime.bus import Bus, BusArgs, add_bus_args, open_session
from masc.runtime.heartbeat import Beat
from masc.runtime.shell import joins
from schemas import SurveillanceResponse, SurveillanceSet, TrialConfig, TrialControl

from .page import create_app, make_server
from .params import resolve
from .sources import FeedSource, planner

SERVICE = "surveillance_page"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc-surveillance-page")
    ap.add_argument("--trial-config", default=None, help="a first trial's configuration")
    ap.add_argument("--host", default=None, help="page address (default: config page.host)")
    ap.add_argument("--port", type=int, default=None, help="page port (default: config page.port)")
    add_bus_args(ap)
    a = ap.parse_args(argv)
    cfg = (
        TrialConfig.model_validate_json(Path(a.trial_config).read_text())
        if a.trial_config
        else TrialConfig()
    )
    params = resolve(None)
    host = a.host or params.page.host
    port = a.port if a.port is not None else params.page.port
    bus_args = BusArgs.from_namespace(a)
    with open_session(bus_args) as session:
        bus = Bus(session, SERVICE, "", bus_args.namespace)
        lock = threading.Lock()
        t0 = {"ns": cfg.t0_mono_ns}

        def now() -> float:
            return max(0.0, (time.monotonic_ns() - t0["ns"]) / 1e9) if t0["ns"] else 0.0

        def publish(msg: SurveillanceResponse) -> None:
            with lock:  # answers come from the web server's threads
                bus.publish("surveillance/response", msg, now())

        feed = FeedSource(publish, planner(cfg, params))
        inbox = bus.inbox(("surveillance/set", "trial/control"), any_trial=True)
        stop = threading.Event()

        beat = Beat(bus, SERVICE)

        def pump() -> None:
            while not stop.is_set():
                with lock:
                    beat()
                for r in inbox.poll():
                    msg = r.msg
                    if isinstance(msg, SurveillanceSet):
                        if msg.header.trial_id == bus.trial_id:
                            feed.on_set(msg)
                    elif isinstance(msg, TrialControl):
                        trial = msg.header.trial_id
                        new = joins(msg, bus.trial_id)
                        if new is not None:
                            with lock:
                                bus.trial_id = trial
                                t0["ns"] = 0
                                feed.set_planner(planner(new, params))
                        if msg.command == "start" and trial == bus.trial_id:
                            t0["ns"] = msg.t0_mono_ns
                inbox.arrived.wait(0.02)

        th = threading.Thread(target=pump, daemon=True)
        th.start()
        bus.declare_alive()
        app = create_app(feed, params)
        server = make_server(app, host, port)
        print(f"surveillance page on http://{host}:{port}/", file=sys.stderr, flush=True)
        try:
            server.run()  # uvicorn handles SIGTERM/SIGINT: streams close, then it returns
        finally:
            stop.set()
            th.join(1.0)
            inbox.undeclare()
            bus.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
