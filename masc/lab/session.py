"""The session engine: one participant's whole session as a pure state machine, the same for a
simulated participant in silico and for a person in the lab.

``Session(study, participant, seed)`` lays out the session's steps from the study (spec section
5): informed consent, demographics, the set-up steps (wheel; eye tracker and pupil baseline where
a trial uses the live estimator), the simulator-sickness questionnaire before, the training
trials, the counterbalanced trials of the participant's Latin-square row (each followed by its
surveys, with breaks), the questionnaire after, done. ``next()`` says what is due; the caller
does it (an executor runs a trial, a person or the simulated participant answers) and reports
back (``begin``, ``outcome``, ``survey``, ``setup``, ``consent``, ``break_done``) or intervenes
(``restart``, ``skip``, ``abort``). No I/O, no clock.

Every call is an event appended to ``journal``; a session is the replay of its journal
(``Session.restore``), so a store that persists each event before acting on it resumes exactly
where it was after a crash: an attempt that began and has no outcome was interrupted, is kept,
flagged ``interrupted`` and rerun as the next attempt.

Only this module knows the schedule (row k of the study's Latin square for ``sub-<k+1>``, from
the number in the code, not the order of creation: a replacement takes the dropped
participant's row), the seeds, the restart rule and the rows of trials.csv.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import PurePosixPath
from typing import Any, Literal

import numpy as np

from masc.lab.metrics import METRIC_KEYS, part_metric_keys
from masc.lab.studies import Study
from schemas import PupilBaselineMm, TrialConfig
from schemas.survey import SurveyAnswer, SurveyError, score, validate

#: Survey columns of trials.csv, in order (empty where a study does not ask that survey).
SURVEY_KEYS = (
    "tlx_raw",
    "tlx_mental",
    "tlx_physical",
    "tlx_temporal",
    "tlx_performance",
    "tlx_effort",
    "tlx_frustration",
    "workload_scale",
    "trust_scale",
)
#: Bookkeeping columns after the measures and surveys.
TAIL_KEYS = ("attempt", "track", "seed", "participant_seed", "log")
_PSEED, _TSEED = 0x5EED, 0x7A1
#: Participant codes: ``sub-`` + the number that picks the Latin-square row, optionally a letter
#: suffix for a replacement participant (sub-07b takes sub-07's row).
CODE = re.compile(r"^sub-(\d{1,4})([a-z]{0,4})$")
#: SSQ symptoms whose "severe" rating stops the session whatever the total.
SSQ_STOP_ITEMS = ("nausea", "vertigo", "dizzy_eyes_open", "dizzy_eyes_closed")


class SessionError(ValueError):
    """A call that does not fit the session's state, with a message saying why."""


class InvalidAnswer(SessionError):
    """A survey answer that does not fit its survey (out of range, missing item...)."""


def derived_seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0] & 0x7FFFFFFF)


def participant_number(code: str) -> int:
    """The number in a participant code (sub-07 -> 7)."""
    m = CODE.match(code)
    if not m or int(m.group(1)) < 1:
        raise SessionError(
            f"participant code {code!r}: expected sub-<number>[letters], e.g. sub-07 or sub-07b "
            "(pseudonymous; the number picks the Latin-square row)"
        )
    return int(m.group(1))


def attempt_dir(participant: str, trial_id: str) -> PurePosixPath:
    """Where an attempt's log and metrics live, relative to the output folder."""
    return PurePosixPath("logs") / participant / trial_id


# -- what is due ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class ConsentDue:
    kind: Literal["consent"] = "consent"


@dataclass(frozen=True)
class SurveyPage:
    survey: str
    half: int | None = None
    #: NASA-TLX followed by its 15 pairwise comparisons
    pairwise: bool = False


@dataclass(frozen=True)
class SurveyDue:
    """Survey pages to answer, in order; ``step`` identifies them (idempotent submission)."""

    step: str
    pages: tuple[SurveyPage, ...]
    phase: Literal["pre", "post", "trial", "break"]
    position: int | None = None  # the trial (1-based) the pages are about
    kind: Literal["survey"] = "survey"


