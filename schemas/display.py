"""Driver display messages (services/display)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .base import Message, NonNeg

Count = Annotated[int, Field(ge=0)]
Theme = Literal["road", "offroad"]
#: where the display's steering torque comes from: off (someone else drives, or disabled),
#: idle (no page holds input), keyboard or gamepad
SteeringSource = Literal["off", "idle", "keyboard", "gamepad"]


class DisplayStatus(Message):
    """The driver display (1 Hz): the refresh rate the trial sets, the rate at which the picture
    in the participant's page actually changed (measured in the page), and what draws it."""

    theme: Theme
    refresh_hz: Annotated[float, Field(gt=0.0, le=240.0)] = Field(
        description="the trial condition (TrialConfig.refresh_hz)"
    )
    clients: Count = Field(description="pages connected (driver and observer pages)")
    frames_sent: Count = Field(description="frames the sample-and-hold scheduler emitted")
    frames_drawn: Count = Field(description="frames the driver page drew (cumulative)")
    frames_presented: Count = Field(
        description="distinct frames the driver page presented (an animation frame showed a new "
        "picture; two frames drawn within one monitor refresh count once)"
    )
    achieved_hz: NonNeg = Field(
        description="distinct frames presented per second over the page's last window; 0 with "
        "no driver page"
    )
    page_visible: bool = Field(description="the driver page is the visible tab")
    renderer: Annotated[str, Field(max_length=256)] = Field(
        description="WebGL renderer string of the driver page ('' with no page)"
    )
    latency_p50_ms: NonNeg | None = Field(
        description="vehicle state published -> frame drawn, median over the last frames"
    )
    latency_p95_ms: NonNeg | None
    steering: SteeringSource
