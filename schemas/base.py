"""Base types of the one schema tree.

Every message on the bus is a pydantic model derived from :class:`Message`. The model *is* the
contract: Python types, strict validation (no extra fields, no coercion, finite floats, bounds) and
the JSON Schema written into MCAP logs all come from it.
"""

from __future__ import annotations

from typing import Annotated, Any, ClassVar

from pydantic import BaseModel, ConfigDict, Field

#: Largest payload any decoder accepts (bytes). Larger payloads are rejected before parsing.
MAX_PAYLOAD_BYTES = 64 * 1024

STRICT = ConfigDict(extra="forbid", strict=True, allow_inf_nan=False, validate_default=False)

Prob = Annotated[float, Field(ge=0.0, le=1.0)]
Workload = Annotated[float, Field(ge=0.0, le=100.0)]
NonNeg = Annotated[float, Field(ge=0.0)]
Seq = Annotated[int, Field(ge=0, le=2**63 - 1)]


class Strict(BaseModel):
    model_config = STRICT


class Header(Strict):
    """Envelope carried by every message. Immutable: a message gets a new one when it is
    stamped, so the unstamped placeholders can be shared."""

    model_config = ConfigDict(**STRICT, frozen=True)

    #: bounded so that every field fits the log's 64-bit times (a larger value is refused by the
    #: decoder instead of failing the recorder)
    t_mono_ns: Annotated[
        int,
        Field(
            ge=0,
            le=2**63 - 1,
            description="publish time on the lab's time base (the sim host's monotonic clock), ns",
        ),
    ]
    t_sim_s: Annotated[
        float, Field(ge=0.0, le=1e9, description="simulated trial time at publish, s")
    ]
    seq: Seq = Field(description="per-publisher, per-key sequence number, starts at 1")
    valid: bool = Field(description="publisher vouches for the content (inputs alive and valid)")
    trial_id: Annotated[str, Field(max_length=64, pattern=r"^[A-Za-z0-9_.-]{0,64}$")]
    source: Annotated[
        str, Field(max_length=64, pattern=r"^[a-z0-9_]{0,64}$", description="publishing service")
    ]


_UNSTAMPED = {
    v: Header(t_mono_ns=0, t_sim_s=0.0, seq=0, valid=v, trial_id="", source="")
    for v in (True, False)
}


#: Placeholder header for messages built by pure cores; the bus shell stamps the real one.
#: One shared (immutable) instance per `valid`: the cores build one message per topic and tick.
def unstamped(valid: bool = True) -> Header:
    return _UNSTAMPED[bool(valid)]


class Message(Strict):
    """Base of every bus message: an envelope plus typed, unit-suffixed fields."""

    header: Header
    #: Short human description used in docs and the MCAP schema title.
    doc: ClassVar[str] = ""

    @classmethod
    def zeroed_fields(cls) -> dict[str, Any]:
        """An unstamped header, every float field 0.0 and every bool False: the base of the
        `neutral()` builders of scripted messages."""
        out: dict[str, Any] = {"header": unstamped()}
        for name, f in cls.model_fields.items():
            if f.annotation is float:
                out[name] = 0.0
            elif f.annotation is bool:
                out[name] = False
        return out
