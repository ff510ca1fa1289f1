"""The participant's experienced load during a trial, and its survey answers after it.

Load (0..1) is the participant's own state, from what it does and perceives, never from the
system's workload estimate or the condition. Momentary demand is time required over time
available (time-line analysis, Parks & Boucek 1989) summed over its tasks:

    demand = driving_base + g_e |lateral error| + g_f frame interval + g_u speed + g_t |tau_h|
             + g_s (expected judge time / answer window, while a set is up)
             + g_a (eyes off the road)

and the load follows it with a first-order lag (tau_s), clipped to 0..1.

Surveys: NASA-TLX subscales (Hart & Staveland 1988) as linear functions of the trial's mean
experienced quantities, with the participant's own bias and rating noise, rounded to the scale's
steps; raw TLX = mean of the six (Hart 2006). Uni-dimensional workload and trust scales likewise.
Coefficients: config/participant.yaml; the scales' ranges and steps are the survey definitions a
person answers too (schemas/survey.py). `answer_pages` turns the answers into the same
`SurveyAnswer` pages a person submits (NASA-TLX with its pairwise comparisons, the Jian
checklist, the SSQ, demographics, consent).
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass

import numpy as np

from schemas.survey import SURVEYS, TLX_PAIRS, TLX_SUBSCALES, Item, SurveyAnswer

from .params import Individual, LoadParams, Subscale, SurveyParams


class LoadModel:
    def __init__(self, p: LoadParams) -> None:
        self.p = p
        self.load = 0.0
        self.demand = 0.0

    def update(
        self,
        dt: float,
        lateral_error_m: float,
        frame_interval_s: float,
        speed_mps: float,
        torque_nm: float,
        time_pressure: float,
        eyes_off_road: bool,
    ) -> float:
        p = self.p
        d = (
            p.driving_base
            + p.lateral_error_per_m * abs(lateral_error_m)
            + p.frame_interval_per_s * frame_interval_s
            + p.speed_per_mps * max(speed_mps, 0.0)
            + p.effort_per_nm * abs(torque_nm)
            + p.surveillance_gain * time_pressure
            + (p.looking_away_gain if eyes_off_road else 0.0)
        )
        self.demand = d
        a = 1.0 - math.exp(-dt / p.tau_s)
        self.load += a * (min(1.0, max(0.0, d)) - self.load)
        return self.load


@dataclass
class Experience:
    """Time integrals of what the participant experienced in one trial."""

    t_s: float = 0.0
    load: float = 0.0
    time_pressure: float = 0.0
    torque_nm: float = 0.0
    disagreement_nm: float = 0.0
    lane_error_m: float = 0.0
    sets_seen: int = 0
    sets_missed: int = 0
    obstacles_hit: int = 0

    def add(
        self, dt: float, load: float, tp: float, torque: float, disagreement: float, lane: float
    ) -> None:
        self.t_s += dt
        self.load += load * dt
        self.time_pressure += min(1.0, tp) * dt
        self.torque_nm += abs(torque) * dt
        self.disagreement_nm += abs(disagreement) * dt
        self.lane_error_m += abs(lane) * dt

    def means(self) -> dict[str, float]:
        T = max(self.t_s, 1e-9)
        return {
            "load": self.load / T,
            "time_pressure": self.time_pressure / T,
            "torque_nm": self.torque_nm / T,
            "disagreement_nm": self.disagreement_nm / T,
            "lane_error_m": self.lane_error_m / T,
            "miss_fraction": self.sets_missed / self.sets_seen if self.sets_seen else 0.0,
            "obstacles_hit": float(self.obstacles_hit),
        }


def _subscale(s: Subscale, q: dict[str, float]) -> float:
    return s.base + sum(getattr(s, k) * q[k] for k in q if k in Subscale.model_fields)


def _on_scale(item: Item, v: float) -> float:
    """Round to the item's steps and clip to its range."""
    lo, hi, step = item.min or 0.0, item.max or 0.0, item.step or 1.0
    return float(min(hi, max(lo, lo + step * round((v - lo) / step))))


