"""Probes for the system tests.

Run as a script inside a test network namespace (test_multihost.py): acts as the trial runner for
the long-lived services (`trial/control` prepare with the attempt's configuration, then start,
repeated at 1 Hz as the runner does), subscribes to workload/estimate through a router and prints
one JSON line per accepted message (monotonic receive time, seq, w), then the inbox's rejection
and gap counts.

`refused(endpoint, tls)`: whether a client with that TLS configuration is kept off a router
(test_security.py, and lab_probe.py on the eye host)."""

import json
import subprocess
import sys
import time
from pathlib import Path

from masc.runtime.bus import Bus, BusArgs, open_session
from schemas import TrialConfig, TrialControl
from schemas.base import unstamped


def main() -> None:
    endpoint, seconds, cfg_file = sys.argv[1], float(sys.argv[2]), sys.argv[3]
    cfg = TrialConfig.model_validate_json(Path(cfg_file).read_text())
    with open_session(BusArgs(connect=[endpoint])) as s:
        inbox = Bus(s, "arbiter", cfg.trial_id).inbox(["workload/estimate"])
        runner = Bus(s, "runner", cfg.trial_id)
        end = time.monotonic() + seconds
        next_say, said = 0.0, 0
        while time.monotonic() < end:
            if time.monotonic() >= next_say:
                next_say = time.monotonic() + 1.0
                cmd = "prepare" if said < 2 else "start"
                ctl = TrialControl(header=unstamped(), command=cmd, config=cfg,
                                   t0_mono_ns=cfg.t0_mono_ns)  # fmt: skip
                runner.publish("trial/control", ctl, 0.0)
                said += 1
            for r in inbox.poll():
                print(json.dumps({"t": r.t_recv_mono_ns / 1e9, "seq": r.msg.header.seq,
                                  "w": r.msg.w}), flush=True)  # fmt: skip
            inbox.arrived.wait(0.05)
        print(json.dumps({"gaps": dict(inbox.seqs.gaps), "rejected": dict(inbox.rejected)}))
        inbox.undeclare()


def refused(endpoint: str, tls: dict, within_s: float = 4.0) -> bool:
    """A client with this TLS configuration, in a process of its own (a client that cannot
    reach its router waits in zenoh.open, retrying): True if it never got connected."""
    conf = {"mode": "client", "scouting": {"multicast": {"enabled": False}},
            "connect": {"endpoints": [endpoint], "timeout_ms": -1, "exit_on_failure": False},
            "transport": {"link": {"tls": tls}}}  # fmt: skip
    code = (
        "import sys, zenoh\n"
        "s = zenoh.open(zenoh.Config.from_json5(sys.argv[1]))\n"
        "print('connected' if list(s.info.routers_zid()) else 'alone', flush=True)\n"
    )
    p = subprocess.Popen([sys.executable, "-c", code, json.dumps(conf)], stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL, text=True)  # fmt: skip
    try:
        out, _ = p.communicate(timeout=within_s)
    except subprocess.TimeoutExpired:
        p.kill()
        out, _ = p.communicate()
    return "connected" not in out


if __name__ == "__main__":
    main()
