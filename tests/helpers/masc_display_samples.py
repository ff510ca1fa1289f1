"""Shared by the driver display's browser tests: Chromium with WebGL on SwiftShader, a replay
server process, synthetic trial logs of chosen poses, and blob finding in screenshots."""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from PIL import Image

from masc.runtime.bus import free_port
from masc.runtime.mcaplog import TrialLogWriter, trial_metadata
from schemas import Header, TrialConfig, VehicleState
from world.track import Track, load_track

CHROMIUM = "/usr/bin/chromium"
REPO = Path(__file__).resolve().parents[2]
#: headless Chromium with WebGL on the CPU (SwiftShader through ANGLE), no network chatter
CHROMIUM_ARGS = [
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
    "--autoplay-policy=no-user-gesture-required",
]


def header(t: float, seq: int, source: str = "vehicle") -> Header:
    return Header(t_mono_ns=round(t * 1e9), t_sim_s=t, seq=seq, valid=True, trial_id="t",
                  source=source)  # fmt: skip


def pose_on_track(track: Track, s: float, left_m: float = 0.0) -> tuple[float, float, float]:
    x, y, psi, _ = track.at(s)
    return x - left_m * math.sin(psi), y + left_m * math.cos(psi), psi


def write_pose_log(
    path: Path, cfg: TrialConfig, poses: list[tuple[float, float, float, float]], hz: float = 100.0
) -> Path:
    """A trial log whose vehicle stands at each (t_from, x, y, yaw) from t_from on, states at
    `hz`, until 2 s after the last one."""
    track = load_track(cfg.track, cfg.obstacles, cfg.obstacle_count)
    md = trial_metadata(cfg, track.obstacles_s, track.length_m)
    t_end = poses[-1][0] + 2.0
    with TrialLogWriter(path, md) as log:
        k, t = 0, 0.0
        while t <= t_end + 1e-9:
            _, x, y, yaw = [p for p in poses if p[0] <= t + 1e-9][-1]
            st = VehicleState.neutral(x_m=x, y_m=y, yaw_rad=yaw, u_mps=0.0)
            k += 1
            st.header = header(t, k)
            log.write("vehicle/state", st, round(t * 1e9))
            t = round(k / hz, 9)
    return path


@contextlib.contextmanager
def replay_server(
    log: Path, *args: str, log_file: Path | None = None
) -> Iterator[tuple[str, subprocess.Popen]]:
    """`python -m services.display --replay LOG ARGS...` on a free port; yields its URL."""
    port = free_port()
    out = open(log_file or os.devnull, "wb")  # noqa: SIM115 - closed below
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.display",
            "--replay",
            str(log),
            "--port",
            str(port),
            *args,
        ],
        cwd=REPO,
        stdout=out,
        stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                urllib.request.urlopen(url + "replay", timeout=1).close()
                break
            except OSError:
                assert proc.poll() is None, f"replay server exited: {proc.returncode}"
                assert time.monotonic() < deadline, "replay server did not come up"
                time.sleep(0.1)
        yield url, proc
    finally:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        out.close()


def post(url: str, params: str = "") -> dict:
    req = urllib.request.Request(url + (("?" + params) if params else ""), method="POST")
    with urllib.request.urlopen(req, timeout=5) as r:
        return json.loads(r.read())


def get(url: str) -> dict:
    try:
        with urllib.request.urlopen(url, timeout=5) as r:
            return json.loads(r.read())
    except urllib.error.HTTPError as exc:  # pragma: no cover - shown in the failure
        raise AssertionError(f"{url}: {exc}") from None


def pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB")).astype(int)


def blobs(mask: np.ndarray, min_px: int = 4) -> list[tuple[float, float, int]]:
    """(u, v, area) of the connected regions of a boolean mask."""
    from scipy import ndimage

    labels, n = ndimage.label(mask)
    out = []
    for i in range(1, n + 1):
        vs, us = np.nonzero(labels == i)
        if len(us) >= min_px:
            out.append((float(us.mean()), float(vs.mean()), len(us)))
    return out


def nearest(found: list[tuple[float, float, int]], u: float, v: float) -> tuple[float, float]:
    """Distance (px) from (u, v) to the nearest blob centre, and that blob's u."""
    best = min(found, key=lambda b: math.hypot(b[0] - u, b[1] - v))
    return math.hypot(best[0] - u, best[1] - v), best[0]
