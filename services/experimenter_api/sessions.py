"""Sessions of the experimenter service: the session engine with a person (or a simulated
participant), persisted event by event.

Every request becomes an engine call; the events it produces are committed to the store before
anything acts on them (a trial's ``begin`` is in the journal before its processes are told to
prepare), so a service killed at any moment resumes exactly where it was: the engine is the
replay of its journal, an attempt under way at the crash is kept, flagged ``interrupted`` and run
again as the next attempt, and no answer that was acknowledged is lost.

Trials run in a worker thread per session through an executor: the real-time executor on the
deployment (people, or the simulated participant in real time), or the in-process executor
(simulated participants in silico: the same `run_session` loop as `masc sim`).
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from masc.lab.realtime import AttemptControl, RealtimeExecutor
from masc.lab.runner import InProcessExecutor, SimulatedParticipant, run_session
from masc.lab.session import (
    Done,
    Session,
    SessionError,
    SetupDue,
    SurveyDue,
    TrialDue,
    attempt_dir,
)
from masc.lab.studies import Study, StudyError, list_studies, load_study
from schemas import AttemptInfo
from schemas.survey import SurveyAnswer

from .store import Store

Kind = Literal["human", "simulated"]
ExecutorKind = Literal["realtime", "inprocess"]


class Busy(SessionError):
    """The session's trial worker is running an attempt."""


@dataclass
class Live:
    """A session in memory: its engine and what runs it."""

    sid: int
    engine: Session
    kind: str
    executor: str
    options: dict[str, Any]
    lock: threading.RLock = field(default_factory=threading.RLock)
    worker: threading.Thread | None = None
    control: AttemptControl | None = None
    running: TrialDue | None = None
    phase: str = "idle"  # idle | preparing | armed | running | closing | simulating
    error: str = ""
    last_result: dict[str, Any] = field(default_factory=dict)
    #: a set-up step being measured: its step and progress (the pupil baseline's recording,
    #: elapsed time, samples)
    measuring: dict[str, Any] = field(default_factory=dict)


