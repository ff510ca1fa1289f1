"""Task logic: pace, deadlines, time-outs, first answer wins, schedules, truth share, scoring."""

from __future__ import annotations

import pytest

from schemas.surveillance import SurveillanceOutcome
from services.surveillance.params import load
from services.surveillance.task import (
    AnswerEvent,
    Ignored,
    Outcome,
    PaceSchedule,
    PhaseChange,
    SurveillanceTask,
    TruthSequence,
    stimulus_seed,
    summarize,
)

P = load()
DT = 0.05


def make(levels=("high",), seed=0, **over) -> SurveillanceTask:
    t = SurveillanceTask(load(over) if over else P, PaceSchedule(tuple(levels)), seed)
    t.start(0.0)
    return t


def run_until(task: SurveillanceTask, t_end: float, t0: float = 0.0, progress=lambda t: 0.0):
    """Advance at the core's step times; return the events."""
    events = []
    k = round(t0 / DT)
    while k * DT <= t_end + 1e-9:
        t = k * DT
        events += task.advance(t, progress(t))
        k += 1
    return events


def sets(events):
    return [e for e in events if isinstance(e, PhaseChange) and e.phase == "set"]


def test_yaml_paces_are_the_published_ones():
    assert P.pace_high_s == 1.5 and P.pace_low_s == 6.5  # spec section 1


@pytest.mark.parametrize(("level", "pace"), [("high", 1.5), ("low", 6.5)])
def test_deadline_is_onset_plus_pace(level, pace):
    task = make((level,))
    ev = run_until(task, P.first_set_delay_s)
    (first,) = sets(ev)
    assert first.t_s == pytest.approx(P.first_set_delay_s)
    s = first.set
    assert s.onset_s == pytest.approx(P.first_set_delay_s)
    assert s.deadline_s == pytest.approx(s.onset_s + pace)
    assert s.pace_s == pace and s.urgency == level


def test_time_out_scores_incorrect_then_white_then_next_set():
    task = make(("high",))
    ev = run_until(task, 6.0)
    outs = [e for e in ev if isinstance(e, Outcome)]
    assert outs and all(o.timed_out and not o.correct and o.answer is None for o in outs)
    assert all(o.response_time_s is None for o in outs)
    # Each time-out is followed by a transition at the deadline, and the next set after it.
    shown = sets(ev)
    trans = [e for e in ev if isinstance(e, PhaseChange) and e.phase == "transition"]
    assert trans[0].t_s == pytest.approx(shown[0].set.deadline_s)
    assert shown[1].t_s == pytest.approx(trans[0].t_s + P.transition_s)
    assert shown[1].set.set_id == shown[0].set.set_id + 1


def test_answer_within_pace_scores_and_starts_the_transition():
    task = make(("high",))
    (first,) = sets(run_until(task, 1.0))
    s = first.set
    t_ans = s.onset_s + 0.73
    ev = task.answer(AnswerEvent(t_ans, s.truth, "keyboard", s.set_id), now_s=t_ans + 0.02)
    out, change = ev
    assert isinstance(out, Outcome) and out.correct and not out.timed_out
    assert out.response_time_s == pytest.approx(0.73)
    assert out.answer_input == "keyboard"
    assert change.phase == "transition" and change.t_s == pytest.approx(t_ans + 0.02)
    # The next set comes transition_s after the white screen appeared, not at the deadline.
    later = sets(run_until(task, 3.0, t0=1.8))
    assert later[0].t_s == pytest.approx(t_ans + 0.02 + P.transition_s, abs=DT)


def test_wrong_answer_is_incorrect():
    task = make(("low",))
    (first,) = sets(run_until(task, 1.0))
    wrong = "clear" if first.set.truth == "danger" else "danger"
    out = task.answer(AnswerEvent(2.0, wrong, "paddle"))[0]
    assert isinstance(out, Outcome) and not out.correct and out.answer == wrong


def test_first_answer_counts_later_ones_are_logged_as_repeat():
    task = make(("low",))
    (first,) = sets(run_until(task, 1.0))
    s = first.set
    right = s.truth
    wrong = "clear" if right == "danger" else "danger"
    task.answer(AnswerEvent(1.5, right, "paddle"))
    again = task.answer(AnswerEvent(1.6, wrong, "keyboard", s.set_id))
    assert len(again) == 1 and isinstance(again[0], Ignored) and again[0].reason == "repeat"
    assert [o.correct for o in task.outcomes] == [True]
    assert task.summary().n_ignored_answers == 1


def test_late_answer_is_ignored_and_the_set_times_out():
    task = make(("high",))
    (first,) = sets(run_until(task, 1.0))
    s = first.set
    late = task.answer(AnswerEvent(s.deadline_s + 0.01, s.truth, "paddle"))
    assert isinstance(late[0], Ignored) and late[0].reason == "late"
    ev = task.advance(s.deadline_s + 0.05, 0.0)
    assert [o.timed_out for o in ev if isinstance(o, Outcome)] == [True]


def test_answer_at_the_deadline_still_counts():
    task = make(("high",))
    (first,) = sets(run_until(task, 1.0))
    s = first.set
    out = task.answer(AnswerEvent(s.deadline_s, s.truth, "paddle"), now_s=s.deadline_s + 0.04)[0]
    assert isinstance(out, Outcome) and out.correct and out.response_time_s == pytest.approx(1.5)


