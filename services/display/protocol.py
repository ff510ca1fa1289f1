"""What a page may send over the display's WebSocket (validated strictly; anything else is
refused and counted). Server -> page messages are plain JSON built by the core (`hello`,
`frame`, `replay`, `steering`)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, TypeAdapter

from schemas.base import Strict
from schemas.display import Theme

Ms = Annotated[float, Field(ge=0.0, le=60_000.0)]
Count = Annotated[int, Field(ge=0, le=10**9)]


class Ready(Strict):
    """The page built its scene."""

    type: Literal["ready"]
    renderer: Annotated[str, Field(max_length=256)]
    theme: Theme
    width_px: Annotated[int, Field(ge=1, le=16384)]
    height_px: Annotated[int, Field(ge=1, le=16384)]


class Input(Strict):
    """Steering input state: keys held and the gamepad axis (None without a gamepad)."""

    type: Literal["input"]
    left: bool
    right: bool
    axis: Annotated[float, Field(ge=-1.0, le=1.0)] | None = None


class Drawn(Strict):
    """Frame n was drawn `since_draw_ms` ago and first presented `since_present_ms` ago (at the
    next animation frame), both measured when this report was sent."""

    type: Literal["drawn"]
    n: Count
    since_draw_ms: Ms
    since_present_ms: Ms


class Status(Strict):
    """The page's own measurements, once a second."""

    type: Literal["status"]
    achieved_hz: Annotated[float, Field(ge=0.0, le=1000.0)]
    frames_drawn: Count
    frames_presented: Count
    visible: bool
    animation_hz: Annotated[float, Field(ge=0.0, le=1000.0)]


class Answer(Strict):
    """A surveillance answer from the combined page (its keys are the surveillance task's)."""

    type: Literal["answer"]
    answer: Literal["danger", "clear"]


class Replay(Strict):
    """Replay control: play, pause, or seek to t_s (trial time)."""

    type: Literal["replay"]
    command: Literal["play", "pause", "seek"]
    t_s: Annotated[float, Field(ge=0.0, le=86_400.0)] | None = None


PageMessage = Annotated[
    Ready | Input | Drawn | Status | Answer | Replay, Field(discriminator="type")
]
PAGE_MESSAGE: TypeAdapter[PageMessage] = TypeAdapter(PageMessage)
#: Largest page message accepted (bytes)
MAX_PAGE_MESSAGE_BYTES = 4096
