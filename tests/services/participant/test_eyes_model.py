"""Simulated participant's eye model: qualitative behaviour and determinism."""

from __future__ import annotations

import numpy as np
import pytest

from masc.lab.workload_sim import _target_at, glance_schedule, load_simulation_params
from services.participant.eyes import EyeModel, EyeParams, load_eye_population
from world.screen import load_layout

RATE = 30.0


@pytest.fixture(scope="module")
def pop():
    return load_eye_population()


def _run(pop, seed, n, target, load):
    m = EyeModel(EyeParams.draw(pop, seed), seed=seed)
    return [
        m.sample(k / RATE, target(k / RATE) if callable(target) else target, load) for k in range(n)
    ]


def _mean_pupil(samples, skip=90):
    v = [0.5 * (s.pupil_left_mm + s.pupil_right_mm) for s in samples[skip:] if s.valid]
    return float(np.mean(v))


def test_higher_load_dilates_pupil(pop):
    for seed in range(5):
        low = _mean_pupil(_run(pop, seed, 1800, "driving", 0.1))
        high = _mean_pupil(_run(pop, seed, 1800, "driving", 0.9))
        # TEPR of a few tenths of a mm (Beatty 1982): the gain is drawn >= 0.05 mm per unit load
        assert high - low > 0.03
        assert high - low < 1.2


def test_pupil_follows_load_with_a_lag(pop):
    p = EyeParams.draw(pop, 3)
    m = EyeModel(p, seed=3)
    base = [m.sample(k / RATE, "driving", 0.0) for k in range(300)]
    step = [m.sample(10 + k / RATE, "driving", 1.0) for k in range(300)]
    early = _mean_pupil(step[:6], skip=0)
    late = _mean_pupil(step[200:], skip=0)
    b = _mean_pupil(base, skip=100)
    assert late - b > 0.6 * p.tepr_gain_mm - 0.15
    assert abs(early - b) < abs(late - b)


def test_faster_pace_less_time_on_road(pop):
    sim = load_simulation_params()
    layout = load_layout()
    rng = np.random.default_rng(0)
    e = {}
    for name in ("low", "high"):
        g = getattr(sim, name)
        glances = glance_schedule(0.0, 120.0, g, 1.0, rng)
        m = EyeModel(EyeParams.draw(pop, 11), seed=11, layout=layout)
        gi = 0
        on_road = valid = 0
        for k in range(int(120 * RATE)):
            tgt, gi = _target_at(glances, k / RATE, gi)
            s = m.sample(k / RATE, tgt, g.load)
            if s.valid:
                valid += 1
                on_road += s.aoi == "driving"
        e[name] = on_road / valid
    assert e["high"] < e["low"] - 0.1


def test_gaze_follows_attention_target(pop):
    s = _run(pop, 2, 600, lambda t: "surveillance" if t >= 10 else "driving", 0.5)
    first = [x.aoi for x in s[30:280] if x.valid]
    second = [x.aoi for x in s[330:] if x.valid]
    assert first.count("driving") / len(first) > 0.9
    assert second.count("surveillance") / len(second) > 0.9
    away = [x.aoi for x in _run(pop, 2, 300, "paddles", 0.5)[60:] if x.valid]
    assert away.count("elsewhere") / len(away) > 0.9


def test_blinks_and_loss_make_invalid_runs(pop):
    s = _run(pop, 4, 30 * 120, "driving", 0.3)
    valid = np.array([x.valid for x in s])
    assert 0.85 < valid.mean() < 0.995
    # blinks last ~0.1-0.4 s: some invalid runs span several samples
    runs, n = [], 0
    for v in valid:
        if not v:
            n += 1
        elif n:
            runs.append(n)
            n = 0
    assert max(runs) >= 3
    assert all(x.pupil_left_mm is None and x.aoi == "unknown" for x in s if not x.valid)


def test_fixations_alternate_with_saccades(pop):
    # Within the road the gaze holds still for most samples and jumps now and then.
    s = [x for x in _run(pop, 6, 900, "driving", 0.3) if x.valid]
    xy = np.array([[x.x_px, x.y_px] for x in s])
    step_deg = np.hypot(*np.diff(xy, axis=0).T) / load_layout().px_per_deg
    assert np.median(step_deg) < 1.0  # fixation: noise and drift only
    assert np.sum(step_deg > 2.0) > 20  # saccades of a few degrees


def test_deterministic_for_a_seed(pop):
    a = _run(pop, 9, 600, "driving", 0.4)
    b = _run(pop, 9, 600, "driving", 0.4)
    c = _run(pop, 10, 600, "driving", 0.4)
    assert a == b
    assert a != c


def test_individual_differences_follow_population(pop):
    base = np.array([EyeParams.draw(pop, s).baseline_pupil_mm for s in range(400)])
    gain = np.array([EyeParams.draw(pop, s).tepr_gain_mm for s in range(400)])
    assert abs(base.mean() - pop.baseline_pupil_mm.mean) < 0.15
    assert abs(base.std() - pop.baseline_pupil_mm.sd) < 0.15
    assert abs(gain.mean() - pop.tepr_gain_mm.mean) < 0.05
    assert EyeParams.draw(pop, 1) == EyeParams.draw(pop, 1)
