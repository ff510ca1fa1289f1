"""The participant's side: what is due, consent, and survey pages (participant token only)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends
from pydantic import BaseModel, ConfigDict, Field

from schemas.survey import SURVEYS, SurveyAnswer

from ..deps import ParticipantSession, Sessions, get_identity
from ..store import IdentityStore

router = APIRouter(prefix="/api/participant", tags=["surveys"])


class Consent(BaseModel):
    model_config = ConfigDict(extra="forbid")
    agree: bool
    #: a name the lab asks for on its consent form goes to the identity store only
    name: Annotated[str, Field(max_length=200)] = ""


class Submission(BaseModel):
    model_config = ConfigDict(extra="forbid")
    #: the pages of the step, in order
    answers: Annotated[list[SurveyAnswer], Field(min_length=1, max_length=8)]
    #: idempotency key: a second submission with the same key is stored once
    key: Annotated[str, Field(min_length=8, max_length=64, pattern=r"^[A-Za-z0-9_-]+$")]


@router.get("/state")
def state(sid: ParticipantSession, sessions: Sessions) -> dict[str, Any]:
    st = sessions.state(sid)
    due = st["due"]
    view: dict[str, Any] = {"due": due, "progress": st["progress"], "phase": st["phase"]}
    if due["kind"] == "survey":
        view["surveys"] = {p["survey"]: SURVEYS[p["survey"]].model_dump() for p in due["pages"]}
    elif due["kind"] == "consent":
        view["surveys"] = {"consent": SURVEYS["consent"].model_dump()}
    return view


@router.post("/consent")
def consent(
    sid: ParticipantSession,
    sessions: Sessions,
    identity: Annotated[IdentityStore, Depends(get_identity)],
    body: Consent,
) -> dict[str, Any]:
    if body.name:
        identity.put(sessions.live(sid).engine.participant, {"name": body.name})
    sessions.consent(sid, body.agree)
    return {"due": sessions.state(sid)["due"]}


@router.post("/surveys/{step}")
def submit(
    step: str, sid: ParticipantSession, sessions: Sessions, body: Submission
) -> dict[str, Any]:
    stored = sessions.survey(sid, step, list(body.answers), body.key)
    return {"stored": stored, "due": sessions.state(sid)["due"]}
