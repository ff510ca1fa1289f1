"""The recorder: its own process in every real-time profile. Every logged topic of each attempt
goes into that attempt's MCAP file (the one log format, docs/log_format.md), with the attempt's
metadata (study, condition, pseudonymous participant code, attempt, software version);
``metrics.json`` is written when the attempt ends. Nothing is overwritten (files are created
exclusively) and both files are fsynced at the end of the attempt.

    python -m masc.lab.recorder --data DIR [bus flags]

An attempt is announced by the runner's ``trial/control`` prepare (its configuration and
``attempt.log_dir``, a relative folder under DIR checked by the schema), recorded from its start
and closed at stop / restart / abort, after a grace period for messages still in flight. The
recorder reports on ``recorder/attempt`` (recording, then finished with the metrics, or
failed). It never dies of a message: what the bus decoder refuses, what arrives for another
attempt, what the queue drops when it overflows and what the writer cannot write are counted
per reason, reported and printed.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.metadata
import json
import os
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from masc.lab.metrics import compute_metrics
from masc.runtime.bus import Bus, BusArgs, Received, add_bus_args, open_session
from masc.runtime.heartbeat import Beat
from masc.runtime.mcaplog import TrialLogWriter, trial_metadata
from masc.runtime.shell import EXIT_DEADLINE_S, StopFlag, status_message
from schemas import TOPICS, RecorderReport, TrialConfig, TrialControl, unstamped
from world.track import load_track

SERVICE = "recorder"
LOGGED = tuple(k for k, s in TOPICS.items() if s.logged)
#: after the end of an attempt, messages already on their way are still written for this long
GRACE_S = 0.3
#: a deque big enough for ~20 s of every logged topic (the recorder keeps up at far more)
QUEUE = 1 << 16


def software_version() -> str:
    try:
        return importlib.metadata.version("masc")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover - not installed
        return "unknown"


@dataclass
class Recording:
    trial_id: str
    config: TrialConfig
    ctl: TrialControl
    t0_ns: int = 0
    writer: TrialLogWriter | None = None
    path: Path | None = None
    ends_at: float | None = None  # monotonic time the grace period ends
    refused: Counter[str] = field(default_factory=Counter)
    base: dict[str, int] = field(default_factory=dict)  # bus refusals before the attempt
    count: int = 0
    error: str = ""


class Recorder:
    """The recorder's logic around its bus session (one attempt at a time)."""

    def __init__(
        self, bus: Bus, data: Path, refusals: Callable[[], dict[str, int]] | None = None
    ) -> None:
        """`refusals()`: the bus inbox's counts of what it refused or dropped, by reason."""
        self.bus = bus
        self.data = Path(data)
        self.refusals = refusals or (lambda: {})
        self.cur: Recording | None = None
        self.prepared: dict[str, TrialControl] = {}
        self.done: set[str] = set()
        self.other = Counter[str]()
        self.notes = Counter[str]()

    # -- control ---------------------------------------------------------------------------------

    def status(self) -> tuple[str, str]:
        """(trial, state) for `system/status`: ("", "running") while it records an attempt
        (its own status is not part of the attempt's log), else the newest attempt prepared
        ("ready": the runner waits for it; its log opens at its start), else ("", "idle")."""
        if self.cur is not None:
            return "", "running"
        if self.prepared:
            return next(reversed(self.prepared)), "ready"
        return "", "idle"

    def control(self, msg: TrialControl, now: float) -> None:
        trial = msg.header.trial_id
        if trial in self.done:
            return
        if msg.command == "prepare" and msg.config is not None:
            self.prepared[trial] = msg
        elif msg.command == "start":
            if self.cur is not None and self.cur.trial_id != trial:
                self.finish(now, force=True)  # a newer attempt supersedes an unclosed one
            if self.cur is None:
                prep = self.prepared.pop(trial, None)
                if prep is not None and prep.config is not None:
                    self.open(prep, msg.t0_mono_ns)
                elif msg.config is not None:
                    # started before this recorder was (it restarted during the attempt): the
                    # attempt's log is the previous file, cut; the runner must rerun it
                    lost = Recording(trial, msg.config, msg)
                    lost.error = "the recorder restarted during the attempt: its log is cut"
                    self.report("failed", lost)
                    self.done.add(trial)
        elif msg.command in ("stop", "restart", "abort"):
            cur = self.cur
            if cur is not None and cur.trial_id == trial and cur.ends_at is None:
                cur.ends_at = now + GRACE_S

    def open(self, prep: TrialControl, t0_ns: int) -> None:
        cfg = prep.config
        assert cfg is not None
        trial = prep.header.trial_id
        rec = Recording(trial, cfg, prep, t0_ns, base=self.refusals())
        self.cur = rec
        folder = self.data / prep.attempt.log_dir if prep.attempt.log_dir else self.data
        rec.path = folder / "trial.mcap"
        info = prep.attempt
        try:
            tr = load_track(cfg.track, cfg.obstacles, cfg.obstacle_count)
            md = trial_metadata(
                cfg,
                tr.obstacles_s,
                tr.length_m,
                participant=info.participant or None,
                extra={
                    "study": info.study,
                    "condition": info.condition,
                    "phase": info.phase,
                    "position": str(info.position),
                    "attempt": str(info.attempt),
                    "software_version": software_version(),
                },
            )
            rec.writer = TrialLogWriter(rec.path, md, fsync=False)
        except Exception as exc:  # an existing file, a full disk: the attempt fails, we don't
            rec.error = f"{type(exc).__name__}: {exc}"
            print(f"recorder: {trial}: cannot open {rec.path}: {rec.error}", file=sys.stderr)
            self.report("failed", rec)
            self.done.add(trial)
            self.cur = None
            return
        self.report("recording", rec)

    # -- data ------------------------------------------------------------------------------------

    def write(self, r: Received) -> None:
        rec = self.cur
        # a topic of every trial (the clocks, the stop, process states) goes into the log of the
        # attempt under way whatever trial it names
        ours = r.msg.header.trial_id == rec.trial_id if rec is not None else False
        if rec is None or rec.writer is None or not (ours or TOPICS[r.key].any_trial):
            self.other["other-trial"] += 1
            return
        try:
            rec.writer.write(r.key, r.msg, max(0, r.t_recv_mono_ns - rec.t0_ns))
            rec.count += 1
        except Exception as exc:  # never die of one message
            rec.refused["write-error"] += 1
            if self.notes[type(exc).__name__] == 0:
                print(f"recorder: cannot write a {r.key} message: {exc!r}", file=sys.stderr)
            self.notes[type(exc).__name__] += 1

    def due(self, now: float) -> bool:
        """The attempt under way has ended and its log is to be finished now."""
        rec = self.cur
        return rec is not None and rec.ends_at is not None and now >= rec.ends_at

    def finish(self, now: float, force: bool = False) -> None:
        rec = self.cur
        if rec is None or (not force and (rec.ends_at is None or now < rec.ends_at)):
            return
        self.cur = None
        self.done.add(rec.trial_id)
        if rec.writer is None or rec.path is None:
            return
        try:
            rec.writer.close(fsync=True)  # the end of an attempt goes to disk
            metrics = compute_metrics(rec.path)
            out = rec.path.with_name("metrics.json")
            with out.open("x") as fh:
                fh.write(json.dumps(metrics, indent=2, sort_keys=True, allow_nan=False) + "\n")
                fh.flush()
                os.fsync(fh.fileno())
        except Exception as exc:
            rec.error = f"{type(exc).__name__}: {exc}"
            print(f"recorder: {rec.trial_id}: {rec.error}", file=sys.stderr)
            self.report("failed", rec)
            return
        self.report("finished", rec, metrics)

    def report(self, state: str, rec: Recording, metrics: dict[str, Any] | None = None) -> None:
        refused = Counter(rec.refused)
        for key, n in self.refusals().items():
            if n > rec.base.get(key, 0):
                refused[key] += n - rec.base.get(key, 0)
        msg = RecorderReport(
            header=unstamped(valid=state != "failed"),
            state=state,  # type: ignore[arg-type]
            log_dir=rec.ctl.attempt.log_dir,
            messages=rec.count,
            refused=dict(refused),
            metrics=metrics or {},
            error=rec.error[:512],
        )
        self.bus.trial_id = rec.trial_id
        self.bus.publish("recorder/attempt", msg, 0.0)
        self.bus.trial_id = ""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc-recorder", description=__doc__.split("\n")[0])
    ap.add_argument("--data", default="runs", help="folder the attempts are written under")
    ap.add_argument("--trial-config", default=None, help="ignored (the runner announces trials)")
    add_bus_args(ap)
    a = ap.parse_args(argv)
    stop = StopFlag()
    stop.install(exit_deadline_s=EXIT_DEADLINE_S)
    bus_args = BusArgs.from_namespace(a)
    with open_session(bus_args) as session:
        bus = Bus(session, SERVICE, "", bus_args.namespace)
        ctl = bus.inbox(("trial/control",), any_trial=True)
        data = bus.inbox(LOGGED, maxlen=QUEUE, any_trial=True)

        def refusals() -> dict[str, int]:
            out = Counter[str]()
            for (_key, reason), n in data.reasons.items():
                out[reason] += n
            if data.dropped:
                out["overflow"] += data.dropped
            out.update(rec.other)
            return dict(out)

        rec = Recorder(bus, Path(a.data), refusals)
        bus.declare_alive()
        beat = Beat(bus, SERVICE)
        print(f"recorder: writing attempts under {Path(a.data).resolve()}", flush=True)
        next_status = 0.0
        try:
            while not stop.set:
                now = time.monotonic()
                beat()
                for r in ctl.poll():
                    if isinstance(r.msg, TrialControl):
                        before = len(rec.prepared)
                        rec.control(r.msg, now)
                        if len(rec.prepared) != before:
                            next_status = 0.0  # say at once that it is ready for it
                for r in data.poll():
                    rec.write(r)
                if rec.due(time.monotonic()):
                    # the log's fsync and its metrics block for seconds on a long attempt:
                    # announced, so that the supervisor does not take it for a hang
                    beat.busy()
                    rec.finish(time.monotonic())
                    beat.busy(0.0)
                if now >= next_status:
                    next_status = now + 1.0
                    # recording an attempt; or ready for the newest one prepared (the runner
                    # starts an attempt only once its recorder is: none runs unrecorded)
                    trial, state = rec.status()
                    st = status_message(None, None, None, 0.0, refusals(), dict(data.seqs.gaps),
                                        SERVICE, state)  # fmt: skip
                    bus.publish("system/status", st, 0.0, trial_id=trial)
                data.arrived.wait(0.01)
        finally:
            if rec.cur is not None:
                with contextlib.suppress(Exception):
                    rec.finish(time.monotonic(), force=True)
            bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
