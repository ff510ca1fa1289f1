"""The in-silico study runner (masc/lab/sim.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from masc.lab import sim
from masc.lab.metrics import METRIC_KEYS
from masc.lab.studies import load_study

COLUMNS = [
    "participant",
    "trial_index",
    "condition",
    *METRIC_KEYS,
    "detection_accuracy_pct",
    "restarts",
    "tlx_raw",
    "workload_scale",
    "trust_scale",
]


def _check(out: Path, study: str, n: int) -> pd.DataFrame:
    st = load_study(study)
    df = pd.read_csv(out / "trials.csv")
    for col in [*COLUMNS, *[f.name for f in st.factors]]:
        assert col in df.columns, col
    assert len(df) == n * len(st.condition_ids)
    for k, (who, grp) in enumerate(df.groupby("participant", sort=True)):
        assert sorted(grp["condition"]) == sorted(st.condition_ids)
        assert list(grp.sort_values("trial_index")["condition"]) == st.order(k)
        assert who.startswith("sub-")
    design = json.loads((out / "study.json").read_text())
    assert design["factors"] == {f.name: [lv.id for lv in f.levels] for f in st.factors}
    for log in df["log"]:
        assert (out / log).is_file() and (out / log).parent.joinpath("metrics.json").exists()
    assert (df["restarts"] >= 0).all() and (df["restarts"] <= st.restart.max_restarts).all()
    assert df["tlx_raw"].between(0, 100).all()
    return df


def test_short_capped_run_writes_every_output(tmp_path: Path) -> None:
    out = tmp_path / "run"
    rc = sim.main(
        [
            "--study",
            "exp3",
            "--participants",
            "2",
            "--seed",
            "1",
            "--out",
            str(out),
            "--no-training",
            "--max-time-s",
            "4",
            "--autonomy",
            "geometric",
            "--quiet",
        ]
    )
    assert rc == 0
    df = _check(out, "exp3", 2)
    summary = json.loads((out / "sim.json").read_text())
    assert summary["trials"] == 8 and summary["speed_vs_real_time"] > 1.0
    # deterministic: the same seed gives the same table
    out2 = tmp_path / "run2"
    sim.main(
        [
            "--study",
            "exp3",
            "--participants",
            "2",
            "--seed",
            "1",
            "--out",
            str(out2),
            "--no-training",
            "--max-time-s",
            "4",
            "--autonomy",
            "geometric",
            "--quiet",
        ]
    )
    df2 = pd.read_csv(out2 / "trials.csv")
    pd.testing.assert_frame_equal(df.drop(columns=["log"]), df2.drop(columns=["log"]))


def test_bad_options_are_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert sim.main(["--study", "exp99", "--out", str(tmp_path)]) == 2
    assert sim.main(["--study", "exp3", "--out", str(tmp_path), "--population", "martian"]) == 2
    assert sim.main(["--study", "exp3", "--out", str(tmp_path), "--workload", "known:500"]) == 2
    err = capsys.readouterr().err
    assert "exp99" in err and "martian" in err and "invalid override" in err


@pytest.mark.slow
def test_parallel_jobs_match_the_serial_run(tmp_path: Path) -> None:
    args = [
        "--study",
        "pilot2",
        "--participants",
        "2",
        "--seed",
        "3",
        "--no-training",
        "--max-time-s",
        "4",
        "--autonomy",
        "geometric",
        "--workload",
        "known:50",
        "--quiet",
    ]
    assert sim.main([*args, "--out", str(tmp_path / "a")]) == 0
    assert sim.main([*args, "--out", str(tmp_path / "b"), "--jobs", "2"]) == 0
    a = pd.read_csv(tmp_path / "a" / "trials.csv").drop(columns=["log"])
    b = pd.read_csv(tmp_path / "b" / "trials.csv").drop(columns=["log"])
    pd.testing.assert_frame_equal(a, b)


@pytest.mark.slow
def test_exp3_four_participants_every_condition(tmp_path: Path) -> None:
    """`masc sim --study exp3 --participants 4 --seed 1 --out DIR` (full-length trials; the
    geometric autonomy stands in while the NMPC is not built)."""
    out = tmp_path / "exp3"
    rc = sim.main(
        [
            "--study",
            "exp3",
            "--participants",
            "4",
            "--seed",
            "1",
            "--out",
            str(out),
            "--no-training",
            "--autonomy",
            "geometric",
            "--quiet",
        ]
    )
    assert rc == 0
    df = _check(out, "exp3", 4)
    # trials that were not cut short by the restart cap reach the finish
    kept = df[df["obstacles_hit"] == 0]
    assert len(kept) > 0 and kept["completed"].all()


def test_training_runs_the_task_alone_and_in_combined_phases(tmp_path: Path, capsys) -> None:
    """Training phases that give only a pace schedule (no urgency) run the surveillance task:
    the surveillance-only phase without a vehicle (the schedule over its time), the combined
    phase while driving. Both used to run without the task. The progress bar counts the
    training phases too."""
    study = tmp_path / "mini.yaml"
    study.write_text(
        """
name: mini
title: mini
participants: 1
base: {autonomy: geometric, obstacles: false, workload: "known:50"}
factors:
  - name: speed
    scheme: true
    levels:
      - {id: low, label: low, set: {speed: low, urgency: low}}
      - {id: high, label: high, set: {speed: high, urgency: low}}
latin_square: {size: 2, balance: williams}
tracks: ["1", "2"]
surveys: [nasa_tlx]
restart: {on_obstacle_hit: true, max_restarts: 1}
training:
  - {label: "drive", max_time_s: 20, set: {speed: low, urgency: none}}
  - {label: "task alone", kind: surveillance-only, max_time_s: 40,
     set: {pace_schedule: [low, high]}}
  - {label: "combined", kind: combined, max_time_s: 30, set: {speed: low, pace_schedule: [high]}}
"""
    )
    out = tmp_path / "run"
    rc = sim.main(["--study", str(study), "--seed", "3", "--out", str(out)])
    assert rc == 0
    assert "5/5" in capsys.readouterr().err  # 3 training phases + 2 trials
    tr = pd.read_csv(out / "training.csv").set_index("label")
    assert list(tr.index) == ["drive", "task alone", "combined"]
    assert pd.isna(tr.loc["drive", "detection_accuracy_pct"])
    alone = out / tr.loc["task alone", "log"]
    assert tr.loc["task alone", "detection_accuracy_pct"] >= 0.0
    assert tr.loc["combined", "detection_accuracy_pct"] >= 0.0
    from masc.runtime.mcaplog import read_log

    keys = {k for k, _m, _t in read_log(alone, None)}
    assert "surveillance/outcome" in keys and "vehicle/state" not in keys
