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
from ..errors import NotFound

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


@router.get("/logs/{participant}/{trial_id}/{name}")
def log_file(
    participant: str, trial_id: str, name: str, _: Experimenter, sessions: Sessions
) -> FileResponse:
    if not CODE.match(participant) or name not in ("trial.mcap", "metrics.json"):
        raise NotFound("no such log")
    if not all(c.isalnum() or c in "-_." for c in trial_id) or trial_id.startswith("."):
        raise NotFound("no such log")
    path = Path(sessions.data) / "logs" / participant / trial_id / name
    if not path.is_file():
        raise NotFound(f"no {name} for {trial_id}")
    return FileResponse(path, filename=f"{trial_id}-{name}")
