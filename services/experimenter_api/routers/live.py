"""Live state for the pages: the service and its bus (health)."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Request

router = APIRouter(prefix="/api", tags=["live"])


@router.get("/health")
def health(request: Request) -> dict[str, Any]:
    """Whether the service and its bus are up (no token needed: it says nothing private)."""
    rt = request.app.state.runtime
    return {"service": "ok", "bus": rt.bus_state() if rt is not None else "none"}
