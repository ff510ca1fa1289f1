"""`masc up`: router and every service as its own process, process states on the bus, a crashed
service restarted, everything stopped cleanly on Ctrl-C."""

import os
import signal
import subprocess
import sys
import time

import pytest

from masc.runtime.bus import Bus, BusArgs, free_port, open_session

pytestmark = [pytest.mark.bus, pytest.mark.slow]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def test_up_supervises_and_stops_on_ctrl_c(tmp_path):
    port = free_port()
    up = subprocess.Popen(
        [sys.executable, "-m", "masc.lab.cli", "up", "--port", str(port),
         "--workdir", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        with open_session(BusArgs(connect=[f"tcp/127.0.0.1:{port}"])) as s:
            inbox = Bus(s, "test", "live").inbox(["system/processes"])
            tables = []
            end = time.monotonic() + 60
            while time.monotonic() < end:
                tables += [r.msg for r in inbox.poll()]
                if tables and all(p.state == "running" for p in tables[-1].processes):
                    break
                time.sleep(0.2)
            procs = {p.name: p for p in tables[-1].processes}
            assert {"router", "vehicle", "wheel_gateway", "arbiter", "autonomy", "driver"} <= set(
                procs
            )
            assert all(p.state == "running" for p in procs.values())
            # a crashed service is restarted
            os.kill(procs["arbiter"].pid, signal.SIGKILL)
            end = time.monotonic() + 20
            restarted = None
            while time.monotonic() < end and restarted is None:
                for r in inbox.poll():
                    a = next(p for p in r.msg.processes if p.name == "arbiter")
                    if a.restarts == 1 and a.state == "running":
                        restarted = a
                time.sleep(0.2)
            assert restarted is not None and restarted.pid != procs["arbiter"].pid
            pids = [p.pid for p in tables[-1].processes if p.pid] + [restarted.pid]
            inbox.undeclare()
        up.send_signal(signal.SIGINT)
        out, _ = up.communicate(timeout=30)
        assert up.returncode == 0, out
        assert "stopped" in out
        assert not any(_alive(pid) for pid in pids), "every child process is gone"
    finally:
        if up.poll() is None:
            up.kill()
