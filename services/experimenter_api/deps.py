"""Dependencies of the routers: settings, store, sessions, bus runtime and the two kinds of
caller (the experimenter's bearer token; a participant's session token). Tests override them."""

from __future__ import annotations

import hmac
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Path, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from .sessions import SessionManager
from .settings import Settings
from .store import IdentityStore, Store

bearer = HTTPBearer(auto_error=False)
Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(bearer)]


def get_settings(request: Request) -> Settings:
    return request.app.state.settings  # type: ignore[no-any-return]


def get_store(request: Request) -> Store:
    return request.app.state.store  # type: ignore[no-any-return]


def get_identity(request: Request) -> IdentityStore:
    return request.app.state.identity  # type: ignore[no-any-return]


def get_sessions(request: Request) -> SessionManager:
    return request.app.state.sessions  # type: ignore[no-any-return]


def get_runtime(request: Request) -> Any:
    return request.app.state.runtime


def experimenter(request: Request, cred: Credentials) -> str:
    """The experimenter: 401 without a token, 403 with another one (a participant's)."""
    if cred is None:
        raise HTTPException(401, "experimenter token needed", {"WWW-Authenticate": "Bearer"})
    if not hmac.compare_digest(cred.credentials, request.app.state.token):
        raise HTTPException(403, "this token may not use the experimenter's endpoints")
    return "experimenter"


def participant(request: Request, cred: Credentials) -> int:
    """A participant's session (from its token): 401 without a token, 403 with another one."""
    if cred is None:
        raise HTTPException(401, "participant token needed", {"WWW-Authenticate": "Bearer"})
    sid = request.app.state.store.session_of_token(cred.credentials)
    if sid is None:
        raise HTTPException(403, "this token is no participant's session token")
    return int(sid)


Experimenter = Annotated[str, Depends(experimenter)]
ParticipantSession = Annotated[int, Depends(participant)]
Sessions = Annotated[SessionManager, Depends(get_sessions)]
StoreDep = Annotated[Store, Depends(get_store)]

#: a session id in a path (bounded: SQLite integers are 64-bit)
SessionId = Annotated[int, Path(ge=1, le=2**62, description="session id")]
