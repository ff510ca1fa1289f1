"""Driving a session: the engine (masc.lab.session) asks, an executor runs its trials and a
participant answers. `run_session` is the one loop for `masc sim` and the experimenter service's
simulated sessions; a person's session goes through the same engine step by step from the API.

- `InProcessExecutor`: every attempt in this process (masc.lab.trial.run_inprocess), the cores of
  the process table; deterministic, faster than real time. A simulated participant's
  `ParticipantCore` is built with its carried `Individual` (what it learnt goes on to its next
  trial).
- `SimulatedParticipant`: consent, the surveys (from the participant model after a trial, from its
  own traits before and after the trials), the pedal.
- `Journal`: the engine's events appended to a JSON-lines file with an fsync each, so a killed run
  resumes from it (`Session.restore`).
- `RowsCsv`: trials.csv written row by row with the study's fixed columns.
"""

from __future__ import annotations

import csv
import json
import os
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from masc.lab.processes import build_core, core_entries
from masc.lab.session import (
    BreakDue,
    ConsentDue,
    Done,
    Outcome,
    Session,
    SetupDue,
    SurveyDue,
    TrialDue,
    attempt_dir,
    derived_seed,
)
from masc.runtime.core import Core, Inputs, Output
from schemas import VehicleEvent
from schemas.survey import SurveyAnswer

#: the simulated participant's stream of its pupil baseline recordings
_PUPIL_SEED = 0xB1


class ObstacleWatch(Core):
    """The experimenter's eye on the run: the attempt is over once an obstacle is hit (the barrel
    explodes on screen), so that it can be restarted."""

    name = "restart_watch"
    period_s = 0.01
    inputs = ("vehicle/event",)
    outputs = ()

    def __init__(self) -> None:
        self.hit = False

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        for ev in inp.drain("vehicle/event"):
            if isinstance(ev, VehicleEvent) and ev.kind == "obstacle_hit":
                self.hit = True
        return []

    def done(self) -> bool:
        return self.hit


@dataclass
class AttemptResult:
    outcome: Outcome
    trial_dir: Path
    sim_s: float
    wall_s: float
    stopped_by: str


class SimulatedParticipant:
    """The simulated participant as the session meets it."""

    def __init__(self, session: Session, population: str = "default") -> None:
        from services.participant.params import Individual, load_participant_params

        self.individual = Individual.draw(
            load_participant_params(), population, session.participant_seed
        )
        self.seed = session.participant_seed
        self.core: Any = None  # its ParticipantCore of the last trial driven
        #: its answers to the trial just driven (the model's values: TLX, workload, trust)
        self.trial_values: dict[str, float] | None = None
        # what it learnt and felt before a restore (the engine's journal notes)
        for note in session.notes:
            if "participant_memory" in note:
                self.individual.experience = dict(note["participant_memory"])
            if note.get("trial_values") is not None:
                self.trial_values = dict(note["trial_values"])

    def consent(self) -> bool:
        return True

    def pupil_baseline(self, detail: dict[str, Any]) -> tuple[dict[str, Any], bool]:
        """The baseline step with its own eyes: looking at the road, no task, recorded as the
        session asks (masc.lab.pupil)."""
        from masc.lab.pupil import simulated_step
        from schemas import TOPICS

        seed = derived_seed(self.seed, _PUPIL_SEED)
        rate = 1.0 / TOPICS["eyes/gaze"].period_s
        n, secs = int(detail.get("recordings", 2)), float(detail.get("seconds", 30.0))
        return simulated_step(self.individual.eyes, seed, n, secs, rate)

    def answer(self, due: SurveyDue) -> list[SurveyAnswer]:
        from services.participant.experience import answer_pages, page_stream

        pages = [(p.survey, p.half, p.pairwise) for p in due.pages]
        if due.phase == "trial" and self.trial_values is None:
            raise RuntimeError(f"{due.step}: no trial was driven before its survey")
        rng = page_stream(self.seed, due.step)
        values = self.trial_values if due.phase == "trial" else None
        return answer_pages(pages, values, self.individual, rng)

    def after_attempt(self, session: Session) -> None:
        """What it learnt in the attempt goes with it to the next one, and what it would answer
        about it is made up now; both go into the journal, so that a resumed run carries them."""
        if self.core is not None:
            self.trial_values = self.core.survey()  # (survey() also remembers)
        session.note(
            participant_memory=dict(self.individual.experience), trial_values=self.trial_values
        )


class InProcessExecutor:
    """Attempts in this process, logs under `out` (masc.lab.session.attempt_dir)."""

    def __init__(self, out: Path, participant: SimulatedParticipant | None = None) -> None:
        self.out = Path(out)
        self.participant = participant

    def cores(self, due: TrialDue) -> tuple[list[Core], ObstacleWatch | None]:
        from services.participant.core import ParticipantCore

        cfg = due.config
        cores: list[Core] = []
        for e in core_entries(cfg):
            if e.name == "participant" and self.participant is not None:
                core = ParticipantCore(cfg, individual=self.participant.individual)
                self.participant.core = core
                cores.append(core)
            else:
                cores.append(build_core(e.name, cfg))
        watch = ObstacleWatch() if due.stop_on_hit else None
        if watch is not None:
            cores.append(watch)
        return cores, watch

    def setup(self, due: SetupDue) -> tuple[dict[str, Any], bool]:
        """Set-up steps of a simulated station: the pupil baseline from the simulated
        participant's eyes; the wheel and the tracker's calibration have nothing to measure."""
        if due.step == "pupil_baseline" and self.participant is not None:
            return self.participant.pupil_baseline(due.detail)
        return {"simulated": True}, True

    def run(self, due: TrialDue, participant: str) -> AttemptResult:
        from masc.lab.trial import run_inprocess

        trial_dir = self.out / attempt_dir(participant, due.trial_id)
        cores, watch = self.cores(due)
        res = run_inprocess(due.config, trial_dir, cores=cores)
        hit = bool(res.metrics.get("obstacles_hit") or 0) or (watch is not None and watch.hit)
        return AttemptResult(
            Outcome(res.metrics, obstacle_hit=hit), trial_dir, res.sim_s, res.wall_s, res.stopped_by
        )


