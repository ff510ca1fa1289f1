"""The experimenter service's app factory, its bus runtime and `masc serve`.

    masc serve [--data DIR] [--host 127.0.0.1] [--port 8000] [--profile all-in-one]
               [--router-port N] [--connect ENDPOINT] [--no-supervise]

The lifespan owns the service's one Zenoh session and, when this host runs the profile's
processes, their supervisor: a process of its own (`masc up`), never a thread of the web
service, so the torque path does not hang on the web server's fate.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import AsyncIterator, Callable
from contextlib import asynccontextmanager
from pathlib import Path
from typing import Any

from fastapi import FastAPI
from fastapi.middleware.cors import CORSMiddleware

from .errors import install
from .pairing import Pairing
from .sessions import SessionManager
from .settings import Settings
from .store import IdentityStore, Store


class Runtime:
    """The service's side of the bus: one session, the supervisor of the deployment, the
    real-time executor that runs a session's attempts."""

    def __init__(self, settings: Settings) -> None:
        from masc.runtime.launcher import with_port
        from masc.runtime.processes import load_profile

        self.settings = settings
        self.profile = load_profile(settings.profile) if settings.profile else None
        listen = self.profile.router.listen if self.profile and self.profile.router else []
        self.endpoints = settings.connect or [with_port(e, settings.router_port) for e in listen]
        self.supervisor: subprocess.Popen[bytes] | None = None
        self.session: Any = None
        self.bus: Any = None
        self.estop_active = False
        self.estop_reason = ""
        self._estop_bus: Any = None
        self._estop_thread: Any = None
        #: the pages' live view of the bus (hub.py), on this one session
        self.hub: Any = None

    def start(self) -> None:
        from masc.runtime.bus import Bus, BusArgs, open_session

        s = self.settings
        if s.supervise and self.profile is not None:
            work = s.data / "supervisor"
            work.mkdir(parents=True, exist_ok=True)
            argv = [sys.executable, "-m", "masc.lab.cli", "up", "--profile", self.profile.name,
                    "--workdir", str(work), "--data", str(s.data)]  # fmt: skip
            if s.router_port is not None:
                argv += ["--port", str(s.router_port)]
            from masc.runtime.launcher import die_with_parent

            log = (work / "supervisor.log").open("ab")
            # started from the lifespan (the server's main thread): if the service dies the
            # supervisor gets SIGTERM and stops the deployment (torque to zero, logs finished)
            self.supervisor = subprocess.Popen(
                argv, stdout=log, stderr=subprocess.STDOUT, preexec_fn=die_with_parent()
            )
            log.close()
        if self.endpoints:
            self.session = open_session(BusArgs(mode="client", connect=self.endpoints))
            self.bus = Bus(self.session, "experimenter_api", "")
        self.live()

    def live(self) -> Any:
        """The live hub of the pages: the dashboard's topics subscribed once on this session
        (health only without a bus)."""
        if self.hub is None:
            from .hub import LiveHub

            self.hub = LiveHub(self.session, self.bus_state, lambda: self.estop_active)
            self.hub.start()
        return self.hub

    def close_live(self) -> None:
        if self.hub is not None:
            self.hub.close()
            self.hub = None

    def executor(self) -> Any:
        from masc.lab.processes import PROCESSES
        from masc.lab.realtime import RealtimeExecutor

        if self.bus is None or self.profile is None:
            raise RuntimeError("no deployment: started without a profile or router")
        return RealtimeExecutor(
            self.bus, self.profile, PROCESSES, self.settings.data, ready_timeout_s=60.0
        )

    def measure_wheel(
        self, seconds: float = 4.0, progress: Callable[[dict[str, Any]], None] | None = None
    ) -> tuple[dict[str, Any], bool]:
        """The wheel set-up check from the wheel gateway's readings between trials, hands off the
        wheel: the torque sensor's zero offset (mean) and drift (mean of the second half of the
        window minus the first: a sensor that holds still changes by less than 0.02 Nm), the
        wheel centred (within 2 deg), the configured range and autocentre off
        (config/steering.yaml, config/wheel_gateway.yaml). `progress` hears the elapsed time
        and the readings so far, about 4 times a second."""
        import numpy as np

        from masc.runtime.config import raw_config
        from schemas import WheelState

        if self.bus is None:
            raise RuntimeError("no bus: the service runs without a deployment")
        inbox = self.bus.inbox(("wheel/state",), any_trial=True)
        t0 = time.monotonic()
        next_report = t0
        got: list[tuple[float, WheelState]] = []
        while (now := time.monotonic()) < t0 + seconds:
            got += [(r.t_recv_mono_ns / 1e9, r.msg) for r in inbox.poll()]  # type: ignore[misc]
            if progress is not None and now >= next_report:
                next_report = now + 0.25
                progress({"elapsed_s": round(now - t0, 1), "seconds": seconds,
                          "readings": len(got)})  # fmt: skip
            time.sleep(0.02)
        inbox.undeclare()
        if len(got) < 10:
            return {"error": f"{len(got)} wheel readings in {seconds:g} s: is the wheel up?"}, False
        t = np.array([a for a, _ in got]) - got[0][0]
        tau = np.array([m.tau_h_nm for _, m in got])
        ang = np.degrees(np.array([m.angle_rad for _, m in got]))
        half = t > t[-1] / 2
        drift = float(np.mean(tau[half]) - np.mean(tau[~half])) if half.any() else 0.0
        g29 = raw_config("wheel_gateway").get("g29", {})
        res: dict[str, Any] = {
            "readings": len(got),
            "zero_offset_nm": float(np.mean(tau)),
            "drift_nm": drift,
            "angle_deg": float(np.mean(ang)),
            # the operating window (+-90 deg: participants must not cross hands, spec section 1)
            "range_deg": float(raw_config("steering")["wheel_range_deg"]),
            "g29_window_deg": float(g29.get("operating_half_range_deg", 0.0)),
            # the gateway writes FF_AUTOCENTER 0 when it opens the G29 (backends.G29Backend)
            "autocentre_off": True,
            "backend": got[-1][1].backend,
        }
        ok = (
            abs(res["zero_offset_nm"]) < 0.05
            and abs(drift) < 0.02
            and abs(res["angle_deg"]) < 2.0
            and res["range_deg"] == 90.0
            and res["g29_window_deg"] == 90.0
        )
        return res, ok

    def measure_pupil(
        self, recordings: int, seconds: float, progress: Callable[[dict[str, Any]], None]
    ) -> tuple[dict[str, Any], bool]:
        """The pupil baseline step from the eye-tracker host's `eyes/gaze` (masc.lab.pupil):
        `recordings` of `seconds` each, the participant looking at the road."""
        from masc.lab.pupil import record_from_bus, summarise
        from schemas import TOPICS

        if self.bus is None:
            raise RuntimeError("no bus: the service runs without a deployment")

        def report(i: int, elapsed_s: float, samples: int) -> None:
            progress({"recording": i, "of": recordings, "elapsed_s": round(elapsed_s, 1),
                      "seconds": seconds, "samples": samples})  # fmt: skip

        recs = record_from_bus(self.bus, recordings, seconds, report)
        return summarise(recs, seconds, 1.0 / TOPICS["eyes/gaze"].period_s)

    def estop(self, active: bool, reason: str = "") -> None:
        """The emergency stop on the bus, at once and then at 1 Hz while active (a process that
        starts later learns it); released only explicitly. Independent of the session engine."""
        import threading

        from masc.lab.estop import publish

        if self.session is None:
            raise RuntimeError("no bus: the service runs without a deployment")
        from masc.runtime.bus import Bus

        if self._estop_bus is None:
            self._estop_bus = Bus(self.session, "experimenter_api", "")
        self.estop_active = active
        self.estop_reason = reason
        publish(self._estop_bus, active, reason)
        if active and (self._estop_thread is None or not self._estop_thread.is_alive()):

            def repeat() -> None:
                while self.estop_active and self.session is not None:
                    time.sleep(1.0)
                    if self.estop_active:
                        publish(self._estop_bus, True, self.estop_reason)

            self._estop_thread = threading.Thread(target=repeat, daemon=True, name="estop")
            self._estop_thread.start()

    def resume(self, trial_id: str) -> None:
        """The experimenter lets the torque path of the attempt under way engage again."""
        from masc.runtime.bus import Bus
        from schemas import TrialControl, unstamped

        if self.session is None:
            raise RuntimeError("no bus: the service runs without a deployment")
        bus = Bus(self.session, "experimenter_api", trial_id)
        bus.publish("trial/control", TrialControl(header=unstamped(), command="resume"), 0.0)
        bus.close()

    def bus_state(self) -> str:
        if self.session is None:
            return "none"
        try:
            return "ok" if list(self.session.info.routers_zid()) else "unreachable"
        except Exception:
            return "unreachable"

    def close(self) -> None:
        self.close_live()
        if self.session is not None:
            with contextlib.suppress(Exception):
                self.bus.close()
                self.session.close()
        if self.supervisor is not None and self.supervisor.poll() is None:
            self.supervisor.send_signal(signal.SIGTERM)
            try:
                self.supervisor.wait(15)
            except subprocess.TimeoutExpired:
                self.supervisor.kill()


