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


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP])
def test_up_stops_cleanly_on_sigterm_and_sighup(tmp_path, sig):
    """A closed terminal (SIGHUP) or a service manager's stop (SIGTERM) stops `masc up` like
    Ctrl-C: the wheel's last state has the torque at zero, every child is gone, the router's port
    is free for the next `masc up`."""
    import socket

    port = free_port()
    up = subprocess.Popen(
        [sys.executable, "-m", "masc.lab.cli", "up", "--port", str(port),
         "--workdir", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        with open_session(BusArgs(connect=[f"tcp/127.0.0.1:{port}"])) as s:
            bus = Bus(s, "test", "live")
            inbox = bus.inbox(["system/processes"])
            wheel = bus.inbox(["wheel/state"], any_trial=True)
            pids: list[int] = []
            end = time.monotonic() + 60
            while time.monotonic() < end and not pids:
                for r in inbox.poll():
                    if all(p.state == "running" for p in r.msg.processes):
                        pids = [p.pid for p in r.msg.processes if p.pid]
                time.sleep(0.2)
            assert pids, "everything came up"
            end = time.monotonic() + 20
            while time.monotonic() < end and not wheel.poll():
                time.sleep(0.1)
            up.send_signal(sig)
            states = []
            end = time.monotonic() + 5
            while time.monotonic() < end:
                states += [r.msg for r in wheel.poll()]
                time.sleep(0.05)
            inbox.undeclare()
            wheel.undeclare()
        out, _ = up.communicate(timeout=30)
        assert up.returncode == 0, out
        assert states and states[-1].tau_ff_applied_nm == 0.0 and not states[-1].engaged
        assert not any(_alive(pid) for pid in pids), "every child process is gone"
        with socket.socket() as sock:  # the router's port is free again
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(("127.0.0.1", port))
    finally:
        if up.poll() is None:
            up.kill()
