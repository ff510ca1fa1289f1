"""The session engine (masc/lab/session.py) over every state and transition: consent, set-up,
surveys, training, trials, hit -> restart, max restarts, interrupted, experimenter restart, skip,
abort, the sickness stop rule, breaks, done; and its journal (every prefix restores the same
state)."""

from __future__ import annotations

import copy

import pytest

from masc.lab.session import (
    BreakDue,
    ConsentDue,
    Done,
    Outcome,
    Session,
    SessionError,
    SetupDue,
    SurveyDue,
    TrialDue,
    participant_number,
)
from masc.lab.studies import Study, load_study
from schemas.survey import TLX_PAIRS, SurveyAnswer


def small_study(**over) -> Study:
    d = {
        "name": "small",
        "participants": 4,
        "base": {"autonomy": "geometric", "workload": "known:50"},
        "factors": [
            {"name": "speed", "levels": [{"id": "low", "set": {"speed": "low"}},
                                         {"id": "high", "set": {"speed": "high"}}]},
            {"name": "urgency", "levels": [{"id": "high", "set": {"urgency": "high"}},
                                           {"id": "low", "set": {"urgency": "low"}}]},
        ],
        "latin_square": {"size": 4},
        "tracks": ["1", "2", "3", "4"],
        "surveys": ["nasa_tlx"],
        "restart": {"on_obstacle_hit": True, "max_restarts": 2},
        "training": [{"label": "drive", "max_time_s": 30, "set": {"urgency": "none"}},
                     {"label": "task", "kind": "surveillance-only", "max_time_s": 20,
                      "set": {"urgency": "low"}}],
        "session": {"break_every": 2},
    }  # fmt: skip
    d.update(over)
    return Study.model_validate(d)


def tlx(v: float = 50, pairwise: bool = False) -> SurveyAnswer:
    ans = {s: v for s in ("mental", "physical", "temporal", "performance", "effort", "frustration")}
    pw = [a for a, _ in TLX_PAIRS] if pairwise else []
    return SurveyAnswer(survey="nasa_tlx", answers=ans, pairwise=pw)


def ssq(level: int = 0, **items) -> SurveyAnswer:
    from schemas.survey import SURVEYS

    ans = {it.id: level for it in SURVEYS["ssq"].items}
    ans.update(items)
    return SurveyAnswer(survey="ssq", answers=ans)


DEMO = SurveyAnswer(survey="demographics", answers={"age": 30, "driving_years": 10})


def through_setup(s: Session) -> None:
    assert isinstance(s.next(), ConsentDue)
    s.consent(True)
    assert s.next() == SurveyDue("demographics", s.slot("demographics").pages, "pre")
    s.survey("demographics", [DEMO])
    due = s.next()
    assert isinstance(due, SetupDue) and due.step == "wheel"
    s.setup("wheel", {"zero_nm": 0.01})
    s.survey("ssq-pre", [ssq()])


def run_attempt(s: Session, hit: bool = False, interrupted: bool = False, metrics=None):
    due = s.next()
    assert isinstance(due, TrialDue), due
    s.begin(due.trial_id)
    m = metrics if metrics is not None else {"lane_keeping_error_m": 0.2, "obstacles_hit": int(hit)}
    return due, s.outcome(due.trial_id, Outcome(m, obstacle_hit=hit, interrupted=interrupted))


def test_layout_follows_the_study():
    s = Session(small_study(), "sub-02", seed=3)
    ids = [x.id for x in s.slots]
    assert ids[:5] == ["consent", "demographics", "setup-wheel", "ssq-pre", "train01"]
    assert ids[5:] == ["train02", "t01", "survey-t01", "t02", "survey-t02", "break02", "t03",
                       "survey-t03", "t04", "survey-t04", "ssq-post"]  # fmt: skip
    # no break after the last trial; no eye set-up without the estimator
    est = Session(small_study(base={"autonomy": "geometric", "workload": "estimator"}), "sub-01", 0)
    assert [x.id for x in est.slots][3:5] == ["setup-eye", "setup-pupil"]
    nothing = small_study(
        session={"consent": False, "demographics": False, "wheel_setup": False,
                 "ssq": {"before": False, "after": False}},
        surveys=[], training=[],
    )  # fmt: skip
    assert [x.id for x in Session(nothing, "sub-01", 0).slots] == ["t01", "t02", "t03", "t04"]


