"""In-silico studies: simulated participants through a study's schedule, faster than real time.

``masc sim --study NAME --participants N --seed S --out DIR [--jobs J] [--no-training] [--report]``

Each simulated participant k (0-based; label sub-<k+1>, its participant seed derived from S and k)
goes through the study's training phases (unless --no-training; a surveillance-only phase runs
the task alone: the participant, the wheel's paddles and the surveillance screen, no vehicle)
and then its Latin-square order, every trial in-process (masc.lab.trial.run_inprocess:
deterministic, no bus). A trial in which an obstacle is hit is stopped at the hit and restarted
with a new trial seed, as the protocol says, at most ``restart.max_restarts`` times; the last
attempt is kept. The same participant (its individual parameters and what it learnt) carries
across its trials.

Outputs:
- ``DIR/logs/<participant>/<trial_id>/`` the trial log (trial.mcap) and metrics.json of every
  attempt, and survey.json of each kept trial;
- ``DIR/trials.csv``: one row per completed (kept) trial: participant, trial_index, condition,
  one column per factor, every key of metrics.json, restarts, tlx_raw, the six TLX subscales,
  workload_scale, trust_scale, and bookkeeping (attempt, track, seed, participant_seed, and
  log: the trial's MCAP file relative to DIR);
- ``DIR/training.csv``: the same for the training trials;
- ``DIR/study.json``: the design (factors and levels) for the analysis; ``DIR/sim.json``: the
  run's options, timing and restart counts.

``--max-time-s`` caps every trial's simulated time (smoke tests and benchmarks only: capped
trials do not reach the finish and their metrics are not the study's).
"""

from __future__ import annotations

import argparse
import csv
import json
import multiprocessing as mp
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from masc.lab.metrics import METRIC_KEYS
from masc.lab.studies import Study, StudyError, load_study, participant_label
from masc.runtime.config import settings
from masc.runtime.core import Core, Inputs, Output
from schemas import TrialConfig, VehicleEvent

SURVEY_KEYS = (
    "tlx_raw",
    "tlx_mental",
    "tlx_physical",
    "tlx_temporal",
    "tlx_performance",
    "tlx_effort",
    "tlx_frustration",
    "workload_scale",
    "trust_scale",
)
_PSEED, _TSEED = 0x5EED, 0x7A1


def derived_seed(*parts: int) -> int:
    return int(np.random.SeedSequence([int(p) for p in parts]).generate_state(1)[0] & 0x7FFFFFFF)