def answer_surveys(
    exp: Experience, p: SurveyParams, ind: Individual, rng: np.random.Generator
) -> dict[str, float]:
    """NASA-TLX subscales, raw TLX, workload scale and trust scale for one trial."""
    q = exp.means()
    out: dict[str, float] = {}
    tlx = {it.id: it for it in SURVEYS["nasa_tlx"].items}
    for name in TLX_SUBSCALES:
        v = _subscale(getattr(p, name), q) + ind.tlx_bias + p.tlx_noise_sd * rng.standard_normal()
        out[f"tlx_{name}"] = _on_scale(tlx[name], v)
    raw = sum(out[f"tlx_{n}"] for n in TLX_SUBSCALES) / len(TLX_SUBSCALES)
    out["tlx_raw"] = float(raw)
    wl = SURVEYS["workload_scale"].items[0]
    top = float(wl.max or 0.0)
    w = raw / 100.0 * top + p.workload_noise_sd * rng.standard_normal()
    out["workload_scale"] = _on_scale(wl, w)
    tr = (
        p.trust_base
        + ind.trust_propensity
        + p.trust_disagreement_per_nm * q["disagreement_nm"]
        + p.trust_lane_error_per_m * q["lane_error_m"]
        + p.trust_obstacle_hit * q["obstacles_hit"]
        + p.trust_noise_sd * rng.standard_normal()
    )
    out["trust"] = tr
    out["trust_scale"] = _on_scale(SURVEYS["trust_scale"].items[0], tr)
    return out


def page_stream(participant_seed: int, step: str) -> np.random.Generator:
    """The random stream of one survey step's answers: seeded by the participant and the step
    only, so that the answers do not depend on what came before (a resumed session, a page
    answered from another process)."""
    return np.random.default_rng([int(participant_seed), 0x5A5E, zlib.crc32(step.encode())])


def answer_pages(
    pages: list[tuple[str, int | None, bool]],
    trial: dict[str, float] | None,
    ind: Individual,
    rng: np.random.Generator,
) -> list[SurveyAnswer]:
    """The survey pages asked (survey id, half, pairwise comparisons asked), answered as
    `SurveyAnswer`s: trial surveys from `trial` (the values of `answer_surveys`; per-half pages
    from its ``h1.`` / ``h2.`` values where it has them), session surveys from the participant
    itself. NASA-TLX pairwise comparisons choose the subscale rated higher (the one that
    contributed more to the workload; ties: the first of the pair)."""
    out: list[SurveyAnswer] = []
    whole = trial
    for survey, half, asks_pairwise in pages:
        trial = whole
        d = SURVEYS[survey]
        answers: dict[str, int | float | bool] = {}
        pairwise: list[str] = []
        if trial is None and survey in ("nasa_tlx", "workload_scale", "trust_scale", "jian_trust"):
            raise ValueError(f"{survey} is about a trial: no trial was driven")
        if trial is not None and half is not None and f"h{half}.tlx_raw" in trial:
            # a page about one half of the track: answered from what it experienced in that half
            trial = {k[3:]: v for k, v in trial.items() if k.startswith(f"h{half}.")}
        if survey == "nasa_tlx":
            assert trial is not None
            answers = {s: trial[f"tlx_{s}"] for s in TLX_SUBSCALES}
            if asks_pairwise:
                pairwise = [a if answers[a] >= answers[b] else b for a, b in TLX_PAIRS]
        elif survey == "workload_scale":
            assert trial is not None
            answers = {"workload": trial["workload_scale"]}
        elif survey == "trust_scale":
            assert trial is not None
            answers = {"trust": trial["trust_scale"]}
        elif survey == "jian_trust":
            assert trial is not None
            # trust items near the trust felt, distrust items near its mirror, with noise
            for it in d.items:
                base = 8.0 - trial["trust"] if it.reverse else trial["trust"]
                answers[it.id] = _on_scale(it, base + 0.6 * rng.standard_normal())
        elif survey == "ssq":
            # a healthy participant in a desktop simulator: mostly none, a few slight
            for it in d.items:
                answers[it.id] = 1.0 if rng.random() < 0.08 else 0.0
        elif survey == "demographics":
            answers = {"age": float(ind.age_years), "driving_years": float(ind.driving_years)}
        elif survey == "consent":
            answers = {"agree": True}
        else:  # pragma: no cover - every SurveyId is handled above
            raise ValueError(f"no answers for survey {survey!r}")
        out.append(SurveyAnswer(survey=survey, answers=answers, pairwise=pairwise, half=half))  # type: ignore[arg-type]
    return out