def test_schedule_row_comes_from_the_code_number():
    st = small_study()
    s7 = Session(st, "sub-07", seed=1)
    assert s7.order == st.order(6)
    # a replacement participant takes the dropped participant's row and seeds
    s7b = Session(st, "sub-07b", seed=1)
    assert s7b.order == s7.order and s7b.participant_seed == s7.participant_seed
    assert Session(st, "sub-3", seed=1).order == st.order(2)
    for bad in ("sub-0", "subject-7", "sub-", "sub-07-x", "Max Mustermann", "sub-7ABC"):
        with pytest.raises(SessionError, match="participant code"):
            participant_number(bad)


def test_no_consent_ends_the_session():
    s = Session(small_study(), "sub-01", 0)
    s.consent(False)
    assert s.next() == Done("no-consent", "consent not given")
    with pytest.raises(SessionError, match="ended"):
        s.consent(True)


def test_a_step_that_is_not_due_is_refused_and_changes_nothing():
    s = Session(small_study(), "sub-01", 0)
    with pytest.raises(SessionError, match="not due"):
        s.survey("demographics", [DEMO])
    with pytest.raises(SessionError, match="no trial is due"):
        s.begin("sub-01-train01")
    s.consent(True)
    bad = SurveyAnswer(survey="demographics", answers={"age": 300, "driving_years": 10})
    with pytest.raises(SessionError, match="outside"):
        s.survey("demographics", [bad])
    with pytest.raises(SessionError, match="asks"):
        s.survey("demographics", [ssq()])
    assert s.next().kind == "survey" and len(s.journal) == 1  # only the consent


def test_training_then_trials_with_surveys_breaks_and_rows():
    s = Session(small_study(), "sub-01", seed=11)
    through_setup(s)
    d1, v1 = run_attempt(s, hit=True)  # training: no restart rule
    assert d1.phase == "training" and d1.trial_id == "sub-01-train01" and v1 == "kept"
    d2, _ = run_attempt(s)
    assert d2.training_kind == "surveillance-only" and d2.config.task_only
    d3, v3 = run_attempt(s)
    assert (d3.phase, d3.position, d3.trial_id, v3) == ("trial", 1, "sub-01-t01-a0", "kept")
    assert d3.config.track == "1" and d3.stop_on_hit
    assert s.rows() == []  # the row waits for its survey
    with pytest.raises(SessionError, match="no pairwise"):
        s.survey("survey-t01", [tlx(50, pairwise=True)])
    s.survey("survey-t01", [tlx(40)])
    (row,) = s.rows()
    assert row["tlx_raw"] == 40 and row["trial_index"] == 1 and row["condition"] == s.order[0]
    assert row["log"] == "logs/sub-01/sub-01-t01-a0/trial.mcap"
    assert set(row) == set(s.trial_columns())
    run_attempt(s)
    s.survey("survey-t02", [tlx(45)])
    assert s.next() == BreakDue(2)
    s.break_done()
    for k in (3, 4):
        run_attempt(s)
        s.survey(f"survey-t{k:02d}", [tlx(50)])
    s.survey("ssq-post", [ssq()])
    assert s.next() == Done("completed")
    assert [r["trial_index"] for r in s.rows()] == [1, 2, 3, 4]
    assert [r["label"] for r in s.training_rows()] == ["drive", "task"]
    assert s.progress()["trials_done"] == 4


def test_obstacle_hit_restarts_up_to_max_then_keeps_the_last():
    s = Session(small_study(), "sub-01", seed=2)
    through_setup(s)
    run_attempt(s)
    run_attempt(s)
    seeds = []
    for a in range(2):
        due, verdict = run_attempt(s, hit=True)
        assert verdict == "restart" and due.attempt == a and due.trial_id.endswith(f"-a{a}")
        seeds.append(due.config.seed)
    due, verdict = run_attempt(s, hit=True)
    assert verdict == "kept" and due.attempt == 2  # max_restarts 2: the third is kept, flagged
    seeds.append(due.config.seed)
    assert len(set(seeds)) == 3  # every attempt its own trial seed
    s.survey("survey-t01", [tlx()])
    (row,) = s.rows()
    assert row["restarts"] == 2 and row["attempt"] == 2 and row["obstacles_hit"] == 1
    states = [(a.state, a.flags) for a in s.slot("t01").attempts]
    assert states == [("restarted", ["obstacle-hit"])] * 2 + [("kept", [])]
    # the order did not move: the next trial is the second condition
    assert s.next().label == s.order[1]  # type: ignore[union-attr]


