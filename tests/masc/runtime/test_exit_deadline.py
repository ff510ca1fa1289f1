"""A launched process ends at the latest EXIT_DEADLINE_S after its stop signal, however its
shutdown goes: with the launcher killed, nobody else would end a process whose shutdown hangs."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

HANGS_ON_STOP = """
import sys, time
from masc.runtime.shell import StopFlag
stop = StopFlag()
stop.install(exit_deadline_s={deadline})
print("ready", flush=True)
while not stop.set:
    time.sleep(0.01)
print("stopping", flush=True)
time.sleep(60)  # a shutdown that never finishes (a hung close)
"""


def _start(deadline: float | None) -> subprocess.Popen[str]:
    p = subprocess.Popen(
        [sys.executable, "-c", HANGS_ON_STOP.format(deadline=deadline)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert p.stdout is not None
    assert p.stdout.readline().strip() == "ready"
    return p


def test_a_hung_shutdown_ends_at_the_deadline():
    p = _start(1.0)
    try:
        t0 = time.monotonic()
        p.send_signal(signal.SIGTERM)
        assert p.stdout is not None and p.stdout.readline().strip() == "stopping"
        rc = p.wait(10)
        took = time.monotonic() - t0
        assert rc == -signal.SIGALRM  # the kernel ended it, not the process's own exit
        assert took >= 0.9
    finally:
        p.kill()


def test_without_a_deadline_the_hung_shutdown_stays():
    p = _start(None)
    try:
        p.send_signal(signal.SIGTERM)
        assert p.stdout is not None and p.stdout.readline().strip() == "stopping"
        with pytest.raises(subprocess.TimeoutExpired):
            p.wait(2.5)
    finally:
        p.kill()
        p.wait(5)
