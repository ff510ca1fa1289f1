"""Surveillance task logic: sets, pace, deadlines, answers, scoring (pure: time comes in).

Spec section 1: an alert announces each new image set; the participant answers "danger" (right
paddle) or "clear" (left paddle) within the pace (1.5 s at high urgency, 6.5 s at low); after an
answer or a time-out a white screen is the transition to the next set. Experiment 2 splits each
track in halves with different paces; the pace schedule here splits the trial's progress (track
station or time) into equal parts, one pace level each.

State machine, advanced only at the times the caller gives:

    wait --(start + first_set_delay)--> set --(answer | deadline)--> transition
    transition --(transition_s)--> set (or idle while the schedule says "none") ...

Scoring rules (documented in docs/surveillance.md):
* the first answer to a set counts; later answers to it are ignored and recorded as "repeat";
* an answer after the deadline is ignored ("late"); the set is scored as a time-out;
* a time-out counts as incorrect (it is no detection and no correct rejection);
* a set cut short by the end of the trial is not scored.
"""

from __future__ import annotations

import math
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from schemas.surveillance import Answer, AnswerInput, PaceLevel, SurveillanceSummary

from .params import SurveillanceParams

Phase = Literal["wait", "set", "transition", "idle", "finished"]
IgnoreReason = Literal["repeat", "late", "early", "stale", "no_set"]

_TRUTH, _STIMULUS = 11, 12


@dataclass(frozen=True)
class PaceSchedule:
    """Pace levels over equal parts of the trial's progress (0..1).

    ``("high", "low")``: first half high urgency, second half low (Experiment 2).
    """

    levels: tuple[PaceLevel, ...]

    def __post_init__(self) -> None:
        if not self.levels:
            raise ValueError("a pace schedule needs at least one level")

    @classmethod
    def parse(cls, spec: str | Sequence[str]) -> PaceSchedule:
        """``"high,low"`` or ``["high", "low"]``."""
        items = [p.strip() for p in spec.split(",")] if isinstance(spec, str) else list(spec)
        for p in items:
            if p not in ("none", "low", "high"):
                raise ValueError(f"pace level {p!r}: expected none, low or high")
        return cls(tuple(items))  # type: ignore[arg-type]

    def level_at(self, progress: float) -> PaceLevel:
        n = len(self.levels)
        i = min(max(math.floor(progress * n), 0), n - 1)
        return self.levels[i]


@dataclass(frozen=True)
class AnswerEvent:
    """One answer as given: its time, value, origin and (if it names one) the set it answers."""

    t_s: float
    answer: Answer
    input: AnswerInput
    set_id: int | None = None


@dataclass(frozen=True)
class SetInfo:
    set_id: int
    onset_s: float
    deadline_s: float
    pace_s: float
    urgency: PaceLevel
    stimulus_seed: int
    difficulty: float
    truth: Answer


@dataclass(frozen=True)
class Outcome:
    set_id: int
    onset_s: float
    deadline_s: float
    pace_s: float
    urgency: PaceLevel
    truth: Answer
    answer: Answer | None
    answer_input: AnswerInput | None
    response_time_s: float | None
    correct: bool
    timed_out: bool

    @classmethod
    def of(
        cls,
        cur: SetInfo,
        answer: Answer | None = None,
        answer_input: AnswerInput | None = None,
        response_time_s: float | None = None,
    ) -> Outcome:
        """The outcome of set `cur`: answered, or (no answer) timed out, scored incorrect."""
        return cls(
            cur.set_id,
            cur.onset_s,
            cur.deadline_s,
            cur.pace_s,
            cur.urgency,
            cur.truth,
            answer,
            answer_input,
            response_time_s,
            answer is not None and answer == cur.truth,
            answer is None,
        )


@dataclass(frozen=True)
class Ignored:
    """An answer that did not count, and why."""

    event: AnswerEvent
    reason: IgnoreReason
    current_set_id: int | None


@dataclass(frozen=True)
class PhaseChange:
    """The screen changed at t_s: a new set, the white transition, or idle."""

    t_s: float
    phase: Literal["set", "transition", "idle"]
    set: SetInfo | None  # the set shown (set) or just ended (transition); last set when idle


Event = PhaseChange | Outcome | Ignored


def stimulus_seed(trial_seed: int, set_id: int) -> int:
    """Seed of set `set_id`'s images: a hash of (trial seed, set id), 31 bits."""
    state = np.random.SeedSequence([trial_seed, set_id, _STIMULUS]).generate_state(1)
    return int(state[0] & 0x7FFFFFFF)


