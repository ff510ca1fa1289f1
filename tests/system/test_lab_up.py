"""`masc up --profile lab --host eye` on a host whose router is not there yet: it says so clearly
and keeps retrying; once the router comes up the host's processes are on the bus; a router
killed and started again is recovered with no manual action (said, and the process states
flow again)."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

import pytest

from masc.runtime.bus import Bus, BusArgs, free_port, open_session

pytestmark = [pytest.mark.bus, pytest.mark.slow]


class Lines:
    """The output of a process, read on a thread, waited for by content."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.lines: list[tuple[float, str]] = []
        self._t = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self._t.start()

    def _read(self, proc: subprocess.Popen) -> None:
        for line in proc.stdout:
            self.lines.append((time.monotonic(), line.rstrip()))

    def wait(self, text: str, timeout_s: float, after: float = 0.0) -> float:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for t, line in list(self.lines):
                if t >= after and text in line:
                    return t
            time.sleep(0.05)
        raise AssertionError(f"no {text!r} in {[x for _, x in self.lines]}")


def router(port: int) -> subprocess.Popen:
    p = subprocess.Popen(
        [sys.executable, "-m", "masc.runtime.router", "--listen", f"tcp/127.0.0.1:{port}"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    p.stdout.readline()
    return p


def states_of(port: int, profile: str, timeout_s: float) -> set[str]:
    with open_session(BusArgs(connect=[f"tcp/127.0.0.1:{port}"])) as s:
        inbox = Bus(s, "test", "").inbox(["system/processes"], any_trial=True)
        end = time.monotonic() + timeout_s
        try:
            while time.monotonic() < end:
                for r in inbox.poll():
                    if r.msg.profile == profile:
                        return {p.name for p in r.msg.processes}
                time.sleep(0.1)
        finally:
            inbox.undeclare()
    return set()


def test_eye_host_waits_for_the_router_and_recovers_its_restart(tmp_path):
    port = free_port()
    up = subprocess.Popen(
        [sys.executable, "-m", "masc.lab.cli", "up", "--profile", "lab", "--host", "eye",
         "--connect", f"tcp/127.0.0.1:{port}", "--workdir", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    out = Lines(up)
    r = None
    try:
        t_first = out.wait("cannot reach the router", 20)
        assert f"tcp/127.0.0.1:{port}" in out.lines[-1][1] or any(
            f"tcp/127.0.0.1:{port}" in x for _, x in out.lines
        )
        out.wait("retrying (waiting 5 s", 15, after=t_first)  # said again, still trying
        r = router(port)
        out.wait("router reachable", 15)
        assert states_of(port, "lab", 20) == {"eyes", "workload", "clock"}
        # the router dies and comes back: said, and recovered without anyone's help
        r.send_signal(signal.SIGKILL)
        r.wait(5)
        t_kill = time.monotonic()
        out.wait("router lost", 10, after=t_kill)
        time.sleep(1.0)
        r = router(port)
        out.wait("router back", 20, after=t_kill)
        assert states_of(port, "lab", 20) == {"eyes", "workload", "clock"}
        assert up.poll() is None
    finally:
        up.send_signal(signal.SIGINT)
        try:
            up.wait(30)
        except subprocess.TimeoutExpired:
            up.kill()
        if r is not None and r.poll() is None:
            r.terminate()
            r.wait(5)
