"""Questionnaires: one definition of every survey a session asks, shared by the participant UI,
the experimenter API, the store and the simulated participant (which answers the same objects).

Each survey is a list of items with their ranges; a response is validated against its definition
(`validate`) and scored (`score`) here only. Sources of the instruments:

- NASA-TLX (Hart & Staveland 1988): six subscales 0-100 in steps of 5 with the standard anchors;
  raw TLX = the mean of the six; the optional 15 pairwise comparisons give each subscale a weight
  (times chosen, 0-5, summing to 15) and the weighted score = sum(weight x rating) / 15.
- Uni-dimensional workload scale: 0-20 (21 points, like a TLX subscale; the reference study's trial
  means reached 15, so its range was at least 0-20) and trust scale 1-7 (Muir & Moray 1996).
- Checklist for trust between people and automation (Jian, Bisantz & Drury 2000): 12 items on a
  7-point scale; items 1-5 measure distrust and are reverse-scored (8 - x) in the trust score
  (the mean of the 12).
- Simulator Sickness Questionnaire (Kennedy, Lane, Berbaum & Lilienthal 1993): 16 symptoms rated
  0-3; nausea (N), oculomotor (O) and disorientation (D) sums weighted 9.54, 7.58 and 13.92, total
  = (N + O + D raw sums) x 3.74.
- Demographics (age, years of driving: spec section 5) and informed consent.
"""

from __future__ import annotations

import itertools
import math
from typing import Annotated, Literal

from pydantic import Field

from .base import Message, Strict

SurveyId = Literal[
    "consent", "demographics", "ssq", "nasa_tlx", "workload_scale", "trust_scale", "jian_trust"
]
ItemKind = Literal["scale", "boolean", "number"]
Value = int | float | bool


class SurveyError(ValueError):
    """A response that does not fit its survey, with a message a person can act on."""


class Item(Strict):
    id: Annotated[str, Field(pattern=r"^[a-z][a-z0-9_]{0,31}$")]
    text: str
    kind: ItemKind = "scale"
    min: float | None = None
    max: float | None = None
    step: float | None = None
    #: labels of the two ends of a scale (low, high)
    anchors: tuple[str, str] | None = None
    #: labels of every point of a short scale (SSQ: none, slight, moderate, severe)
    labels: list[str] | None = None
    #: a distrust item of the Jian checklist, scored 8 - x
    reverse: bool = False
    #: a boolean item that must be true (consent)
    must_be_true: bool = False
    #: SSQ subscales this symptom counts towards
    ssq: tuple[Literal["N", "O", "D"], ...] = ()

    def points(self) -> list[float]:
        if self.kind != "scale" or self.min is None or self.max is None or not self.step:
            return []
        n = round((self.max - self.min) / self.step)
        return [self.min + i * self.step for i in range(n + 1)]


class SurveyDef(Strict):
    id: SurveyId
    title: str
    instructions: str
    items: list[Item]
    #: NASA-TLX: the 15 pairwise comparisons may follow the ratings
    pairwise: bool = False
    source: str = ""


def _tlx_item(sid: str, text: str, low: str = "Very low", high: str = "Very high") -> Item:
    return Item(id=sid, text=text, min=0, max=100, step=5, anchors=(low, high))


TLX_SUBSCALES: tuple[str, ...] = (
    "mental", "physical", "temporal", "performance", "effort", "frustration"
)  # fmt: skip
#: The 15 pairs of subscales in a fixed order (each response names the winner of each pair).
TLX_PAIRS: tuple[tuple[str, str], ...] = tuple(itertools.combinations(TLX_SUBSCALES, 2))

_SSQ = [
    ("general_discomfort", "General discomfort", ("N", "O")),
    ("fatigue", "Fatigue", ("O",)),
    ("headache", "Headache", ("O",)),
    ("eye_strain", "Eye strain", ("O",)),
    ("difficulty_focusing", "Difficulty focusing", ("O", "D")),
    ("increased_salivation", "Increased salivation", ("N",)),
    ("sweating", "Sweating", ("N",)),
    ("nausea", "Nausea", ("N", "D")),
    ("difficulty_concentrating", "Difficulty concentrating", ("N", "O")),
    ("fullness_of_head", "Fullness of head", ("D",)),
    ("blurred_vision", "Blurred vision", ("O", "D")),
    ("dizzy_eyes_open", "Dizzy (eyes open)", ("D",)),
    ("dizzy_eyes_closed", "Dizzy (eyes closed)", ("D",)),
    ("vertigo", "Vertigo", ("D",)),
    ("stomach_awareness", "Stomach awareness", ("N",)),
    ("burping", "Burping", ("N",)),
]
SSQ_WEIGHTS = {"N": 9.54, "O": 7.58, "D": 13.92}
SSQ_TOTAL_WEIGHT = 3.74