class TruthSequence:
    """Danger/clear per set: exactly round(fraction * block) danger sets in every block,
    shuffled with the trial seed, so the danger share is fixed (not a coin per set)."""

    def __init__(self, trial_seed: int, fraction: float, block: int) -> None:
        self.seed, self.fraction, self.block = trial_seed, fraction, block
        self._blocks: dict[int, list[Answer]] = {}

    def __getitem__(self, set_id: int) -> Answer:
        b, i = divmod(set_id, self.block)
        if b not in self._blocks:
            n_danger = round(self.fraction * self.block)
            danger: list[Answer] = ["danger"] * n_danger
            clear: list[Answer] = ["clear"] * (self.block - n_danger)
            items = danger + clear
            rng = np.random.default_rng([self.seed, b, _TRUTH])
            self._blocks[b] = [items[j] for j in rng.permutation(self.block)]
        return self._blocks[b][i]


class SurveillanceTask:
    """The task's state machine. Feed it answers in time order, advance it to the caller's time.

    `progress` (0..1) is how far the trial is along the schedule: the vehicle's station over the
    track length while driving, elapsed time over the trial duration in surveillance-only mode.
    """

    def __init__(
        self,
        params: SurveillanceParams,
        schedule: PaceSchedule,
        trial_seed: int = 0,
        difficulty: float | None = None,
    ) -> None:
        self.p = params
        self.schedule = schedule
        self.trial_seed = trial_seed
        self.difficulty = params.difficulty if difficulty is None else difficulty
        self.truths = TruthSequence(trial_seed, params.danger_fraction, params.truth_block_sets)
        self.phase: Phase = "wait"
        self.current: SetInfo | None = None  # the set on screen, or the one that just ended
        self.answered = False  # the current set has its (first) answer
        self.next_set_id = 0
        self._start_s: float | None = None
        self._transition_end_s = 0.0
        self.outcomes: list[Outcome] = []
        self.ignored: list[Ignored] = []
        self.unscored_sets = 0

    # -- what set k will be (pure, so a page can render ahead) --------------------------------

    def planned(self, set_id: int) -> tuple[int, Answer, float]:
        """(stimulus seed, truth, difficulty) of set `set_id`."""
        return stimulus_seed(self.trial_seed, set_id), self.truths[set_id], self.difficulty

    def pace_of(self, level: PaceLevel) -> float:
        return self.p.pace_high_s if level == "high" else self.p.pace_low_s

    # -- inputs -------------------------------------------------------------------------------

    def start(self, t_s: float) -> None:
        """The trial started at t_s (first set after first_set_delay_s)."""
        if self._start_s is None:
            self._start_s = t_s

    def answer(self, ev: AnswerEvent, now_s: float | None = None) -> list[Event]:
        """Score an answer given at `ev.t_s` and received at `now_s` (default: ev.t_s).

        Call with the state as last advanced; answers in time order. The white transition
        starts at `now_s`, the time the screen can change.
        """
        cur = self.current
        if self.phase == "set" and cur is not None:
            if ev.set_id is not None and ev.set_id != cur.set_id:
                return [self._ignore(ev, "stale")]
            if ev.t_s > cur.deadline_s:
                return [self._ignore(ev, "late")]
            if ev.set_id is None and ev.t_s < cur.onset_s:
                # A paddle pressed before this set was shown (delivered late) answers nothing.
                # An answer naming the set was given after its onset by construction, so a
                # negative time is clock offset between publishers: clamped to 0 below.
                return [self._ignore(ev, "early")]
            rt = max(0.0, ev.t_s - cur.onset_s)
            out = Outcome.of(cur, ev.answer, ev.input, rt)
            self.outcomes.append(out)
            self.answered = True
            change = self._to_transition(ev.t_s if now_s is None else max(now_s, ev.t_s))
            return [out, change]
        if self.phase == "transition" and cur is not None:
            if ev.set_id is not None and ev.set_id != cur.set_id:
                return [self._ignore(ev, "stale")]
            return [self._ignore(ev, "repeat" if self.answered else "late")]
        return [self._ignore(ev, "no_set")]

    def advance(self, t_s: float, progress: float) -> list[Event]:
        """Run time-outs and phase changes due by t_s; `progress` in [0, 1] picks the pace level.

        Phases change at most at the times the caller advances to (the step times), so a set's
        onset is the time it is first published.
        """
        events: list[Event] = []
        if self.phase in ("finished",) or self._start_s is None:
            return events
        if self.phase == "set" and self.current is not None and t_s >= self.current.deadline_s:
            cur = self.current
            out = Outcome.of(cur)  # timed out
            self.outcomes.append(out)
            events += [out, self._to_transition(t_s)]
        if self.phase == "transition" and t_s >= self._transition_end_s:
            self.phase = "wait"
        if self.phase in ("wait", "idle"):
            if t_s < self._start_s + self.p.first_set_delay_s:
                return events
            level = self.schedule.level_at(progress)
            if level == "none":
                if self.phase != "idle":
                    self.phase = "idle"
                    events.append(PhaseChange(t_s, "idle", self.current))
                return events
            events.append(self._new_set(t_s, level))
        return events

    def finish(self, t_s: float) -> list[Event]:
        """End of the trial: an unanswered set on screen is dropped (not scored)."""
        if self.phase == "finished":
            return []
        if self.phase == "set" and not self.answered:
            self.unscored_sets += 1
        self.phase = "finished"
        return [PhaseChange(t_s, "idle", self.current)]

    # -- internals ----------------------------------------------------------------------------

    def _ignore(self, ev: AnswerEvent, reason: IgnoreReason) -> Ignored:
        cur = None if self.current is None else self.current.set_id
        ig = Ignored(ev, reason, cur)
        self.ignored.append(ig)
        return ig

    def _to_transition(self, t_s: float) -> PhaseChange:
        self.phase = "transition"
        self._transition_end_s = t_s + self.p.transition_s
        return PhaseChange(t_s, "transition", self.current)

    def _new_set(self, t_s: float, level: PaceLevel) -> PhaseChange:
        set_id = self.next_set_id
        self.next_set_id += 1
        seed, truth, difficulty = self.planned(set_id)
        pace = self.pace_of(level)
        self.current = SetInfo(set_id, t_s, t_s + pace, pace, level, seed, difficulty, truth)
        self.answered = False
        self.phase = "set"
        return PhaseChange(t_s, "set", self.current)

    def summary(self) -> SurveillanceSummary:
        return summarize(self.outcomes, n_ignored=len(self.ignored))


