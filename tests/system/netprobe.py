"""Probe run inside a test network namespace: subscribes to workload/estimate through a router
and prints one JSON line per accepted message (monotonic receive time, seq, w), then the inbox's
rejection and gap counts. Used by test_multihost.py."""

import json
import sys
import time

from masc.runtime.bus import Bus, BusArgs, open_session


def main() -> None:
    endpoint, seconds = sys.argv[1], float(sys.argv[2])
    with open_session(BusArgs(connect=[endpoint])) as s:
        inbox = Bus(s, "arbiter", "mh").inbox(["workload/estimate"])
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for r in inbox.poll():
                print(json.dumps({"t": r.t_recv_mono_ns / 1e9, "seq": r.msg.header.seq,
                                  "w": r.msg.w}), flush=True)  # fmt: skip
            inbox.arrived.wait(0.05)
        print(json.dumps({"gaps": dict(inbox.seqs.gaps), "rejected": dict(inbox.rejected)}))
        inbox.undeclare()


if __name__ == "__main__":
    main()
