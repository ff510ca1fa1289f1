"""Dashboard figures (`masc bench dashboard`, or `python -m services.experimenter_api.bench`):

the latency of the dashboard's live view, from a bus message (its publish time) to the page
having drawn the trace sample that shows it, in headless Chromium. A router, the experimenter
service (a process of its own, connected to the router, no deployment) and the dashboard signed
in run as in a lab; this process publishes what a trial does (vehicle state, arbiter output and
wheel state at 100 Hz, the speed limit at 10 Hz, the attempt's prepare) driving the centre line
of a track. The hub sends trace samples at 20 Hz; the page reports when it drew each one and
the service turns that into latencies (an upper bound: the report's own transfer counts).
Besides the latency: the messages published and the samples drawn per second, and the CPU the
service (its live hub, the page's stream and reports) takes, in % of one core. A benchmark prints
figures; it asserts nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from masc.runtime.bus import Bus, BusArgs, free_port, open_session
from schemas import (
    ArbiterOutput,
    SpeedLimit,
    TrialConfig,
    TrialControl,
    VehicleState,
    WheelState,
    unstamped,
)
from world.track import load_track

CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run"]  # fmt: skip
TRIAL = "bench-dashboard"
SPEED_MPS = 12.5


class TrialTraffic:
    """The bus traffic of a running attempt, at its rates."""

    def __init__(self, session: Any, track: str) -> None:
        self.buses = {n: Bus(session, n, TRIAL) for n in
                      ("vehicle", "arbiter", "wheel_gateway", "autonomy", "runner")}  # fmt: skip
        self.cfg = TrialConfig(trial_id=TRIAL, track=track, mode="realtime")
        self.track = load_track(track, True, 4)
        self.stop = threading.Event()
        self.published = 0

    def run(self) -> None:
        b = self.buses
        prep = TrialControl(header=unstamped(), command="prepare", config=self.cfg)
        t0 = time.monotonic()
        k = 0
        while not self.stop.is_set():
            k += 1
            t = k * 0.01
            if k % 100 == 1:
                b["runner"].publish("trial/control", prep, 0.0)
            s = (SPEED_MPS * t) % (self.track.length_m - 50.0)
            off = 0.5 * math.sin(0.5 * t)
            x, y = self.track.offset_point(s, off)
            b["vehicle"].publish("vehicle/state", VehicleState.neutral(
                x_m=x, y_m=y, yaw_rad=self.track.at(s)[2], u_mps=SPEED_MPS, s_m=s,
                lateral_error_m=off, distance_m=SPEED_MPS * t), t)  # fmt: skip
            b["arbiter"].publish("arbiter/output", ArbiterOutput(
                header=unstamped(), consolidation="adaptive", beta=0.6 + 0.2 * math.sin(t),
                tau_a_nm=0.5 * math.sin(0.7 * t), tau_h_nm=0.2 * math.cos(0.9 * t), tau_hat=0.1,
                tau_ff_nm=0.3, delta_a_rad=0.0, delta_c_rad=0.0, w=50 + 20 * math.sin(0.2 * t),
                e=0.8, workload_ok=True, plan_ok=True, wheel_ok=True, flags=[]), t)  # fmt: skip
            b["wheel_gateway"].publish("wheel/state", WheelState.neutral(), t)
            if k % 10 == 0:
                b["autonomy"].publish("autonomy/speed_limit", SpeedLimit(
                    header=unstamped(), mode="adaptive", speed_max_mps=15.0, w=50.0,
                    tau_h_nm=0.0, gamma_hat=0.5, fallback=False), t)  # fmt: skip
            self.published += 4 if k % 10 == 0 else 3
            delay = t0 + t + 0.01 - time.monotonic()
            if delay > 0:
                time.sleep(delay)

    def close(self) -> None:
        for bus in self.buses.values():
            bus.close()


def cpu_s(pid: int) -> float | None:
    """User and system CPU seconds of a process so far (Linux /proc), None elsewhere."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _get(url: str, token: str) -> Any:
    import httpx

    r = httpx.get(url, headers={"Authorization": f"Bearer {token}"}, timeout=10)
    r.raise_for_status()
    return r.json()


