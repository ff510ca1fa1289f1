"""Bus runtime with a real router on loopback: validation, counting, liveliness, shutdown."""

import json
import signal
import subprocess
import sys
import time

import pytest
import zenoh

from masc.runtime.bus import Bus, BusArgs, open_session
from schemas import HumanTorque, TrialConfig, TrialControl, encode, unstamped

pytestmark = pytest.mark.bus


def _wait(pred, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_validated_pubsub_rejects_and_counts(router):
    args = BusArgs(connect=[router])
    with open_session(args) as sa, open_session(args) as sb:
        good = Bus(sa, "driver", "t1")
        inbox = Bus(sb, "wheel_gateway", "t1").inbox(["driver/torque"])
        # declare both publishers first and let the routes settle before the first put
        good.publisher("driver/torque")
        # the raw puts must not be dropped by congestion control (DROP by default) on a busy
        # machine, and go out only once the subscriber's route is known
        raw = sa.declare_publisher(
            "masc/driver/torque", congestion_control=zenoh.CongestionControl.BLOCK
        )
        assert _wait(lambda: raw.matching_status.matching, timeout=10.0)
        time.sleep(0.5)
        for _ in range(3):
            good.publish(
                "driver/torque", HumanTorque(header=unstamped(), tau_h_nm=0.5, hands_on=True), 1.0
            )
        bad_payloads = [b"not json", b'{"header": {}}', b"x" * 70000]
        m = HumanTorque(header=unstamped(), tau_h_nm=0.1, hands_on=True)
        m.header = m.header.model_copy(update={"source": "autonomy", "seq": 1, "trial_id": "t1"})
        bad_payloads.append(encode(m))  # publisher that must not write this key
        d = json.loads(encode(HumanTorque(header=unstamped(), tau_h_nm=0.1, hands_on=True)))
        d["header"].update(source="driver", seq=2, trial_id="t1")
        d["tau_h_nm"] = "0.1"  # string for a number
        bad_payloads.append(json.dumps(d).encode())
        d["tau_h_nm"] = 0.1
        d["header"]["seq"] = 1  # old sequence number (replay)
        bad_payloads.append(json.dumps(d).encode())
        d["header"].update(seq=99, trial_id="other")  # another trial's message
        bad_payloads.append(json.dumps(d).encode())
        for p in bad_payloads:
            raw.put(p)
        got = []
        assert _wait(
            lambda: (
                (got.extend(inbox.poll()) or True)
                and sum(inbox.rejected.values()) + inbox.other_trial >= 7
            ),
            timeout=15.0,
        ), (dict(inbox.reasons), inbox.other_trial, [r.msg.header.seq for r in got])
        assert [r.msg.header.seq for r in got] == [1, 2, 3]
        # six are bad input; another attempt's message is not bad input: counted apart
        assert inbox.rejected["driver/torque"] == 6 and inbox.other_trial == 1
        reasons = {r for (_, r) in inbox.reasons}
        assert {"invalid", "oversize", "publisher", "stale-seq"} <= reasons


def test_publisher_permission_enforced_locally(router):
    with open_session(BusArgs(connect=[router])) as s, pytest.raises(PermissionError):
        Bus(s, "driver", "t").publisher("wheel/command")


def test_service_before_router_then_router_starts(tmp_path):
    """A client started before its router waits and connects when the router comes up."""
    from masc.runtime.bus import free_port

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    cfg = TrialConfig(trial_id="early", workload="known:70")
    cfg_path = tmp_path / "cfg.json"
    cfg_path.write_text(cfg.model_dump_json())
    svc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "masc.runtime.service",
            "services.workload",
            "--trial-config",
            str(cfg_path),
            "--connect",
            ep,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    time.sleep(1.5)
    assert svc.poll() is None, "service must not exit when its router is absent"
    router = subprocess.Popen(
        [sys.executable, "-m", "masc.runtime.router", "--listen", ep], stdout=subprocess.PIPE
    )
    try:
        router.stdout.readline()
        with open_session(BusArgs(connect=[ep])) as s:
            inbox = Bus(s, "arbiter", "early").inbox(["workload/estimate"])
            runner = Bus(s, "runner", "early")
            # a long-lived service takes the attempt's configuration with its start
            start = TrialControl(
                header=unstamped(), command="start", t0_mono_ns=time.monotonic_ns(), config=cfg
            )
            got = []

            def started():
                runner.publish("trial/control", start, 0.0)  # services wait for the epoch
                got.extend(inbox.poll())
                return bool(got)

            assert _wait(started, timeout=15.0)
            assert got[0].msg.w == 70.0
        t = time.monotonic()
        svc.send_signal(signal.SIGTERM)
        svc.wait(5)
        assert time.monotonic() - t < 2.0, "clean shutdown within 2 s"
        assert svc.returncode == 0
    finally:
        svc.kill()
        router.terminate()
        router.wait(5)


def test_liveliness_token_gone_on_kill(router, tmp_path):
    cfg = TrialConfig(trial_id="live", workload="known:50")
    (tmp_path / "c.json").write_text(cfg.model_dump_json())
    with open_session(BusArgs(connect=[router])) as s:
        bus = Bus(s, "launcher", "live")
        present: dict[str, bool] = {}
        sub = bus.watch_alive(lambda n, up: present.__setitem__(n, up))
        svc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "masc.runtime.service",
                "services.workload",
                "--trial-config",
                str(tmp_path / "c.json"),
                "--connect",
                router,
            ]
        )
        try:
            assert _wait(lambda: present.get("workload") is True, 15.0)
            svc.kill()
            assert _wait(lambda: present.get("workload") is False, 3.0)
        finally:
            svc.kill()
            sub.undeclare()
