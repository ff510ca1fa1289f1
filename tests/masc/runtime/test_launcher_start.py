"""How the launcher starts a host's share: its router first, listening, then the processes (which
find it at their first try); clients that retry their router every 100-250 ms, not on Zenoh's
default 1 s, 2 s, 4 s back-off; a router that cannot listen does not hold the start up."""

from __future__ import annotations

import json
import socket
import time
from pathlib import Path

import pytest

import masc.runtime.launcher as launcher_mod
from masc.runtime.bus import CONNECT_RETRY, BusArgs, free_port, zenoh_config
from masc.runtime.launcher import Launcher
from masc.runtime.processes import ProcessEntry, Profile, RouterSpec

HELPERS = Path(__file__).resolve().parents[2] / "helpers"


def _launcher(tmp_path, port: int, monkeypatch) -> Launcher:
    monkeypatch.setenv("PYTHONPATH", str(HELPERS))
    beater = {"args": ["--block", "0"], "restart": "never"}
    prof = Profile(name="start-test", router=RouterSpec(listen=["tcp/127.0.0.1:7447"]),
                   processes={"beater": beater})  # fmt: skip
    return Launcher(prof, [ProcessEntry("beater", "masc_beater", kind="program")], None, tmp_path,
                    port=port)  # fmt: skip


def test_clients_retry_their_router_soon_and_routers_do_not_connect():
    client = zenoh_config(BusArgs(connect=["tcp/127.0.0.1:7447"]))
    assert json.loads(client.get_json("connect/retry")) == CONNECT_RETRY
    assert CONNECT_RETRY["period_max_ms"] <= 250
    router = zenoh_config(BusArgs(mode="router", listen=["tcp/127.0.0.1:7447"]))
    assert json.loads(router.get_json("connect/retry")) is None


@pytest.mark.bus
def test_the_router_listens_before_the_processes_start(tmp_path, monkeypatch):
    port = free_port()
    la = _launcher(tmp_path, port, monkeypatch)
    la.start()
    try:
        # at once: the router listened before start() went on to the other processes
        assert "router listening" in (tmp_path / "logs" / "router.log").read_text()
        socket.create_connection(("127.0.0.1", port), timeout=1.0).close()
        assert la.proc("beater").popen is not None
    finally:
        la.stop()


@pytest.mark.bus
def test_a_router_that_cannot_listen_does_not_hold_the_start(tmp_path, monkeypatch):
    monkeypatch.setattr(launcher_mod, "ROUTER_START_S", 60.0)
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        la = _launcher(tmp_path, port, monkeypatch)
        t = time.monotonic()
        la.start()
        waited = time.monotonic() - t
        try:
            assert la.router is not None and la.router.popen is not None
            assert la.router.popen.poll() is not None, "the router could not listen and exited"
            assert waited < 30.0, "start() went on when the router exited, not at the timeout"
            assert la.proc("beater").popen is not None
        finally:
            la.stop()
