"""The pupil baseline step (masc.lab.pupil): judged the same for people and the simulated
participant, carried by every trial after it, and used by the live estimator in place of its
in-trial calibration."""

from __future__ import annotations

import argparse

import pytest

from masc.lab.cliargs import add_model_args, model_values
from masc.lab.pupil import baseline_of, recording_stats, simulated_step, summarise
from masc.lab.runner import InProcessExecutor, SimulatedParticipant
from masc.lab.session import ConsentDue, Session, SetupDue, SurveyDue, TrialDue
from masc.lab.studies import Study, load_study
from masc.runtime.core import Inputs
from schemas import PupilBaselineMm, TrialConfig
from schemas.workload import GazeSample, GazeSampleData
from services.participant.eyes import EyeModel
from services.workload import build

RATE = 30.0


def _rec(n: int, left: float | None, right: float | None, lost_every: int = 0):
    out = []
    for k in range(n):
        lost = lost_every and k % lost_every == 0
        out.append(
            GazeSampleData(
                k / RATE, 500.0, 300.0, "driving", None if lost else left,
                None if lost else right, not lost,
            )
        )  # fmt: skip
    return out


def test_a_passed_step_is_the_mean_per_eye_over_every_valid_sample():
    recs = [_rec(30, 4.0, 4.4, lost_every=10), _rec(30, 4.2, 4.6)]
    res, ok = summarise(recs, 1.0, RATE)
    assert ok
    assert res["left_mm"] == pytest.approx((27 * 4.0 + 30 * 4.2) / 57)
    assert res["right_mm"] == pytest.approx((27 * 4.4 + 30 * 4.6) / 57)
    assert res["n_samples"] == 57
    assert [r["valid"] for r in res["recordings"]] == [27, 30]
    assert baseline_of({"ok": True, **res}) == PupilBaselineMm(
        left_mm=res["left_mm"], right_mm=res["right_mm"], n_samples=57
    )


def test_a_recording_with_too_few_pupil_samples_fails_and_says_which():
    # the second recording: the tracker lost the eyes for most of it
    recs = [_rec(30, 4.0, 4.4), _rec(30, None, None, lost_every=2)]
    res, ok = summarise(recs, 1.0, RATE)
    assert not ok and "left_mm" not in res
    assert res["error"].startswith("recording 2: fewer than 15 valid pupil samples")
    assert baseline_of({"ok": False, **res}) is None
    # nothing recorded at all (no tracker on the bus)
    res, ok = summarise([[], []], 30.0, RATE)
    assert not ok and "recording 1, 2" in res["error"]
    # marked done by hand: no measurement to carry
    assert baseline_of({"ok": True, "marked_by": "experimenter"}) is None


def test_one_eye_lost_falls_back_to_the_other():
    stats = recording_stats(_rec(10, None, 4.5))
    assert (stats.valid, stats.left_mm, stats.right_mm) == (10, None, 4.5)
    res, ok = summarise([_rec(30, None, 4.5)], 1.0, RATE)
    assert ok and res["left_mm"] == res["right_mm"] == pytest.approx(4.5)


def test_the_simulated_participant_measures_its_own_resting_pupil():
    part = SimulatedParticipant(Session(load_study("exp5"), "sub-01", 1))
    eyes = part.individual.eyes
    res, ok = part.pupil_baseline({"recordings": 2, "seconds": 30.0})
    assert ok and res["simulated"] and len(res["recordings"]) == 2
    # the drawn baseline, half the anisocoria to each side, within the pupil's slow unrest
    half = 0.5 * eyes.anisocoria_mm
    assert res["left_mm"] == pytest.approx(eyes.baseline_pupil_mm + half, abs=0.1)
    assert res["right_mm"] == pytest.approx(eyes.baseline_pupil_mm - half, abs=0.1)
    # blinks and tracker loss: most samples but not all carry a pupil
    assert all(0.8 * 900 < r["valid"] < 900 for r in res["recordings"])
    # deterministic for a participant (the same seed, the same step)
    assert part.pupil_baseline({"recordings": 2, "seconds": 30.0}) == (res, ok)
    assert simulated_step(eyes, 1, 1, 2.0, RATE) != simulated_step(eyes, 2, 1, 2.0, RATE)


def _to_first_trial(session: Session, ex: InProcessExecutor, part: SimulatedParticipant):
    steps = {}
    while True:
        d = session.next()
        if isinstance(d, ConsentDue):
            session.consent(True)
        elif isinstance(d, SurveyDue):
            session.survey(d.step, part.answer(d))
        elif isinstance(d, SetupDue):
            res, ok = ex.setup(d)
            steps[d.step] = res
            session.setup(d.step, res, ok)
        else:
            assert isinstance(d, TrialDue)
            return d, steps


