"""SurveillanceCore: the secondary task as a pure core on the bus contract.

Inputs: ``vehicle/state`` (station along the track: picks the pace level of the schedule; the
task starts when the vehicle has moved, and ends at the finish), ``wheel/state`` (paddles:
rising edge of the right paddle = "danger", of the left = "clear"), ``surveillance/response``
(keyboard on the page, or a simulated participant). Outputs: ``surveillance/set`` at every phase
change (new set, white transition, idle), re-sent every ``republish_s`` for late subscribers, and
``surveillance/outcome`` once per scored set.

The time of an answer is ``header.t_sim_s`` of the message carrying it (the bus stamps it at
publish); an unstamped message (seq 0) is timed at the step that receives it.
"""

from __future__ import annotations

from typing import Literal

import schemas
from masc.runtime.core import Core, Inputs, Output
from schemas import SurveillanceOutcome, SurveillanceSet, VehicleState, WheelState, unstamped
from schemas.surveillance import SurveillanceResponse, SurveillanceScreen, SurveillanceSummary

from .params import SurveillanceParams, resolve
from .stimuli import difficulty_terms
from .task import (
    AnswerEvent,
    Event,
    Ignored,
    Outcome,
    PaceSchedule,
    PhaseChange,
    SetInfo,
    SurveillanceTask,
)

ScheduleBy = Literal["distance", "time"]


