"""Driver display figures (`masc bench display`, or `python -m services.display.bench`):

the latency from a vehicle-state message (its publish time) to the frame that shows it drawn in
the browser (WebGL finished) and presented (the next animation frame), at 20 Hz, and the rate at
which the picture changes at 20 Hz and at 2.5 Hz. A router, the display process and headless
Chromium run as in a trial; this process publishes the vehicle states (driving the centre line
of track 1 at 12.5 m/s with a slow weave) at 100 Hz. Every figure names the renderer and the
view size. A benchmark prints figures; it asserts nothing.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path
from typing import Any

import numpy as np

from masc.runtime.bus import Bus, BusArgs, free_port, open_session
from schemas import TrialConfig, VehicleState
from world.track import load_track

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu-sandbox",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--mute-audio",
]
SPEED_MPS = 12.5


def _get(url: str) -> dict[str, Any]:
    with urllib.request.urlopen(url, timeout=5) as r:
        return json.loads(r.read())  # type: ignore[no-any-return]


class StatePublisher:
    """Vehicle states at 100 Hz along the track's centre line, with a 1 m weave (so every frame
    is a different picture); remembers each state's publish time by sequence number."""

    def __init__(self, bus: Bus, track_name: str) -> None:
        self.bus = bus
        self.track = load_track(track_name, True, 4)
        self.published: dict[int, int] = {}
        self.stop = threading.Event()

    def run(self) -> None:
        t0 = time.monotonic()
        k = 0
        while not self.stop.is_set():
            k += 1
            t = k * 0.01
            s = (SPEED_MPS * t) % (self.track.length_m - 50.0)
            off = math.sin(t * 0.7)
            x, y = self.track.offset_point(s, off)
            psi = self.track.at(s)[2]
            st = VehicleState.neutral(
                x_m=x,
                y_m=y,
                yaw_rad=psi,
                u_mps=SPEED_MPS,
                s_m=s,
                lateral_error_m=off,
                distance_m=SPEED_MPS * t,
            )
            seq = self.bus.publish("vehicle/state", st, t)
            self.published[seq] = time.monotonic_ns()
            delay = t0 + t + 0.01 - time.monotonic()
            if delay > 0:
                time.sleep(delay)