class Scored(Protocol):
    """What summarize reads of a scored set (task Outcome or SurveillanceOutcome message)."""

    @property
    def urgency(self) -> PaceLevel | None: ...
    @property
    def truth(self) -> Answer: ...
    @property
    def answer(self) -> Answer | None: ...
    @property
    def response_time_s(self) -> float | None: ...
    @property
    def correct(self) -> bool: ...
    @property
    def timed_out(self) -> bool: ...


def summarize(outcomes: Iterable[Scored], n_ignored: int = 0) -> SurveillanceSummary:
    """Accuracy and response-time summary of scored sets (task Outcomes or SurveillanceOutcome
    messages), broken down by pace level when the outcomes carry it.

    detection_accuracy_pct = 100 * correct / scored sets; time-outs count as incorrect.
    """
    items = list(outcomes)
    by: dict[Literal["low", "high"], list[Scored]] = {}
    for o in items:
        if o.urgency == "low" or o.urgency == "high":
            by.setdefault(o.urgency, []).append(o)
    top = _summary(items, n_ignored)
    if by:
        top = top.model_copy(update={"by_urgency": {k: _summary(v, 0) for k, v in by.items()}})
    return top


def _summary(items: list[Scored], n_ignored: int) -> SurveillanceSummary:
    n = len(items)
    correct = sum(1 for o in items if o.correct)
    rts = [o.response_time_s for o in items if o.response_time_s is not None]
    return SurveillanceSummary(
        n_sets=n,
        n_answered=sum(1 for o in items if o.answer is not None),
        n_correct=correct,
        n_timed_out=sum(1 for o in items if o.timed_out),
        n_danger=sum(1 for o in items if o.truth == "danger"),
        n_hits=sum(1 for o in items if o.truth == "danger" and o.answer == "danger"),
        n_false_alarms=sum(1 for o in items if o.truth == "clear" and o.answer == "danger"),
        n_ignored_answers=n_ignored,
        detection_accuracy_pct=100.0 * correct / n if n else None,
        mean_response_time_s=float(statistics.fmean(rts)) if rts else None,
        median_response_time_s=float(statistics.median(rts)) if rts else None,
    )