_JIAN = [
    "The system is deceptive",
    "The system behaves in an underhanded manner",
    "I am suspicious of the system's intent, action, or outputs",
    "I am wary of the system",
    "The system's actions will have a harmful or injurious outcome",
    "I am confident in the system",
    "The system provides security",
    "The system has integrity",
    "The system is dependable",
    "The system is reliable",
    "I can trust the system",
    "I am familiar with the system",
]

SURVEYS: dict[str, SurveyDef] = {
    s.id: s
    for s in [
        SurveyDef(
            id="consent",
            title="Informed consent",
            instructions=(
                "Please read the information sheet the experimenter gave you. You may stop at any "
                "time without giving a reason."
            ),
            items=[
                Item(
                    id="agree",
                    text="I have read the information sheet and agree to take part",
                    kind="boolean",
                    must_be_true=True,
                )
            ],
        ),
        SurveyDef(
            id="demographics",
            title="About you",
            instructions="Two questions about you.",
            items=[
                Item(id="age", text="Age (years)", kind="number", min=16, max=110, step=1),
                Item(
                    id="driving_years",
                    text="Years of driving experience",
                    kind="number",
                    min=0,
                    max=95,
                    step=0.5,
                ),
            ],
        ),
        SurveyDef(
            id="ssq",
            title="How do you feel right now?",
            instructions="Rate how much each symptom affects you right now.",
            items=[
                Item(
                    id=i,
                    text=t,
                    min=0,
                    max=3,
                    step=1,
                    labels=["None", "Slight", "Moderate", "Severe"],
                    ssq=s,  # type: ignore[arg-type]
                )
                for i, t, s in _SSQ
            ],
            source="Kennedy, Lane, Berbaum & Lilienthal 1993",
        ),
        SurveyDef(
            id="nasa_tlx",
            title="NASA Task Load Index",
            instructions="Rate the trial you just drove on each scale.",
            items=[
                _tlx_item("mental", "Mental demand: how mentally demanding was the task?"),
                _tlx_item("physical", "Physical demand: how physically demanding was the task?"),
                _tlx_item(
                    "temporal", "Temporal demand: how hurried or rushed was the pace of the task?"
                ),
                _tlx_item(
                    "performance",
                    "Performance: how successful were you in accomplishing what you were asked?",
                    "Perfect",
                    "Failure",
                ),
                _tlx_item(
                    "effort", "Effort: how hard did you have to work to reach your performance?"
                ),
                _tlx_item(
                    "frustration",
                    "Frustration: how insecure, discouraged, irritated, stressed or annoyed were "
                    "you?",
                ),
            ],
            pairwise=True,
            source="Hart & Staveland 1988",
        ),
        SurveyDef(
            id="workload_scale",
            title="Workload",
            instructions="How much workload did you experience?",
            items=[
                Item(
                    id="workload",
                    text="Workload",
                    min=0,
                    max=20,
                    step=1,
                    anchors=("Very low", "Very high"),
                )
            ],
        ),
        SurveyDef(
            id="trust_scale",
            title="Trust",
            instructions="How much did you trust the automation?",
            items=[
                Item(
                    id="trust",
                    text="Trust in the automation",
                    min=1,
                    max=7,
                    step=1,
                    anchors=("Not at all", "Completely"),
                )
            ],
            source="Muir & Moray 1996",
        ),
        SurveyDef(
            id="jian_trust",
            title="Trust in the automation",
            instructions="How much do you agree with each statement about the automation?",
            items=[
                Item(
                    id=f"item{i + 1:02d}",
                    text=t,
                    min=1,
                    max=7,
                    step=1,
                    anchors=("Not at all", "Extremely"),
                    reverse=i < 5,
                )
                for i, t in enumerate(_JIAN)
            ],
            source="Jian, Bisantz & Drury 2000",
        ),
    ]
}


class SurveyAnswer(Strict):
    """One completed survey page as a participant (or the simulated one) submits it."""

    survey: SurveyId
    answers: dict[Annotated[str, Field(max_length=32)], Value] = Field(max_length=64)
    #: NASA-TLX only: the winner of each pair of TLX_PAIRS, in that order (empty: not asked)
    pairwise: Annotated[list[str], Field(max_length=15)] = Field(default_factory=list)
    #: the half of the track the page is about (per-half surveys), else None
    half: Literal[1, 2] | None = None


