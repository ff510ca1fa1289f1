"""Security of the lab's links on a real router over loopback (mutual TLS, access control from the
topic table): a client without a certificate, or with one of another lab's CA, is refused; the
eye host's workload identity cannot put a wheel command (and the router's log says so); a foreign
process's huge sequence number or spoofed liveliness token no longer disturbs the arbiter's
stream; a whole real-time trial runs with every link mutual TLS under the access control."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
import zenoh
from netprobe import refused

from masc.lab.certs import make_lab_pki
from masc.lab.trial import run_realtime
from masc.runtime.bus import Bus, BusArgs, free_port, open_session
from masc.runtime.security import client_config
from schemas import TrialConfig, WheelCommand
from schemas.codec import encode

pytestmark = [pytest.mark.bus, pytest.mark.slow]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    root = tmp_path_factory.mktemp("lab")
    make_lab_pki(root / "pki")
    make_lab_pki(root / "other")  # another lab's CA and certificates
    port = free_port()
    ep = f"tls/127.0.0.1:{port}"
    log = root / "router.log"
    with log.open("w") as fh:
        router = subprocess.Popen(
            [sys.executable, "-m", "masc.runtime.router", "--listen", ep, "--pki",
             str(root / "pki")], stdout=fh, stderr=subprocess.STDOUT,
        )  # fmt: skip
    end = time.monotonic() + 20
    while "router listening" not in log.read_text():
        assert time.monotonic() < end and router.poll() is None, log.read_text()
        time.sleep(0.1)
    yield {"root": root, "pki": root / "pki", "ep": ep, "log": log}
    router.terminate()
    router.wait(10)


def _session(lab, identity: str, pki: Path | None = None) -> zenoh.Session:
    return open_session(BusArgs(connect=[lab["ep"]], pki=str(pki or lab["pki"]),
                                tls_identity=identity))  # fmt: skip


def _connected(s: zenoh.Session, within_s: float) -> bool:
    end = time.monotonic() + within_s
    while time.monotonic() < end:
        if list(s.info.routers_zid()):
            return True
        time.sleep(0.1)
    return False


def test_a_lab_certificate_connects(lab):
    with _session(lab, "arbiter") as s:
        assert _connected(s, 10.0)


def test_no_certificate_or_another_labs_is_refused(lab):
    ours = client_config(lab["pki"], "arbiter")["transport"]["link"]["tls"]
    assert not refused(lab["ep"], ours), "the check itself: a lab certificate connects"
    ca_only = {"root_ca_certificate": str(lab["pki"] / "ca.pem")}
    assert refused(lab["ep"], ca_only), "a client without a certificate was let in"
    other = client_config(lab["root"] / "other", "arbiter")["transport"]["link"]["tls"]
    other = {**other, "root_ca_certificate": str(lab["pki"] / "ca.pem")}  # trusts our router
    assert refused(lab["ep"], other), "a certificate of another CA was let in"


def test_the_eye_host_cannot_command_the_wheel(lab):
    cmd = WheelCommand(header=schemas_header("arbiter", 1), tau_ff_nm=1.0, engage=True)
    with _session(lab, "wheel_gateway") as sub, _session(lab, "arbiter") as arb, \
            _session(lab, "workload") as eye:  # fmt: skip
        got: list[bytes] = []
        sub.declare_subscriber("masc/wheel/command", lambda s: got.append(s.payload.to_bytes()))
        for s in (arb, eye):
            assert _connected(s, 10.0)
        time.sleep(0.5)
        eye.put("masc/wheel/command", encode(cmd))  # claims to be the arbiter in its header
        time.sleep(0.5)
        assert got == [], "the workload identity put a wheel command"
        arb.put("masc/wheel/command", encode(cmd))
        end = time.monotonic() + 5
        while not got and time.monotonic() < end:
            time.sleep(0.05)
        assert len(got) == 1, "the arbiter's own command arrives"
    log = lab["log"].read_text()
    assert "CertCommonName(workload)" in log and "unauthorized to Put (ingress)" in log


def schemas_header(source: str, seq: int):
    from schemas import Header

    return Header(t_mono_ns=time.monotonic_ns(), t_sim_s=0.0, seq=seq, valid=True, trial_id="",
                  source=source)  # fmt: skip


def test_foreign_huge_seq_and_spoofed_liveliness_do_not_disturb_the_arbiter(lab):
    with _session(lab, "wheel_gateway") as gw, _session(lab, "arbiter") as arb, \
            _session(lab, "workload") as eye:  # fmt: skip
        for s in (gw, arb, eye):
            assert _connected(s, 10.0)
        inbox = Bus(gw, "wheel_gateway").inbox(["wheel/command"])
        real = Bus(arb, "arbiter")
        real.declare_alive()
        time.sleep(0.5)
        got = []

        def send(n: int) -> None:
            for _ in range(n):
                cmd = WheelCommand(header=schemas_header("", 0), tau_ff_nm=0.5, engage=True)
                real.publish("wheel/command", cmd, 0.0)
                time.sleep(0.01)

        send(10)
        time.sleep(0.3)
        got += inbox.poll()
        restarts = dict(inbox.restarts)
        # a foreign process: a huge sequence number in the arbiter's name, a spoofed token
        lock = WheelCommand(header=schemas_header("arbiter", 2**62), tau_ff_nm=2.0, engage=True)
        eye.put("masc/wheel/command", encode(lock))
        token = eye.liveliness().declare_token("masc/alive/arbiter/spoof")
        time.sleep(0.5)
        send(10)
        time.sleep(0.3)
        after = inbox.poll()
        assert len(after) == 10 and all(r.msg.tau_ff_nm == 0.5 for r in after), "still accepted"
        assert inbox.restarts == restarts, "the spoofed token reset nothing"
        assert not inbox.rejected.get("wheel/command"), inbox.rejected
        token.undeclare()
        inbox.undeclare()
        real.close()
        assert len(got) == 10


def test_a_realtime_trial_under_mutual_tls_and_access_control(lab, tmp_path):
    cfg = TrialConfig(trial_id="tls", track="gen:3:450", driver="preview", autonomy="geometric",
                      obstacles=False, max_time_s=70.0, urgency="low")  # fmt: skip
    res = run_realtime(cfg, tmp_path, pki=lab["pki"])
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert res.stopped_by == "vehicle", (res.stopped_by, m.get("faults"))
    assert m["completed"], m
    bad = [f for f in m["faults"].split(",") if f.startswith(("rejected", "process"))]
    assert not bad, m["faults"]