def _phase(
    bus_endpoint: str,
    bus: Bus,
    refresh_hz: float,
    seconds: float,
    width: int,
    height: int,
    work: Path,
) -> dict[str, Any]:
    cfg = TrialConfig(trial_id="bench", track="1", refresh_hz=refresh_hz, mode="realtime")
    cfg_path = work / f"trial-{refresh_hz:g}.json"
    cfg_path.write_text(cfg.model_dump_json())
    port = free_port()
    url = f"http://127.0.0.1:{port}/"
    display = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.display",
            "--trial-config",
            str(cfg_path),
            "--connect",
            bus_endpoint,
            "--port",
            str(port),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    chromium = shutil.which("chromium") or "/usr/bin/chromium"
    browser: subprocess.Popen[bytes] | None = None
    pub = StatePublisher(bus, cfg.track)
    th = threading.Thread(target=pub.run, daemon=True)
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                _get(url + "stats")
                break
            except OSError:
                if time.monotonic() > deadline or display.poll() is not None:
                    raise RuntimeError("the display process did not come up") from None
                time.sleep(0.2)
        th.start()
        browser = subprocess.Popen(
            [
                chromium,
                *CHROMIUM_FLAGS,
                f"--window-size={width},{height}",
                f"--user-data-dir={work / f'profile-{refresh_hz:g}'}",
                url,
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 60
        while not _get(url + "stats")["status"]["renderer"]:
            if time.monotonic() > deadline:
                raise RuntimeError("the page did not report")
            time.sleep(0.2)
        time.sleep(3.0)  # warm-up: shaders compiled, steady state
        t_start = time.monotonic_ns()
        time.sleep(seconds)
        stats = _get(url + "stats")
    finally:
        pub.stop.set()
        if th.is_alive():
            th.join(2)
        for proc in (browser, display):
            if proc is not None:
                proc.terminate()
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()
    frames = [f for f in stats["frames"] if f["origin_ns"] >= t_start]
    drawn = [
        (f["drawn_ns"] - pub.published[f["seq"]]) / 1e6
        for f in frames
        if f["drawn_ns"] is not None and f["seq"] in pub.published
    ]
    presented = [
        (f["presented_ns"] - pub.published[f["seq"]]) / 1e6
        for f in frames
        if f["presented_ns"] is not None and f["seq"] in pub.published
    ]
    shown = sorted(f["presented_ns"] for f in frames if f["presented_ns"] is not None)
    rate = (len(shown) - 1) / ((shown[-1] - shown[0]) / 1e9) if len(shown) > 2 else 0.0
    status = stats["status"]
    return {
        "renderer": status["renderer"],
        "frames_sent": len(frames),
        "frames_presented": len(shown),
        "achieved_hz": rate,
        "drawn_ms": drawn,
        "presented_ms": presented,
        "page_achieved_hz": status["achieved_hz"],
    }


def bench_display(
    seconds: float = 20.0, sizes: tuple[tuple[int, int], ...] = ((640, 360), (960, 540))
) -> dict[str, float | str]:
    """Both refresh rates at the first view size; the latency at 20 Hz at every size (a CPU
    renderer's cost grows with the pixels)."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen(
        [sys.executable, "-m", "masc.runtime.router", "--listen", endpoint],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    assert router.stdout is not None
    router.stdout.readline()  # "router listening on ..."
    runs: list[tuple[float, int, int, dict[str, Any]]] = []
    try:
        with (
            tempfile.TemporaryDirectory(prefix="masc-display-bench-") as tmp,
            open_session(BusArgs(mode="client", connect=[endpoint])) as session,
        ):
            bus = Bus(session, "vehicle", "bench")
            for i, (w, h) in enumerate(sizes):
                for hz in (20.0, 2.5) if i == 0 else (20.0,):
                    runs.append((hz, w, h, _phase(endpoint, bus, hz, seconds, w, h, Path(tmp))))
            bus.close()
    finally:
        router.terminate()
        router.wait(5)

    def pct(xs: list[float], q: float) -> float:
        return round(float(np.percentile(xs, q)), 2) if xs else float("nan")

    out: dict[str, float | str] = {"display_renderer": str(runs[0][3]["renderer"])}
    for hz, w, h, r in runs:
        tag = f"{hz:g}hz_{w}x{h}".replace(".", "_")
        out[f"display_achieved_hz_{tag}"] = round(float(r["achieved_hz"]), 3)
        out[f"display_frames_presented_{tag}"] = f"{r['frames_presented']}/{r['frames_sent']}"
        if hz == 20.0:
            out[f"display_latency_drawn_p50_ms_{tag}"] = pct(r["drawn_ms"], 50)
            out[f"display_latency_drawn_p95_ms_{tag}"] = pct(r["drawn_ms"], 95)
            out[f"display_latency_presented_p50_ms_{tag}"] = pct(r["presented_ms"], 50)
            out[f"display_latency_presented_p95_ms_{tag}"] = pct(r["presented_ms"], 95)
            out[f"display_latency_presented_max_ms_{tag}"] = pct(r["presented_ms"], 100)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument(
        "--size", action="append", default=[], help="WxH, repeatable (first: both rates)"
    )
    a = ap.parse_args(argv)
    sizes: tuple[tuple[int, int], ...] = ((640, 360), (960, 540))
    if a.size:
        sizes = tuple((int(w), int(h)) for w, h in (s.split("x") for s in a.size))
    for k, v in bench_display(a.seconds, sizes).items():
        print(f"{k:48s} {v}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
