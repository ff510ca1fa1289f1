"""The recorder killed (SIGKILL) in the middle of an attempt: its log is readable up to at most
200 ms before the kill (unchunked MCAP, flushed every 100 ms), the restarted recorder reports the
attempt's log cut, and the runner ends the attempt as interrupted."""

from __future__ import annotations

import signal

import pytest

from masc.lab.trial import run_realtime
from masc.runtime.mcaplog import is_finished, read_log
from schemas import TrialConfig

KILL_AT_S = 8.0


@pytest.mark.bus
@pytest.mark.slow
def test_recorder_killed_mid_attempt_loses_at_most_200_ms(tmp_path):
    killed: dict[str, float] = {}

    def fault(launcher, t):
        if t >= KILL_AT_S and "t" not in killed and launcher is not None:
            launcher.signal("recorder", signal.SIGKILL)
            killed["t"] = t

    cfg = TrialConfig(trial_id="rec-crash", driver="preview", autonomy="geometric",
                      max_time_s=20.0)  # fmt: skip
    res = run_realtime(cfg, tmp_path, on_tick=fault)
    assert killed, "the recorder was killed"
    log = tmp_path / "trial.mcap"
    assert not is_finished(log)  # cut, not closed
    last = max(t for _k, _m, t in read_log(log, ["vehicle/state"])) / 1e9
    assert last >= killed["t"] - 0.2, (last, killed["t"])
    # the runner saw the recorder's report of a cut log and ended the attempt there
    assert res.stopped_by == "recorder-lost"
    assert res.sim_s < 20.0