class SurveillanceCore(Core):
    name = "surveillance"
    period_s = 0.05
    inputs = ("vehicle/state", "wheel/state", "surveillance/response")
    outputs = ("surveillance/set", "surveillance/outcome", "surveillance/screen")

    def __init__(
        self,
        cfg: schemas.TrialConfig,
        params: SurveillanceParams | dict | None = None,
        *,
        schedule_by: ScheduleBy = "distance",
        track_length_m: float | None = None,
    ) -> None:
        """`schedule_by="time"` is the surveillance-only mode (no driving): the schedule runs
        over ``cfg.max_time_s`` and the trial ends then. Otherwise the schedule runs over the
        track (`track_length_m`, default the length of ``cfg.track``)."""
        self.cfg = cfg
        self.p = resolve(params)
        self.schedule_by: ScheduleBy = schedule_by
        self.active = cfg.urgency != "none"
        levels = tuple(cfg.pace_schedule) or (cfg.urgency,)
        self.task = SurveillanceTask(self.p, PaceSchedule(levels), cfg.seed)
        if schedule_by == "distance" and track_length_m is None and self.active:
            from world.track import load_track

            track_length_m = load_track(cfg.track, obstacles=False).length_m
        self.track_length_m = track_length_m
        self._prev_paddles: tuple[bool, bool] | None = None
        self._last_set: SurveillanceSet | None = None
        self._last_pub_s: float | None = None
        self._done = False
        self.ambiguous_paddle_presses = 0
        self.events: list[Event] = []  # everything the task decided, in order (for tests, logs)

    # -- Core ---------------------------------------------------------------------------------

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        responses = inp.drain("surveillance/response")
        wheel = inp.drain("wheel/state")
        inp.drain("vehicle/state")
        if not self.active:
            return self._idle_heartbeat(t_s)

        ending, progress, valid = False, 0.0, True
        if self.schedule_by == "time":
            self.task.start(0.0)
            progress = t_s / self.cfg.max_time_s
            ending = t_s >= self.cfg.max_time_s
        else:
            veh = inp.latest("vehicle/state")
            valid = inp.fresh("vehicle/state", t_s) is not None
            if isinstance(veh, VehicleState):
                if veh.distance_m > 0.0:  # the vehicle has moved: the trial is under way
                    self.task.start(t_s)
                progress = veh.s_m / (self.track_length_m or 1.0)
                ending = veh.finished

        answers = self._paddle_answers(t_s, wheel) + self._response_answers(t_s, responses)
        answers.sort(key=lambda a: a.t_s)
        events: list[Event] = []
        for a in answers:
            events += self.task.answer(a, now_s=t_s)
        if ending and not self._done:
            events += self.task.finish(t_s)
            self._done = True
        elif not self._done:
            events += self.task.advance(t_s, progress)
        self.events += events
        return self._publish(t_s, events, valid)

    def shutdown(self, t_s: float) -> list[Output]:
        """Leave the screen idle; an unanswered set on screen is not scored."""
        events = self.task.finish(t_s) if self.active else []
        self.events += events
        return [("surveillance/set", self._idle_msg(t_s))]

    def done(self) -> bool:
        return self._done

    # -- results ------------------------------------------------------------------------------

    @property
    def outcomes(self) -> list[Outcome]:
        return self.task.outcomes

    @property
    def ignored(self) -> list[Ignored]:
        return self.task.ignored

    def summary(self) -> SurveillanceSummary:
        return self.task.summary()

    def planned(self, set_id: int) -> tuple[int, str, float]:
        """(stimulus seed, truth, difficulty) that set `set_id` will have."""
        return self.task.planned(set_id)

    # -- internals ----------------------------------------------------------------------------

    def _paddle_answers(self, t_s: float, wheel: list[schemas.Message]) -> list[AnswerEvent]:
        """Rising edges of the paddles; both rising in one sample is ambiguous and ignored."""
        out: list[AnswerEvent] = []
        for msg in wheel:
            if not isinstance(msg, WheelState):
                continue
            cur = (msg.paddle_left, msg.paddle_right)
            prev, self._prev_paddles = self._prev_paddles, cur
            if prev is None:  # a paddle held when the stream starts is no press
                continue
            left = cur[0] and not prev[0]
            right = cur[1] and not prev[1]
            if left and right:
                self.ambiguous_paddle_presses += 1
            elif left or right:
                t = _event_time(msg, t_s)
                out.append(AnswerEvent(t, "danger" if right else "clear", "paddle"))
        return out

    def _response_answers(self, t_s: float, msgs: list[schemas.Message]) -> list[AnswerEvent]:
        out = []
        for m in msgs:
            if not isinstance(m, SurveillanceResponse):
                continue
            out.append(AnswerEvent(_event_time(m, t_s), m.answer, m.input, m.set_id))
        return out

    def _set_msg(self, ch: PhaseChange, valid: bool) -> SurveillanceSet:
        if ch.phase == "idle" or ch.set is None:
            return self._idle_msg(ch.t_s, valid)
        s = ch.set
        return SurveillanceSet(
            header=unstamped(valid=valid),
            set_id=s.set_id,
            phase=ch.phase,
            onset_s=s.onset_s,
            deadline_s=s.deadline_s,
            pace_s=s.pace_s,
            stimulus_seed=s.stimulus_seed,
            difficulty=s.difficulty,
            truth=s.truth,
            urgency=s.urgency,
        )

    def _screen_msg(self, s: SetInfo, valid: bool) -> SurveillanceScreen:
        """The set's appearance from the generator's difficulty terms (no rendering needed)."""
        terms = difficulty_terms(s.difficulty, self.p.stimuli)
        danger = s.truth == "danger"
        hull_l, hull_w = self.p.stimuli.threat_hull_m
        area = (hull_l / terms.ground_m_per_px) * (hull_w / terms.ground_m_per_px)
        return SurveillanceScreen(
            header=unstamped(valid=valid),
            set_id=s.set_id,
            threat_area_px=float(area) if danger else 0.0,
            threat_contrast=float(terms.threat_contrast) if danger else 0.0,
            clutter=float(terms.clutter),
        )

    def _idle_msg(self, t_s: float, valid: bool = True) -> SurveillanceSet:
        # Idle: set_id counts the sets shown so far; pace_s and the stimulus carry no meaning.
        return SurveillanceSet(
            header=unstamped(valid=valid),
            set_id=self.task.next_set_id,
            phase="idle",
            onset_s=max(0.0, t_s),
            deadline_s=max(0.0, t_s),
            pace_s=self.p.pace_low_s,
            stimulus_seed=0,
            difficulty=self.task.difficulty,
            truth=None,
            urgency="none",
        )

    def _publish(self, t_s: float, events: list[Event], valid: bool) -> list[Output]:
        out: list[Output] = []
        for ev in events:
            if isinstance(ev, Outcome):
                out.append(("surveillance/outcome", _outcome_msg(ev, valid)))
            elif isinstance(ev, PhaseChange):
                msg = self._set_msg(ev, valid)
                out.append(("surveillance/set", msg))
                self._last_set = msg
                if ev.phase == "set" and ev.set is not None:
                    out.append(("surveillance/screen", self._screen_msg(ev.set, valid)))
        if any(k == "surveillance/set" for k, _ in out):
            self._last_pub_s = t_s
            return out
        if self._last_set is None:  # before the first set: the screen is idle
            self._last_set = self._idle_msg(t_s, valid)
            self._last_pub_s = t_s
            out.append(("surveillance/set", self._last_set))
        elif self._last_pub_s is not None and t_s - self._last_pub_s >= self.p.republish_s:
            self._last_pub_s = t_s
            out.append(("surveillance/set", self._last_set))
        return out

    def _idle_heartbeat(self, t_s: float) -> list[Output]:
        if self._last_pub_s is not None and t_s - self._last_pub_s < self.p.idle_republish_s:
            return []
        self._last_pub_s = t_s
        return [("surveillance/set", self._idle_msg(t_s))]


def _event_time(msg: schemas.Message, t_s: float) -> float:
    """When the answer was given: the publisher's stamp if the message is stamped, never later
    than now."""
    h = msg.header
    return min(h.t_sim_s, t_s) if h.seq > 0 else t_s


def _outcome_msg(o: Outcome, valid: bool) -> SurveillanceOutcome:
    return SurveillanceOutcome(
        header=unstamped(valid=valid),
        set_id=o.set_id,
        onset_s=o.onset_s,
        deadline_s=o.deadline_s,
        truth=o.truth,
        answer=o.answer,
        response_time_s=o.response_time_s,
        correct=o.correct,
        timed_out=o.timed_out,
        pace_s=o.pace_s,
        urgency=o.urgency,
        answer_input=o.answer_input,
    )
