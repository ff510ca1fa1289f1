"""A long-lived page that comes up after the runner's last prepare (started late, or restarted
during the attempt) joins the attempt from the runner's repeated start, as the cores do
(`masc.runtime.shell.joins`): the surveillance page then shows the attempt's sets. Before, it
waited for a prepare that never came and dropped every set as another trial's."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
import time
import urllib.request

import pytest

from masc.runtime.bus import Bus, BusArgs, free_port, open_session
from masc.runtime.shell import joins
from schemas import SurveillanceSet, TrialConfig, TrialControl, unstamped


def _control(command: str, trial: str, cfg: TrialConfig | None, processes=()) -> TrialControl:
    header = unstamped().model_copy(update={"trial_id": trial})
    return TrialControl(header=header, command=command, config=cfg, t0_mono_ns=1,
                        processes=list(processes))  # fmt: skip


def test_a_program_joins_on_a_prepare_or_an_unseen_start():
    cfg = TrialConfig(trial_id="a1")
    assert joins(_control("prepare", "a1", cfg), "") == cfg
    assert joins(_control("start", "a1", cfg), "") == cfg, "a start it has not seen prepared"
    assert joins(_control("start", "a1", cfg), "a1") is None, "already on it"
    assert joins(_control("prepare", "a1", cfg), "a1") is None, "a repeat"
    assert joins(_control("start", "a1", None), "") is None, "nothing to build it from"
    assert joins(_control("stop", "a1", cfg), "") is None
    assert joins(_control("start", "a1", cfg, ["vehicle"]), "", "display") is None, "not named"
    assert joins(_control("start", "a1", cfg, ["display"]), "", "display") == cfg


@pytest.mark.bus
def test_the_surveillance_page_started_after_the_prepare_shows_the_sets(router, tmp_path):
    cfg = TrialConfig(trial_id="late", urgency="low")
    port = free_port()
    stop = threading.Event()

    def runner() -> None:  # the attempt under way: its start said every 0.5 s, sets published
        with open_session(BusArgs(connect=[router])) as s:
            run, task = Bus(s, "runner", "late"), Bus(s, "surveillance", "late")
            k = 0
            while not stop.is_set():
                start = _control("start", "late", cfg)
                start.t0_mono_ns = time.monotonic_ns()
                run.publish("trial/control", start, 0.0)
                task.publish("surveillance/set", SurveillanceSet(
                    header=unstamped(), set_id=k, phase="set", onset_s=0.1 * k,
                    deadline_s=0.1 * k + 6.5, pace_s=6.5, stimulus_seed=7, difficulty=0.5,
                    truth="clear"), 0.1 * k)  # fmt: skip
                k += 1
                time.sleep(0.5)
            run.close()
            task.close()

    th = threading.Thread(target=runner, daemon=True)
    th.start()
    page = subprocess.Popen([sys.executable, "-m", "services.surveillance.bus_page", "--port",
                             str(port), "--connect", router], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    try:
        url = f"http://127.0.0.1:{port}/events"
        end = time.monotonic() + 30
        got = ""
        while time.monotonic() < end and "event: state" not in got:
            try:
                with urllib.request.urlopen(url, timeout=3) as r:
                    got = r.read1(4096).decode()  # the first event of the stream
            except OSError:
                time.sleep(0.3)
        assert "event: state" in got, "the page showed no set of the attempt"
        data = json.loads(next(ln for ln in got.splitlines() if ln.startswith("data:"))[5:])
        assert data["phase"] == "set" and data["stimulus_seed"] == 7
    finally:
        stop.set()
        page.terminate()
        page.wait(10)
        th.join(5)
