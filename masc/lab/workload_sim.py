"""Labelled eye-tracking sessions from simulated participants, for training and evaluating the
workload estimator in silico (`masc workload train|evaluate --simulated`).

Each simulated participant's eyes are the participant model's `EyeModel`
(services/participant/eyes.py); a glance schedule per surveillance set at the paces of low
(6.5 s) and high (1.5 s) urgency stands in for the attention model (config/workload_sim.yaml).
The estimator's own code (services/workload) is trained and evaluated on them unchanged.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field

from masc.lab.pupil import simulated_recordings
from masc.runtime.config import Frac, NonNeg, Params, Pos, load_params
from schemas.workload import GazeSampleData
from services.participant.eyes import EyeModel, EyeParams, load_eye_population
from services.workload.features import PupilBaseline
from services.workload.params import WorkloadParams, load_workload_params
from services.workload.train import LABELS, LabelledSession, evaluate, train
from world.screen import ScreenLayout, load_layout

PosInt = Annotated[int, Field(ge=1)]


class SimGlances(Params):
    """Glance schedule of one urgency level (simple stand-in for the attention model)."""

    pace_s: Pos
    load: Frac
    react_median_s: Pos
    dwell_median_s: Pos
    dwell_log_sd: NonNeg
    look_prob: Frac
    extra_check_prob: Frac
    elsewhere_prob: Frac
    elsewhere_dwell_s: Pos


class SimulationParams(Params):
    baseline_recordings: PosInt
    baseline_recording_s: Pos
    block_s: Pos
    blocks: Annotated[list[Literal["low", "high"]], Field(min_length=2)]
    dwell_scale_log_sd: NonNeg
    load_sd: NonNeg
    low: SimGlances
    high: SimGlances
    train_fraction: Annotated[float, Field(gt=0.0, lt=1.0)]


def load_simulation_params(overrides: dict | None = None) -> SimulationParams:
    return load_params("workload_sim", SimulationParams, overrides)


def glance_schedule(
    t0: float, t1: float, g: SimGlances, dwell_scale: float, rng: np.random.Generator
) -> list[tuple[float, float, str]]:
    """Glances away from the road during one urgency block: per surveillance set (every pace_s)
    a glance after a reaction time, sometimes a second check, sometimes a look at the paddles."""
    out: list[tuple[float, float, str]] = []
    t_set = t0
    while t_set < t1:
        end_set = min(t1, t_set + g.pace_s)
        cur = t_set
        if rng.random() < g.look_prob:
            start = t_set + g.react_median_s * math.exp(rng.normal(0.0, 0.3))
            dwell = g.dwell_median_s * dwell_scale * math.exp(rng.normal(0.0, g.dwell_log_sd))
            stop = min(end_set - 0.05, start + max(0.2, dwell))
            if stop > start:
                out.append((start, stop, "surveillance"))
                cur = stop
                if rng.random() < g.elsewhere_prob and cur + g.elsewhere_dwell_s < end_set:
                    out.append((cur, cur + g.elsewhere_dwell_s, "elsewhere"))
                    cur += g.elsewhere_dwell_s
                if rng.random() < g.extra_check_prob:
                    s2 = cur + 0.8 + rng.exponential(0.5)
                    e2 = min(end_set - 0.05, s2 + 0.6 * max(0.2, dwell))
                    if e2 - s2 > 0.15:
                        out.append((s2, e2, "surveillance"))
        t_set += g.pace_s
    return out


def _target_at(glances: list[tuple[float, float, str]], t: float, i: int) -> tuple[str, int]:
    while i < len(glances) and glances[i][1] <= t:
        i += 1
    if i < len(glances) and glances[i][0] <= t < glances[i][1]:
        return glances[i][2], i
    return "driving", i


def simulate_participant(
    pid: int, params: WorkloadParams, layout: ScreenLayout, seed: int, sim: SimulationParams
) -> LabelledSession:
    rate = params.features.sample_rate_hz
    pseed = int(seed) * 100_003 + int(pid)
    eyes = load_eye_population()
    eye = EyeModel(EyeParams.draw(eyes, pseed), seed=pseed, layout=layout, rate_hz=rate)
    rng = np.random.default_rng([pseed, 0x6A])
    dwell_scale = math.exp(rng.normal(0.0, sim.dwell_scale_log_sd))
    load_off = rng.normal(0.0, sim.load_sd)
    # Pupil baseline: the protocol's recordings, looking at the road, no secondary task (the
    # session's baseline step, masc.lab.pupil)
    recordings = simulated_recordings(eye, sim.baseline_recordings, sim.baseline_recording_s, rate)
    k = sum(len(r) for r in recordings)
    baseline = PupilBaseline.from_samples(recordings)
    samples: list[GazeSampleData] = []
    segments = []
    t_start = k / rate
    for b, name in enumerate(sim.blocks):
        g = sim.low if name == "low" else sim.high
        t0 = t_start + b * sim.block_s
        t1 = t0 + sim.block_s
        segments.append((t0, t1, LABELS[name]))
        glances = glance_schedule(t0, t1, g, dwell_scale, rng)
        load = float(min(1.0, max(0.0, g.load + load_off)))
        gi = 0
        while k / rate < t1 - 1e-9:
            t = k / rate
            target, gi = _target_at(glances, t, gi)
            samples.append(eye.sample(t, target, load))
            k += 1
    return LabelledSession(f"sim-{seed}-{pid:03d}", baseline, samples, segments)


def simulate_sessions(
    n: int,
    seed: int,
    params: WorkloadParams | None = None,
    layout: ScreenLayout | None = None,
    sim: SimulationParams | None = None,
) -> list[LabelledSession]:
    params = params or load_workload_params()
    layout = layout or load_layout()
    sim = sim or load_simulation_params()
    return [simulate_participant(i, params, layout, seed, sim) for i in range(n)]


def evaluate_simulated(
    participants: int,
    seed: int,
    params: WorkloadParams | None = None,
    sim: SimulationParams | None = None,
) -> dict[str, Any]:
    """Simulate N participants, train on the first `train_fraction`, evaluate on the rest."""
    params = params or load_workload_params()
    sim = sim or load_simulation_params()
    layout = load_layout()
    sessions = simulate_sessions(participants, seed, params, layout, sim)
    n_train = max(params.models.calibration_folds, round(participants * sim.train_fraction))
    if n_train >= participants:
        raise ValueError(
            f"{participants} participants leave none held out; use at least {n_train + 1}"
        )
    bundle = train(sessions[:n_train], params, layout)
    scores = evaluate(bundle, sessions[n_train:], params, layout)
    return {
        "participants": participants,
        "seed": seed,
        "trained_on": n_train,
        "held_out": participants - n_train,
        "fusion_weights": bundle.fusion_weights,
        "scores": scores,
    }
