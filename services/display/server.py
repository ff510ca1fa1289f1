"""The display's web face: the page, its modules, and the WebSocket that streams frames to pages
and takes their input. Shared by the live process (live.py) and the replay (replay.py).

Routes:
  GET  /                 the driver view (static/index.html); ?theme=road|offroad,
                         ?layout=combined (road and surveillance task side by side),
                         ?role=observer (the experimenter's copy: no steering, a status line),
                         ?photodiode=1 (a patch that flips with every frame), ?hud=1
  GET  /static/...       the page's scripts and style
  GET  /vendor/three/... three.js and its add-ons (/vendor/three-addons/...), from node_modules
                         (installed by `make setup`)
  WS   /ws?role=...      hello, frames and replay state out; input, reports, answers in
  GET  /stats            the display's status and the last frames with the page's reports
  GET  /replay           replay position (404 when live)
  POST /replay/{play|pause|seek}?t_s=T
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from fastapi import FastAPI, HTTPException, Query, WebSocket, WebSocketDisconnect
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles
from pydantic import ValidationError

from schemas import SurveillanceResponse
from schemas.display import Theme

from . import protocol
from .core import DisplayCore, Role

HERE = Path(__file__).resolve().parent
STATIC_DIR = HERE / "static"
THREE_DIR = HERE / "node_modules" / "three" / "build"
THREE_ADDONS_DIR = HERE / "node_modules" / "three" / "examples" / "jsm"
#: frames waiting for a slow page: older ones are dropped (only the newest picture matters)
PAGE_QUEUE = 8


class Page:
    def __init__(self, pid: int, role: Role) -> None:
        self.id = pid
        self.role: Role = role
        self.queue: asyncio.Queue[str] = asyncio.Queue(maxsize=PAGE_QUEUE)
        self.dropped = 0

    def push(self, text: str) -> None:
        if self.queue.full():
            with contextlib.suppress(asyncio.QueueEmpty):
                self.queue.get_nowait()
                self.dropped += 1
        self.queue.put_nowait(text)


class Hub:
    """The pages connected; `broadcast` may be called from any thread. The first driver page
    still connected is the primary one: its input steers and its measurements are reported."""

    def __init__(self) -> None:
        self.loop: asyncio.AbstractEventLoop | None = None
        self.pages: dict[int, Page] = {}
        self._ids = itertools.count(1)

    def add(self, role: Role) -> Page:
        self.loop = asyncio.get_running_loop()
        page = Page(next(self._ids), role)
        self.pages[page.id] = page
        return page

    def remove(self, page: Page) -> None:
        self.pages.pop(page.id, None)

    @property
    def primary(self) -> int | None:
        return next((p.id for p in self.pages.values() if p.role == "driver"), None)

    def broadcast(self, msg: dict[str, Any]) -> None:
        loop = self.loop
        if loop is None or not self.pages:
            return
        text = json.dumps(msg, separators=(",", ":"))
        with contextlib.suppress(RuntimeError):  # the loop closed while stopping
            loop.call_soon_threadsafe(self._fanout, text)

    def _fanout(self, text: str) -> None:
        for page in list(self.pages.values()):
            page.push(text)


@dataclass
class Engine:
    """What the web face needs from its shell: the core (guarded by `lock`, which the shell's
    threads take too), the hub, the monotonic clock, and the shell's actions."""

    core: DisplayCore
    hub: Hub = field(default_factory=Hub)
    lock: threading.Lock = field(default_factory=threading.Lock)
    now_ns: Callable[[], int] = time.monotonic_ns
    #: publish a surveillance answer (live); None: answers are dropped (replay)
    answer: Callable[[SurveillanceResponse], None] | None = None
    #: replay control (replay only): (command, t_s) -> replay state
    replay: Callable[[str, float | None], dict[str, Any]] | None = None


