"""A hung service (SIGSTOP: its main loop stops, its liveliness token stays) is found by its
missing heartbeat within a second, killed and restarted, and the trial is flagged; a hung or lost
vehicle ends the attempt (interrupted: it is run again)."""

from __future__ import annotations

import signal

import pytest

from masc.lab.trial import run_realtime
from masc.runtime.heartbeat import HUNG_AFTER_S
from schemas import TrialConfig

STOP_AT_S = 6.0


@pytest.mark.bus
@pytest.mark.slow
@pytest.mark.parametrize("name", ["wheel_gateway", "arbiter", "autonomy", "workload", "driver",
                                  "recorder", "vehicle"])  # fmt: skip
def test_a_hung_service_is_found_within_a_second(tmp_path, name):
    seen: dict = {}

    def fault(launcher, t):
        if launcher is None:
            return
        p = launcher.proc(name)
        if t >= STOP_AT_S and "stopped" not in seen:
            import time

            seen["stopped"] = time.monotonic()
            launcher.signal(name, signal.SIGSTOP)
        if "stopped" in seen and "hung" not in seen:
            for when, what in p.history:
                if what == "hung" and when >= seen["stopped"]:
                    seen["hung"] = when
        seen["restarts"] = p.restarts
        seen["hangs"] = p.hangs

    cfg = TrialConfig(trial_id=f"hung-{name.replace('_', '-')}", driver="preview",
                      autonomy="geometric", max_time_s=14.0)  # fmt: skip
    res = run_realtime(cfg, tmp_path, on_tick=fault)
    assert "hung" in seen, f"{name} was not found hung"
    found = seen["hung"] - seen["stopped"]
    assert found <= 1.0, f"found after {found:.2f} s"
    # its last beat came at most one period (0.2 s) before the stop: not found before its timeout
    assert found >= HUNG_AFTER_S - 0.3, f"found after {found:.2f} s, before the timeout"
    assert seen["hangs"] == 1, seen
    if name == "vehicle":
        # the attempt ends (it is run again); the vehicle comes back for the next one
        assert res.stopped_by == "vehicle-lost"
        return
    assert seen["restarts"] == 1, (seen, res.stopped_by, res.metrics["faults"])
    if name == "recorder":
        assert res.stopped_by == "recorder-lost"
    else:
        assert f"process-hung:{name}" in res.metrics["faults"], res.metrics["faults"]
        assert res.stopped_by == "max_time"