@dataclass(frozen=True)
class SetupDue:
    step: Literal["wheel", "eye_calibration", "pupil_baseline"]
    detail: dict[str, Any] = field(default_factory=dict)
    kind: Literal["setup"] = "setup"


@dataclass(frozen=True)
class TrialDue:
    """An attempt to run: its configuration (trial id, seeds, track), what it is, how many came
    before it in the same slot."""

    config: TrialConfig
    slot: str  # "train01" or "t03": stable id of the training trial or counterbalanced trial
    phase: Literal["training", "trial"]
    position: int  # 1-based index among the training trials or the counterbalanced trials
    attempt: int
    label: str  # condition id or training label
    training_kind: Literal["drive", "surveillance-only", "combined"] | None = None
    #: end the attempt at an obstacle hit (the study's restart rule; the last allowed attempt
    #: also ends there, flagged)
    stop_on_hit: bool = False
    kind: Literal["trial"] = "trial"

    @property
    def trial_id(self) -> str:
        return self.config.trial_id


@dataclass(frozen=True)
class BreakDue:
    after: int  # counterbalanced trials done
    kind: Literal["break"] = "break"


@dataclass(frozen=True)
class Done:
    reason: Literal["completed", "aborted", "sickness", "no-consent"]
    detail: str = ""
    kind: Literal["done"] = "done"


Due = ConsentDue | SurveyDue | SetupDue | TrialDue | BreakDue | Done


# -- what happened -------------------------------------------------------------------------------


@dataclass
class Attempt:
    trial_id: str
    attempt: int
    state: Literal["running", "kept", "restarted", "interrupted", "skipped"] = "running"
    #: why it was not kept: obstacle-hit, experimenter, interrupted
    flags: list[str] = field(default_factory=list)
    metrics: dict[str, Any] = field(default_factory=dict)


@dataclass
class Slot:
    """One step of the session."""

    id: str
    kind: Literal["consent", "survey", "setup", "trial", "break"]
    phase: str = ""
    position: int = 0
    label: str = ""
    pages: tuple[SurveyPage, ...] = ()
    setup: str = ""
    condition: str | None = None
    training_index: int | None = None
    attempts: list[Attempt] = field(default_factory=list)
    restarts: int = 0  # restarts after an obstacle hit (the restart rule)
    done: bool = False
    skipped: bool = False
    result: dict[str, Any] = field(default_factory=dict)  # set-up results, survey scores
    answers: list[dict[str, Any]] = field(default_factory=list)  # validated survey answers


@dataclass(frozen=True)
class Outcome:
    """What an executor reports about one attempt."""

    metrics: dict[str, Any]
    obstacle_hit: bool = False
    interrupted: bool = False  # a crash or a lost vehicle/router ended it early

    def to_json(self) -> dict[str, Any]:
        return {"metrics": self.metrics, "hit": self.obstacle_hit, "interrupted": self.interrupted}

    @classmethod
    def from_json(cls, d: dict[str, Any]) -> Outcome:
        return cls(dict(d["metrics"]), bool(d["hit"]), bool(d["interrupted"]))


# -- the engine ----------------------------------------------------------------------------------


