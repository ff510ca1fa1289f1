"""The participant's side: what is due, consent, and survey pages (participant token only)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Request
from pydantic import BaseModel, ConfigDict, Field

from schemas.survey import SURVEYS, TLX_PAIRS, SurveyAnswer

from ..deps import ParticipantSession, Sessions, StoreDep, get_identity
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


class Pair(BaseModel):
    model_config = ConfigDict(extra="forbid")
    #: the code the dashboard shows (dashes and spaces ignored, any case)
    code: Annotated[str, Field(min_length=4, max_length=24)]


@router.post("/pair")
def pair(request: Request, store: StoreDep, body: Pair) -> dict[str, Any]:
    """Trade a one-time pairing code for the session's participant token (no token needed: the
    code is the credential; it works once)."""
    sid = request.app.state.pairing.redeem(body.code)
    if sid is None:
        raise HTTPException(403, "unknown, used or expired code: ask the experimenter for another")
    row = store.session(sid)
    store.log("participant", "paired", {}, sid)
    return {"participant_token": row["token"], "participant": row["participant"]}


@router.get("/state")
def state(sid: ParticipantSession, sessions: Sessions) -> dict[str, Any]:
    st = sessions.state(sid)
    due = st["due"]
    view: dict[str, Any] = {"due": due, "progress": st["progress"], "phase": st["phase"]}
    if due["kind"] == "survey":
        view["surveys"] = {p["survey"]: SURVEYS[p["survey"]].model_dump() for p in due["pages"]}
        if any(p["pairwise"] for p in due["pages"]):
            #: the pairs in the order the answer lists their winners
            view["tlx_pairs"] = [list(pr) for pr in TLX_PAIRS]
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
