"""The supervisor's hang check: a process whose beats stop for longer than HUNG_AFTER_S is
killed; one that announced a bounded blocking step first (busy_s) is left alone for it."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from masc.runtime.bus import Bus, BusArgs, free_port, open_session
from masc.runtime.heartbeat import HUNG_AFTER_S, late_after
from masc.runtime.launcher import Launcher
from masc.runtime.processes import ProcessEntry, Profile, RouterSpec

HELPERS = Path(__file__).resolve().parents[2] / "helpers"


def test_a_busy_announcement_extends_the_hang_timeout():
    assert late_after(0.0) == HUNG_AFTER_S
    assert late_after(5.0) == HUNG_AFTER_S + 5.0


def _supervise(tmp_path: Path, monkeypatch, args: list[str]) -> tuple[int, str]:
    monkeypatch.setenv("PYTHONPATH", str(HELPERS))
    port = free_port()
    prof = Profile(name="beat-test", router=RouterSpec(listen=["tcp/127.0.0.1:7447"]),
                   processes={"beater": {"args": args, "restart": "never"}})  # fmt: skip
    table = [ProcessEntry("beater", "masc_beater", kind="program")]
    launcher = Launcher(prof, table, None, tmp_path, port=port)
    launcher.start()
    session = open_session(BusArgs(connect=launcher.router_endpoints))
    bus = Bus(session, "launcher", "", "masc")
    launcher.attach(bus)
    try:
        p = launcher.proc("beater")
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and p.state == "running":
            launcher.poll()
            time.sleep(0.02)
        return p.hangs, (tmp_path / "logs" / "beater.log").read_text()
    finally:
        bus.close()
        session.close()
        launcher.stop()


@pytest.mark.bus
def test_a_process_that_stops_beating_is_killed(tmp_path, monkeypatch):
    hangs, log = _supervise(tmp_path, monkeypatch, ["--block", "2.0"])
    assert hangs == 1
    assert "done" not in log


@pytest.mark.bus
def test_a_process_that_announced_its_block_is_left_to_finish(tmp_path, monkeypatch):
    hangs, log = _supervise(tmp_path, monkeypatch, ["--busy", "3.0", "--block", "2.0"])
    assert hangs == 0
    assert "done" in log