def test_answers_without_a_set_or_for_another_set_are_ignored():
    task = make(("high",))
    assert task.answer(AnswerEvent(0.2, "danger", "keyboard", 0))[0].reason == "no_set"
    (first,) = sets(run_until(task, 1.0))
    stale = task.answer(AnswerEvent(1.1, "danger", "keyboard", first.set.set_id + 5))
    assert stale[0].reason == "stale"
    early = task.answer(AnswerEvent(first.set.onset_s - 0.1, "danger", "paddle"))
    assert early[0].reason == "early"
    assert task.outcomes == []


def test_schedule_levels_split_progress_in_equal_parts():
    sch = PaceSchedule.parse("high,low")
    assert [sch.level_at(x) for x in (0.0, 0.49, 0.5, 0.99, 1.0, 1.2)] == [
        "high",
        "high",
        "low",
        "low",
        "low",
        "low",
    ]
    three = PaceSchedule.parse(["low", "high", "high"])
    assert [three.level_at(x) for x in (0.2, 0.34, 0.9)] == ["low", "high", "high"]
    with pytest.raises(ValueError):
        PaceSchedule.parse("fast")


def test_pace_is_fixed_at_onset_across_the_switch():
    task = make(("high", "low"))
    ev = run_until(task, 40.0, progress=lambda t: t / 40.0)
    for s in sets(ev):
        want = "high" if s.t_s / 40.0 < 0.5 else "low"
        assert s.set.urgency == want
        pace = P.pace_high_s if want == "high" else P.pace_low_s
        assert s.set.deadline_s - s.set.onset_s == pytest.approx(pace)
    assert {s.set.urgency for s in sets(ev)} == {"high", "low"}


def test_none_segment_idles_then_resumes():
    task = make(("none", "high"))
    ev = run_until(task, 10.0, progress=lambda t: t / 10.0)
    idle = [e for e in ev if isinstance(e, PhaseChange) and e.phase == "idle"]
    shown = sets(ev)
    assert len(idle) == 1 and idle[0].t_s == pytest.approx(P.first_set_delay_s)
    assert shown and min(s.t_s for s in shown) >= 5.0


def test_finish_drops_the_unanswered_set():
    task = make(("low",))
    run_until(task, 2.0)
    ev = task.finish(2.05)
    assert ev[0].phase == "idle" and task.unscored_sets == 1 and task.outcomes == []
    assert task.advance(20.0, 0.0) == []


def test_danger_share_is_exact_per_block_and_seeded():
    for fraction, block in ((0.5, 10), (0.3, 10), (0.25, 8)):
        seq = TruthSequence(7, fraction, block)
        for b in range(5):
            n = sum(seq[b * block + i] == "danger" for i in range(block))
            assert n == round(fraction * block)
    a = [TruthSequence(1, 0.5, 10)[i] for i in range(40)]
    assert a == [TruthSequence(1, 0.5, 10)[i] for i in range(40)]
    assert a != [TruthSequence(2, 0.5, 10)[i] for i in range(40)]


def test_stimulus_seeds_are_deterministic_and_distinct():
    seeds = [stimulus_seed(3, i) for i in range(200)]
    assert seeds == [stimulus_seed(3, i) for i in range(200)]
    assert len(set(seeds)) == 200
    assert seeds[:5] != [stimulus_seed(4, i) for i in range(5)]


def test_summary_counts_time_outs_as_incorrect():
    task = make(("high",))
    shown = sets(run_until(task, 1.0))
    s = shown[0].set
    task.answer(AnswerEvent(1.4, s.truth, "paddle"), now_s=1.4)
    run_until(task, 12.0, t0=1.45)  # the rest time out
    summ = task.summary()
    assert summ.n_sets == len(task.outcomes) >= 3
    assert summ.n_correct == 1 and summ.n_timed_out == summ.n_sets - 1
    assert summ.detection_accuracy_pct == pytest.approx(100.0 / summ.n_sets)
    assert summ.mean_response_time_s == pytest.approx(0.4)
    assert set(summ.by_urgency) == {"high"}


def test_summarize_accepts_messages_and_splits_by_urgency():
    from schemas import unstamped

    def msg(i, urgency, truth, answer, rt):
        return SurveillanceOutcome(
            header=unstamped(),
            set_id=i,
            onset_s=float(i),
            deadline_s=i + 1.5,
            truth=truth,
            answer=answer,
            response_time_s=rt,
            correct=answer == truth,
            timed_out=answer is None,
            urgency=urgency,
        )

    outs = [
        msg(0, "high", "danger", "danger", 0.5),
        msg(1, "high", "clear", "danger", 0.7),
        msg(2, "high", "clear", None, None),
        msg(3, "low", "clear", "clear", 2.0),
    ]
    s = summarize(outs)
    assert s.n_sets == 4 and s.n_correct == 2 and s.detection_accuracy_pct == 50.0
    assert s.n_hits == 1 and s.n_false_alarms == 1 and s.n_timed_out == 1
    assert s.median_response_time_s == pytest.approx(0.7)
    assert s.by_urgency["high"].detection_accuracy_pct == pytest.approx(100.0 / 3)
    assert s.by_urgency["low"].detection_accuracy_pct == 100.0
    assert summarize([]).detection_accuracy_pct is None
