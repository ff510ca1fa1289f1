"""Per-urgency measures of trials with a pace schedule (Experiment 2's halves): present for each
level of the schedule, and their time-weighted means give the trial's."""

from __future__ import annotations

import pytest

from masc.lab.metrics import PART_METRIC_KEYS, compute_trace, part_metric_keys
from masc.lab.session import Session
from masc.lab.studies import load_study
from masc.lab.trial import run_inprocess
from schemas import TrialConfig


@pytest.fixture(scope="module")
def halves(tmp_path_factory):
    out = tmp_path_factory.mktemp("halves")
    # a bias below the avoidance stage's 1 m threshold: with 1 m the car can stay beyond it from
    # the first obstacle to the end, leaving the second half without a lane-keeping sample
    cfg = TrialConfig(
        track="gen:5:600", driver="model", autonomy="geometric", speed="constant",
        consolidation="modified", workload="known:50", bias_m=0.5, obstacles=True,
        obstacle_count=2, pace_schedule=["high", "low"], urgency="high", max_time_s=120.0,
    )  # fmt: skip
    res = run_inprocess(cfg, out / "t")
    metrics, trace = compute_trace(out / "t" / "trial.mcap")
    return res, metrics, trace


def test_each_level_has_every_measure(halves):
    res, metrics, _ = halves
    assert res.metrics["completed"]
    for key in part_metric_keys():
        assert key in metrics and key in res.metrics
    assert metrics["detection_accuracy_pct_urgency_high"] is not None


def test_the_halves_average_to_the_trial(halves):
    _, m, trace = halves
    hi, lo = m["mission_duration_s_urgency_high"], m["mission_duration_s_urgency_low"]
    assert hi + lo == pytest.approx(m["mission_duration_s"], abs=0.05)
    assert hi > lo > 0.0  # equal halves; the first includes the start from standstill
    lk = trace.lane_keeping
    half = trace.s_m >= trace.s_m.max() / 2  # the second half's samples (approximately)
    for key in ("lane_keeping_error_m", "lane_keeping_torque_nm"):
        w_hi, w_lo = float((lk & ~half).sum()), float((lk & half).sum())
        mean = (m[f"{key}_urgency_high"] * w_hi + m[f"{key}_urgency_low"] * w_lo) / (w_hi + w_lo)
        assert mean == pytest.approx(m[key], rel=0.02), key
    assert m["obstacles_hit_urgency_high"] + m["obstacles_hit_urgency_low"] == m["obstacles_hit"]


def test_trials_csv_of_experiment_2_has_the_per_level_columns():
    st = load_study("exp2")
    cols = Session(st, "sub-01", 0).trial_columns()
    assert cols[-len(part_metric_keys()) :] == part_metric_keys()
    assert len(part_metric_keys()) == 2 * len(PART_METRIC_KEYS)
    cols3 = Session(load_study("exp3"), "sub-01", 0).trial_columns()
    assert not set(part_metric_keys()) & set(cols3)


def test_in_memory_metrics_equal_the_metrics_of_the_log_read_back(halves, tmp_path):
    """run_inprocess scores the records its writer kept; the MCAP re-read (the path of recorded
    trials) must give the same values, and so must the trace both compute."""
    import dataclasses

    import numpy as np

    from masc.lab.metrics import METRIC_TOPICS
    from masc.runtime.mcaplog import TrialLogWriter, read_log, read_metadata

    res, reread, _ = halves
    assert res.metrics == reread
    # the same comparison on a log written here, with the writer's records at hand
    md = read_metadata(res.out_dir / "trial.mcap")
    md.pop("log_format_version", None)
    with TrialLogWriter(tmp_path / "copy.mcap", md, compressed=True, keep=METRIC_TOPICS) as log:
        for key, msg, t_ns in read_log(res.out_dir / "trial.mcap", strict=True):
            log.write(key, msg, t_ns)
    assert log.kept and {k for k, _, _ in log.kept} <= set(METRIC_TOPICS)
    m_mem, tr_mem = compute_trace(tmp_path / "copy.mcap", records=log.kept)
    m_file, tr_file = compute_trace(tmp_path / "copy.mcap")
    assert m_mem == m_file == reread
    for f in dataclasses.fields(tr_file):
        a, b = getattr(tr_mem, f.name), getattr(tr_file, f.name)
        if isinstance(b, np.ndarray):
            assert np.array_equal(a, b, equal_nan=True), f.name
        else:
            assert a == b, f.name


def test_the_objects_alive_before_a_trial_are_frozen_for_its_duration_only(tmp_path):
    import gc

    from masc.lab.processes import build_cores
    from masc.runtime.core import Core

    class Probe(Core):
        name = "gc_probe"
        period_s = 0.01
        inputs = ()
        outputs = ()

        def __init__(self) -> None:
            self.frozen: list[int] = []

        def step(self, t_s, inp):
            self.frozen.append(gc.get_freeze_count())
            return []

    cfg = TrialConfig(driver="hands-off", autonomy="geometric", max_time_s=1.0)
    probe = Probe()
    run_inprocess(cfg, tmp_path / "t", cores=[*build_cores(cfg), probe])
    assert probe.frozen and min(probe.frozen) > 1000  # the modules, the cores, the track
    assert gc.get_freeze_count() == 0