def create_app(settings: Settings, runtime: Runtime | None = None) -> FastAPI:
    """The app; `runtime` None makes one from the settings at start-up (tests pass their own,
    or a Runtime without a profile for an app with no deployment)."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        # the long-lived resources: the store, the identity store, the sessions in memory, the
        # one Zenoh session and the deployment's supervisor
        rt = runtime if runtime is not None else Runtime(settings)
        if runtime is None:
            rt.start()
        app.state.runtime = rt
        app.state.hub = rt.live()
        app.state.pairing = Pairing()
        app.state.store = Store(settings.data)
        app.state.identity = IdentityStore(settings.data)
        app.state.sessions = SessionManager(
            app.state.store, settings.data, rt.executor if rt.profile is not None else None
        )
        try:
            yield
        finally:
            if runtime is None:
                rt.close()
            else:
                rt.close_live()
            app.state.store.close()
            app.state.identity.close()

    app = FastAPI(
        title="MASC experimenter service",
        description="Studies, participants, sessions, trials, surveys and exports.",
        version="1",
        lifespan=lifespan,
    )
    app.state.settings = settings
    app.state.token = settings.experimenter_token()
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "POST", "PUT"],
            allow_headers=["Authorization", "Content-Type"],
        )
    install(app)
    from .routers import exports, live, pages, participants, sessions, studies, surveys, trials

    for r in (studies, participants, sessions, trials, surveys, exports, live, pages):
        app.include_router(r.router)
    pages.mount(app)
    return app


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc serve", description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="runs/lab", help="store and logs (default runs/lab)")
    ap.add_argument("--host", default="127.0.0.1")
    ap.add_argument("--port", type=int, default=8000)
    ap.add_argument("--profile", default="all-in-one", help="deployment profile ('' for none)")
    ap.add_argument("--router-port", type=int, default=None)
    ap.add_argument("--connect", action="append", default=[], help="the lab router's endpoint")
    ap.add_argument("--no-supervise", dest="supervise", action="store_false",
                    help="another host runs the profile's processes")  # fmt: skip
    a = ap.parse_args(argv)
    import uvicorn

    settings = Settings(
        data=Path(a.data),
        host=a.host,
        port=a.port,
        profile=a.profile or None,
        router_port=a.router_port,
        connect=a.connect,
        supervise=a.supervise,
    )
    app = create_app(settings)
    print(f"experimenter service on http://{a.host}:{a.port}/  (data {settings.data})", flush=True)
    print(f"experimenter token in {settings.data / 'experimenter.token'}", flush=True)
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    uvicorn.run(app, host=a.host, port=a.port, log_level="info")
    time.sleep(0.1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
