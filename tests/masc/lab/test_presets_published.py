"""Presets as published (spec sections 3 and 5): each experiment's NMPC cost, Experiment 2's
estimator and per-half surveys, track lengths that fit the reference timing, Experiment 1's eight
tracks and both bias sides."""

from __future__ import annotations

import json
from collections import Counter

import pytest

from masc.lab.studies import load_study, track_of_length
from masc.lab.trial import run_inprocess
from masc.runtime import mcaplog
from world.track import load_track

PUBLISHED_COST = {
    "exp1": "exp1",  # Eq. 3.3
    "pilot1": "exp1",
    "exp2": "exp2",  # Eq. 3.5
    "exp3": "exp3-5",  # Eq. 4.1
    "exp4": "exp3-5",
    "exp5": "exp3-5",
    "pilot2": "exp3-5",
}


def _configs(name: str):
    st = load_study(name)
    cfgs = [st.trial_config(c, i) for i, c in enumerate(st.condition_ids)]
    cfgs += [st.training_config(tt, i) for i, tt in enumerate(st.training)]
    return st, cfgs


@pytest.mark.parametrize("name", sorted(PUBLISHED_COST))
def test_every_trial_of_a_preset_runs_the_published_nmpc_cost(name):
    _, cfgs = _configs(name)
    assert {c.nmpc_cost for c in cfgs} == {PUBLISHED_COST[name]}


def test_the_cost_is_in_the_logged_config(tmp_path):
    st = load_study("exp2")
    cfg = st.trial_config(st.condition_ids[0], 0).model_copy(
        update={"autonomy": "geometric", "workload": "known:50", "max_time_s": 1.0}
    )
    run_inprocess(cfg, tmp_path / "t")
    logged = json.loads(mcaplog.read_metadata(tmp_path / "t" / "trial.mcap")["config"])
    assert logged["nmpc_cost"] == "exp2"
    assert logged["workload_fusion"] == "hmm_gaze"


def test_experiment_2_uses_the_gaze_hmm_and_asks_scales_per_half():
    st, cfgs = _configs("exp2")
    assert {c.workload_fusion for c in cfgs} == {"hmm_gaze"}
    assert st.surveys_per_half == ["workload_scale", "trust_scale"]
    for c in st.condition_ids:
        assert sorted(st.trial_config(c, 0).pace_schedule) == ["high", "low"]


@pytest.mark.parametrize("name", ["exp3", "exp4", "exp5", "pilot2"])
def test_trials_of_experiments_3_to_5_are_1500_m(name):
    st, _ = _configs(name)
    for i, c in enumerate(st.condition_ids):
        assert load_track(st.trial_config(c, i).track).length_m == pytest.approx(1500.0)


@pytest.mark.parametrize("name", ["exp3", "exp4", "exp5", "pilot2"])
def test_training_drives_last_as_the_protocol_says(name):
    st = load_study(name)
    speed = {"low": 12.5, "high": 22.5, "adaptive": 17.0}
    minutes = {"drive low": (4.0, 5.0), "drive high": (2.0, 3.0), "drive adaptive": (1.5, 2.5)}
    for i, tt in enumerate(st.training):
        if tt.label not in minutes:
            continue
        cfg = st.training_config(tt, i)
        drive_min = load_track(cfg.track).length_m / speed[cfg.speed] / 60.0
        lo, hi = minutes[tt.label]
        assert lo <= drive_min <= hi, tt.label
        assert cfg.max_time_s > drive_min * 60.0  # a cap, never what ends the trial


def test_experiment_1_runs_on_eight_tracks_biased_to_both_sides():
    st = load_study("exp1")
    n = st.participants
    tracks = {st.trial_config(c, i).track for i, c in enumerate(st.order(0))}
    assert len(tracks) == 8
    sides: Counter[tuple[str, str]] = Counter()
    for k in range(n):
        for pos, c in enumerate(st.order(k)):
            b = st.trial_config(c, pos).bias_m
            if b:
                sides[(c, "left" if b > 0 else "right")] += 1
    biased = [c for c in st.condition_ids if "-biased-" in c]
    for c in biased:
        assert sides[(c, "left")] == sides[(c, "right")] == n // 2


def test_track_of_length_keeps_the_reference_start():
    assert track_of_length("1", 1500) == "gen:6:1500"
    assert track_of_length("gen:101", 1500) == "gen:101:1500"
    assert track_of_length("3", None) == "3"
    a, b = load_track("1", obstacles=False), load_track("gen:6:1500", obstacles=False)
    assert a.segments[:6] == b.segments[:6]