class SessionManager:
    def __init__(
        self,
        store: Store,
        data: Path,
        realtime: Callable[[], RealtimeExecutor] | None = None,
    ) -> None:
        """`realtime()` gives the service's real-time executor (None: in-process only)."""
        self.store = store
        self.data = Path(data)
        self.realtime = realtime
        self._live: dict[int, Live] = {}
        self._lock = threading.Lock()
        self._rt_lock = threading.Lock()  # one real-time attempt at a time on the rig

    # -- studies ----------------------------------------------------------------------------------

    def study(self, name: str) -> Study:
        custom = self.store.studies()
        if name in custom:
            return Study.model_validate(custom[name])
        if name in list_studies():
            return load_study(name)
        raise StudyError(f"no study {name!r}: presets {list_studies()}, custom {sorted(custom)}")

    def study_names(self) -> list[str]:
        return sorted(set(list_studies()) | set(self.store.studies()))

    # -- sessions ---------------------------------------------------------------------------------

    def create(
        self,
        participant: str,
        study: str,
        seed: int,
        kind: Kind,
        executor: ExecutorKind,
        options: dict[str, Any],
    ) -> tuple[int, str]:
        st = self.study(study)
        over = dict(options.get("overrides", {}))
        over.setdefault("driver", "model" if kind == "simulated" else "human")
        over.setdefault("mode", "realtime" if executor == "realtime" else "inprocess")
        options = {**options, "overrides": over}
        # the engine refuses a bad code or setting before anything is stored
        Session(st, participant, seed, training=options.get("training", True), overrides=over)
        if kind == "human" and executor == "inprocess":
            raise SessionError("a person's trials run in real time (executor realtime)")
        if not self.store.has_participant(participant):
            raise SessionError(f"no participant {participant}: add it first")
        sid, token = self.store.add_session(participant, study, seed, kind, executor, options)
        self.store.log("experimenter", "session-created", {"study": study, "kind": kind}, sid)
        return sid, token

    def live(self, sid: int) -> Live:
        with self._lock:
            lv = self._live.get(sid)
            if lv is not None:
                return lv
            row = self.store.session(sid)
            st = self.study(row["study"])
            opts = row["options"]
            journal = self.store.journal(sid)
            eng = Session.restore(
                st,
                row["participant"],
                row["seed"],
                journal,
                interrupted="rerun",
                training=opts.get("training", True),
                overrides=opts.get("overrides", {}),
            )
            # an attempt that was under way when the service stopped: its outcome goes on file
            self.store.append(sid, eng.journal[len(journal) :])
            lv = Live(sid, eng, row["kind"], row["executor"], opts)
            self._live[sid] = lv
            return lv

    def _commit(self, lv: Live, before: int, submission: tuple[str, str] | None = None) -> None:
        self.store.append(lv.sid, lv.engine.journal[before:], submission)
        d = lv.engine.next()
        if isinstance(d, Done):
            self.store.set_ended(lv.sid, d.reason)

    def act(self, sid: int, fn: Callable[[Session], Any], actor: str, action: str) -> Any:
        """Run one engine call for a request and commit what it journaled."""
        lv = self.live(sid)
        with lv.lock:
            busy = lv.worker is not None and lv.worker.is_alive()
            if busy and action not in ("restart", "abort"):
                raise Busy(f"session {sid} is running an attempt ({lv.phase})")
            before = len(lv.engine.journal)
            out = fn(lv.engine)
            self._commit(lv, before)
        self.store.log(actor, action, {}, sid)
        return out

    # -- the participant's answers ----------------------------------------------------------------

    def consent(self, sid: int, given: bool) -> None:
        self.act(sid, lambda s: s.consent(given), "participant", "consent")

    def survey(self, sid: int, step: str, answers: list[SurveyAnswer], key: str) -> bool:
        """Submit survey step `step`; False when `key` was submitted before (stored once)."""
        lv = self.live(sid)
        with lv.lock:
            if self.store.submitted(sid, key) is not None:
                return False
            before = len(lv.engine.journal)
            lv.engine.survey(step, answers)
            self._commit(lv, before, submission=(key, step))
        return True

    # -- trials -----------------------------------------------------------------------------------

    def start_trial(self, sid: int, start_on: str = "pedal") -> TrialDue:
        """Begin the attempt that is due and run it in the session's worker."""
        lv = self.live(sid)
        with lv.lock:
            if lv.worker is not None and lv.worker.is_alive():
                raise Busy(f"session {sid} is running an attempt ({lv.phase})")
            if lv.kind == "simulated" and lv.executor == "inprocess":
                raise SessionError("an in-silico session runs by itself: POST .../simulate")
            due = lv.engine.next()
            if not isinstance(due, TrialDue):
                raise SessionError(f"no trial is due now: {due.kind} is")
            if self.realtime is None:
                raise SessionError("this service runs no deployment (started without a profile)")
            before = len(lv.engine.journal)
            lv.engine.begin(due.trial_id)
            self._commit(lv, before)  # journaled before the services are told anything
            lv.control = AttemptControl()
            lv.running = due
            lv.phase = "preparing"
            lv.error = ""
            lv.worker = threading.Thread(
                target=self._run_realtime, args=(lv, due, start_on), daemon=True,
                name=f"session-{sid}-{due.trial_id}",
            )  # fmt: skip
            lv.worker.start()
        self.store.log("experimenter", "trial-start", {"trial": due.trial_id}, sid)
        return due

    def _run_realtime(self, lv: Live, due: TrialDue, start_on: str) -> None:
        assert self.realtime is not None and lv.control is not None
        part = lv.engine.participant
        info = AttemptInfo(
            study=lv.engine.study.name,
            condition=due.label if due.phase == "trial" else "",
            participant=part,
            phase=due.phase,
            position=due.position,
            attempt=due.attempt,
            log_dir=str(attempt_dir(part, due.trial_id)),
        )
        res = None
        try:
            with self._rt_lock:
                ex = self.realtime()
                ex.start_on = start_on  # type: ignore[assignment]
                lv.phase = "running"
                res = ex.run(due, info, lv.control)
        except Exception as exc:  # the attempt is interrupted, never the service
            lv.error = f"{type(exc).__name__}: {exc}"
            traceback.print_exc()
        with lv.lock:
            before = len(lv.engine.journal)
            if res is not None and res.ended_by == "restart":
                lv.engine.restart(res.reason)
            elif res is not None and res.ended_by == "abort":
                lv.engine.abort(res.reason)
            elif res is None:
                from masc.lab.session import Outcome

                lv.engine.outcome(due.trial_id, Outcome({}, interrupted=True))
            else:
                lv.engine.outcome(due.trial_id, res.outcome)
            self._commit(lv, before)
            lv.last_result = {
                "trial": due.trial_id,
                "ended_by": res.ended_by if res is not None else "error",
                "reason": res.reason if res is not None else lv.error,
                "metrics": res.outcome.metrics if res is not None else {},
                "times": res.times if res is not None else {},
            }
            lv.running = None
            lv.control = None
            lv.phase = "idle"

    def control(self, sid: int, command: Literal["start", "restart", "abort", "stop"],
                reason: str = "") -> None:  # fmt: skip
        """An experimenter's command for the attempt under way; with no attempt under way,
        restart/abort/skip act on the session itself."""
        lv = self.live(sid)
        with lv.lock:
            ctl = lv.control
        if ctl is not None:
            ctl.request(command, reason)
            self.store.log("experimenter", f"trial-{command}", {"reason": reason}, sid)
            return
        if command == "abort":
            self.act(sid, lambda s: s.abort(reason), "experimenter", "abort")
        elif command == "restart":
            self.act(sid, lambda s: s.restart(reason), "experimenter", "restart")
        else:
            raise SessionError(f"no attempt under way to {command}")

    # -- set-up steps measured on the rig ---------------------------------------------------------

    def measure(
        self,
        sid: int,
        step: str,
        fn: Callable[[Callable[[dict[str, Any]], None]], tuple[dict[str, Any], bool]],
    ) -> None:
        """Measure set-up step `step` in the session's worker: `fn(progress)` returns the
        step's result and whether it passed; the step is journaled when it ends (a failed one
        stays due, to be repeated). Progress is in the session's state (`measuring`)."""
        lv = self.live(sid)
        with lv.lock:
            if lv.worker is not None and lv.worker.is_alive():
                raise Busy(f"session {sid} is busy ({lv.phase})")
            due = lv.engine.next()
            if not isinstance(due, SetupDue) or due.step != step:
                raise SessionError(f"set-up step {step!r} is not due now: {describe(due)}")
            lv.phase = "measuring"
            lv.error = ""
            lv.measuring = {"step": step}
            lv.worker = threading.Thread(
                target=self._measure, args=(lv, step, fn), daemon=True, name=f"setup-{sid}-{step}"
            )
            lv.worker.start()
        self.store.log("experimenter", f"setup-{step}-measure", {}, sid)

    def _measure(
        self,
        lv: Live,
        step: str,
        fn: Callable[[Callable[[dict[str, Any]], None]], tuple[dict[str, Any], bool]],
    ) -> None:
        try:
            result, ok = fn(lambda p: lv.measuring.update(p))
        except Exception as exc:  # the step fails, never the service
            result, ok = {"error": f"{type(exc).__name__}: {exc}"}, False
            traceback.print_exc()
        with lv.lock:
            try:
                before = len(lv.engine.journal)
                lv.engine.setup(step, result, ok)
                self._commit(lv, before)
                if not ok:
                    lv.error = f"set-up {step} not passed: {result.get('error', '')}"
            except SessionError as exc:  # aborted (the participant withdrew) while it measured
                lv.error = f"set-up {step} not kept: {exc}"
            finally:
                lv.measuring = {}
                lv.phase = "idle"
        self.store.log("experimenter", f"setup-{step}", {"ok": ok}, lv.sid)

    def wait_idle(self, sid: int, timeout_s: float = 600.0) -> None:
        lv = self.live(sid)
        w = lv.worker
        if w is not None:
            w.join(timeout_s)

    # -- in silico --------------------------------------------------------------------------------

    def simulate(self, sid: int, population: str = "default") -> None:
        """Run a simulated participant's whole session in this service, in-process: the same
        `run_session` loop as `masc sim` (its trials.csv rows are the same for a seed)."""
        lv = self.live(sid)
        with lv.lock:
            if lv.kind != "simulated" or lv.executor != "inprocess":
                raise SessionError("only an in-silico session (simulated, inprocess) simulates")
            if lv.worker is not None and lv.worker.is_alive():
                raise Busy(f"session {sid} is running ({lv.phase})")
            lv.phase = "simulating"
            lv.worker = threading.Thread(
                target=self._simulate, args=(lv, population), daemon=True, name=f"sim-{sid}"
            )
            lv.worker.start()

    def _simulate(self, lv: Live, population: str) -> None:
        sm = self

        class StoreJournal:
            def append(self, events: Any) -> None:
                events = list(events)
                with lv.lock:
                    sm.store.append(lv.sid, events)

        try:
            part = SimulatedParticipant(lv.engine, population)
            ex = InProcessExecutor(self.data, part)
            run_session(lv.engine, ex, part, StoreJournal())  # type: ignore[arg-type]
            d = lv.engine.next()
            if isinstance(d, Done):
                self.store.set_ended(lv.sid, d.reason)
        except Exception as exc:
            lv.error = f"{type(exc).__name__}: {exc}"
            traceback.print_exc()
        finally:
            lv.phase = "idle"

    # -- views ------------------------------------------------------------------------------------

    def state(self, sid: int) -> dict[str, Any]:
        lv = self.live(sid)
        with lv.lock:
            eng = lv.engine
            due = eng.next()
            return {
                "id": sid,
                "participant": eng.participant,
                "study": eng.study.name,
                "kind": lv.kind,
                "executor": lv.executor,
                "due": describe(due),
                "progress": eng.progress(),
                "phase": lv.phase,
                "measuring": dict(lv.measuring),
                "running": lv.running.trial_id if lv.running is not None else None,
                "error": lv.error,
                "last_result": lv.last_result,
                "order": eng.order,
                "participant_seed": eng.participant_seed,
                "consent": consent_state(eng),
                #: results of the set-up steps so far (the last try of each)
                "setup": {x.setup: x.result for x in eng.slots if x.kind == "setup" and x.result},
            }

    def attempts(self, sid: int) -> list[dict[str, Any]]:
        lv = self.live(sid)
        with lv.lock:
            out = []
            for s in lv.engine.slots:
                for a in s.attempts:
                    out.append(
                        {
                            "slot": s.id,
                            "phase": s.phase,
                            "position": s.position,
                            "label": s.label,
                            "trial_id": a.trial_id,
                            "attempt": a.attempt,
                            "state": a.state,
                            "flags": a.flags,
                            "metrics": a.metrics,
                            "log": str(attempt_dir(lv.engine.participant, a.trial_id)),
                        }
                    )
            return out

    def rows(self, study: str) -> tuple[list[str], list[dict[str, Any]], list[dict[str, Any]]]:
        """trials.csv columns and rows, and surveys.csv rows, of every session of `study`."""
        cols = Session(self.study(study), "sub-01", 0).trial_columns()
        rows: list[dict[str, Any]] = []
        surveys: list[dict[str, Any]] = []
        for s in self.store.sessions():
            if s["study"] != study:
                continue
            lv = self.live(int(s["id"]))
            with lv.lock:
                rows += lv.engine.rows()
                surveys += [{"session": lv.sid, **r} for r in lv.engine.survey_rows()]
        rows.sort(key=lambda r: (r["participant"], r["trial_index"]))
        return cols, rows, surveys

    def wait(self, sid: int, until: Callable[[dict[str, Any]], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if until(self.state(sid)):
                return True
            time.sleep(0.05)
        return False


def consent_state(eng: Session) -> str:
    """given, pending, refused, or not-asked (the study asks for none)."""
    slot = next((x for x in eng.slots if x.kind == "consent"), None)
    if slot is None:
        return "not-asked"
    if slot.done:
        return "given"
    return "refused" if eng.ended is not None and eng.ended.reason == "no-consent" else "pending"


def describe(due: Any) -> dict[str, Any]:
    """What is due, as JSON for the pages."""
    d: dict[str, Any] = {"kind": due.kind}
    if isinstance(due, SurveyDue):
        d.update(
            step=due.step,
            phase=due.phase,
            position=due.position,
            pages=[{"survey": p.survey, "half": p.half, "pairwise": p.pairwise} for p in due.pages],
        )
    elif isinstance(due, TrialDue):
        d.update(
            trial_id=due.trial_id,
            phase=due.phase,
            position=due.position,
            attempt=due.attempt,
            label=due.label,
            training_kind=due.training_kind,
            track=due.config.track,
            # the session's pupil baseline the attempt runs with (None: calibrated in the trial)
            pupil_baseline=pb.model_dump() if (pb := due.config.pupil_baseline) else None,
        )
    elif isinstance(due, Done):
        d.update(reason=due.reason, detail=due.detail)
    elif hasattr(due, "step"):
        d.update(step=due.step, detail=getattr(due, "detail", {}))
    elif hasattr(due, "after"):
        d.update(after=due.after)
    return d
