"""Exports: trials.csv and surveys.csv of a study, and each attempt's log (pseudonymous only:
nothing of the identity store is ever exported)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse, PlainTextResponse

from masc.lab.session import CODE

from ..deps import Experimenter, Sessions
from ..errors import Invalid, NotFound

router = APIRouter(prefix="/api/exports", tags=["exports"])


def _csv(cols: list[str], rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})
    return buf.getvalue()


@router.get("/{study}/trials.csv", response_class=PlainTextResponse)
def trials_csv(study: str, _: Experimenter, sessions: Sessions) -> PlainTextResponse:
    cols, rows, _s = sessions.rows(study)
    return PlainTextResponse(_csv(cols, rows), media_type="text/csv")


@router.get("/{study}/surveys.csv", response_class=PlainTextResponse)
def surveys_csv(study: str, _: Experimenter, sessions: Sessions) -> PlainTextResponse:
    _c, _r, rows = sessions.rows(study)
    cols = ["session", "participant", "step", "phase", "trial_index", "condition", "survey", "half"]
    for r in rows:
        cols += [k for k in r if k not in cols]
    return PlainTextResponse(_csv(cols, rows), media_type="text/csv")


def _log_path(sessions: Sessions, participant: str, trial_id: str, name: str) -> Path:
    if not CODE.match(participant) or not 0 < len(trial_id) <= 64:
        raise NotFound("no such log")
    if not all(c.isascii() and (c.isalnum() or c in "-_.") for c in trial_id) or trial_id[0] == ".":
        raise NotFound("no such log")
    return Path(sessions.data) / "logs" / participant / trial_id / name


@router.get("/logs/{participant}/{trial_id}/plot.png", response_class=FileResponse,
            responses={200: {"content": {"image/png": {}}}})  # fmt: skip
def trial_plot(
    participant: str, trial_id: str, _: Experimenter, sessions: Sessions
) -> FileResponse:
    """The attempt's figure (analysis.plots.trial_plot: path on the track, lateral error,
    torques, beta, w and speed), made from its log once and kept beside the service's data."""
    log = _log_path(sessions, participant, trial_id, "trial.mcap")
    if not log.is_file():
        raise NotFound(f"no log for {trial_id}")
    out = Path(sessions.data) / "plots" / participant / f"{trial_id}.png"
    if not out.is_file() or out.stat().st_mtime < log.stat().st_mtime:
        from analysis.plots import trial_plot as plot

        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_suffix(".tmp.png")
        try:
            plot(log, tmp, trial_id)
        except Exception as exc:  # a log without what the figure needs: say so, never a 5xx
            tmp.unlink(missing_ok=True)
            raise Invalid(f"no figure of {trial_id}: {type(exc).__name__}: {exc}") from None
        tmp.replace(out)
    return FileResponse(out, media_type="image/png", headers={"Cache-Control": "no-store"})


@router.get("/logs/{participant}/{trial_id}/{name}")
def log_file(
    participant: str, trial_id: str, name: str, _: Experimenter, sessions: Sessions
) -> FileResponse:
    if name not in ("trial.mcap", "metrics.json"):
        raise NotFound("no such log")
    path = _log_path(sessions, participant, trial_id, name)
    if not path.is_file():
        raise NotFound(f"no {name} for {trial_id}")
    return FileResponse(path, filename=f"{trial_id}-{name}")
