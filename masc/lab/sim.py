"""In-silico studies: simulated participants through a study's sessions, faster than real time.

``masc sim --study NAME --participants N --seed S --out DIR [--jobs J] [--no-training] [--report]``
``masc sim --resume DIR``

Each simulated participant k (0-based; code sub-<k+1>) goes through its session as the session
engine lays it out (masc.lab.session: consent, demographics, set-up, the sickness questionnaire,
the training phases unless --no-training, its Latin-square order with the surveys after each
trial, the questionnaire after), every trial in-process (masc.lab.runner.InProcessExecutor:
deterministic, no bus), every answer from the simulated participant model. The engine's restart
rule restarts a trial in which an obstacle is hit (at most ``restart.max_restarts`` times); the
same participant (its individual parameters and what it learnt) carries across its trials. A
person's session in the lab goes through the same engine (the experimenter service).

Outputs:
- ``DIR/logs/<participant>/<trial_id>/`` the trial log (trial.mcap) and metrics.json of every
  attempt;
- ``DIR/trials.csv``: one row per completed (kept) trial: participant, trial_index, condition,
  one column per factor, every key of metrics.json, restarts, tlx_raw, the six TLX subscales,
  workload_scale, trust_scale, bookkeeping (attempt, track, seed, participant_seed, and log: the
  trial's MCAP file relative to DIR), then the study's extra survey columns; written row by row;
- ``DIR/training.csv``: the same for the training trials; ``DIR/surveys.csv``: every answered
  survey page with its items and scores;
- ``DIR/journal/<participant>.jsonl``: the session engine's events (``--resume DIR`` replays them
  and carries on: an attempt under way when the run was killed runs again the same);
- ``DIR/study.json``: the design for the analysis; ``DIR/sim.json``: the run's options, timing
  and restart counts.

``--max-time-s`` caps every trial's simulated time (smoke tests and benchmarks only: capped
trials do not reach the finish and their metrics are not the study's).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import shutil
import sys
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from masc.lab.cliargs import choices_of
from masc.lab.runner import (
    InProcessExecutor,
    Journal,
    RowsCsv,
    SimulatedParticipant,
    run_session,
    training_columns,
)
from masc.lab.session import Session, TrialDue, attempt_dir
from masc.lab.studies import Study, StudyError, load_study, participant_label
from masc.runtime.config import settings
from schemas import TrialConfig


@dataclass(frozen=True)
class SimOptions:
    study: str
    seed: int
    out: str
    training: bool = True
    population: str = "default"
    max_time_s: float | None = None
    autonomy: str | None = None
    workload: str | None = None


def _overrides(o: SimOptions) -> dict[str, Any]:
    d: dict[str, Any] = {"driver": "model", "mode": "inprocess", "population": o.population}
    if o.max_time_s is not None:
        d["max_time_s"] = o.max_time_s
    if o.autonomy is not None:
        d["autonomy"] = o.autonomy
    if o.workload is not None:
        d["workload"] = o.workload
    return d


def new_session(study: Study, who: str, opts: SimOptions) -> Session:
    return Session(study, who, opts.seed, training=opts.training, overrides=_overrides(opts))


def restore_session(study: Study, who: str, opts: SimOptions, journal: Journal) -> Session:
    """The participant's session from its journal; an attempt it was killed in runs again the
    same (its partial log is moved aside)."""
    events = journal.read()
    s = Session.restore(
        study,
        who,
        opts.seed,
        events,
        interrupted="discard",
        training=opts.training,
        overrides=_overrides(opts),
    )
    if len(s.journal) != len(events):
        journal.rewrite(s.journal)
    due = s.next()
    if isinstance(due, TrialDue):
        partial = Path(opts.out) / attempt_dir(who, due.trial_id)
        if partial.exists():
            k = 1
            while (aside := partial.with_name(f"{partial.name}.partial{k}")).exists():
                k += 1
            shutil.move(str(partial), str(aside))
    return s


def run_participant(k: int, n: int, opts: SimOptions, ticks: Any = None) -> dict[str, Any]:
    """Everything participant k (0-based, code sub-<k+1>) does in the study, through the session
    engine; rows for trials.csv, training.csv and surveys.csv."""
    study = load_study(opts.study)
    who = participant_label(k, n)
    journal = Journal(Path(opts.out) / "journal" / f"{who}.jsonl")
    session = restore_session(study, who, opts, journal) if journal.path.exists() else None
    if session is None:
        session = new_session(study, who, opts)
    participant = SimulatedParticipant(session, opts.population)
    executor = InProcessExecutor(Path(opts.out), participant)

    def on_trial(due: TrialDue, _res: Any) -> None:
        if ticks is not None and due.attempt == 0:
            ticks.put(("tick", 1))

    def on_row(row: dict[str, Any]) -> None:
        if ticks is not None:
            ticks.put(("row", row))

    stats = run_session(session, executor, participant, journal, on_row, on_trial)
    return {
        "participant": who,
        "rows": session.rows(),
        "training_rows": session.training_rows(),
        "survey_rows": session.survey_rows(),
        "restarts": sum(s.restarts for s in session.slots),
        "sim_s": stats.sim_s,
        "wall_s": stats.wall_s,
        "ended": session.next().kind,
    }


def _worker(args: tuple[int, int, SimOptions, Any]) -> dict[str, Any]:
    return run_participant(*args)


def _write_csv(path: Path, rows: list[dict[str, Any]], first: list[str]) -> None:
    cols = list(first)
    for r in rows:
        cols += [k for k in r if k not in cols]
    RowsCsv(path, cols).start(rows)


def _row_key(r: dict[str, Any]) -> tuple[str, int]:
    return (str(r["participant"]), int(r["trial_index"]))


RUN_FILE = "run.json"


def run_study(
    study: Study, participants: int, opts: SimOptions, jobs: int = 1, progress: bool = True
) -> dict[str, Any]:
    """Run the whole in-silico study; returns the summary written to DIR/sim.json.

    trials.csv grows row by row as trials complete (its columns fixed by the study before the
    first row); once every participant is done it is rewritten in participant order, so the file
    does not depend on which worker finished first. Each participant's session is journaled in
    DIR/journal/, so a killed run resumes (`masc sim --resume DIR`) where it was."""
    from tqdm import tqdm

    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.json").write_text(json.dumps(study.design(), indent=2))
    run = {"options": asdict(opts), "participants": participants, "settings": settings()}
    (out / RUN_FILE).write_text(json.dumps(run, indent=2))
    columns = new_session(study, participant_label(0, participants), opts).trial_columns()
    # rows of sessions already journaled (a resumed run) come first
    done_rows: list[dict[str, Any]] = []
    for k in range(participants):
        who = participant_label(k, participants)
        j = Journal(out / "journal" / f"{who}.jsonl")
        if j.path.exists():
            done_rows += restore_session(study, who, opts, j).rows()
    trials_csv = RowsCsv(out / "trials.csv", columns)
    trials_csv.start(sorted(done_rows, key=_row_key))
    seen = {_row_key(r) for r in done_rows}

    def take(msg: tuple[str, Any]) -> None:
        kind, val = msg
        if kind == "tick":
            bar.update(val)
        elif _row_key(val) not in seen:
            seen.add(_row_key(val))
            trials_csv.append(val)

    # the training phases count in the progress too (they are a good part of the time)
    per_participant = len(study.condition_ids) + (len(study.training) if opts.training else 0)
    total = participants * per_participant
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []
    bar = tqdm(
        total=total, unit="trial", desc=f"sim {study.name}", disable=not progress, file=sys.stderr
    )
    if jobs <= 1:
        q: Any = _Direct(take)
        for k in range(participants):
            results.append(run_participant(k, participants, opts, q))
    else:
        ctx = mp.get_context("spawn")
        with ctx.Manager() as mgr:
            q = mgr.Queue()
            stop = threading.Event()

            def pump() -> None:
                while not stop.is_set() or not q.empty():
                    try:
                        take(q.get(timeout=0.2))
                    except Exception:
                        continue

            th = threading.Thread(target=pump, daemon=True)
            th.start()
            with ctx.Pool(jobs) as pool:
                results = pool.map(
                    _worker, [(k, participants, opts, q) for k in range(participants)]
                )
            stop.set()
            th.join()
    bar.close()
    wall = time.perf_counter() - t0
    results.sort(key=lambda r: r["participant"])
    rows = [r for res in results for r in res["rows"]]
    trials_csv.start(sorted(rows, key=_row_key))
    train = [r for res in results for r in res["training_rows"]]
    if train:
        RowsCsv(out / "training.csv", training_columns(train)).start(train)
    surveys = [r for res in results for r in res["survey_rows"]]
    if surveys:
        _write_csv(out / "surveys.csv", surveys, SURVEY_ROW_FIRST)
    sim_s = sum(r["sim_s"] for r in results)
    summary = {
        "study": study.name,
        "participants": participants,
        "seed": opts.seed,
        "jobs": jobs,
        "training": opts.training,
        "population": opts.population,
        "max_time_s": opts.max_time_s,
        "autonomy": opts.autonomy,
        "workload": opts.workload,
        "settings": settings(),  # --set tuning changes in force
        "trials": len(rows),
        "restarts": sum(r["restarts"] for r in results),
        "sessions_ended": {r["participant"]: r["ended"] for r in results},
        "simulated_s": sim_s,
        "wall_s": wall,
        "speed_vs_real_time": sim_s / wall if wall > 0 else None,
        "trial_wall_s_sum": sum(r["wall_s"] for r in results),
    }
    (out / "sim.json").write_text(json.dumps(summary, indent=2))
    return summary


SURVEY_ROW_FIRST = ["participant", "step", "phase", "trial_index", "condition", "survey", "half"]


class _Direct:
    """The workers' queue in a single-process run."""

    def __init__(self, take: Any) -> None:
        self.take = take

    def put(self, msg: tuple[str, Any]) -> None:
        self.take(msg)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="masc sim",
        description="in-silico study with simulated participants (faster than real time)",
    )
    ap.add_argument("--study", help="preset name (masc study list) or a .yaml path")
    ap.add_argument("--participants", type=int, default=None, help="default: the study's number")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="output folder")
    ap.add_argument(
        "--resume",
        metavar="DIR",
        default=None,
        help="carry on a killed run in DIR with its options (its journal says where it was)",
    )
    ap.add_argument("--jobs", type=int, default=1, help="participants in parallel processes")
    ap.add_argument("--no-training", dest="training", action="store_false")
    ap.add_argument("--report", action="store_true", help="run analysis.report.analyze(DIR)")
    ap.add_argument("--population", default="default", help="participant population preset")
    ap.add_argument(
        "--max-time-s",
        type=float,
        default=None,
        help="cap every trial (smoke tests and benchmarks only)",
    )
    ap.add_argument(
        "--autonomy",
        choices=choices_of(TrialConfig, "autonomy"),
        default=None,
        help="override the study's autonomy",
    )
    ap.add_argument("--workload", default=None, help="override the study's workload (known:W)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    from masc.lab.cli import add_settings_arg, apply_cli_settings

    add_settings_arg(ap)
    a = ap.parse_args(argv)
    if a.jobs < 1:
        print("masc sim: --jobs must be >= 1", file=sys.stderr)
        return 2
    if a.resume:
        return _resume(Path(a.resume), a)
    if not a.study or not a.out:
        print("masc sim: give --study and --out (or --resume DIR)", file=sys.stderr)
        return 2
    if not apply_cli_settings(a.settings, "masc sim"):
        return 2
    try:
        study = load_study(a.study)
    except StudyError as exc:
        print(f"masc sim: {exc}", file=sys.stderr)
        return 2
    n = a.participants or study.participants
    if n < 1 or a.seed < 0:
        print("masc sim: --participants must be >= 1, --seed >= 0", file=sys.stderr)
        return 2
    from services.participant.params import load_participant_params

    if a.population not in load_participant_params().populations:
        print(f"masc sim: unknown population {a.population!r}", file=sys.stderr)
        return 2
    opts = SimOptions(
        study.name if Path(a.study).suffix not in (".yaml", ".yml") else a.study,
        a.seed,
        a.out,
        a.training,
        a.population,
        a.max_time_s,
        a.autonomy,
        a.workload,
    )
    try:
        # Fail before the long run if a trial cannot be configured (e.g. a bad override).
        study.trial_config(study.condition_ids[0], 0, **_overrides(opts))
    except Exception as exc:
        print(f"masc sim: invalid override: {exc}", file=sys.stderr)
        return 2
    if (Path(opts.out) / "journal").exists():
        print(
            f"masc sim: {opts.out} holds a run already: carry it on with --resume {opts.out}, "
            "or choose another --out",
            file=sys.stderr,
        )
        return 2
    return _run(study, n, opts, a)


def _resume(out: Path, a: argparse.Namespace) -> int:
    from masc.runtime.config import apply_settings

    try:
        run = json.loads((out / RUN_FILE).read_text())
    except (OSError, ValueError) as exc:
        print(f"masc sim: --resume {out}: no run to resume ({exc})", file=sys.stderr)
        return 2
    apply_settings(run.get("settings", {}))
    opts = SimOptions(**{**run["options"], "out": str(out)})
    try:
        study = load_study(opts.study)
    except StudyError as exc:
        print(f"masc sim: {exc}", file=sys.stderr)
        return 2
    return _run(study, int(run["participants"]), opts, a)


def _run(study: Study, n: int, opts: SimOptions, a: argparse.Namespace) -> int:
    summary = run_study(study, n, opts, a.jobs, progress=not a.quiet)
    print(json.dumps(summary, indent=2))
    print(f"trials: {Path(opts.out) / 'trials.csv'}")
    if a.report:
        try:
            from analysis.report import analyze
        except ImportError:
            print("masc sim: --report: analysis.report is not available", file=sys.stderr)
            return 0
        print(f"report: {analyze(Path(opts.out))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