def create_app(engine: Engine) -> FastAPI:
    if not (THREE_DIR / "three.module.js").exists():
        raise RuntimeError(
            f"three.js is not installed in {THREE_DIR.parent}: run `make setup` "
            "(npm ci in services/display)"
        )
    core, hub, lock = engine.core, engine.hub, engine.lock
    app = FastAPI(title="MASC driver display")
    app.state.engine = engine
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="static")
    app.mount("/vendor/three", StaticFiles(directory=THREE_DIR), name="three")
    app.mount("/vendor/three-addons", StaticFiles(directory=THREE_ADDONS_DIR), name="three-addons")

    @app.get("/", include_in_schema=False)
    def index() -> FileResponse:
        return FileResponse(STATIC_DIR / "index.html", headers={"Cache-Control": "no-store"})

    @app.get("/stats")
    def stats() -> dict[str, Any]:
        with lock:
            status = core.status(len(hub.pages)).model_dump(mode="json", exclude={"header"})
            return {
                "status": status,
                "frames": core.frame_log(),
                "rejected": core.rejected,
                "dropped": {p.id: p.dropped for p in hub.pages.values()},
                "page": {"animation_hz": core.page.animation_hz},
            }

    def replay_action(command: str, t_s: float | None) -> dict[str, Any]:
        if engine.replay is None:
            raise HTTPException(404, "not a replay")
        return engine.replay(command, t_s)

    @app.get("/replay")
    def replay_state() -> dict[str, Any]:
        return replay_action("state", None)

    @app.post("/replay/{command}")
    def replay_command(
        command: Literal["play", "pause", "seek"],
        t_s: float | None = Query(default=None, ge=0.0, le=86_400.0),
    ) -> dict[str, Any]:
        if command == "seek" and t_s is None:
            raise HTTPException(422, "seek needs t_s")
        return replay_action(command, t_s)

    def handle(page: Page, text: str) -> None:
        if len(text) > protocol.MAX_PAGE_MESSAGE_BYTES:
            core.rejected += 1
            return
        try:
            msg = protocol.PAGE_MESSAGE.validate_json(text)
        except ValidationError:
            core.rejected += 1
            return
        primary = page.id == hub.primary
        if isinstance(msg, protocol.Replay):
            if engine.replay is not None:
                engine.replay(msg.command, msg.t_s)
            return
        if isinstance(msg, protocol.Answer):
            if page.role == "driver" and engine.answer is not None:
                with lock:
                    resp = core.answer(msg.answer)
                if resp is not None:
                    engine.answer(resp)
            return
        if not primary:
            return
        with lock:
            if isinstance(msg, protocol.Input):
                core.on_input(engine.now_ns() / 1e9, msg.left, msg.right, msg.axis)
            elif isinstance(msg, protocol.Drawn):
                core.on_drawn(engine.now_ns(), msg.n, msg.since_draw_ms, msg.since_present_ms)
            elif isinstance(msg, protocol.Status):
                core.on_page_status(
                    msg.achieved_hz,
                    msg.frames_drawn,
                    msg.frames_presented,
                    msg.visible,
                    msg.animation_hz,
                )
            elif isinstance(msg, protocol.Ready):
                core.on_ready(msg.renderer, msg.theme)

    async def sender(ws: WebSocket, page: Page) -> None:
        while True:
            await ws.send_text(await page.queue.get())

    @app.websocket("/ws")
    async def ws_endpoint(
        websocket: WebSocket, role: Role = "driver", theme: Theme | None = None
    ) -> None:
        # Browsers let any page open a WebSocket anywhere: only this server's own pages (or a
        # client that is no browser page, without an Origin) may steer or watch.
        origin = websocket.headers.get("origin")
        if origin is not None and origin != f"http://{websocket.headers.get('host', '')}":
            await websocket.close(code=1008)
            return
        await websocket.accept()
        page = hub.add(role)
        with lock:
            hello = core.hello(role, theme)
        if engine.replay is not None:
            hello["replay"] = engine.replay("state", None)
        await websocket.send_text(json.dumps(hello, separators=(",", ":")))
        task = asyncio.create_task(sender(websocket, page))
        try:
            while True:
                handle(page, await websocket.receive_text())
        except (WebSocketDisconnect, RuntimeError):
            pass
        finally:
            task.cancel()
            was_primary = page.id == hub.primary
            hub.remove(page)
            if was_primary:
                with lock:
                    core.page_gone()

    return app


def bind(host: str, port: int) -> socket.socket:
    """The listening socket, bound before the server starts (a busy port is the caller's to
    report, instead of uvicorn exiting the process)."""
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError:
        sock.close()
        raise
    sock.listen(64)
    sock.setblocking(False)
    return sock


def make_server(app: FastAPI):  # -> uvicorn.Server
    import uvicorn

    config = uvicorn.Config(
        app, log_level="warning", timeout_graceful_shutdown=2, ws="websockets-sansio"
    )
    return uvicorn.Server(config)
