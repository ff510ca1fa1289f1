"""Control consolidation messages (services/arbiter)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from .base import Message, Prob, Workload
from .wheel import Torque

Consolidation = Literal["none", "adaptive", "torque-adaptive", "modified"]


class ArbiterOutput(Message):
    """Everything the consolidation used and produced in one cycle (Eq. 3.1, 3.2, 3.4)."""

    consolidation: Consolidation
    beta: Annotated[float, Field(ge=0.0, le=2.5)]
    tau_a_nm: Torque = Field(description="autonomy torque from the PID")
    tau_h_nm: Torque
    tau_hat: float = Field(description="tau_h / tau_h_max")
    tau_h_beta_nm: Torque | None = Field(
        default=None,
        description="the torque that entered beta (Eq. 3.2/3.4): |tau_h| low-passed "
        "(config/arbiter.yaml tau_h_filter), or tau_h as measured; "
        "beta = f(w, this / tau_h_max, e)",
    )
    tau_ff_nm: Torque = Field(description="beta * tau_a, sent to the wheel")
    delta_a_rad: float = Field(description="autonomy's road-wheel angle at the current time")
    delta_c_rad: float = Field(description="road-wheel angle from the wheel angle")
    w: Workload | None = None
    e: Prob | None = None
    workload_ok: bool
    plan_ok: bool
    wheel_ok: bool
    flags: Annotated[list[Annotated[str, Field(max_length=48)]], Field(max_length=16)]
