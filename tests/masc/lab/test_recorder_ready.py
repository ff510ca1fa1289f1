"""No attempt runs unrecorded: the recorder is awaited by the runner like a core. On a real
router the recorder process says it is ready for a prepared attempt (`system/status`, the
attempt's trial id), at once, and running once it records it (its own status then not part
of the attempt's log); the process table marks it
awaited, so the real-time runner does not start before that. Before, a recorder that came up
after the runner's last prepare saw only the start, took itself for restarted and failed the
attempt, which then had no log."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from masc.lab.processes import PROCESSES, entry
from masc.lab.realtime import RealtimeExecutor
from masc.runtime.bus import Bus, BusArgs, open_session
from masc.runtime.processes import load_profile
from schemas import AttemptInfo, ServiceStatus, TrialConfig, TrialControl, unstamped


def test_the_recorder_is_awaited_before_the_start():
    assert entry("recorder").awaited and entry("recorder").kind == "program"
    ex = RealtimeExecutor(None, load_profile("all-in-one"), PROCESSES, ".")  # type: ignore[arg-type]
    names, awaited = ex.processes(TrialConfig(driver="preview"))
    assert "recorder" in names and "recorder" in awaited and "vehicle" in awaited
    assert "display" in names and "display" not in awaited  # a page is not waited for


@pytest.mark.bus
def test_the_recorder_says_ready_for_a_prepared_attempt_then_running(router, tmp_path):
    cfg = TrialConfig(trial_id="rec-1", driver="preview", mode="realtime")
    proc = subprocess.Popen([sys.executable, "-m", "masc.lab.recorder", "--data", str(tmp_path),
                             "--connect", router], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    seen: list[tuple[str, str]] = []
    try:
        with open_session(BusArgs(connect=[router])) as s:
            run = Bus(s, "runner", "rec-1")
            status = run.inbox(("system/status",), any_trial=True)

            def until(want: tuple[str, str], say: TrialControl, timeout_s: float = 30.0) -> bool:
                end = time.monotonic() + timeout_s
                while time.monotonic() < end:
                    run.publish("trial/control", say, 0.0)
                    for r in status.poll():
                        m = r.msg
                        if isinstance(m, ServiceStatus) and m.process == "recorder":
                            seen.append((m.header.trial_id, m.state))
                            if (m.header.trial_id, m.state) == want:
                                return True
                    time.sleep(0.2)
                return False

            # idle before any prepare
            info = AttemptInfo(log_dir="rec-1")
            prepare = TrialControl(header=unstamped(), command="prepare", config=cfg,
                                   attempt=info)  # fmt: skip
            assert until(("rec-1", "ready"), prepare), seen
            assert ("", "idle") in seen or seen[0] == ("rec-1", "ready")
            start = TrialControl(header=unstamped(), command="start", config=cfg, attempt=info,
                                 t0_mono_ns=time.monotonic_ns())  # fmt: skip
            # recording: its own status is not part of the attempt (no trial id)
            assert until(("", "running"), start), seen
            assert cfg.trial_id and list((tmp_path / "rec-1").glob("trial.mcap*")), "recording"
            run.publish("trial/control", TrialControl(header=unstamped(), command="stop"), 0.0)
            status.undeclare()
            run.close()
    finally:
        proc.terminate()
        proc.wait(10)
