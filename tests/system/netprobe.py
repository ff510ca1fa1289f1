"""Probe run inside a test network namespace: acts as the trial runner for the long-lived services
(`trial/control` prepare with the attempt's configuration, then start, repeated at 1 Hz as the
runner does), subscribes to workload/estimate through a router and prints one JSON line per
accepted message (monotonic receive time, seq, w), then the inbox's rejection and gap counts.
Used by test_multihost.py."""

import json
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


if __name__ == "__main__":
    main()
