"""`masc calibrate`: the simulated participant against the reference study's figures.

The calibration condition is Experiment 4's low-speed autonomy with low urgency (6.5 s) and the
non-adaptive consolidation (``--study exp4 --condition low-low``), where people reached the
figures of ``TARGETS``. Every other condition is validation: ``--condition`` names any condition
of any study and the command prints the model's figures (the targets only where they apply).
No parameter of the participant is keyed by condition: it meets the figures through what it
perceives and does.

Each of ``--trials`` trials is a fresh participant (participant seed k) on the study's track of
position k, restarted on an obstacle hit as the study says; its NASA-TLX comes from its survey
answers after the kept attempt. Figures are means over the kept trials; the restart rate is
restarts per trial. Deterministic for a seed (``--seed``), whatever ``--jobs``.

    masc calibrate --study exp4 --condition low-low --trials 60 --jobs 2
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from tqdm import tqdm

#: Experiment 4, low-speed autonomy (12.5 m/s), low urgency (6.5 s), non-adaptive consolidation:
#: the reference study's means of people. Key -> (target, tolerance, absolute tolerance?).
TARGETS: dict[str, tuple[float, float, bool]] = {
    "lane_keeping_error_m": (0.283, 0.15, False),
    "lane_keeping_torque_nm": (0.361, 0.15, False),
    "emergency_deviation_m": (2.41, 0.15, False),
    "obstacle_avoidance_torque_nm": (1.49, 0.15, False),
    "mission_duration_s": (122.5, 0.15, False),
    "detection_accuracy_pct": (90.9, 5.0, True),
    "tlx_raw": (17.9, 0.15, False),
}
#: obstacle hits are rare for people: a restart in under 5 % of the trials
RESTART_RATE_MAX = 0.05
CALIBRATION = ("exp4", "low-low")
FIGURES = (*TARGETS, "obstacles_hit")


def run_one(args: tuple[str, str, int, int, float | None, str]) -> dict[str, Any]:
    """Trial k of the condition (participant seed `seed + k`), restarts included."""
    from masc.lab.processes import build_core, core_entries
    from masc.lab.studies import load_study
    from masc.lab.trial import run_inprocess
    from masc.runtime.core import Core
    from services.participant.core import ParticipantCore
    from services.participant.params import Individual, load_participant_params

    study_name, condition, k, seed, max_time_s, out = args
    st = load_study(study_name)
    pseed = seed + k
    ind = Individual.draw(load_participant_params(), "default", pseed)
    extra: dict[str, Any] = {"participant_seed": pseed, "driver": "model"}
    if max_time_s is not None:
        extra["max_time_s"] = max_time_s
    restarts = 0
    while True:
        cfg = st.trial_config(
            condition, k, trial_id=f"cal{k:03d}a{restarts}", seed=1000 * k + restarts, **extra
        )
        cores: list[Core] = []
        participant = None
        for e in core_entries(cfg):
            if e.name == "participant":
                participant = ParticipantCore(cfg, individual=ind)
                cores.append(participant)
            else:
                cores.append(build_core(e.name, cfg))
        res = run_inprocess(cfg, Path(out) / cfg.trial_id, cores=cores)
        hit = bool(res.metrics.get("obstacles_hit"))
        if not (hit and st.restart.on_obstacle_hit and restarts < st.restart.max_restarts):
            break
        restarts += 1
    assert participant is not None
    answers = participant.survey()
    row = {key: res.metrics.get(key) for key in FIGURES if key in res.metrics}
    row.update(
        tlx_raw=answers["tlx_raw"], restarts=restarts, trial=k, wall_s=res.wall_s, sim_s=res.sim_s
    )
    return row


def _mean(rows: list[dict[str, Any]], key: str) -> float | None:
    vals = [float(r[key]) for r in rows if r.get(key) is not None]
    return sum(vals) / len(vals) if vals else None


def calibrate(
    study: str, condition: str, trials: int, jobs: int = 1, seed: int = 0,
    max_time_s: float | None = None, progress: bool = False,
) -> dict[str, Any]:  # fmt: skip
    """Run the trials; figures (model mean, target, within tolerance) and the restart rate."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        work = [(study, condition, k, seed, max_time_s, d) for k in range(trials)]
        bar = tqdm(
            total=trials, unit="trial", desc=f"calibrate {study} {condition}",
            disable=not progress, file=sys.stderr,
        )  # fmt: skip
        rows = []
        if jobs > 1:
            with ProcessPoolExecutor(jobs) as ex:
                for fut in as_completed([ex.submit(run_one, w) for w in work]):
                    rows.append(fut.result())
                    bar.update(1)
        else:
            for w in work:
                rows.append(run_one(w))
                bar.update(1)
        bar.close()
    rows.sort(key=lambda r: r["trial"])
    calibrating = (study, condition) == CALIBRATION
    figures: dict[str, dict[str, Any]] = {}
    for key in FIGURES:
        m = _mean(rows, key)
        fig: dict[str, Any] = {"model": m}
        if key in TARGETS:
            target, tol, absolute = TARGETS[key]
            fig["target"] = target
            if m is not None:
                err = m - target if absolute else (m - target) / target
                fig["error"] = err
                fig["ok"] = abs(err) <= tol
        figures[key] = fig
    restarts = sum(int(r["restarts"]) for r in rows)
    rate = restarts / len(rows) if rows else 0.0
    return {
        "study": study,
        "condition": condition,
        "calibration_condition": calibrating,
        "trials": len(rows),
        "restarts": restarts,
        "restart_rate": rate,
        "restart_rate_ok": rate < RESTART_RATE_MAX,
        "figures": figures,
        "all_ok": calibrating
        and rate < RESTART_RATE_MAX
        and all(f.get("ok", True) for f in figures.values()),
        "wall_s": time.perf_counter() - t0,
        "rows": rows,
    }