def test_every_trial_after_the_step_carries_the_baseline(tmp_path):
    """In silico (the executor of `masc sim`): the session's pupil step is measured and each
    training trial and trial of the session runs with it."""
    s = Session(load_study("exp5"), "sub-01", 1)
    part = SimulatedParticipant(s)
    due, steps = _to_first_trial(s, InProcessExecutor(tmp_path, part), part)
    pb = due.config.pupil_baseline
    assert pb is not None and due.config.workload == "estimator"
    assert (pb.left_mm, pb.right_mm) == (steps["pupil_baseline"]["left_mm"],
                                         steps["pupil_baseline"]["right_mm"])  # fmt: skip
    assert s.pupil_baseline() == pb
    # a restored session (the journal) gives the same trials
    again = Session.restore(load_study("exp5"), "sub-01", 1, s.journal)
    assert again.next() == s.next()


def test_no_step_or_a_step_marked_by_hand_leaves_the_trials_calibrating():
    s = Session(load_study("exp5"), "sub-01", 1)
    s.consent(True)
    while not isinstance(d := s.next(), TrialDue):
        if isinstance(d, SurveyDue):
            s.survey(d.step, SimulatedParticipant(s).answer(d))
        else:
            s.setup(d.step, {"marked_by": "experimenter"})
    assert d.config.pupil_baseline is None
    # a study without the eye tracker has no step
    st = load_study("exp3")
    assert all(sl.setup != "pupil_baseline" for sl in Session(st, "sub-01", 1).slots)


def _gaze(model: EyeModel, n: int):
    for k in range(n):
        yield GazeSample.from_data(model.sample(k / RATE, "driving", 0.3), "sim")


def test_the_estimator_uses_the_baseline_instead_of_calibrating():
    """With the session's baseline the live estimate is ok once its window has filled (4 s);
    without one it calibrates for the first 30 s of the trial."""
    part = SimulatedParticipant(Session(load_study("exp5"), "sub-01", 1))
    res, _ = part.pupil_baseline({"recordings": 2, "seconds": 30.0})
    base = PupilBaselineMm(left_mm=res["left_mm"], right_mm=res["right_mm"], n_samples=1)
    first_ok = {}
    for name, pb in (("with", base), ("without", None)):
        cfg = TrialConfig(trial_id="t", workload="estimator", pupil_baseline=pb)
        core = build(cfg)
        inp = Inputs(core.inputs, core.deadlines)
        model = EyeModel(part.individual.eyes, seed=5)
        samples = list(_gaze(model, int(40 * RATE)))
        k = 0
        for tick in range(400):  # 40 s at 10 Hz
            t = tick * 0.1
            while k < len(samples) and k / RATE <= t:
                inp.deliver("eyes/gaze", samples[k], k / RATE)
                k += 1
            ((_, est),) = core.step(t, inp)
            inp.clear_queues()
            if est.state == "ok" and name not in first_ok:
                first_ok[name] = t
    assert first_ok["with"] < 6.0
    assert first_ok["without"] >= 30.0


def test_the_trial_flag_takes_the_baseline_as_json():
    ap = argparse.ArgumentParser()
    add_model_args(ap, TrialConfig, include=["trial_id", "pupil_baseline"])
    ns = ap.parse_args(
        ["--trial-id", "t", "--pupil-baseline", '{"left_mm": 4.1, "right_mm": 4.3, "n_samples": 9}']
    )
    cfg = TrialConfig(**model_values(ns, TrialConfig))
    assert cfg.pupil_baseline == PupilBaselineMm(left_mm=4.1, right_mm=4.3, n_samples=9)
    with pytest.raises(ValueError, match="left_mm"):
        TrialConfig(trial_id="t", pupil_baseline={"left_mm": 40.0, "right_mm": 4.0, "n_samples": 1})


def test_custom_study_step_length(tmp_path):
    st = Study.model_validate(
        {**load_study("exp5").model_dump(), "name": "short",
         "session": {**load_study("exp5").session.model_dump(), "pupil_baseline_s": 5.0,
                     "pupil_baseline_recordings": 3}}
    )  # fmt: skip
    s = Session(st, "sub-01", 1)
    part = SimulatedParticipant(s)
    due, steps = _to_first_trial(s, InProcessExecutor(tmp_path, part), part)
    assert [r["samples"] for r in steps["pupil_baseline"]["recordings"]] == [150, 150, 150]
    assert due.config.pupil_baseline is not None
