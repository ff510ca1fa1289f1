"""API figures (`masc bench api`, or `python -m services.experimenter_api.api_bench`): request
latency of the experimenter service while dashboards stream live data.

A router, the service as its own process and this process publishing a running attempt's traffic
(vehicle state, arbiter output and wheel state at 100 Hz, the speed limit at 10 Hz) run as in a
lab. The same mix of requests a dashboard makes (health, studies, a study's schedule,
participants, sessions, a new participant) is timed first with no live stream open, then with
N streams (`/api/live/stream`, Server-Sent Events read as a dashboard reads them) open at once;
the ratio of the two is the streams' cost. A benchmark prints figures; it asserts nothing."""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from typing import Any

import httpx
import numpy as np

from services.experimenter_api.bench import lab_service

#: the goal of the issue: p99 of a request with five dashboards streaming
GOAL_P99_MS = 50.0


def _stream(url: str, token: str, stop: threading.Event, counts: list[int], k: int) -> None:
    headers = {"Authorization": f"Bearer {token}", "Accept": "text/event-stream"}
    with (
        httpx.Client(timeout=httpx.Timeout(10.0, read=30.0)) as c,
        c.stream("GET", url + "/api/live/stream", headers=headers) as r,
    ):
        for line in r.iter_lines():
            if line.startswith("data:"):
                counts[k] += 1
            if stop.is_set():
                return


def _requests(url: str, token: str, n: int) -> list[float]:
    """`n` rounds of the dashboard's requests; the latency of each request in ms."""
    h = {"Authorization": f"Bearer {token}"}
    out: list[float] = []
    with httpx.Client(base_url=url, headers=h, timeout=10.0) as c:
        mix: list[tuple[str, str, dict[str, Any] | None]] = [
            ("GET", "/api/health", None),
            ("GET", "/api/studies", None),
            ("GET", "/api/studies/exp4/schedule", None),
            ("GET", "/api/participants", None),
            ("GET", "/api/sessions", None),
            ("POST", "/api/participants", {}),
        ]
        for i in range(n):
            method, path, body = mix[i % len(mix)]
            t0 = time.perf_counter()
            r = c.request(method, path, json=body)
            out.append((time.perf_counter() - t0) * 1e3)
            if r.status_code >= 400:
                raise RuntimeError(f"{method} {path}: {r.status_code} {r.text[:200]}")
    return out


def _figures(lat: list[float]) -> dict[str, float]:
    a = np.asarray(lat)
    return {q: round(float(np.percentile(a, p)), 2) for q, p in (("p50", 50), ("p99", 99))} | {
        "max": round(float(a.max()), 2)
    }


def bench_api(streams: int = 5, requests: int = 600, warmup_s: float = 3.0) -> dict[str, Any]:
    with lab_service() as (url, token, traffic, _pid):
        time.sleep(warmup_s)
        _requests(url, token, 30)  # warm caches and connections
        alone = _figures(_requests(url, token, requests))
        stop = threading.Event()
        counts = [0] * streams
        threads = [threading.Thread(target=_stream, args=(url, token, stop, counts, k),
                                    daemon=True) for k in range(streams)]  # fmt: skip
        for t in threads:
            t.start()
        time.sleep(warmup_s)
        c0, t0 = list(counts), time.monotonic()
        loaded = _figures(_requests(url, token, requests))
        rate = (sum(counts) - sum(c0)) / max(1e-9, time.monotonic() - t0) / max(1, streams)
        stop.set()
        published = traffic.published
    return {
        "api_requests_per_run": requests,
        "api_alone_p50_ms": alone["p50"],
        "api_alone_p99_ms": alone["p99"],
        "api_streams": streams,
        "api_streaming_p50_ms": loaded["p50"],
        "api_streaming_p99_ms": loaded["p99"],
        "api_streaming_max_ms": loaded["max"],
        "api_streaming_over_alone_p99": round(loaded["p99"] / max(1e-9, alone["p99"]), 2),
        "api_events_per_stream_per_s": round(rate, 1),
        "api_goal_p99_ms": GOAL_P99_MS,
        "bus_messages_published": published,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc bench api", description=__doc__.split("\n")[0])
    ap.add_argument("--streams", type=int, default=5)
    ap.add_argument("--requests", type=int, default=600)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    figures = bench_api(a.streams, a.requests)
    if a.json:
        print(json.dumps(figures))
    else:
        for k, v in figures.items():
            print(f"{k:34s} {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