def _check_value(item: Item, v: Value) -> Value:
    if item.kind == "boolean":
        if not isinstance(v, bool):
            raise SurveyError(f"{item.id}: answer yes or no (true/false), got {v!r}")
        if item.must_be_true and not v:
            raise SurveyError(f"{item.id}: must be agreed to go on")
        return v
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise SurveyError(f"{item.id}: a number is needed, got {v!r}")
    lo, hi = item.min, item.max
    if (lo is not None and v < lo) or (hi is not None and v > hi):
        raise SurveyError(f"{item.id}: {v} is outside {lo:g}..{hi:g}")
    if item.step:
        base = lo if lo is not None else 0.0
        k = (v - base) / item.step
        if abs(k - round(k)) > 1e-6:
            raise SurveyError(f"{item.id}: {v} is not on the scale (steps of {item.step:g})")
    return v


def validate(answer: SurveyAnswer) -> SurveyAnswer:
    """The answer if it fits its survey (every item answered, each in range and on the scale, no
    unknown item, a complete pairwise set or none); else SurveyError saying what is wrong."""
    d = SURVEYS[answer.survey]
    known = {it.id for it in d.items}
    extra = sorted(set(answer.answers) - known)
    if extra:
        raise SurveyError(f"{d.id}: unknown items {extra}; items are {sorted(known)}")
    missing = [it.id for it in d.items if it.id not in answer.answers]
    if missing:
        raise SurveyError(f"{d.id}: please answer {missing}")
    for it in d.items:
        _check_value(it, answer.answers[it.id])
    if answer.pairwise:
        if not d.pairwise:
            raise SurveyError(f"{d.id} has no pairwise comparisons")
        if len(answer.pairwise) != len(TLX_PAIRS):
            raise SurveyError(
                f"{d.id}: {len(TLX_PAIRS)} pairwise choices needed, got {len(answer.pairwise)}"
            )
        for (a, b), w in zip(TLX_PAIRS, answer.pairwise, strict=True):
            if w not in (a, b):
                raise SurveyError(f"{d.id}: pair ({a}, {b}): choose {a!r} or {b!r}, got {w!r}")
    return answer


def score(answer: SurveyAnswer) -> dict[str, float]:
    """Scores of a validated answer, keyed as in trials.csv/surveys.csv (per-half surveys get a
    `_h1`/`_h2` suffix)."""
    a = answer.answers
    out: dict[str, float] = {}
    if answer.survey == "nasa_tlx":
        for sid in TLX_SUBSCALES:
            out[f"tlx_{sid}"] = float(a[sid])
        out["tlx_raw"] = sum(float(a[s]) for s in TLX_SUBSCALES) / len(TLX_SUBSCALES)
        if answer.pairwise:
            weights = {s: answer.pairwise.count(s) for s in TLX_SUBSCALES}
            out["tlx_weighted"] = sum(weights[s] * float(a[s]) for s in TLX_SUBSCALES) / 15.0
    elif answer.survey == "workload_scale":
        out["workload_scale"] = float(a["workload"])
    elif answer.survey == "trust_scale":
        out["trust_scale"] = float(a["trust"])
    elif answer.survey == "jian_trust":
        d = SURVEYS["jian_trust"]
        vals = [8.0 - float(a[it.id]) if it.reverse else float(a[it.id]) for it in d.items]
        out["jian_trust"] = sum(vals) / len(vals)
    elif answer.survey == "ssq":
        raw = {"N": 0.0, "O": 0.0, "D": 0.0}
        for it in SURVEYS["ssq"].items:
            for sub in it.ssq:
                raw[sub] += float(a[it.id])
        out["ssq_nausea"] = raw["N"] * SSQ_WEIGHTS["N"]
        out["ssq_oculomotor"] = raw["O"] * SSQ_WEIGHTS["O"]
        out["ssq_disorientation"] = raw["D"] * SSQ_WEIGHTS["D"]
        out["ssq_total"] = (raw["N"] + raw["O"] + raw["D"]) * SSQ_TOTAL_WEIGHT
    elif answer.survey == "demographics":
        out["age"] = float(a["age"])
        out["driving_years"] = float(a["driving_years"])
    if answer.half is not None:
        out = {f"{k}_h{answer.half}": v for k, v in out.items()}
    return out


class ParticipantReport(Message):
    """What the simulated participant would answer about the trial it just drove (its model's
    values: TLX subscales, workload and trust), published when the attempt ends so that a
    simulated person at the survey page can answer like a person would."""

    values: dict[Annotated[str, Field(max_length=32)], float] = Field(max_length=64)