def _measure(url: str, token: str, traffic: TrialTraffic, pid: int, seconds: float,
             warmup_s: float, chromium: str, width: int,
             height: int) -> dict[str, Any]:  # fmt: skip
    """The dashboard signed in, watching the trial's traffic: its figures over `seconds`."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=CHROMIUM_FLAGS)
        try:
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(url + "/dashboard")
            page.fill("#token", token)
            page.click("#login")
            page.wait_for_function("document.body.dataset.stream === 'open'", timeout=30_000)
            time.sleep(warmup_s)
            drawn0 = page.evaluate("window.mascDashboard.drawn")
            n0 = _get(url + "/api/live/stats", token)["drawn"]
            pub0, cpu0, w0 = traffic.published, cpu_s(pid), time.monotonic()
            time.sleep(seconds)
            drawn1 = page.evaluate("window.mascDashboard.drawn")
            pub1, cpu1, w1 = traffic.published, cpu_s(pid), time.monotonic()
            time.sleep(1.5)  # the page's last report
            n = _get(url + "/api/live/stats", token)["drawn"] - n0
            stats = _get(url + f"/api/live/stats?last={max(1, n)}", token)
        finally:
            browser.close()
    lat = stats["latency"]
    wall = w1 - w0
    cpu = None if cpu0 is None or cpu1 is None else round(100.0 * (cpu1 - cpu0) / wall, 1)
    return {
        "dashboard_view": f"{width}x{height}",
        "dashboard_seconds": seconds,
        "dashboard_bus_messages_per_s": round((pub1 - pub0) / wall, 1),
        "dashboard_samples_drawn_per_s": round((drawn1 - drawn0) / wall, 2),
        "dashboard_service_cpu_pct_of_core": cpu,
        "dashboard_samples_dropped": sum(stats["dropped"].values()),
        "dashboard_latency_samples": lat["samples"],
        "dashboard_latency_p50_ms": lat["publish_to_drawn_p50_ms"],
        "dashboard_latency_p95_ms": lat["publish_to_drawn_p95_ms"],
        "dashboard_latency_max_ms": lat["publish_to_drawn_max_ms"],
        "dashboard_receive_to_drawn_p95_ms": lat["receive_to_drawn_p95_ms"],
    }


def bench_dashboard(seconds: float = 30.0, warmup_s: float = 5.0,
                    width: int = 1600, height: int = 1000) -> dict[str, Any]:  # fmt: skip
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError as exc:
        raise SystemExit("masc bench dashboard needs playwright (make setup)") from exc
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    with lab_service() as (url, token, traffic, pid):
        return _measure(url, token, traffic, pid, seconds, warmup_s, chromium, width, height)


@contextlib.contextmanager
def lab_service(track: str = "1") -> Iterator[tuple[str, str, TrialTraffic, int]]:
    """A router, the experimenter service as its own process on it (no deployment) and this
    process publishing a running attempt's traffic: yields (url, experimenter token, traffic,
    the service's pid)."""
    rport, port = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{rport}"
    url = f"http://127.0.0.1:{port}"
    router = subprocess.Popen([sys.executable, "-m", "masc.runtime.router", "--listen", endpoint],
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)  # fmt: skip
    assert router.stdout is not None
    router.stdout.readline()  # "router listening on ..."
    svc: subprocess.Popen[bytes] | None = None
    try:
        with (
            tempfile.TemporaryDirectory(prefix="masc-service-bench-") as tmp,
            open_session(BusArgs(connect=[endpoint])) as session,
        ):
            data = Path(tmp) / "lab"
            svc = subprocess.Popen(
                [sys.executable, "-m", "services.experimenter_api.main", "--data", str(data),
                 "--port", str(port), "--profile", "", "--connect", endpoint, "--no-supervise"],
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
            deadline = time.monotonic() + 60
            while not (data / "experimenter.token").exists() or not _up(url):
                if time.monotonic() > deadline or svc.poll() is not None:
                    raise RuntimeError("the experimenter service did not come up")
                time.sleep(0.2)
            token = (data / "experimenter.token").read_text().strip()
            traffic = TrialTraffic(session, track)
            th = threading.Thread(target=traffic.run, daemon=True)
            th.start()
            try:
                yield url, token, traffic, svc.pid
            finally:
                # stop publishing before the session closes
                traffic.stop.set()
                th.join(2)
                traffic.close()
    finally:
        for proc in (svc, router):
            if proc is not None and proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(20)
                except subprocess.TimeoutExpired:
                    proc.kill()


def _up(url: str) -> bool:
    import urllib.request

    with contextlib.suppress(OSError):
        urllib.request.urlopen(url + "/api/health", timeout=1).read()
        return True
    return False


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--json", action="store_true", help="one JSON object on stdout")
    a = ap.parse_args(argv)
    figures = bench_dashboard(a.seconds)
    if a.json:
        print(json.dumps(figures, sort_keys=True))
    else:
        for k, v in figures.items():
            print(f"{k:40s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
