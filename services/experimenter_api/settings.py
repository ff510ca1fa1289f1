"""Settings of the experimenter service (one validated model; `masc serve` fills it)."""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field


class Settings(BaseModel):
    model_config = ConfigDict(extra="forbid")

    #: where the store, the identity store and every attempt's log live
    data: Path = Path("runs/lab")
    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=0, le=65535)] = 8000
    #: the deployment profile whose processes this host supervises (None: another host does,
    #: or no real-time trials are run)
    profile: str | None = "all-in-one"
    #: the router's port (None: the profile's)
    router_port: Annotated[int, Field(ge=0, le=65535)] | None = None
    #: endpoints of the lab router (default: the profile's, with router_port)
    connect: list[str] = Field(default_factory=list)
    #: start the profile's processes under a supervisor process of their own
    supervise: bool = True
    #: the experimenter's bearer token (default: DATA/experimenter.token, made at first start)
    token: str | None = None
    #: origins allowed to call the API from a browser (the pages are served from here)
    cors_origins: list[str] = Field(default_factory=list)
    #: how a real-time attempt starts when the request does not say
    start_on: Literal["pedal", "auto", "experimenter"] = "pedal"

    def experimenter_token(self) -> str:
        """The bearer token of the experimenter (created with mode 0600 at the first start)."""
        if self.token:
            return self.token
        path = self.data / "experimenter.token"
        if path.exists():
            return path.read_text().strip()
        self.data.mkdir(parents=True, exist_ok=True)
        tok = secrets.token_urlsafe(24)
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "w") as fh:
            fh.write(tok + "\n")
        return tok