def test_restart_rule_off_keeps_a_hit():
    s = Session(small_study(restart={"on_obstacle_hit": False}), "sub-01", seed=2)
    through_setup(s)
    run_attempt(s)
    run_attempt(s)
    due, verdict = run_attempt(s, hit=True)
    assert verdict == "kept" and not due.stop_on_hit


def test_interrupted_attempt_is_kept_flagged_and_rerun():
    s = Session(small_study(), "sub-01", seed=2)
    through_setup(s)
    run_attempt(s)
    run_attempt(s)
    due, verdict = run_attempt(s, interrupted=True, metrics={})
    assert verdict == "rerun"
    nxt = s.next()
    assert isinstance(nxt, TrialDue) and nxt.attempt == 1 and nxt.position == due.position
    assert s.slot("t01").attempts[0].flags == ["interrupted"]
    run_attempt(s)
    s.survey("survey-t01", [tlx()])
    assert s.rows()[0]["restarts"] == 0 and s.rows()[0]["attempt"] == 1


def test_experimenter_restart_neither_advances_nor_repeats_the_order():
    s = Session(small_study(), "sub-01", seed=2)
    through_setup(s)
    run_attempt(s)
    run_attempt(s)
    due = s.next()
    s.begin(due.trial_id)  # type: ignore[union-attr]
    s.restart("participant let go of the wheel")
    again = s.next()
    assert isinstance(again, TrialDue) and again.attempt == 1 and again.label == due.label  # type: ignore[union-attr]
    att = s.slot("t01").attempts[0]
    assert att.state == "restarted" and att.flags[0] == "experimenter"
    with pytest.raises(SessionError, match="not under way"):
        s.outcome(due.trial_id, Outcome({}))  # type: ignore[union-attr]


def test_skip_a_condition_drops_its_survey_and_row():
    s = Session(small_study(), "sub-01", seed=2)
    through_setup(s)
    run_attempt(s)
    run_attempt(s)
    s.skip("wheel sensor fault")
    due = s.next()
    assert isinstance(due, TrialDue) and due.position == 2
    assert s.slot("t01").skipped and s.slot("survey-t01").skipped and s.rows() == []
    with pytest.raises(SessionError, match="cannot be skipped"):
        Session(small_study(), "sub-01", 0).skip()


def test_abort_ends_the_session_and_keeps_data():
    s = Session(small_study(), "sub-01", seed=2)
    through_setup(s)
    run_attempt(s)
    due = s.next()
    s.begin(due.trial_id)  # type: ignore[union-attr]
    s.abort("withdrew")
    assert s.next() == Done("aborted", "withdrew")
    assert s.slot("train02").attempts[0].flags == ["aborted"]
    assert s.training_rows()[0]["label"] == "drive"
    with pytest.raises(SessionError, match="ended"):
        s.begin(due.trial_id)  # type: ignore[union-attr]


@pytest.mark.parametrize(
    ("answer", "stops"),
    [
        (ssq(0), False),
        (ssq(0, fatigue=1, headache=2), False),
        (ssq(1), True),
        (ssq(0, nausea=3), True),
    ],
)
def test_sickness_stop_rule(answer, stops):
    s = Session(small_study(), "sub-01", seed=2)
    s.consent(True)
    s.survey("demographics", [DEMO])
    s.setup("wheel", {})
    scores = s.survey("ssq-pre", [answer])
    assert (s.next().kind == "done") == stops
    if stops:
        assert s.next().reason == "sickness" and "SSQ total" in s.next().detail  # type: ignore[union-attr]
    assert scores["ssq_total"] == pytest.approx(
        3.74 * sum(len(it.ssq) * answer.answers[it.id] for it in _ssq_items())
    )


def _ssq_items():
    from schemas.survey import SURVEYS

    return SURVEYS["ssq"].items


