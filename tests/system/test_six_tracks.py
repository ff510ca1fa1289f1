"""Spine acceptance: the autonomy alone completes each reference track; the preview driver
avoids the obstacles (in-process runs)."""

import pytest

from masc.lab.trial import run_inprocess
from schemas import TrialConfig

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("track", ["1", "2", "3", "4", "5", "6"])
def test_hands_off_completes_without_liftoff(track, tmp_path):
    cfg = TrialConfig(
        trial_id=f"ho{track}",
        track=track,
        driver="hands-off",
        autonomy="geometric",
        obstacles=False,
        speed="low",
    )
    m = run_inprocess(cfg, tmp_path).metrics
    print(f"track {track}: lane-keeping error {m['lane_keeping_error_m']:.3f} m")
    assert m["completed"] and not m["rollover"] and m["liftoff_s"] == 0.0
    assert m["lane_keeping_error_m"] <= 0.3


@pytest.mark.parametrize("consolidation", ["none", "adaptive"])
@pytest.mark.parametrize("track", ["2", "5"])
def test_preview_driver_avoids_obstacles(track, consolidation, tmp_path):
    cfg = TrialConfig(
        trial_id=f"pv{track}",
        track=track,
        driver="preview",
        autonomy="geometric",
        obstacles=True,
        consolidation=consolidation,
        speed="low",
    )
    m = run_inprocess(cfg, tmp_path).metrics
    assert m["completed"] and m["obstacles_hit"] == 0
    assert m["emergency_deviation_m"] is not None and m["emergency_deviation_m"] > 1.0
