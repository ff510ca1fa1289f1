"""Attention and the surveillance task of the simulated participant.

Attention shares the eyes between the driving screen and the surveillance screen:

* An alert announces each new image set; after an orienting latency (longer under load) the eyes
  go to the surveillance screen, unless driving needs them (an obstacle it has seen is close in
  time, or its own lateral error is large: the value term of SEEV, Wickens et al. 2003) or it has
  only just come back to the road (minimum road glance).
* On the surveillance screen it takes in the set once the gaze shift has settled; the inspection
  time a set needs grows with its difficulty and with load (log-normal across sets). It returns
  to the road when it has judged the set, when the set ends, or when its glance reaches the most
  it tolerates away from the road (Senders et al. 1967: shorter at higher speed). Under little
  time pressure it keeps glances short and interleaves road glances; under high time pressure it
  stays up to the tolerance and answers by the deadline it expects, with what it has seen.
* The answer window is learnt from experience: a prior, then the window it saw a set time out in,
  slowly forgotten back to the prior.

The observer (signal detection with a speed-accuracy trade-off, Wickelgren 1977):
d'(t) = d'max(difficulty) (1 - exp(-(t - t0) / tau)); evidence ~ N(+-d'/2, 1) around the
criterion. Which sign applies depends on whether the screen shows a threat, information that must
come from the screen's content; the set message's `truth` field is never read. Without a source
of the screen's content (``threat_on_screen`` None) the evidence carries no signal and the answer
is a guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from schemas import SurveillanceSet
from schemas.surveillance import Answer

from .params import AttentionParams, Individual, ObserverParams


class Observer:
    """Inspection time and decision of one participant on one image set."""

    def __init__(self, p: ObserverParams, ind: Individual) -> None:
        self.p = p
        self.ind = ind

    def mean_inspect_s(self, difficulty: float, load: float) -> float:
        p = self.p
        base = p.inspect_base_s + p.inspect_difficulty_s * difficulty
        return base * (1.0 + p.inspect_load_gain * load) * self.ind.inspect_time_scale

    def required_inspect_s(self, difficulty: float, load: float, rng: np.random.Generator) -> float:
        """Inspection time this set needs (log-normal around the mean, median-preserving)."""
        return self.mean_inspect_s(difficulty, load) * math.exp(
            self.p.inspect_log_sd * float(rng.standard_normal())
        )

    def dprime(self, difficulty: float, inspect_s: float) -> float:
        p = self.p
        dmax = (
            p.dprime_easy + (p.dprime_hard - p.dprime_easy) * difficulty
        ) * self.ind.dprime_scale
        t = inspect_s - p.sat_intercept_s
        return 0.0 if t <= 0.0 else dmax * (1.0 - math.exp(-t / p.sat_tau_s))

    def decide(
        self,
        threat_on_screen: bool | None,
        difficulty: float,
        inspect_s: float,
        rng: np.random.Generator,
    ) -> Answer:
        """'danger' or 'clear' after `inspect_s` seconds of looking at the set."""
        d = self.dprime(difficulty, inspect_s)
        mu = 0.0 if threat_on_screen is None else (0.5 * d if threat_on_screen else -0.5 * d)
        x = mu + float(rng.standard_normal())
        answer: Answer = "danger" if x > self.p.criterion else "clear"
        if rng.random() < self.p.lapse_rate:
            answer = "clear" if answer == "danger" else "danger"
        return answer


@dataclass
class PendingSet:
    set_id: int
    t_alert_s: float
    difficulty: float
    required_s: float
    inspected_s: float = 0.0
    decided: bool = False
    answer: Answer | None = None
    ended: bool = False


@dataclass(frozen=True)
class Press:
    t_s: float
    set_id: int
    answer: Answer


class Attention:
    """Where the eyes are, the set being handled, and the paddle presses it decides on."""

    def __init__(
        self,
        p: AttentionParams,
        obs_p: ObserverParams,
        ind: Individual,
        rng: np.random.Generator,
    ) -> None:
        self.p = p
        self.obs_p = obs_p
        self.ind = ind
        self.observer = Observer(obs_p, ind)
        self.rng = rng
        self.target = "driving"
        self.t_switch = 0.0
        self.pending: PendingSet | None = None
        self.window_s = ind.experience.get("window_s", obs_p.window_prior_s)
        self.presses: list[Press] = []  # scheduled, not yet executed
        self.time_pressure = 0.0
        # experience counters (for the surveys)
        self.sets_seen = 0
        self.sets_answered = 0
        self.sets_missed = 0
        self.glances_away = 0

    # -- what the screen shows ------------------------------------------------------------------

    def on_screen(self, t_s: float, msgs: list[SurveillanceSet], load: float) -> None:
        """Screen changes (alerts, transitions) as they arrive; `truth` is never read."""
        for m in msgs:
            cur = self.pending
            if m.phase == "set" and (cur is None or m.set_id != cur.set_id):
                if cur is not None and not cur.decided and not cur.ended:
                    self._ended_unanswered(t_s, cur)
                self.pending = PendingSet(
                    m.set_id,
                    t_s,
                    float(m.difficulty),
                    self.observer.required_inspect_s(float(m.difficulty), load, self.rng),
                )
                self.sets_seen += 1
            elif m.phase in ("transition", "idle") and cur is not None and m.set_id == cur.set_id:
                if not cur.decided and not cur.ended:
                    self._ended_unanswered(t_s, cur)
                cur.ended = True

    def _ended_unanswered(self, t_s: float, cur: PendingSet) -> None:
        # It saw the set go without its answer: the window was about this long.
        self.sets_missed += 1
        cur.ended = True
        self.window_s = max(0.3, t_s - cur.t_alert_s)

    # -- one step -------------------------------------------------------------------------------

    def max_glance_s(self, speed_mps: float) -> float:
        p = self.p
        tol = p.max_off_road_s * p.off_road_ref_speed_mps / max(speed_mps, 1.0)
        tol = min(p.max_off_road_s, max(p.min_off_road_s, tol)) * self.ind.off_road_scale
        # relaxed (short, interleaved) glances at low time pressure, the full tolerance at high
        w = min(1.0, max(0.0, (self.time_pressure - 0.2) / 0.5))
        return min(tol, p.relaxed_glance_s) + w * max(0.0, tol - p.relaxed_glance_s)

    def _expected_need_s(self, cur: PendingSet, load: float) -> float:
        p, o = self.p, self.obs_p
        return (
            p.alert_latency_s
            + p.alert_latency_load_s * load
            + p.gaze_shift_s
            + self.observer.mean_inspect_s(cur.difficulty, load)
            + o.motor_time_s
        )

    def step(
        self,
        t_s: float,
        dt: float,
        load: float,
        speed_mps: float,
        defer: bool,
        threat_on_screen: bool | None = None,
        screens: dict[int, bool] | None = None,
    ) -> list[Press]:
        """Advance attention; returns the paddle presses due now."""
        p, o = self.p, self.obs_p
        # Forget the learnt window towards the prior (no time-out seen for a while).
        self.window_s += (o.window_prior_s - self.window_s) * min(1.0, dt / o.window_forget_s)
        cur = self.pending
        active = cur is not None and not cur.decided and not cur.ended
        self.time_pressure = 0.0
        if active:
            assert cur is not None
            self.time_pressure = min(1.5, self._expected_need_s(cur, load) / self.window_s)

        if self.target == "driving":
            if active:
                assert cur is not None
                hurry = min(1.0, max(0.0, (self.time_pressure - 0.2) / 0.5))
                road_min = p.min_road_glance_s + hurry * (
                    p.hurried_road_glance_s - p.min_road_glance_s
                )
                latency = p.alert_latency_s + p.alert_latency_load_s * load
                if t_s >= cur.t_alert_s + latency and t_s - self.t_switch >= road_min and not defer:
                    self._switch(t_s, "surveillance")
                    self.glances_away += 1
        else:
            if cur is None or cur.decided or cur.ended:
                self._switch(t_s, "driving")
            else:
                if t_s - self.t_switch >= p.gaze_shift_s:
                    cur.inspected_s += dt
                elapsed = t_s - cur.t_alert_s
                time_left = self.window_s - elapsed - o.motor_time_s - o.deadline_margin_s
                if cur.inspected_s >= cur.required_s or (time_left <= 0.0 and cur.inspected_s > 0):
                    cur.decided = True
                    seen = threat_on_screen if screens is None else screens.get(cur.set_id)
                    answer = self.observer.decide(seen, cur.difficulty, cur.inspected_s, self.rng)
                    cur.answer = answer
                    self.presses.append(Press(t_s + o.motor_time_s, cur.set_id, answer))
                    self._switch(t_s, "driving")
                elif defer or t_s - self.t_switch >= p.gaze_shift_s + self.max_glance_s(speed_mps):
                    # back to the road when the glance is as long as it tolerates, or at once
                    # when driving needs the eyes (the set stays pending: it may look again)
                    self._switch(t_s, "driving")

        due = [pr for pr in self.presses if pr.t_s <= t_s + 1e-9]
        if due:
            self.presses = [pr for pr in self.presses if pr.t_s > t_s + 1e-9]
            self.sets_answered += len(due)
        return due

    def _switch(self, t_s: float, target: str) -> None:
        if target != self.target:
            self.target = target
            self.t_switch = t_s

    def eyes_on_road(self, t_s: float) -> bool:
        """The eyes rest on the driving screen (the gaze shift back has settled)."""
        return self.target == "driving" and t_s - self.t_switch >= self.p.gaze_shift_s

    def task_active(self) -> bool:
        cur = self.pending
        return cur is not None and not cur.decided and not cur.ended