class Session:
    def __init__(
        self,
        study: Study,
        participant: str,
        seed: int,
        *,
        training: bool = True,
        overrides: dict[str, Any] | None = None,
    ) -> None:
        """`overrides` set TrialConfig fields of every trial (the runner's: driver, run mode,
        population, autonomy or workload substitutes, a time cap for smoke runs)."""
        self.study = study
        self.participant = participant
        self.number = participant_number(participant)
        self.k = self.number - 1  # Latin-square row (0-based)
        self.seed = int(seed)
        self.training = training
        self.overrides = dict(overrides or {})
        self.participant_seed = derived_seed(self.seed, self.k, _PSEED)
        self.order = study.order(self.k)
        self.journal: list[dict[str, Any]] = []
        self.slots = self._layout()
        self.cursor = 0
        self.ended: Done | None = None
        self.running: str | None = None  # trial id of the attempt under way
        self.notes: list[dict[str, Any]] = []

    # -- layout ---------------------------------------------------------------------------------

    def uses_estimator(self) -> bool:
        s = self.study
        cfgs = [s.trial_config(c, 0) for c in s.condition_ids]
        cfgs += [s.training_config(tt, i) for i, tt in enumerate(s.training)]
        over = self.overrides.get("workload")
        return over == "estimator" if over else any(c.workload == "estimator" for c in cfgs)

    def _layout(self) -> list[Slot]:
        s, ss = self.study, self.study.session
        out: list[Slot] = []
        if ss.consent:
            out.append(Slot("consent", "consent"))
        if ss.demographics:
            out.append(Slot("demographics", "survey", "pre", pages=(SurveyPage("demographics"),)))
        if ss.wheel_setup:
            out.append(Slot("setup-wheel", "setup", setup="wheel"))
        eye = ss.eye_setup == "yes" or (ss.eye_setup == "auto" and self.uses_estimator())
        if eye:
            out.append(Slot("setup-eye", "setup", setup="eye_calibration"))
            out.append(Slot("setup-pupil", "setup", setup="pupil_baseline"))
        if ss.ssq.before:
            out.append(Slot("ssq-pre", "survey", "pre", pages=(SurveyPage("ssq"),)))
        if self.training:
            for i, tt in enumerate(s.training):
                out.append(
                    Slot(
                        f"train{i + 1:02d}",
                        "trial",
                        "training",
                        position=i + 1,
                        label=tt.label,
                        training_index=i,
                    )
                )
        pages: list[SurveyPage] = []
        for sid in s.surveys:
            pages.append(SurveyPage(sid, None, sid == "nasa_tlx" and s.tlx_pairwise))
        for half in (1, 2):
            pages.extend(
                SurveyPage(sid, half, sid == "nasa_tlx" and s.tlx_pairwise)
                for sid in s.surveys_per_half
            )
        n = len(self.order)
        for pos, cond in enumerate(self.order):
            out.append(Slot(f"t{pos + 1:02d}", "trial", "trial", pos + 1, cond, condition=cond))
            if pages:
                out.append(
                    Slot(f"survey-t{pos + 1:02d}", "survey", "trial", pos + 1, pages=tuple(pages))
                )
            if ss.break_every and (pos + 1) % ss.break_every == 0 and pos + 1 < n:
                out.append(Slot(f"break{pos + 1:02d}", "break", position=pos + 1))
                if ss.ssq.at_breaks:
                    out.append(
                        Slot(f"ssq-b{pos + 1:02d}", "survey", "break", pos + 1, pages=(
                            SurveyPage("ssq"),))
                    )  # fmt: skip
        if ss.ssq.after:
            out.append(Slot("ssq-post", "survey", "post", pages=(SurveyPage("ssq"),)))
        return out

    # -- queries --------------------------------------------------------------------------------

    @property
    def current(self) -> Slot | None:
        return None if self.ended or self.cursor >= len(self.slots) else self.slots[self.cursor]

    def slot(self, slot_id: str) -> Slot:
        for s in self.slots:
            if s.id == slot_id:
                return s
        raise SessionError(f"no step {slot_id!r} in this session")

    def next(self) -> Due:
        """What is due now."""
        if self.ended is not None:
            return self.ended
        cur = self.current
        if cur is None:
            return Done("completed")
        if cur.kind == "consent":
            return ConsentDue()
        if cur.kind == "survey":
            return SurveyDue(cur.id, cur.pages, cur.phase, cur.position or None)  # type: ignore[arg-type]
        if cur.kind == "setup":
            return SetupDue(cur.setup, self._setup_detail(cur.setup))  # type: ignore[arg-type]
        if cur.kind == "break":
            return BreakDue(cur.position)
        return self._trial_due(cur)

    def _setup_detail(self, step: str) -> dict[str, Any]:
        ss = self.study.session
        if step == "pupil_baseline":
            return {"recordings": ss.pupil_baseline_recordings, "seconds": ss.pupil_baseline_s}
        return {}

    def pupil_baseline(self) -> PupilBaselineMm | None:
        """The baseline measured by the session's pupil step (None: no step, or it was marked
        done by hand without a measurement: the estimator then measures one in each trial)."""
        from masc.lab.pupil import baseline_of

        for sl in self.slots:
            if sl.setup == "pupil_baseline" and sl.done:
                return baseline_of(sl.result)
        return None

    def _trial_due(self, cur: Slot) -> TrialDue:
        a = len(cur.attempts)
        s = self.study
        base = self.pupil_baseline()
        over = {**self.overrides, **({"pupil_baseline": base} if base is not None else {})}
        if cur.phase == "training":
            assert cur.training_index is not None
            i = cur.training_index
            tt = s.training[i]
            extra = dict(over)
            extra.setdefault("max_time_s", tt.max_time_s)
            # attempts of a training trial after the first get their own id and seed
            tid = f"{self.participant}-train{i + 1:02d}" + (f"-a{a}" if a else "")
            seed_parts = [self.seed, self.k, 1000 + i, _TSEED] + ([a] if a else [])
            cfg = s.training_config(
                tt,
                i,
                trial_id=tid,
                seed=derived_seed(*seed_parts),
                participant_seed=self.participant_seed,
                task_only=tt.kind == "surveillance-only",
                **extra,
            )
            return TrialDue(cfg, cur.id, "training", cur.position, a, tt.label, tt.kind)
        assert cur.condition is not None
        pos = cur.position - 1
        cfg = s.trial_config(
            cur.condition,
            pos,
            trial_id=f"{self.participant}-t{cur.position:02d}-a{a}",
            seed=derived_seed(self.seed, self.k, pos, a, _TSEED),
            participant_seed=self.participant_seed,
            **over,
        )
        return TrialDue(
            cfg, cur.id, "trial", cur.position, a, cur.condition, None, s.restart.on_obstacle_hit
        )

    # -- events ---------------------------------------------------------------------------------

    def _log(self, event: dict[str, Any]) -> None:
        self.journal.append(event)

    def _advance(self) -> None:
        cur = self.current
        if cur is not None:
            cur.done = True
        self.cursor += 1

    def _expect(self, kind: str, slot_id: str | None = None) -> Slot:
        if self.ended is not None:
            raise SessionError(f"the session has ended ({self.ended.reason})")
        cur = self.current
        if cur is None or cur.kind != kind:
            due = self.next().kind
            raise SessionError(f"a {kind} is not due now: {due} is")
        if slot_id is not None and cur.id != slot_id:
            raise SessionError(f"step {slot_id!r} is not due now: {cur.id!r} is")
        return cur

    def consent(self, given: bool) -> None:
        self._expect("consent")
        self._log({"e": "consent", "given": bool(given)})
        if given:
            self._advance()
        else:
            self.ended = Done("no-consent", "consent not given")

    def setup(self, step: str, result: dict[str, Any], ok: bool = True) -> None:
        cur = self._expect("setup")
        if cur.setup != step:
            raise SessionError(f"set-up step {step!r} is not due now: {cur.setup!r} is")
        self._log({"e": "setup", "step": step, "result": result, "ok": bool(ok)})
        cur.result = {"ok": bool(ok), **result}
        if ok:
            self._advance()

    def survey(self, step: str, answers: Sequence[SurveyAnswer]) -> dict[str, float]:
        """Answer the pages of survey step `step` (all at once). Returns the scores."""
        cur = self._expect("survey", step)
        wanted = [(p.survey, p.half) for p in cur.pages]
        got = [(a.survey, a.half) for a in answers]
        if got != wanted:
            raise InvalidAnswer(f"step {step!r} asks {wanted}, got {got}")
        scores: dict[str, float] = {}
        for page, a in zip(cur.pages, answers, strict=True):
            if page.pairwise and not a.pairwise:
                raise InvalidAnswer(f"{step}: {a.survey}: the 15 pairwise comparisons are asked")
            if a.pairwise and not page.pairwise:
                raise InvalidAnswer(f"{step}: {a.survey}: no pairwise comparisons are asked")
            try:
                scores.update(score(validate(a)))
            except SurveyError as exc:
                raise InvalidAnswer(str(exc)) from None
        self._log({"e": "survey", "step": step, "answers": [a.model_dump() for a in answers]})
        cur.answers = [a.model_dump() for a in answers]
        cur.result = scores
        self._advance()
        if any(p.survey == "ssq" for p in cur.pages):
            self._ssq_rule(answers, scores)
        return scores

    def _ssq_rule(self, answers: Sequence[SurveyAnswer], scores: dict[str, float]) -> None:
        limit = self.study.session.ssq.stop_total
        ssq = next(a for a in answers if a.survey == "ssq")
        severe = [k for k in SSQ_STOP_ITEMS if ssq.answers.get(k) == 3]
        if scores.get("ssq_total", 0.0) >= limit or severe:
            why = f"SSQ total {scores.get('ssq_total', 0.0):.1f} (stop at {limit:g})"
            if severe:
                why += f"; severe {', '.join(severe)}"
            # after the last trials the session is complete anyway
            if self.current is not None:
                self.ended = Done("sickness", why)

    def break_done(self) -> None:
        self._expect("break")
        self._log({"e": "break_done"})
        self._advance()

    def begin(self, trial_id: str) -> TrialDue:
        """An executor starts the attempt that is due (journaled before the trial runs)."""
        if self.ended is not None:
            raise SessionError(f"the session has ended ({self.ended.reason})")
        due = self.next()
        if not isinstance(due, TrialDue):
            raise SessionError(f"no trial is due now: {due.kind} is")
        if due.trial_id != trial_id:
            raise SessionError(f"attempt {trial_id!r} is not due now: {due.trial_id!r} is")
        if self.running is not None:
            raise SessionError(f"attempt {self.running!r} is under way")
        self._log({"e": "begin", "trial": trial_id})
        cur = self.current
        assert cur is not None
        cur.attempts.append(Attempt(trial_id, due.attempt))
        self.running = trial_id
        return due

    def _running_attempt(self, trial_id: str) -> tuple[Slot, Attempt]:
        cur = self.current
        if self.running != trial_id or cur is None or not cur.attempts:
            raise SessionError(f"attempt {trial_id!r} is not under way (running: {self.running})")
        return cur, cur.attempts[-1]

    def outcome(self, trial_id: str, out: Outcome) -> Literal["kept", "restart", "rerun"]:
        """The attempt under way ended. Returns what the engine made of it: kept (the session
        moves on), restart (an obstacle was hit: the same trial again, up to max_restarts) or
        rerun (interrupted: kept, flagged, run again as the next attempt)."""
        cur, att = self._running_attempt(trial_id)
        self._log({"e": "outcome", "trial": trial_id, **out.to_json()})
        self.running = None
        att.metrics = dict(out.metrics)
        if out.interrupted:
            att.state, att.flags = "interrupted", ["interrupted"]
            return "rerun"
        rule = self.study.restart
        hit_rule = cur.phase == "trial" and out.obstacle_hit and rule.on_obstacle_hit
        if hit_rule and cur.restarts < rule.max_restarts:
            att.state, att.flags = "restarted", ["obstacle-hit"]
            cur.restarts += 1
            return "restart"
        att.state = "kept"
        self._advance()
        return "kept"

    def restart(self, reason: str = "") -> None:
        """The experimenter restarts the attempt under way (or the one just due): the attempt is
        kept and flagged, the same trial runs again; the order does not move."""
        cur = self.current
        if self.ended is not None or cur is None or cur.kind != "trial":
            raise SessionError("no trial to restart")
        self._log({"e": "restart", "reason": reason})
        if self.running is not None:
            att = cur.attempts[-1]
            att.state, att.flags = "restarted", ["experimenter", *([reason] if reason else [])]
            self.running = None

    def skip(self, reason: str = "") -> None:
        """Skip the step that is due (a logged experimenter action; a skipped trial has no row)."""
        cur = self.current
        if self.ended is not None or cur is None:
            raise SessionError("nothing to skip")
        if cur.kind == "consent":
            raise SessionError("consent cannot be skipped")
        self._log({"e": "skip", "reason": reason})
        if self.running is not None:
            cur.attempts[-1].state = "skipped"
            self.running = None
        cur.skipped = True
        self._advance()
        # the surveys of a skipped trial go with it
        nxt = self.current
        if cur.kind == "trial" and nxt is not None and nxt.id == f"survey-{cur.id}":
            nxt.skipped = True
            self._advance()

    def abort(self, reason: str = "") -> None:
        """The participant withdraws (or the experimenter ends the session): data is kept."""
        if self.ended is not None:
            raise SessionError(f"the session has ended ({self.ended.reason})")
        self._log({"e": "abort", "reason": reason})
        if self.running is not None:
            cur = self.current
            assert cur is not None
            cur.attempts[-1].state, cur.attempts[-1].flags = "interrupted", ["aborted"]
            self.running = None
        self.ended = Done("aborted", reason)

    # -- journal --------------------------------------------------------------------------------

    def apply(self, ev: dict[str, Any]) -> None:
        """Replay one journal event."""
        e = ev["e"]
        if e == "consent":
            self.consent(ev["given"])
        elif e == "setup":
            self.setup(ev["step"], ev["result"], ev["ok"])
        elif e == "survey":
            self.survey(ev["step"], [SurveyAnswer.model_validate(a) for a in ev["answers"]])
        elif e == "break_done":
            self.break_done()
        elif e == "begin":
            self.begin(ev["trial"])
        elif e == "outcome":
            self.outcome(ev["trial"], Outcome.from_json(ev))
        elif e == "restart":
            self.restart(ev["reason"])
        elif e == "skip":
            self.skip(ev["reason"])
        elif e == "abort":
            self.abort(ev["reason"])
        elif e == "note":
            self.note(**{k: v for k, v in ev.items() if k != "e"})
        else:
            raise SessionError(f"unknown journal event {e!r}")

    def note(self, **data: Any) -> None:
        """Journal what the caller needs back on a restore (e.g. what a simulated participant
        learnt); the engine itself ignores it."""
        self._log({"e": "note", **data})
        self.notes.append(data)

    @classmethod
    def restore(
        cls,
        study: Study,
        participant: str,
        seed: int,
        journal: Iterable[dict[str, Any]],
        interrupted: Literal["rerun", "discard"] = "rerun",
        **kw: Any,
    ) -> Session:
        """The session its journal describes. An attempt that began without an outcome (the
        service or the trial crashed) is, with ``interrupted="rerun"`` (people), closed as
        interrupted and journaled, so it is kept, flagged and run again as the next attempt;
        with ``"discard"`` (deterministic in-silico runs) it is forgotten and runs again the
        same, so a resumed run gives the rows of an uninterrupted one."""
        s = cls(study, participant, seed, **kw)
        for ev in journal:
            s.apply(ev)
        if s.running is not None:
            if interrupted == "rerun":
                s.outcome(s.running, Outcome({}, interrupted=True))
            else:
                cur = s.current
                assert cur is not None
                cur.attempts.pop()
                last_begin = max(i for i, ev in enumerate(s.journal) if ev["e"] == "begin")
                del s.journal[last_begin]
                s.running = None
        return s

    # -- results --------------------------------------------------------------------------------

    def trial_columns(self) -> list[str]:
        """trials.csv columns, fixed per study before the first row."""
        s = self.study
        cols = ["participant", "trial_index", "condition", *[f.name for f in s.factors]]
        cols += [*METRIC_KEYS, "restarts", *SURVEY_KEYS]
        extra: list[str] = []
        if s.tlx_pairwise:
            extra.append("tlx_weighted")
        if "jian_trust" in s.surveys:
            extra.append("jian_trust")
        for sid in s.surveys_per_half:
            key = "tlx_raw" if sid == "nasa_tlx" else sid
            extra += [f"{key}_h1", f"{key}_h2"]
        # measures per urgency level of trials with a pace schedule (Experiment 2's halves)
        if any(s.trial_config(c, 0).pace_schedule for c in s.condition_ids):
            extra += part_metric_keys()
        return [*cols, *TAIL_KEYS, *extra]

    def trial_row(self, slot: Slot) -> dict[str, Any] | None:
        """The trials.csv row of a completed counterbalanced trial (None until its surveys are
        answered, and for a skipped trial)."""
        if slot.kind != "trial" or slot.phase != "trial" or slot.skipped or not slot.done:
            return None
        survey = self._slot_after(slot, f"survey-{slot.id}")
        if survey is not None and not survey.done:
            return None
        kept = next(a for a in reversed(slot.attempts) if a.state == "kept")
        due = self._due_for(slot, kept.attempt)
        cfg = due.config
        row: dict[str, Any] = {
            "participant": self.participant,
            "trial_index": slot.position,
            "condition": slot.condition,
        }
        assert slot.condition is not None
        row.update(self.study.levels_of(slot.condition))
        row.update(kept.metrics)
        row["restarts"] = slot.restarts
        scores = survey.result if survey is not None and not survey.skipped else {}
        for key in SURVEY_KEYS:
            row[key] = scores.get(key)
        row.update(
            {
                "attempt": kept.attempt,
                "track": cfg.track,
                "seed": cfg.seed,
                "participant_seed": self.participant_seed,
                "log": str(attempt_dir(self.participant, kept.trial_id) / "trial.mcap"),
            }
        )
        for key in self.trial_columns():
            if key not in row:
                row[key] = scores.get(key)
        return row

    def training_row(self, slot: Slot) -> dict[str, Any] | None:
        if slot.phase != "training" or not slot.done or slot.skipped:
            return None
        kept = next(a for a in reversed(slot.attempts) if a.state == "kept")
        assert slot.training_index is not None
        tt = self.study.training[slot.training_index]
        return {
            "participant": self.participant,
            "trial_index": slot.position,
            "label": tt.label,
            "kind": tt.kind,
            **kept.metrics,
            "log": str(attempt_dir(self.participant, kept.trial_id) / "trial.mcap"),
        }

    def rows(self) -> list[dict[str, Any]]:
        out = []
        for slot in self.slots:
            r = self.trial_row(slot)
            if r is not None:
                out.append(r)
        return out

    def training_rows(self) -> list[dict[str, Any]]:
        return [r for s in self.slots if (r := self.training_row(s)) is not None]

    def survey_rows(self) -> list[dict[str, Any]]:
        """surveys.csv rows: one per answered page."""
        out = []
        for slot in self.slots:
            if slot.kind != "survey" or not slot.done or slot.skipped:
                continue
            for a in slot.answers:
                ans = SurveyAnswer.model_validate(a)
                trial = self._slot_before(slot)
                out.append(
                    {
                        "participant": self.participant,
                        "step": slot.id,
                        "phase": slot.phase,
                        "trial_index": slot.position or None,
                        "condition": trial.condition if trial is not None else None,
                        "survey": ans.survey,
                        "half": ans.half,
                        **{f"item_{k}": v for k, v in ans.answers.items()},
                        **({"pairwise": ";".join(ans.pairwise)} if ans.pairwise else {}),
                        **score(ans),
                    }
                )
        return out

    def _slot_after(self, slot: Slot, slot_id: str) -> Slot | None:
        i = self.slots.index(slot)
        if i + 1 < len(self.slots) and self.slots[i + 1].id == slot_id:
            return self.slots[i + 1]
        return None

    def _slot_before(self, slot: Slot) -> Slot | None:
        if slot.phase != "trial":
            return None
        i = self.slots.index(slot)
        prev = self.slots[i - 1] if i > 0 else None
        return prev if prev is not None and prev.kind == "trial" else None

    def _due_for(self, slot: Slot, attempt: int) -> TrialDue:
        """The TrialDue that attempt `attempt` of a trial slot had (its configuration)."""
        saved = slot.attempts
        slot.attempts = saved[:attempt]
        try:
            return self._trial_due(slot)
        finally:
            slot.attempts = saved

    def progress(self) -> dict[str, Any]:
        """Counts for a progress display (training and trials done of their totals)."""
        trials = [s for s in self.slots if s.kind == "trial"]
        return {
            "training_done": sum(1 for s in trials if s.phase == "training" and s.done),
            "training_total": sum(1 for s in trials if s.phase == "training"),
            "trials_done": sum(1 for s in trials if s.phase == "trial" and s.done),
            "trials_total": sum(1 for s in trials if s.phase == "trial"),
            "attempts": sum(len(s.attempts) for s in trials),
            "step": self.current.id if self.current is not None else None,
            "ended": self.ended.reason if self.ended is not None else None,
        }
