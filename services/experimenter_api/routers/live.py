"""Live state for the pages: the service and its bus (health)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from pydantic import BaseModel, ConfigDict, Field

from ..deps import Experimenter, get_runtime
from ..errors import Invalid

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