def test_setup_failure_holds_the_step():
    s = Session(small_study(), "sub-01", seed=2)
    s.consent(True)
    s.survey("demographics", [DEMO])
    s.setup("wheel", {"drift_nm_per_min": 0.5}, ok=False)
    assert s.next().kind == "setup" and s.slot("setup-wheel").result["ok"] is False
    with pytest.raises(SessionError, match="not due"):
        s.setup("pupil_baseline", {})
    s.setup("wheel", {"drift_nm_per_min": 0.01})
    assert s.next().kind == "survey"


def test_per_half_surveys_and_pairwise_columns():
    st = small_study(surveys=["jian_trust"], surveys_per_half=["workload_scale", "trust_scale"],
                     tlx_pairwise=True)  # fmt: skip
    s = Session(st, "sub-01", 0)
    pages = s.slot("survey-t01").pages
    assert [(p.survey, p.half) for p in pages] == [
        ("jian_trust", None), ("workload_scale", 1), ("trust_scale", 1),
        ("workload_scale", 2), ("trust_scale", 2),
    ]  # fmt: skip
    cols = s.trial_columns()
    for c in ("jian_trust", "workload_scale_h1", "trust_scale_h2", "tlx_weighted"):
        assert c in cols
    with pytest.raises(ValueError, match="per trial and per half"):
        small_study(surveys=["trust_scale"], surveys_per_half=["trust_scale"])


def script(s: Session) -> None:
    """A session with every kind of event."""
    through_setup(s)
    run_attempt(s)
    s.skip("demo")
    run_attempt(s, hit=True)
    run_attempt(s, interrupted=True, metrics={})
    due = s.next()
    s.begin(due.trial_id)  # type: ignore[union-attr]
    s.restart("x")
    run_attempt(s)
    s.survey("survey-t01", [tlx(35)])
    run_attempt(s)
    s.survey("survey-t02", [tlx(40)])
    s.break_done()
    run_attempt(s)


def snapshot(s: Session):
    return (
        s.next(),
        s.rows(),
        s.training_rows(),
        [(x.id, x.done, x.skipped, [(a.trial_id, a.state, a.flags) for a in x.attempts])
         for x in s.slots],
    )  # fmt: skip


PUBLIC = ("consent", "setup", "survey", "break_done", "begin", "outcome", "restart", "skip",
          "abort")  # fmt: skip


def test_every_journal_prefix_restores_the_same_state():
    st = small_study()
    live = Session(st, "sub-03", seed=9)
    marks = [(0, snapshot(live))]
    for name in PUBLIC:
        fn = getattr(live, name)

        def wrapped(*a, _fn=fn, **kw):
            out = _fn(*a, **kw)
            marks.append((len(live.journal), snapshot(live)))
            return out

        setattr(live, name, wrapped)
    script(live)
    assert len(marks) == len(live.journal) + 1
    for n, state in marks:
        prefix = copy.deepcopy(live.journal[:n])
        if n and prefix[-1]["e"] == "begin":
            # restored while an attempt was under way: closed as interrupted (tested below)
            continue
        assert snapshot(Session.restore(st, "sub-03", 9, prefix)) == state, f"after {n} events"


def test_restore_of_an_attempt_under_way():
    st = small_study()
    s = Session(st, "sub-01", seed=1)
    through_setup(s)
    due = s.next()
    s.begin(due.trial_id)  # type: ignore[union-attr]
    rerun = Session.restore(st, "sub-01", 1, s.journal)
    assert rerun.slot("train01").attempts[0].flags == ["interrupted"]
    assert rerun.next().attempt == 1  # type: ignore[union-attr]
    assert rerun.journal[-1]["e"] == "outcome" and rerun.journal[-1]["interrupted"]
    same = Session.restore(st, "sub-01", 1, s.journal, interrupted="discard")
    assert same.next() == due and all(ev["e"] != "begin" for ev in same.journal)


def test_presets_lay_out_and_the_exp2_halves():
    for name in ("exp1", "exp2", "exp3", "exp4", "exp5", "pilot1", "pilot2"):
        st = load_study(name)
        s = Session(st, "sub-01", 0)
        trials = [x for x in s.slots if x.kind == "trial" and x.phase == "trial"]
        assert [x.condition for x in trials] == st.order(0)
        assert len([x for x in s.slots if x.phase == "training"]) == len(st.training)
