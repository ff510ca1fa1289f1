"""Studies: the presets and custom studies, validated by the same rules as masc.lab.studies."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Body, Query
from pydantic import ValidationError

from masc.lab.studies import Study

from ..deps import Experimenter, Sessions, StoreDep
from ..errors import Invalid

router = APIRouter(prefix="/api/studies", tags=["studies"])


def _summary(st: Study) -> dict[str, Any]:
    return {
        "name": st.name,
        "title": st.title,
        "participants": st.participants,
        "conditions": st.condition_ids,
        "factors": {f.name: [lv.id for lv in f.levels] for f in st.factors},
        "surveys": list(st.surveys),
        "surveys_per_half": list(st.surveys_per_half),
        "training": [t.label for t in st.training],
        "expected_minutes": st.session.expected_minutes,
    }


@router.get("")
def list_studies(_: Experimenter, sessions: Sessions) -> list[dict[str, Any]]:
    return [_summary(sessions.study(n)) for n in sessions.study_names()]


@router.get("/{name}")
def get_study(name: str, _: Experimenter, sessions: Sessions) -> dict[str, Any]:
    st = sessions.study(name)
    return {**_summary(st), "definition": st.model_dump(mode="json")}


@router.post("", status_code=201)
def create_study(
    _: Experimenter,
    sessions: Sessions,
    store: StoreDep,
    study: Annotated[dict[str, Any], Body(description="a study in the studies/*.yaml format")],
) -> dict[str, Any]:
    try:
        st = Study.model_validate(study)
    except ValidationError as exc:
        msgs = [
            f"{'.'.join(str(x) for x in e['loc']) or '(study)'}: {e['msg']}"
            for e in exc.errors(include_url=False)
        ]
        raise Invalid("invalid study: " + "; ".join(msgs)) from None
    if st.name in sessions.study_names():
        raise Invalid(f"a study named {st.name!r} exists already")
    store.add_study(st.name, st.model_dump(mode="json"))
    return _summary(st)


@router.get("/{name}/schedule")
def schedule(
    name: str,
    _: Experimenter,
    sessions: Sessions,
    participants: Annotated[int | None, Query(ge=1, le=1000)] = None,
) -> dict[str, list[str]]:
    st = sessions.study(name)
    return st.schedule(participants or st.participants)
