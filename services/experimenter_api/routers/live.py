"""Live state for the pages: the service and its bus (health), the emergency stop, and the
dashboard's live stream of the bus."""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Request
from fastapi.responses import StreamingResponse
from pydantic import BaseModel, ConfigDict, Field

from ..deps import Experimenter, get_runtime
from ..errors import Invalid
from ..hub import LiveHub

router = APIRouter(prefix="/api", tags=["live"])


class Stop(BaseModel):
    model_config = ConfigDict(extra="forbid")
    reason: Annotated[str, Field(max_length=256)] = ""


@router.post("/estop")
def estop(_: Experimenter, rt: Annotated[Any, Depends(get_runtime)], body: Stop) -> dict[str, Any]:
    """The emergency stop: the wheel's torque to exactly zero at once, nothing engages it until
    it is released and the driver or the experimenter resumes. Straight onto the bus: no session
    is consulted."""
    if rt is None or rt.session is None:
        raise Invalid("no deployment on this service's bus")
    rt.estop(True, body.reason or "experimenter")
    return {"estop": True}


@router.post("/estop/release")
def release(_: Experimenter, rt: Annotated[Any, Depends(get_runtime)]) -> dict[str, Any]:
    if rt is None or rt.session is None:
        raise Invalid("no deployment on this service's bus")
    rt.estop(False)
    return {"estop": False}


@router.get("/health")
def health(request: Request) -> dict[str, Any]:
    """Whether the service and its bus are up (no token needed: it says nothing private)."""
    rt = request.app.state.runtime
    return {
        "service": "ok",
        "bus": rt.bus_state() if rt is not None else "none",
        "estop": bool(rt is not None and rt.estop_active),
    }


# -- the pages' live view ------------------------------------------------------------------------

#: a comment line keeps an idle stream open through proxies and shows a dead one to the page
KEEPALIVE_S = 10.0


def get_hub(request: Request) -> LiveHub:
    return request.app.state.hub  # type: ignore[no-any-return]


Hub = Annotated[LiveHub, Depends(get_hub)]


@router.get(
    "/live/stream",
    response_class=StreamingResponse,
    responses={200: {"content": {"text/event-stream": {}}}},
)
async def stream(request: Request, _: Experimenter, hub: Hub) -> StreamingResponse:
    """The dashboard's live data as Server-Sent Events, read with fetch (the token goes in the
    Authorization header, never in the URL): first a `hello` (health, the attempt's track, the
    path so far), then `trace` samples (20 Hz at most), `health` (1 Hz) and events (obstacle
    hits, the emergency stop, a new attempt, surveillance answers), each one JSON object."""
    cid, client, hello = hub.add_client()

    async def events() -> AsyncIterator[str]:
        try:
            yield f"data: {hello}\n\n"
            while True:
                try:
                    text = await asyncio.wait_for(client.queue.get(), KEEPALIVE_S)
                except TimeoutError:
                    if await request.is_disconnected():
                        return
                    yield ": keep-alive\n\n"
                    continue
                yield f"data: {text}\n\n"
        finally:
            hub.remove_client(cid)

    return StreamingResponse(
        events(),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"},
    )


class Drawn(BaseModel):
    model_config = ConfigDict(extra="forbid")
    #: (trace sample id, milliseconds since the page drew it)
    frames: Annotated[
        list[tuple[Annotated[int, Field(ge=1, le=2**53)], Annotated[float, Field(ge=0, le=6e4)]]],
        Field(max_length=512),
    ]


@router.post("/live/drawn")
def drawn(_: Experimenter, hub: Hub, body: Drawn) -> dict[str, int]:
    """The page's account of when it drew the trace samples: the live view's latency."""
    return {"known": hub.drawn([(int(i), float(ms)) for i, ms in body.frames],
                               time.monotonic_ns())}  # fmt: skip


@router.get("/live/stats")
def live_stats(
    _: Experimenter,
    hub: Hub,
    last: Annotated[int | None, Query(ge=1, le=20_000, description="the last N samples")] = None,
) -> dict[str, Any]:
    """Bus message -> drawn latency of the pages (every sample kept, or the last N), pages
    watching, messages refused."""
    return hub.stats(last)
