"""Entry points: `masc workload train|evaluate ...` (`main(argv)`) and `masc bench workload`
(`bench()`).

  masc workload train (--sessions MANIFEST.yaml | --simulated [--participants N] [--seed S])
                      [--out FILE]
  masc workload evaluate (--sessions MANIFEST.yaml --model FILE
                          | --simulated [--participants N] [--seed S]) [--json]
"""

from __future__ import annotations

import argparse
import json as jsonlib
import sys
import time
from pathlib import Path

import numpy as np

from masc.lab.workload_sim import evaluate_simulated, simulate_sessions
from masc.runtime.core import Inputs
from schemas import TrialConfig
from schemas.workload import GazeSample
from services.workload.core import GAZE, WorkloadCore
from services.workload.models import ModelBundle, default_model_path
from services.workload.params import feature_hash, load_workload_params
from services.workload.train import evaluate, load_manifest, train
from world.screen import load_layout


def _model_path(arg: str | None) -> Path:
    return Path(arg) if arg else default_model_path()


def _table(scores: dict) -> str:
    lines = [f"{'model':<26}{'precision':>10}{'recall':>8}{'F1':>8}{'n':>8}"]
    for name, s in scores.items():
        lines.append(
            f"{name:<26}{s['precision']:>10.3f}{s['recall']:>8.3f}{s['f1']:>8.3f}{s['n']:>8d}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="masc workload", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    for name in ("train", "evaluate"):
        p = sub.add_parser(name)
        p.add_argument("--sessions", help="YAML manifest of labelled sessions")
        p.add_argument("--simulated", action="store_true", help="use simulated participants")
        p.add_argument("--participants", type=int, default=12)
        p.add_argument("--seed", type=int, default=1)
        p.add_argument("--json", action="store_true")
        if name == "train":
            p.add_argument("--out", help="model file (default: training.model_file)")
        else:
            p.add_argument("--model", help="model file to evaluate (with --sessions)")
    a = ap.parse_args(argv)
    params = load_workload_params()
    layout = load_layout()
    if bool(a.sessions) == bool(a.simulated):
        ap.error("give exactly one of --sessions or --simulated")

    if a.cmd == "train":
        if a.simulated:
            sessions = simulate_sessions(a.participants, a.seed, params, layout)
        else:
            sessions = load_manifest(a.sessions)
        bundle = train(sessions, params, layout)
        out = bundle.save(_model_path(a.out))
        info = {"model": str(out), "feature_hash": bundle.feature_hash, **bundle.meta}
        print(jsonlib.dumps(info) if a.json else f"wrote {out} ({info})")
        return 0

    if a.simulated:
        rep = evaluate_simulated(a.participants, a.seed, params)
    else:
        h = feature_hash(params.features, layout.model_dump())
        bundle = ModelBundle.load(_model_path(a.model), expected_hash=h)
        rep = {"scores": evaluate(bundle, load_manifest(a.sessions), params, layout)}
    if a.json:
        print(jsonlib.dumps(rep, indent=2))
    else:
        if a.simulated:
            print(
                f"simulated participants: {rep['participants']} (seed {rep['seed']}), trained on "
                f"{rep['trained_on']}, evaluated on {rep['held_out']} held out"
            )
        print(_table(rep["scores"]))
    return 0


def bench(updates: int = 600, participants: int = 4, seed: int = 7) -> dict:
    """Update latency of WorkloadCore.step at 10 Hz on a simulated gaze stream (3 new samples per
    update, full 4 s window, every model active). Trains a small simulated bundle first."""
    params = load_workload_params()
    layout = load_layout()
    sessions = simulate_sessions(participants + 1, seed, params, layout)
    bundle = train(sessions[:participants], params, layout)
    sess = sessions[participants]
    core = WorkloadCore(TrialConfig(workload="estimator"), bundle, sess.baseline, params, layout)
    inp = Inputs(core.inputs, core.deadlines)
    samples = sess.samples
    period = core.period_s
    t0 = samples[0].t_device_s
    i = 0
    lat = []
    states: dict[str, int] = {}
    n_steps = int(params.features.window_s / period) + updates
    for k in range(1, n_steps + 1):
        t = t0 + k * period
        while i < len(samples) and samples[i].t_device_s <= t + 1e-9:
            inp.deliver(GAZE, GazeSample.from_data(samples[i], "simulated"), samples[i].t_device_s)
            i += 1
        if i >= len(samples):
            break
        c0 = time.perf_counter_ns()
        out = core.step(t, inp)
        c1 = time.perf_counter_ns()
        inp.clear_queues()
        if k > params.features.window_s / period:
            lat.append((c1 - c0) / 1e6)
            st = out[0][1].state  # type: ignore[attr-defined]
            states[st] = states.get(st, 0) + 1
    arr = np.array(lat)
    res = {
        "updates": len(lat),
        "rate_hz": 1.0 / period,
        "p50_ms": float(np.percentile(arr, 50)),
        "p99_ms": float(np.percentile(arr, 99)),
        "max_ms": float(arr.max()),
        "goal_p99_ms": 5.0,
        "states": states,
    }
    return res


if __name__ == "__main__":
    sys.exit(main())
