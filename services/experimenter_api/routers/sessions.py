"""Sessions: a participant's way through a study, step by step (the session engine)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Request
from pydantic import BaseModel, ConfigDict, Field

from ..deps import Experimenter, SessionId, Sessions, StoreDep, get_runtime
from ..errors import Invalid

router = APIRouter(prefix="/api/sessions", tags=["sessions"])


class NewSession(BaseModel):
    model_config = ConfigDict(extra="forbid")
    participant: Annotated[str, Field(max_length=16)]
    study: Annotated[str, Field(max_length=64)]
    seed: Annotated[int, Field(ge=0, le=2**31 - 1)] = 0
    #: a person, or the simulated participant (in silico, or in real time on the rig)
    kind: Literal["human", "simulated"] = "human"
    executor: Literal["realtime", "inprocess"] = "realtime"
    training: bool = True
    #: TrialConfig fields for every trial (e.g. autonomy substitutes, a time cap for a demo)
    overrides: dict[str, Any] = Field(default_factory=dict)
    population: Annotated[str, Field(max_length=32)] = "default"


class SetupResult(BaseModel):
    model_config = ConfigDict(extra="forbid")
    ok: bool = True
    result: dict[str, float | int | str | bool | None] = Field(default_factory=dict)
    #: wheel: measure it now from the wheel gateway's readings (the result and ok come from it);
    #: pupil_baseline: record it from the eye tracker (in the background: the state's
    #: `measuring` shows its progress, the step is journaled when the recordings end)
    measure: bool = False


class Reason(BaseModel):
    model_config = ConfigDict(extra="forbid")
    reason: Annotated[str, Field(max_length=256)] = ""


@router.post("", status_code=201)
def create_session(_: Experimenter, sessions: Sessions, body: NewSession) -> dict[str, Any]:
    over = dict(body.overrides)
    if body.population != "default":
        over["population"] = body.population
    sid, token = sessions.create(
        body.participant,
        body.study,
        body.seed,
        body.kind,
        body.executor,
        {"training": body.training, "overrides": over, "population": body.population},
    )
    return {"id": sid, "participant_token": token, "state": sessions.state(sid)}


@router.get("")
def list_sessions(_: Experimenter, store: StoreDep) -> list[dict[str, Any]]:
    return [
        {k: s[k] for k in ("id", "participant", "study", "kind", "executor", "ended")}
        for s in store.sessions()
    ]


@router.get("/{sid}")
def get_session(sid: SessionId, _: Experimenter, sessions: Sessions) -> dict[str, Any]:
    return sessions.state(sid)


@router.get("/{sid}/token")
def participant_token(sid: SessionId, _: Experimenter, store: StoreDep) -> dict[str, str]:
    return {"participant_token": store.session(sid)["token"]}


@router.post("/{sid}/pairing", status_code=201)
def pairing(sid: SessionId, request: Request, _: Experimenter, store: StoreDep) -> dict[str, Any]:
    """A one-time code that opens the participant's survey page for this session (pairing.py):
    shown as a link and a QR code of /survey#pair=CODE, or typed on the page."""
    store.session(sid)  # 404 for an unknown session
    pair = request.app.state.pairing
    code, ttl = pair.issue(sid)
    return {"code": pair.pretty(code), "expires_in_s": ttl, "path": f"/survey#pair={code}"}


@router.post("/{sid}/setup/{step}")
def setup(
    sid: SessionId,
    step: str,
    _: Experimenter,
    sessions: Sessions,
    runtime: Annotated[Any, Depends(get_runtime)],
    body: SetupResult,
) -> dict[str, Any]:
    result, ok = dict(body.result), body.ok
    if body.measure:
        if step not in ("wheel", "pupil_baseline"):
            raise Invalid(f"only the wheel and the pupil baseline are measured here, not {step!r}")
        if runtime is None or runtime.bus is None:
            raise Invalid(f"no deployment to measure the {step.replace('_', ' ')} on")
        # measured in the session's worker (the wheel 4 s, the pupil baseline a minute or
        # more), its progress in the state; the result is journaled when it ends
        if step == "pupil_baseline":
            detail = sessions.state(sid)["due"].get("detail", {})
            n, secs = int(detail.get("recordings", 2)), float(detail.get("seconds", 30.0))
            sessions.measure(sid, step, lambda progress: runtime.measure_pupil(n, secs, progress))
        else:
            sessions.measure(sid, step, lambda progress: runtime.measure_wheel(progress=progress))
        return {**sessions.state(sid), "setup": {"step": step, "measuring": True}}
    sessions.act(sid, lambda s: s.setup(step, result, ok), "experimenter", f"setup-{step}")
    return {**sessions.state(sid), "setup": {"step": step, "ok": ok, "result": result}}


@router.post("/{sid}/break-done")
def break_done(sid: SessionId, _: Experimenter, sessions: Sessions) -> dict[str, Any]:
    sessions.act(sid, lambda s: s.break_done(), "experimenter", "break-done")
    return sessions.state(sid)


@router.post("/{sid}/skip")
def skip(sid: SessionId, _: Experimenter, sessions: Sessions, body: Reason) -> dict[str, Any]:
    sessions.act(sid, lambda s: s.skip(body.reason), "experimenter", "skip")
    return sessions.state(sid)


@router.post("/{sid}/abort")
def abort(sid: SessionId, _: Experimenter, sessions: Sessions, body: Reason) -> dict[str, Any]:
    sessions.control(sid, "abort", body.reason)
    return sessions.state(sid)


@router.post("/{sid}/simulate", status_code=202)
def simulate(sid: SessionId, _: Experimenter, sessions: Sessions) -> dict[str, Any]:
    """Run an in-silico session (simulated participant, in-process) to its end."""
    st = sessions.live(sid)
    sessions.simulate(sid, st.options.get("population", "default"))
    return sessions.state(sid)


@router.get("/{sid}/events")
def events(sid: SessionId, _: Experimenter, store: StoreDep) -> list[dict[str, Any]]:
    return store.events(sid)
