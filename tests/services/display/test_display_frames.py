"""The display's refresh model agrees with the simulated participant's (DisplayView.display):
the same state streams give the same frames, at 20 Hz and 2.5 Hz, on regular, jittery and
recorded streams; a replay's seek keeps the recording's frame grid."""

from __future__ import annotations

import numpy as np
import pytest

from masc.lab.trial import run_inprocess
from masc.runtime.mcaplog import read_log
from schemas import TrialConfig, VehicleState
from services.display.frames import FrameScheduler
from services.participant.perception import DisplayView


def state(t: float) -> VehicleState:
    st = VehicleState.neutral(x_m=t, s_m=t)
    st.header = st.header.model_copy(update={"t_sim_s": t})
    return st


def participant_frames(times: list[float], refresh_hz: float) -> list[float]:
    """The participant model's frame times for a stream of states stamped `times`."""
    view, out = DisplayView(refresh_hz), []
    for t in times:
        view.display(t, state(t))
        if view.frame is not None and (not out or view.frame.t_s != out[-1]):
            out.append(view.frame.t_s)
    return out


def display_frames(times: list[float], refresh_hz: float) -> list[float]:
    sched = FrameScheduler(refresh_hz)
    return [t for t in times if sched.offer(t)]


@pytest.mark.parametrize("refresh_hz", [20.0, 2.5, 60.0, 7.0])
def test_regular_stream_same_frames_as_the_participant_model(refresh_hz):
    times = [round(k * 0.01, 10) for k in range(1, 3001)]
    ours = display_frames(times, refresh_hz)
    assert ours == participant_frames(times, refresh_hz)
    # one frame per period, at the first state at or after each instant
    assert len(ours) == pytest.approx(30.0 * refresh_hz, abs=1)
    gaps = np.diff(ours)
    assert gaps.min() >= 1.0 / refresh_hz - 0.0100001


@pytest.mark.parametrize("refresh_hz", [20.0, 2.5])
def test_jittery_real_time_stream_same_frames(refresh_hz):
    rng = np.random.default_rng(3)
    dt = np.clip(rng.normal(0.01, 0.003, 4000), 0.001, 0.05)
    dt[rng.integers(0, 4000, 20)] = 0.2  # stalls
    times = list(np.cumsum(dt) + 0.37)
    assert display_frames(times, refresh_hz) == participant_frames(times, refresh_hz)


def test_recorded_trial_same_frames(tmp_path):
    cfg = TrialConfig(track="gen:3:450", driver="preview", obstacles=False, max_time_s=12.0,
                      refresh_hz=2.5)  # fmt: skip
    run_inprocess(cfg, tmp_path)
    times = [m.header.t_sim_s for k, m, _ in read_log(tmp_path / "trial.mcap", ["vehicle/state"])]
    assert len(times) > 1000
    for hz in (20.0, 2.5):
        ours = display_frames(times, hz)
        assert ours == participant_frames(times, hz)
        assert len(ours) == pytest.approx((times[-1] - times[0]) * hz + 1, abs=1)


def test_seek_keeps_the_recorded_grid():
    sched = FrameScheduler(2.5)
    assert sched.offer(0.13)  # anchor
    sched.seek(5.0)  # the caller shows the state at 5.0 itself
    # the next frame is the grid's next instant after 5.0: 0.13 + 13 * 0.4 = 5.33
    assert sched.next_instant_s == pytest.approx(5.33)
    assert not sched.offer(5.2) and sched.offer(5.33)
    sched.seek(0.0)  # back before the anchor: the grid's first instant
    assert sched.next_instant_s == pytest.approx(0.13)


def test_bad_rates_refused():
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError):
            FrameScheduler(bad)
