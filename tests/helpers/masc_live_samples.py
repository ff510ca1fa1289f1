"""Stamped bus messages of the kinds the dashboard's live view reads, for its unit and bus tests,
and the experimenter service as a process of its own for the browser tests (the pages, the
stream, a service that can be stopped and started again on the same data)."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

from schemas import (
    ArbiterOutput,
    Header,
    ProcessInfo,
    ProcessStates,
    ServiceStatus,
    SpeedLimit,
    VehicleState,
    WheelState,
)
from schemas.system import InputStatus

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = "/usr/bin/chromium"
#: Debian's Chromium, headless, no network chatter (the pages need no GPU)
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
AXE = REPO / "services" / "experimenter_api" / "web" / "node_modules" / "axe-core" / "axe.min.js"


def hdr(seq: int, source: str, trial: str = "t1", t_s: float = 0.0, t_ns: int = 0) -> Header:
    return Header(t_mono_ns=t_ns, t_sim_s=t_s, seq=seq, valid=True, trial_id=trial, source=source)


def vehicle(
    seq: int, t_s: float, x: float, y: float = 0.0, trial: str = "t1", **kw
) -> VehicleState:
    st = VehicleState.neutral(x_m=x, y_m=y, u_mps=kw.pop("u", 12.5), s_m=x, **kw)
    st.header = hdr(seq, "vehicle", trial, t_s)
    return st


def arbiter(seq: int, t_s: float, beta: float = 0.7, flags: list[str] | None = None,
            trial: str = "t1", **kw) -> ArbiterOutput:  # fmt: skip
    base = dict(consolidation="adaptive", beta=beta, tau_a_nm=0.4, tau_h_nm=0.1, tau_hat=0.05,
                tau_ff_nm=0.28, delta_a_rad=0.0, delta_c_rad=0.0, w=50.0, e=0.8,
                workload_ok=True, plan_ok=True, wheel_ok=True, flags=flags or [])  # fmt: skip
    base.update(kw)
    return ArbiterOutput(header=hdr(seq, "arbiter", trial, t_s), **base)


def speed_limit(seq: int, t_s: float, v: float = 15.0, trial: str = "t1") -> SpeedLimit:
    return SpeedLimit(header=hdr(seq, "autonomy", trial, t_s), mode="adaptive", speed_max_mps=v,
                      w=50.0, tau_h_nm=0.1, gamma_hat=0.5, fallback=False)  # fmt: skip


def wheel(seq: int, t_s: float, trial: str = "t1") -> WheelState:
    ws = WheelState.neutral()
    ws.header = hdr(seq, "wheel_gateway", trial, t_s)
    return ws


def status(process: str, state: str = "running", stale: tuple[str, ...] = (),
           trial: str = "t1", seq: int = 1) -> ServiceStatus:  # fmt: skip
    inputs = {k: InputStatus(alive=k not in stale, rate_ok=True, valid=True, rate_hz=100.0,
                             age_s=0.01) for k in ("wheel/state", *stale)}  # fmt: skip
    return ServiceStatus(header=hdr(seq, process, trial), service=process, process=process,
                         state=state, period_s=0.01, loops=10, lag_p50_ms=0.1, lag_p99_ms=0.5,
                         lag_max_ms=1.0, overruns=0, rejected={}, seq_gaps={},
                         inputs=inputs)  # type: ignore[arg-type]  # fmt: skip


def processes(**states: str) -> ProcessStates:
    return ProcessStates(
        header=hdr(1, "launcher", ""),
        profile="all-in-one",
        processes=[ProcessInfo(name=n, pid=1, state=s, restarts=1 if s == "restarting" else 0,
                               exit_code=None) for n, s in states.items()],  # type: ignore[arg-type]
    )  # fmt: skip


# -- the service as a process ---------------------------------------------------------------------


def wait_http(url: str, timeout_s: float = 60.0, proc: subprocess.Popen | None = None) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"the service exited ({proc.returncode})")
        try:
            urllib.request.urlopen(url, timeout=1.0).read()
            return
        except OSError:
            time.sleep(0.2)
    raise RuntimeError(f"{url} did not answer")


class Service:
    """`python -m services.experimenter_api.main` on a port, stoppable and startable again on the
    same data (its token file stays)."""

    def __init__(self, data: Path, port: int, *extra: str, env: dict[str, str] | None = None):
        self.data, self.port, self.extra = data, port, list(extra)
        self.env = {**os.environ, **(env or {}), "PYTHONUNBUFFERED": "1"}
        self.proc: subprocess.Popen | None = None
        self.url = f"http://127.0.0.1:{port}"

    def start(self, timeout_s: float = 90.0) -> None:
        argv = [sys.executable, "-m", "services.experimenter_api.main", "--data", str(self.data),
                "--port", str(self.port), *self.extra]  # fmt: skip
        self.data.mkdir(parents=True, exist_ok=True)
        log = (self.data / "service-test.log").open("ab")
        self.proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=self.env,
                                     cwd=REPO)  # fmt: skip
        log.close()
        wait_http(self.url + "/api/health", timeout_s, self.proc)

    @property
    def token(self) -> str:
        return (self.data / "experimenter.token").read_text().strip()

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(40)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        self.proc = None


@contextlib.contextmanager
def service(data: Path, port: int, *extra: str, env: dict[str, str] | None = None,
            timeout_s: float = 90.0) -> Iterator[Service]:  # fmt: skip
    s = Service(data, port, *extra, env=env)
    s.start(timeout_s)
    try:
        yield s
    finally:
        s.stop()