def table(res: dict[str, Any]) -> str:
    """The figures as a Markdown table (model vs target)."""
    lines = [
        f"{res['study']} {res['condition']}: {res['trials']} trials, "
        f"{res['restarts']} restarts ({100 * res['restart_rate']:.1f} %)",
        "",
        "| figure | model | target | error | within |",
        "|---|---|---|---|---|",
    ]
    for key, f in res["figures"].items():
        m = "-" if f["model"] is None else f"{f['model']:.3g}"
        if "target" not in f:
            lines.append(f"| {key} | {m} | | | |")
            continue
        absolute = TARGETS[key][2]
        err = f.get("error")
        e = "-" if err is None else (f"{err:+.1f} pt" if absolute else f"{100 * err:+.1f} %")
        ok = "" if "ok" not in f else ("yes" if f["ok"] else "no")
        if not res["calibration_condition"]:
            ok = "(validation)"
        lines.append(f"| {key} | {m} | {f['target']:.3g} | {e} | {ok} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="masc calibrate",
        description="the simulated participant's figures vs the reference study's",
    )
    ap.add_argument("--study", default=CALIBRATION[0], help="preset name or .yaml path")
    ap.add_argument("--condition", default=CALIBRATION[1], help="condition id of the study")
    ap.add_argument("--trials", type=int, default=60, help="trials (one participant each)")
    ap.add_argument("--jobs", type=int, default=1, help="trials in parallel processes")
    ap.add_argument("--seed", type=int, default=0, help="first participant seed")
    ap.add_argument("--max-time-s", type=float, default=None, help="cap trials (smoke tests)")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of the table")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    ap.add_argument(
        "--set", action="append", default=[], metavar="FILE.KEY=VALUE",
        help="change a tuning value of config/FILE.yaml for this run (repeatable)",
    )  # fmt: skip
    a = ap.parse_args(argv)
    from masc.lab.studies import StudyError, load_study
    from masc.runtime.config import apply_settings, parse_settings

    try:
        st = load_study(a.study)
        st.levels_of(a.condition)
    except (StudyError, KeyError) as exc:
        print(f"masc calibrate: {exc}", file=sys.stderr)
        return 2
    if a.set:
        apply_settings(parse_settings(a.set))
    res = calibrate(st.name if Path(a.study).suffix != ".yaml" else a.study, a.condition,
                    a.trials, a.jobs, a.seed, a.max_time_s, progress=not a.quiet)  # fmt: skip
    if a.json:
        print(json.dumps({k: v for k, v in res.items()}, indent=2, default=float))
    else:
        print(table(res))
        print(f"\n{res['wall_s']:.0f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
