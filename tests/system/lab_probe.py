"""Probes of test_lab_hosts.py, run inside the test's namespaces.

`runner ENDPOINT PROFILE SECONDS OUT BASELINE`: the experimenter host's runner: one real-time
attempt (a person's trial with the live workload estimate, the session's pupil baseline from the
JSON file BASELINE) through `RealtimeExecutor` on the lab profile; prints the result as JSON.

`marker ENDPOINT OUT`: on the sim host: for each attempt started, publishes `sync/marker` at
known trial times (its own clock: the time base), appending (label, t_mono_ns) to OUT.

With a lab PKI folder as the last argument, `runner` and `marker` connect over mutual TLS as
the runner identity.

`intrude ENDPOINT PKI SECONDS`: on the eye host, under its workload identity: puts wheel commands
(claiming the arbiter's name in their headers, a huge sequence number) for SECONDS; and a client
with no certificate of its own tries the router. Prints what happened as JSON.

`clocks ENDPOINT SECONDS`: prints every `system/clock` message (JSON lines) with this host's
CLOCK_REALTIME and CLOCK_MONOTONIC at receipt (the test's ground truth: a time namespace offsets
the monotonic clock, not the real-time one).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from masc.runtime.bus import Bus, BusArgs, open_session
from schemas import AttemptInfo, PupilBaselineMm, SyncMarker, TrialConfig, TrialControl, unstamped

MARKER_TIMES_S = (7.0, 9.5, 12.0, 14.5, 17.0, 19.5, 22.0, 24.5)


def _args(endpoint: str, pki: str | None) -> BusArgs:
    return BusArgs(connect=[endpoint], pki=pki, tls_identity="runner" if pki else None)


def runner(
    endpoint: str, profile: str, seconds: float, out: str, baseline: str, pki: str | None = None
) -> None:
    from masc.lab.processes import PROCESSES
    from masc.lab.realtime import RealtimeExecutor
    from masc.runtime.processes import load_profile

    # the session's baseline step done: the estimate is live after its first window (4 s), not
    # after the in-trial baseline (30 s)
    base = PupilBaselineMm.model_validate_json(Path(baseline).read_text())
    cfg = TrialConfig(trial_id="lab1", driver="human", workload="estimator", max_time_s=seconds,
                      consolidation="adaptive", pupil_baseline=base)  # fmt: skip
    with open_session(_args(endpoint, pki)) as s:
        bus = Bus(s, "runner", cfg.trial_id)
        ex = RealtimeExecutor(bus, load_profile(profile), PROCESSES, Path(out), start_on="auto",
                              ready_timeout_s=90.0, result_timeout_s=90.0)  # fmt: skip
        res = ex.run(cfg, AttemptInfo(log_dir="lab1"), stop_on_hit=False)
        print(json.dumps({"ended_by": res.ended_by, "reason": res.reason, "sim_s": res.sim_s,
                          "offset_ms": ex.clock.offset_ns() / 1e6}), flush=True)  # fmt: skip
        bus.close()


def marker(endpoint: str, out: str, pki: str | None = None) -> None:
    with open_session(_args(endpoint, pki)) as s:
        bus = Bus(s, "runner", "")
        ctl = bus.inbox(("trial/control",), any_trial=True)
        started: dict[str, int] = {}
        sent: set[tuple[str, int]] = set()
        while True:
            for r in ctl.poll():
                m = r.msg
                if isinstance(m, TrialControl) and m.command == "start" and m.t0_mono_ns:
                    started.setdefault(m.header.trial_id, m.t0_mono_ns)
            now = time.monotonic_ns()
            for trial, t0 in started.items():
                for i, t in enumerate(MARKER_TIMES_S):
                    if (trial, i) not in sent and now >= t0 + t * 1e9:
                        sent.add((trial, i))
                        bus.trial_id = trial
                        label = f"{trial}-m{i}"
                        seq = bus.publish("sync/marker", SyncMarker(header=unstamped(),
                                          label=label), (now - t0) / 1e9)  # fmt: skip
                        with open(out, "a") as fh:
                            fh.write(json.dumps({"label": label, "seq": seq}) + "\n")
            time.sleep(0.0005)


def intrude(endpoint: str, pki: str, seconds: float) -> None:
    from netprobe import refused

    from schemas import Header, WheelCommand
    from schemas.codec import encode

    out: dict[str, object] = {}
    with open_session(BusArgs(connect=[endpoint], pki=pki, tls_identity="workload")) as s:
        end = time.monotonic() + 10
        while not list(s.info.routers_zid()) and time.monotonic() < end:
            time.sleep(0.1)
        out["workload_connected"] = bool(list(s.info.routers_zid()))
        n = 0
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            n += 1
            hdr = Header(t_mono_ns=time.monotonic_ns(), t_sim_s=0.0, seq=2**60 + n, valid=True,
                         trial_id="", source="arbiter")  # fmt: skip
            s.put("masc/wheel/command", encode(WheelCommand(header=hdr, tau_ff_nm=2.5,
                                                            engage=True)))  # fmt: skip
            time.sleep(0.05)
        out["puts"] = n
    # a client with the lab's CA but no certificate of its own: the router refuses it
    ca_only = {"root_ca_certificate": f"{pki}/ca.pem"}
    out["no_certificate_connected"] = not refused(endpoint, ca_only, within_s=5.0)
    print(json.dumps(out), flush=True)


def clocks(endpoint: str, seconds: float) -> None:
    with open_session(BusArgs(connect=[endpoint])) as s:
        inbox = Bus(s, "test", "").inbox(("system/clock",), any_trial=True)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            for r in inbox.poll():
                print(json.dumps({**r.msg.model_dump(exclude={"header"}),
                                  "real_ns": time.clock_gettime_ns(time.CLOCK_REALTIME),
                                  "mono_ns": time.monotonic_ns()}), flush=True)  # fmt: skip
            time.sleep(0.05)
        inbox.undeclare()


if __name__ == "__main__":
    what, *args = sys.argv[1:]
    if what == "runner":
        runner(args[0], args[1], float(args[2]), args[3], args[4], *args[5:6])
    elif what == "marker":
        marker(args[0], args[1], *args[2:3])
    elif what == "intrude":
        intrude(args[0], args[1], float(args[2]))
    elif what == "clocks":
        clocks(args[0], float(args[1]))
