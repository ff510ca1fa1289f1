"""Trials of a session: start (at once, or when the pedal is pressed), restart, stop, abort."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends
from pydantic import BaseModel, ConfigDict, Field

from ..deps import Experimenter, SessionId, Sessions, get_runtime
from ..errors import Invalid

router = APIRouter(prefix="/api/sessions/{sid}", tags=["trials"])


class Start(BaseModel):
    model_config = ConfigDict(extra="forbid")
    #: pedal: the participant's pedal press starts it; auto: at once; experimenter: a second
    #: POST .../trial/go does
    start_on: Literal["pedal", "auto", "experimenter"] | None = None


class Reason(BaseModel):
    model_config = ConfigDict(extra="forbid")
    reason: Annotated[str, Field(max_length=256)] = ""


@router.post("/trial/start", status_code=202)
def start(sid: SessionId, _: Experimenter, sessions: Sessions, body: Start) -> dict[str, Any]:
    due = sessions.start_trial(sid, body.start_on or "pedal")
    return {"trial_id": due.trial_id, "state": sessions.state(sid)}


@router.post("/trial/go", status_code=202)
def go(sid: SessionId, _: Experimenter, sessions: Sessions) -> dict[str, Any]:
    sessions.control(sid, "start")
    return sessions.state(sid)


@router.post("/trial/restart", status_code=202)
def restart(sid: SessionId, _: Experimenter, sessions: Sessions, body: Reason) -> dict[str, Any]:
    sessions.control(sid, "restart", body.reason)
    return sessions.state(sid)


@router.post("/trial/stop", status_code=202)
def stop(sid: SessionId, _: Experimenter, sessions: Sessions, body: Reason) -> dict[str, Any]:
    """End the attempt now and keep it (it counts as run: the session moves on)."""
    sessions.control(sid, "stop", body.reason)
    return sessions.state(sid)


@router.post("/trial/resume", status_code=202)
def resume(
    sid: SessionId, _: Experimenter, sessions: Sessions, rt: Annotated[Any, Depends(get_runtime)]
) -> dict[str, Any]:
    """Let the torque path of the attempt under way engage again after a fault (where the
    study's `reengage` allows the experimenter)."""
    running = sessions.state(sid)["running"]
    if running is None:
        raise Invalid("no attempt under way")
    if rt is None or rt.session is None:
        raise Invalid("no deployment on this service's bus")
    rt.resume(running)
    return sessions.state(sid)


@router.get("/attempts")
def attempts(sid: SessionId, _: Experimenter, sessions: Sessions) -> list[dict[str, Any]]:
    return sessions.attempts(sid)
