"""The time base over a real router on loopback: the sim host's clock process answers, another
host's converges within its first burst (both on one clock here: the offset is 0 within half
the round trip) and publishes offset, round trip and drift on system/clock and system/status."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest

from masc.runtime.bus import Bus, BusArgs, free_port, open_session
from schemas import ClockStatus, ServiceStatus

pytestmark = [pytest.mark.bus, pytest.mark.slow]


def test_follower_converges_and_reports(tmp_path):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen([sys.executable, "-m", "masc.runtime.router", "--listen", ep],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    router.stdout.readline()
    procs = []
    for host, roles in (("sim", "sim"), ("eye", "eye")):
        env = {**os.environ, "MASC_HOST": host, "MASC_ROLES": roles}
        procs.append(subprocess.Popen([sys.executable, "-m", "masc.runtime.timebase",
                                       "--connect", ep], env=env))  # fmt: skip
    try:
        with open_session(BusArgs(connect=[ep])) as s:
            inbox = Bus(s, "test", "").inbox(["system/clock", "system/status"], any_trial=True)
            clocks: dict[str, list[ClockStatus]] = {}
            status: list[ServiceStatus] = []
            end = time.monotonic() + 30
            while time.monotonic() < end:
                for r in inbox.poll():
                    if isinstance(r.msg, ClockStatus):
                        clocks.setdefault(r.msg.host, []).append(r.msg)
                    elif isinstance(r.msg, ServiceStatus) and r.msg.process == "clock":
                        status.append(r.msg)
                done = [c for c in clocks.get("eye", []) if c.converged]
                if len(done) >= 3 and "sim" in clocks:
                    break
                time.sleep(0.05)
            inbox.undeclare()
    finally:
        for p in [*procs, router]:
            p.terminate()
            p.wait(10)
    assert clocks["sim"][-1].reference and clocks["sim"][-1].offset_ns == 0
    eye = clocks["eye"]
    # a loaded machine can answer the first burst late: an estimate before convergence says so
    assert not any(c.reference for c in eye) and eye[-1].converged
    assert all(c.header.valid == c.converged for c in eye)
    assert sum(c.converged for c in eye) >= 3
    last = eye[-1]
    assert abs(last.offset_ns) <= last.rtt_ns / 2 + 1000, "one clock: offset 0 within rtt/2"
    assert last.rtt_ns < 20_000_000 and last.exchanges >= 16
    eye_status = [st for st in status if st.service == "timesync_eye"]
    assert eye_status and eye_status[-1].clock_rtt_ms is not None
    assert eye_status[-1].clock_offset_ms is not None and eye_status[-1].clock_drift_ppm is not None