class ObstacleWatch(Core):
    """The experimenter's eye on the run: the trial is over once an obstacle is hit (the barrel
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


def _run_one(
    cfg: TrialConfig, out: Path, individual: Any, watch: bool, surveillance_only: bool = False
) -> tuple[Any, Any, bool]:
    """One attempt: (TrialResult, the participant core, obstacle hit).

    `surveillance_only`: the task alone, as in its training phase (no vehicle, no autonomy): the
    participant at the station with the wheel's paddles and the surveillance screen, the schedule
    running over ``cfg.max_time_s``."""
    from masc.lab.processes import build_core, build_cores
    from masc.lab.trial import run_inprocess
    from services.participant.core import ParticipantCore
    from services.surveillance.core import SurveillanceCore

    cores: list[Core] = []
    participant = None
    if surveillance_only:
        participant = ParticipantCore(cfg, individual=individual)
        wheel = build_core("wheel_gateway", cfg)
        cores = [wheel, SurveillanceCore(cfg, schedule_by="time"), participant]
    else:
        for c in build_cores(cfg):
            if c.name == "driver":
                participant = ParticipantCore(cfg, individual=individual)
                c = participant
            cores.append(c)
    w = ObstacleWatch()
    if watch:
        cores.append(w)
    res = run_inprocess(cfg, out, cores=cores)
    hit = bool(res.metrics.get("obstacles_hit") or 0) or w.hit
    return res, participant, hit


def run_participant(k: int, n: int, opts: SimOptions, ticks: Any = None) -> dict[str, Any]:
    """Everything participant k does in the study; rows for trials.csv and training.csv."""
    from services.participant.params import Individual, load_participant_params

    study = load_study(opts.study)
    who = participant_label(k, n)
    pseed = derived_seed(opts.seed, k, _PSEED)
    individual = Individual.draw(load_participant_params(), opts.population, pseed)
    over = _overrides(opts)
    logs = Path(opts.out) / "logs" / who
    rows: list[dict[str, Any]] = []
    training_rows: list[dict[str, Any]] = []
    restarts_total = 0
    sim_s = wall_s = 0.0

    if opts.training:
        for i, tt in enumerate(study.training):
            tid = f"{who}-train{i + 1:02d}"
            extra = {**over}
            if opts.max_time_s is None:
                extra["max_time_s"] = tt.max_time_s
            cfg = study.training_config(
                tt,
                i,
                trial_id=tid,
                seed=derived_seed(opts.seed, k, 1000 + i, _TSEED),
                participant_seed=pseed,
                **extra,
            )
            only = tt.kind == "surveillance-only"
            res, part, _ = _run_one(cfg, logs / tid, individual, False, surveillance_only=only)
            part.remember()
            sim_s += res.sim_s
            wall_s += res.wall_s
            training_rows.append(
                {
                    "participant": who,
                    "trial_index": i + 1,
                    "label": tt.label,
                    "kind": tt.kind,
                    **res.metrics,
                    "log": str((logs / tid / "trial.mcap").relative_to(opts.out)),
                }
            )
            if ticks is not None:
                ticks.put(1)

    levels = {c: study.levels_of(c) for c in study.condition_ids}
    for pos, cond in enumerate(study.order(k)):
        restarts = 0
        attempt = 0
        while True:
            tid = f"{who}-t{pos + 1:02d}-a{attempt}"
            cfg = study.trial_config(
                cond,
                pos,
                trial_id=tid,
                seed=derived_seed(opts.seed, k, pos, attempt, _TSEED),
                participant_seed=pseed,
                **over,
            )
            rule = study.restart
            res, part, hit = _run_one(cfg, logs / tid, individual, watch=rule.on_obstacle_hit)
            sim_s += res.sim_s
            wall_s += res.wall_s
            if hit and rule.on_obstacle_hit and attempt < rule.max_restarts:
                part.remember()
                restarts += 1
                attempt += 1
                continue
            break
        survey = part.survey()
        (logs / tid / "survey.json").write_text(json.dumps(survey, indent=2, sort_keys=True))
        restarts_total += restarts
        row: dict[str, Any] = {"participant": who, "trial_index": pos + 1, "condition": cond}
        row.update(levels[cond])
        row.update(res.metrics)
        row["restarts"] = restarts
        row.update({key: survey[key] for key in SURVEY_KEYS})
        row.update(
            {
                "attempt": attempt,
                "track": cfg.track,
                "seed": cfg.seed,
                "participant_seed": pseed,
                "log": str((logs / tid / "trial.mcap").relative_to(opts.out)),
            }
        )
        rows.append(row)
        if ticks is not None:
            ticks.put(1)
    return {
        "participant": who,
        "rows": rows,
        "training_rows": training_rows,
        "restarts": restarts_total,
        "sim_s": sim_s,
        "wall_s": wall_s,
    }


def _worker(args: tuple[int, int, SimOptions, Any]) -> dict[str, Any]:
    return run_participant(*args)


def _write_csv(path: Path, rows: list[dict[str, Any]], first: list[str]) -> None:
    cols = list(first)
    for r in rows:
        for key in r:
            if key not in cols:
                cols.append(key)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in cols})


def run_study(
    study: Study, participants: int, opts: SimOptions, jobs: int = 1, progress: bool = True
) -> dict[str, Any]:
    """Run the whole in-silico study; returns the summary written to DIR/sim.json."""
    from tqdm import tqdm

    out = Path(opts.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "study.json").write_text(json.dumps(study.design(), indent=2))
    # the training phases count in the progress too (they are a good part of the time)
    per_participant = len(study.condition_ids) + (len(study.training) if opts.training else 0)
    total = participants * per_participant
    t0 = time.perf_counter()
    results: list[dict[str, Any]] = []
    bar = tqdm(
        total=total, unit="trial", desc=f"sim {study.name}", disable=not progress, file=sys.stderr
    )
    if jobs <= 1:
        q: Any = _Counter(bar)
        for k in range(participants):
            results.append(run_participant(k, participants, opts, q))
    else:
        ctx = mp.get_context("spawn")
        with ctx.Manager() as mgr:
            q = mgr.Queue()
            stop = threading.Event()

            def pump() -> None:
                while not stop.is_set():
                    try:
                        q.get(timeout=0.2)
                        bar.update(1)
                    except Exception:
                        continue

            th = threading.Thread(target=pump, daemon=True)
            th.start()
            with ctx.Pool(jobs) as pool:
                results = pool.map(
                    _worker, [(k, participants, opts, q) for k in range(participants)]
                )
            time.sleep(0.3)
            stop.set()
            th.join()
    bar.close()
    wall = time.perf_counter() - t0
    results.sort(key=lambda r: r["participant"])
    rows = [r for res in results for r in res["rows"]]
    first = [
        "participant",
        "trial_index",
        "condition",
        *[f.name for f in study.factors],
        *METRIC_KEYS,
        "restarts",
        *SURVEY_KEYS,
    ]
    _write_csv(out / "trials.csv", rows, first)
    train = [r for res in results for r in res["training_rows"]]
    if train:
        _write_csv(out / "training.csv", train, ["participant", "trial_index", "label", "kind"])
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
        "simulated_s": sim_s,
        "wall_s": wall,
        "speed_vs_real_time": sim_s / wall if wall > 0 else None,
        "trial_wall_s_sum": sum(r["wall_s"] for r in results),
    }
    (out / "sim.json").write_text(json.dumps(summary, indent=2))
    return summary


class _Counter:
    """Progress ticks in the single-process run."""

    def __init__(self, bar: Any) -> None:
        self.bar = bar

    def put(self, n: int) -> None:
        self.bar.update(n)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="masc sim",
        description="in-silico study with simulated participants (faster than real time)",
    )
    ap.add_argument("--study", required=True, help="preset name (masc study list) or a .yaml path")
    ap.add_argument("--participants", type=int, default=None, help="default: the study's number")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", required=True)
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
        choices=["nmpc", "geometric"],
        default=None,
        help="override the study's autonomy",
    )
    ap.add_argument("--workload", default=None, help="override the study's workload (known:W)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    from masc.lab.cli import add_settings_arg, apply_cli_settings

    add_settings_arg(ap)
    a = ap.parse_args(argv)
    if not apply_cli_settings(a.settings, "masc sim"):
        return 2
    try:
        study = load_study(a.study)
    except StudyError as exc:
        print(f"masc sim: {exc}", file=sys.stderr)
        return 2
    n = a.participants or study.participants
    if n < 1 or a.jobs < 1 or a.seed < 0:
        print("masc sim: --participants and --jobs must be >= 1, --seed >= 0", file=sys.stderr)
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
    summary = run_study(study, n, opts, a.jobs, progress=not a.quiet)
    print(json.dumps(summary, indent=2))
    print(f"trials: {Path(a.out) / 'trials.csv'}")
    if a.report:
        try:
            from analysis.report import analyze
        except ImportError:
            print("masc sim: --report: analysis.report is not available", file=sys.stderr)
            return 0
        print(f"report: {analyze(Path(a.out))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
