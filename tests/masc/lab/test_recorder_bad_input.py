"""The recorder as its own process on a real router, fed bad input on every logged topic in the
middle of an attempt: a 2^70 `t_mono_ns` (past MCAP's 64-bit publish time), a 2^70 sequence
number, not JSON, a missing header, an unknown field, a wrong publisher, an oversize payload.
Each one is refused and counted in the attempt's report; the valid messages around them are all
written, and the attempt's log is finished."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest
import zenoh
from masc_log_samples import sample_message

from masc.lab.recorder import LOGGED
from masc.runtime.bus import Bus, BusArgs, free_port, open_session
from masc.runtime.mcaplog import is_finished, read_log
from schemas import MAX_PAYLOAD_BYTES, TOPICS, RecorderReport, TrialConfig, TrialControl
from schemas.base import unstamped
from schemas.codec import encode

#: every payload is delivered (a burst of 64 KiB payloads would be dropped under congestion)
BLOCK = zenoh.CongestionControl.BLOCK

pytestmark = [pytest.mark.bus, pytest.mark.slow]

TRIAL = "bad-input"
#: topics the test publishes on as their publisher would (the runner's own are left to it)
FED = [k for k in LOGGED if k not in ("trial/control", "recorder/attempt")]


def _valid(key: str, seq: int) -> bytes:
    msg = sample_message(key, seq, 0.1 * seq)
    spec = TOPICS[key]
    source = next(p for p in spec.publishers if p != "*") if spec.publishers != ("*",) else "x"
    hdr = msg.header.model_copy(update={"seq": seq, "trial_id": TRIAL, "source": source})
    return encode(msg.model_copy(update={"header": hdr}))


def _bad(key: str, seq: int) -> dict[str, bytes]:
    good = json.loads(_valid(key, seq))

    def with_header(**kw: object) -> bytes:
        d = json.loads(json.dumps(good))
        d["header"].update(kw)
        return json.dumps(d).encode()

    no_header = {k: v for k, v in good.items() if k != "header"}
    bad = {
        "huge-time": with_header(t_mono_ns=2**70),
        "huge-seq": with_header(seq=2**70),
        "not-json": b"\x00\xffnot json",
        "no-header": json.dumps(no_header).encode(),
        "unknown-field": json.dumps({**good, "surprise": 1}).encode(),
        "publisher": with_header(source="intruder"),
        "oversize": b" " * (MAX_PAYLOAD_BYTES + 1),
    }
    if "*" in TOPICS[key].publishers:  # anyone may publish there (the display's page, ...)
        del bad["publisher"]
    return bad


def test_bad_input_on_every_topic_is_counted_and_the_log_goes_on(tmp_path):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    router = subprocess.Popen([sys.executable, "-m", "masc.runtime.router", "--listen", ep],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    router.stdout.readline()
    rec = subprocess.Popen(
        [sys.executable, "-m", "masc.lab.recorder", "--data", str(tmp_path), "--connect", ep],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        with open_session(BusArgs(connect=[ep])) as s:
            runner = Bus(s, "runner", TRIAL)
            reports = runner.inbox(["recorder/attempt"], any_trial=True)
            cfg = TrialConfig(trial_id=TRIAL)

            def say(command: str) -> None:
                runner.publish("trial/control", TrialControl(
                    header=unstamped(), command=command, config=cfg,
                    t0_mono_ns=time.monotonic_ns()), 0.0)  # fmt: skip

            def wait_for(state: str, timeout: float, command: str) -> RecorderReport:
                end, next_say = time.monotonic() + timeout, 0.0
                while time.monotonic() < end:
                    if time.monotonic() >= next_say:
                        say(command)
                        next_say = time.monotonic() + 0.5
                    for r in reports.poll():
                        if r.msg.state == state:
                            return r.msg
                        assert r.msg.state != "failed", r.msg.error
                    assert rec.poll() is None, rec.stdout.read()
                    time.sleep(0.02)
                raise AssertionError(f"no {state!r} report")

            status = runner.inbox(["system/status"], any_trial=True)
            end = time.monotonic() + 30.0
            while not any(r.msg.service == "recorder" for r in status.poll()):
                assert time.monotonic() < end and rec.poll() is None, "the recorder came up"
                time.sleep(0.1)
            status.undeclare()
            say("prepare")
            time.sleep(0.3)
            wait_for("recording", 30.0, "start")
            n_bad = 0
            for seq in range(1, 4):  # valid, then all the bad, then valid again, three rounds
                for key in FED:
                    s.put(f"masc/{key}", _valid(key, 10 * seq + 1), congestion_control=BLOCK)
                    for payload in _bad(key, 10 * seq + 2).values():
                        s.put(f"masc/{key}", payload, congestion_control=BLOCK)
                        n_bad += 1
                    s.put(f"masc/{key}", _valid(key, 10 * seq + 5), congestion_control=BLOCK)
                time.sleep(0.2)
            time.sleep(0.5)
            report = wait_for("finished", 30.0, "stop")
            reports.undeclare()
        assert rec.poll() is None, "the recorder is still running"
        refused = sum(report.refused.get(r, 0) for r in ("invalid", "oversize", "publisher"))
        assert refused == n_bad, report.refused
        assert report.refused.get("oversize", 0) == 3 * len(FED)
        closed = [k for k in FED if "*" not in TOPICS[k].publishers]
        assert report.refused.get("publisher", 0) == 3 * len(closed)
        log = tmp_path / "trial.mcap"
        assert is_finished(log)
        written: dict[str, list[int]] = {}
        for key, msg, _t in read_log(log, FED):
            written.setdefault(key, []).append(msg.header.seq)
        for key in FED:
            assert written.get(key) == [11, 15, 21, 25, 31, 35], key
    finally:
        for p in (rec, router):
            p.terminate()
            p.wait(10)
