"""The live hub: the dashboard's topics subscribed once on the service's one Zenoh session, fanned
out to every page that watches (Server-Sent Events, routers/live.py).

Zenoh callbacks only keep raw payloads (the newest one of each periodic topic: a ring of 1; the
aperiodic ones in a bounded queue) and wake the hub's thread when there is something to send;
that thread decodes and validates (schemas.decode), feeds the pure `LiveView` and pushes what it
says to the pages' queues: traces at 20 Hz at most (sent as soon as a new vehicle state or
arbiter output arrives once the period is over, so the throttle adds no delay to the newest
value), health at 1 Hz, events at once. A slow page loses its oldest messages, never the bus.

The latency of the live view, bus message -> drawn in the browser, is measured here too: every
trace sample keeps its newest message's publish and receive times, the page reports how long
ago it drew each sample (POST /api/live/drawn), and the hub turns that into drawn times on its
own clock (an upper bound: the report's own transfer counts as latency).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from schemas import TOPICS, Rejected, decode

from .live_view import HEALTH_PERIOD_NS, LIVE_TOPICS, MAP_POINTS, TRACE_TOPICS, LiveView

#: messages waiting for a slow page (the oldest go first)
CLIENT_QUEUE = 256
#: aperiodic messages waiting for the hub's thread
EVENT_QUEUE = 4096
#: trace samples remembered for the latency reports, and latencies kept
FRAMES_KEPT = 4096
LATENCIES_KEPT = 20_000


@dataclass
class Client:
    queue: asyncio.Queue[str]
    loop: asyncio.AbstractEventLoop
    dropped: int = 0

    def push(self, text: str) -> None:
        if self.queue.full():
            with contextlib.suppress(asyncio.QueueEmpty):
                self.queue.get_nowait()
                self.dropped += 1
        self.queue.put_nowait(text)


@dataclass
class Latency:
    """Bus message -> drawn, per trace sample a page drew."""

    from_publish_ms: collections.deque[float] = field(
        default_factory=lambda: collections.deque(maxlen=LATENCIES_KEPT)
    )
    from_receive_ms: collections.deque[float] = field(
        default_factory=lambda: collections.deque(maxlen=LATENCIES_KEPT)
    )

    def summary(self, last: int | None = None) -> dict[str, Any]:
        """Percentiles over every sample kept, or the `last` ones."""
        pub = list(self.from_publish_ms)[-last:] if last else list(self.from_publish_ms)
        rec = list(self.from_receive_ms)[-last:] if last else list(self.from_receive_ms)

        def pct(xs: list[float], q: float) -> float | None:
            return round(float(np.percentile(xs, q)), 2) if xs else None

        return {
            "samples": len(pub),
            "publish_to_drawn_p50_ms": pct(pub, 50),
            "publish_to_drawn_p95_ms": pct(pub, 95),
            "publish_to_drawn_max_ms": pct(pub, 100),
            "receive_to_drawn_p50_ms": pct(rec, 50),
            "receive_to_drawn_p95_ms": pct(rec, 95),
        }


def track_view(spec: tuple[str, bool, int]) -> dict[str, Any]:
    """The map of a track: its centre line (at most MAP_POINTS points), obstacles, road width."""
    from world.track import load_track

    tr = load_track(*spec)
    step = max(1, int(np.ceil(len(tr.s) / MAP_POINTS)))
    idx = list(range(0, len(tr.s), step))
    if idx[-1] != len(tr.s) - 1:
        idx.append(len(tr.s) - 1)
    return {
        "spec": spec[0],
        "length_m": round(tr.length_m, 1),
        "half_width_m": tr.half_width_m,
        "obstacle_radius_m": tr.obstacle_radius_m,
        "x": [round(float(tr.x[i]), 2) for i in idx],
        "y": [round(float(tr.y[i]), 2) for i in idx],
        "obstacles": [[round(x, 2), round(y, 2)] for x, y in tr.obstacle_xy()],
    }


class LiveHub:
    def __init__(
        self,
        session: Any,
        bus_state: Callable[[], str],
        estop_active: Callable[[], bool],
        namespace: str = "masc",
    ) -> None:
        """`session`: the service's Zenoh session (None: no bus; health only)."""
        self.session = session
        self.namespace = namespace
        self.bus_state = bus_state
        self.estop_active = estop_active
        self.view = LiveView()
        self.lock = threading.Lock()
        self.clients: dict[int, Client] = {}
        self._ids = 0
        self._newest: dict[str, tuple[bytes, int]] = {}
        self._taken: dict[str, int] = {}
        self._events: collections.deque[tuple[str, Any, int]] = collections.deque(
            maxlen=EVENT_QUEUE
        )
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._next_trace_ns = 0
        self._subs: list[Any] = []
        self._thread: threading.Thread | None = None
        self.rejected: collections.Counter[str] = collections.Counter()
        self.frames: collections.OrderedDict[int, tuple[int, int]] = collections.OrderedDict()
        self.latency = Latency()
        self.track: dict[str, Any] | None = None
        self._tracks: dict[tuple[str, bool, int], dict[str, Any] | None] = {}
        self.last_health: dict[str, Any] = {}

    # -- life -----------------------------------------------------------------------------------

    def start(self) -> None:
        if self.session is not None:
            prefix = f"{self.namespace}/"
            for key in LIVE_TOPICS:
                periodic = key in TRACE_TOPICS

                def cb(sample: Any, _key: str = key, _periodic: bool = periodic) -> None:
                    # only keep the payload and wake the thread: nothing blocks, nothing decodes
                    t = time.monotonic_ns()
                    if _periodic:
                        self._newest[_key] = (sample.payload.to_bytes(), t)
                        if t >= self._next_trace_ns:
                            self._wake.set()
                    else:
                        self._events.append((_key, sample.payload.to_bytes(), t))
                        self._wake.set()

                self._subs.append(self.session.declare_subscriber(prefix + key, cb))
            alive = f"{self.namespace}/alive/"

            def on_alive(sample: Any) -> None:
                _service, _, process = str(sample.key_expr)[len(alive) :].partition("/")
                present = str(sample.kind).endswith("PUT")
                self._events.append(("alive", (process or _service, present), time.monotonic_ns()))
                self._wake.set()

            self._subs.append(
                self.session.liveliness().declare_subscriber(alive + "**", on_alive, history=True)
            )
        self._thread = threading.Thread(target=self._run, daemon=True, name="live-hub")
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(5)
        for s in self._subs:
            with contextlib.suppress(Exception):
                s.undeclare()
        self._subs = []

    # -- pages ----------------------------------------------------------------------------------

    def add_client(self) -> tuple[int, Client, str]:
        """A page starts watching: its queue, and the first message (what it needs to draw the
        current state: health, the attempt's track, the path so far)."""
        client = Client(asyncio.Queue(maxsize=CLIENT_QUEUE), asyncio.get_running_loop())
        with self.lock:
            self._ids += 1
            cid = self._ids
            self.clients[cid] = client
            hello = {
                "type": "hello",
                "health": self._health(time.monotonic_ns()),
                "trial": self.view.trial_id,
                "track": self.track,
                "path": self.view.snapshot_path(),
            }
        return cid, client, json.dumps(hello, separators=(",", ":"))

    def remove_client(self, cid: int) -> None:
        with self.lock:
            self.clients.pop(cid, None)

    def _send(self, msg: dict[str, Any]) -> None:
        text = json.dumps(msg, separators=(",", ":"))
        for c in list(self.clients.values()):
            with contextlib.suppress(RuntimeError):  # that page's loop has closed
                c.loop.call_soon_threadsafe(c.push, text)

    def drawn(self, reports: list[tuple[int, float]], now_ns: int) -> int:
        """A page drew these trace samples `since_ms` before now: their latencies. Returns how
        many were known."""
        n = 0
        with self.lock:
            for fid, since_ms in reports:
                fr = self.frames.pop(fid, None)
                if fr is None:
                    continue
                t_pub, t_recv = fr
                t_drawn = now_ns - round(since_ms * 1e6)
                self.latency.from_publish_ms.append((t_drawn - t_pub) / 1e6)
                self.latency.from_receive_ms.append((t_drawn - t_recv) / 1e6)
                n += 1
        return n

    def stats(self, last: int | None = None) -> dict[str, Any]:
        with self.lock:
            return {
                "latency": self.latency.summary(last),
                "drawn": len(self.latency.from_publish_ms),
                "pages": len(self.clients),
                "dropped": {str(k): c.dropped for k, c in self.clients.items()},
                "rejected": dict(self.rejected),
            }

    # -- the hub's thread -----------------------------------------------------------------------

    def _health(self, now_ns: int) -> dict[str, Any]:
        h = self.view.health(now_ns, self.bus_state(), self.estop_active())
        self.last_health = h
        return h

    def _decode(self, key: str, payload: bytes) -> Any:
        try:
            return decode(TOPICS[key], payload)
        except Rejected:
            self.rejected[key] += 1
            return None

    def _on(self, key: str, msg: Any, t: int) -> None:
        for out in self.view.on_message(key, msg, t):
            if out["type"] == "trial":
                spec = out.pop("track")
                self.track = self._track(out["trial"], spec)
                out["track"] = self.track
            self._send(out)

    def _track(self, trial: str, spec: tuple[str, bool, int] | None) -> dict[str, Any] | None:
        if spec is None:
            return self.track if self.track is not None else None
        if spec not in self._tracks:
            try:
                self._tracks[spec] = track_view(spec)
            except (ValueError, OverflowError) as exc:  # a track this service cannot build
                self._tracks[spec] = {"error": str(exc)}
        tv = self._tracks[spec]
        return {**tv, "trial": trial} if tv is not None else None

    def _run(self) -> None:
        next_health = time.monotonic_ns()
        while not self._stop.is_set():
            now = time.monotonic_ns()
            until = next_health
            if any(self._taken.get(k) != t for k, (_p, t) in list(self._newest.items())):
                until = min(until, self._next_trace_ns)  # a newer value waits for its period
            self._wake.wait(max(0.0, (until - now) / 1e9))
            self._wake.clear()
            now = time.monotonic_ns()
            with self.lock:
                while self._events:
                    key, payload, t = self._events.popleft()
                    if key == "alive":
                        self.view.set_alive(*payload)
                        continue
                    msg = self._decode(key, payload)
                    if msg is not None:
                        self._on(key, msg, t)
                if now >= self.view.next_trace_ns:
                    # the callbacks only ever replace the value of a key: a copy of the items
                    # is a consistent list of the newest payloads
                    for key, (payload, t) in list(self._newest.items()):
                        if self._taken.get(key) == t:
                            continue
                        self._taken[key] = t
                        msg = self._decode(key, payload)
                        if msg is not None:
                            self._on(key, msg, t)
                    tr = self.view.trace(now)
                    if tr is not None:
                        self.frames[tr["id"]] = (tr.pop("t_pub_ns"), tr.pop("t_recv_ns"))
                        while len(self.frames) > FRAMES_KEPT:
                            self.frames.popitem(last=False)
                        self._send(tr)
                self._next_trace_ns = self.view.next_trace_ns
                if now >= next_health:
                    next_health = now + HEALTH_PERIOD_NS
                    self._send(self._health(now))
