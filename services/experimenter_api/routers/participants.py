"""Participants: pseudonymous codes (sub-XX); an identity, if the lab keeps one at all, goes to
the identity store only."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends
from pydantic import BaseModel, ConfigDict, Field

from masc.lab.session import participant_number

from ..deps import Experimenter, StoreDep, get_identity
from ..errors import Invalid, NotFound
from ..store import IdentityStore

router = APIRouter(prefix="/api/participants", tags=["participants"])


class NewParticipant(BaseModel):
    model_config = ConfigDict(extra="forbid")
    #: sub-<number>[letters]; default: the next free number
    code: Annotated[str, Field(max_length=16)] | None = None


class Identity(BaseModel):
    model_config = ConfigDict(extra="forbid")
    name: Annotated[str, Field(max_length=200)] = ""
    email: Annotated[str, Field(max_length=200)] = ""
    phone: Annotated[str, Field(max_length=50)] = ""


@router.get("")
def list_participants(_: Experimenter, store: StoreDep) -> list[dict[str, Any]]:
    by: dict[str, list[dict[str, Any]]] = {}
    for s in store.sessions():
        by.setdefault(s["participant"], []).append(
            {"id": s["id"], "study": s["study"], "kind": s["kind"], "ended": s["ended"]}
        )
    return [{"code": c, "sessions": by.get(c, [])} for c in store.participants()]


@router.post("", status_code=201)
def add_participant(_: Experimenter, store: StoreDep, body: NewParticipant) -> dict[str, str]:
    code = body.code
    if code is None:
        used = {participant_number(c) for c in store.participants()}
        n = next(k for k in range(1, 10_000) if k not in used)
        code = f"sub-{n:02d}"
    try:
        participant_number(code)
    except ValueError as exc:
        raise Invalid(str(exc)) from None
    store.add_participant(code)
    store.log("experimenter", "participant-added", {"code": code})
    return {"code": code}


@router.put("/{code}/identity", status_code=204)
def set_identity(
    code: str,
    _: Experimenter,
    store: StoreDep,
    identity: Annotated[IdentityStore, Depends(get_identity)],
    body: Identity,
) -> None:
    if not store.has_participant(code):
        raise NotFound(f"no participant {code}")
    identity.put(code, body.model_dump())
    store.log("experimenter", "identity-kept", {"code": code})  # what was kept is not logged
