"""beta's torque input: low-passed |tau_h| by default (90 % of a torque step within 0.3 s), the
printed raw form selectable, and the torque that entered beta logged so beta is recomputable."""

from __future__ import annotations

import pytest

from masc.lab.beta_bench import arbiter_params, high_band_power, step_response
from masc.runtime.core import Inputs
from schemas import AutonomyPlan, TrialConfig, WheelState, WorkloadEstimate, unstamped
from services.arbiter.consolidation import beta_adaptive
from services.arbiter.core import ArbiterCore


def plan() -> AutonomyPlan:
    return AutonomyPlan(
        header=unstamped(), t0_s=0.0, dt_s=0.05, delta_a_rad=[0.05] * 80, speed_mps=[12.5] * 80,
        status="ok", solver="t", solve_time_ms=0.0, iterations=0, cost=0.0,
    )  # fmt: skip


def est(w: float) -> WorkloadEstimate:
    return WorkloadEstimate(
        header=unstamped(), w=w, e=1.0, p_high=0.0, model_probs={}, confidence=1.0,
        state="ok", source="known",
    )  # fmt: skip


def test_the_filtered_beta_reaches_90_percent_of_a_torque_step_within_0_3_s():
    r = step_response("lowpass")
    assert r["beta_before"] == pytest.approx(1.0, abs=0.01)
    assert r["beta_after"] == pytest.approx(0.1, abs=0.01)
    assert 0.05 < r["t90_s"] <= 0.3


def test_the_raw_form_is_the_printed_formula_at_once():
    r = step_response("raw")
    assert r["t90_s"] == 0.0
    core = ArbiterCore(TrialConfig(consolidation="adaptive"), params=arbiter_params("raw"))
    inp = Inputs(core.inputs)
    inp.deliver("wheel/state", WheelState.neutral(tau_h_nm=-0.6, backend="t"), 0.0)
    inp.deliver("autonomy/plan", plan(), 0.0)
    inp.deliver("workload/estimate", est(w=50.0), 0.0)
    out = dict(core.step(0.0, inp))["arbiter/output"]
    assert out.tau_h_beta_nm == pytest.approx(0.6)
    assert out.beta == pytest.approx(beta_adaptive(50.0, 0.6 / 1.7))


def test_beta_is_recomputable_from_the_logged_filtered_torque():
    core = ArbiterCore(TrialConfig(consolidation="adaptive"), params=arbiter_params("lowpass"))
    for k in range(60):
        t = k * 0.01
        inp = Inputs(core.inputs)
        tau = 0.8 if k >= 10 else 0.0
        inp.deliver("wheel/state", WheelState.neutral(tau_h_nm=tau, backend="t"), t)
        inp.deliver("autonomy/plan", plan(), t)
        inp.deliver("workload/estimate", est(w=50.0), t)
        out = dict(core.step(t, inp))["arbiter/output"]
        assert out.beta == pytest.approx(beta_adaptive(50.0, out.tau_h_beta_nm / 1.7))
        if k == 12:  # 20 ms after the step: the filtered torque is on its way, not there
            assert 0.0 < out.tau_h_beta_nm < 0.3


def test_high_band_power_sees_only_the_fast_part():
    import numpy as np

    t = np.arange(0, 20, 0.01)
    slow, fast = np.sin(2 * np.pi * 0.5 * t), 0.1 * np.sin(2 * np.pi * 5.0 * t)
    assert high_band_power(slow, 100.0) < 1e-3 * high_band_power(fast, 100.0)
    assert high_band_power(slow + fast, 100.0) == pytest.approx(0.005, rel=0.05)