class Journal:
    """A session's events, one JSON object a line, each fsynced before the run goes on."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)

    def read(self) -> list[dict[str, Any]]:
        if not self.path.exists():
            return []
        out = []
        for line in self.path.read_text().splitlines():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                break  # a torn last line (killed mid-write): everything before it stands
        return out

    def rewrite(self, events: Iterable[dict[str, Any]]) -> None:
        """Replace the file (atomically) with `events`."""
        tmp = self.path.with_suffix(self.path.suffix + ".tmp")
        with tmp.open("w") as fh:
            for ev in events:
                fh.write(json.dumps(ev, sort_keys=True) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        tmp.replace(self.path)

    def append(self, events: Iterable[dict[str, Any]]) -> None:
        events = list(events)
        if not events:
            return
        with self.path.open("a") as fh:
            for ev in events:
                fh.write(json.dumps(ev, sort_keys=True) + "\n")
            fh.flush()
            os.fsync(fh.fileno())


class RowsCsv:
    """A CSV file written row by row: the header first (the study's fixed columns), each row
    flushed and fsynced as it comes. Keys a row has beyond the columns are refused."""

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path = Path(path)
        self.columns = list(columns)

    def start(self, rows: Iterable[dict[str, Any]] = ()) -> None:
        """Write the header and `rows` (replacing the file atomically)."""
        tmp = self.path.with_suffix(self.path.suffix + ".tmp")
        with tmp.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=self.columns)
            w.writeheader()
            for r in rows:
                w.writerow(self._cells(r))
            fh.flush()
            os.fsync(fh.fileno())
        tmp.replace(self.path)

    def _cells(self, row: dict[str, Any]) -> dict[str, Any]:
        extra = sorted(set(row) - set(self.columns))
        if extra:
            raise ValueError(f"{self.path.name}: row has columns {extra} not in the header")
        return {k: ("" if row.get(k) is None else row.get(k)) for k in self.columns}

    def append(self, row: dict[str, Any]) -> None:
        with self.path.open("a", newline="") as fh:
            csv.DictWriter(fh, fieldnames=self.columns).writerow(self._cells(row))
            fh.flush()
            os.fsync(fh.fileno())


def training_columns(rows: Iterable[dict[str, Any]]) -> list[str]:
    from masc.lab.metrics import METRIC_KEYS

    cols = ["participant", "trial_index", "label", "kind", *METRIC_KEYS, "log"]
    for r in rows:
        cols += [k for k in r if k not in cols]
    return cols


@dataclass
class SessionStats:
    sim_s: float = 0.0
    wall_s: float = 0.0
    restarts: int = 0


def run_session(
    session: Session,
    executor: InProcessExecutor,
    participant: SimulatedParticipant,
    journal: Journal | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    on_trial: Callable[[TrialDue, AttemptResult], None] | None = None,
) -> SessionStats:
    """Drive `session` to its end: every step answered by the simulated participant, every trial
    run by the executor, every event journaled before the next step, every completed trials.csv
    row handed to `on_row` as soon as it is complete."""
    stats = SessionStats()
    saved = len(session.journal)
    emitted = {r["trial_index"] for r in session.rows()}

    def commit() -> None:
        nonlocal saved
        if journal is not None:
            journal.append(session.journal[saved:])
        saved = len(session.journal)
        for r in session.rows():
            if r["trial_index"] not in emitted:
                emitted.add(r["trial_index"])
                if on_row is not None:
                    on_row(r)

    while True:
        due = session.next()
        if isinstance(due, Done):
            break
        if isinstance(due, ConsentDue):
            session.consent(participant.consent())
        elif isinstance(due, SetupDue):
            result, ok = executor.setup(due)
            if not ok:  # in silico a step fails the same way again: never loop on it
                raise RuntimeError(f"set-up step {due.step} failed: {result.get('error', result)}")
            session.setup(due.step, result, ok)
        elif isinstance(due, SurveyDue):
            session.survey(due.step, participant.answer(due))
        elif isinstance(due, BreakDue):
            session.break_done()
        elif isinstance(due, TrialDue):
            session.begin(due.trial_id)
            commit()  # the attempt is journaled before it runs
            t0 = time.perf_counter()
            res = executor.run(due, session.participant)
            stats.sim_s += res.sim_s
            stats.wall_s += time.perf_counter() - t0
            verdict = session.outcome(due.trial_id, res.outcome)
            stats.restarts += verdict == "restart"
            participant.after_attempt(session)
            if on_trial is not None:
                on_trial(due, res)
        commit()
    commit()
    return stats
