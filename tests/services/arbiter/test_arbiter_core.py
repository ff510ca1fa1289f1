"""Arbiter core: PID torque toward the plan, beta per mode, fallbacks as flags."""

import math

import pytest

from masc.runtime.core import Inputs
from schemas import AutonomyPlan, TrialConfig, WheelState, WorkloadEstimate, unstamped
from services.arbiter.consolidation import beta_adaptive
from services.arbiter.core import ArbiterCore, plan_sample


def wheel(angle=0.0, tau_h=0.0):
    return WheelState.neutral(angle_rad=angle, tau_h_nm=tau_h, backend="test")


def plan(t0=0.0, delta=0.05, n=80, status="ok"):
    return AutonomyPlan(
        header=unstamped(),
        t0_s=t0,
        dt_s=0.05,
        delta_a_rad=[delta] * n,
        speed_mps=[12.5] * n,
        status=status,
        solver="t",
        solve_time_ms=0.0,
        iterations=0,
        cost=0.0,
    )


def est(w=50.0, e=1.0, state="ok"):
    return WorkloadEstimate(
        header=unstamped(),
        w=w,
        e=e,
        p_high=0.0,
        model_probs={},
        confidence=1.0,
        state=state,
        source="known",
    )


def run(core, t, w=None, p=None, e=None):
    inp = Inputs(core.inputs)
    if w is not None:
        inp.deliver("wheel/state", w, t)
    if p is not None:
        inp.deliver("autonomy/plan", p, t)
    if e is not None:
        inp.deliver("workload/estimate", e, t)
    outs = dict(core.step(t, inp))
    return outs["wheel/command"], outs["arbiter/output"]


def test_plan_sample_interpolates_and_flags_horizon():
    p = AutonomyPlan(
        header=unstamped(),
        t0_s=1.0,
        dt_s=0.5,
        delta_a_rad=[0.0, 1.0, 2.0],
        speed_mps=[10.0, 12.0, 14.0],
        status="ok",
        solver="t",
        solve_time_ms=0.0,
        iterations=0,
        cost=0.0,
    )
    assert plan_sample(p, 1.25) == (0.5, 11.0, True)
    assert plan_sample(p, 5.0)[2] is False
    assert plan_sample(p, 5.0)[0] == 2.0


@pytest.mark.parametrize("mode", ["none", "adaptive", "torque-adaptive", "modified"])
def test_torque_toward_plan_every_mode(mode):
    core = ArbiterCore(TrialConfig(consolidation=mode))
    cmd, out = run(core, 0.0, wheel(0.0), plan(delta=0.05), est())
    assert out.plan_ok and out.wheel_ok and not cmd.engage  # settle time first
    assert out.tau_a_nm == pytest.approx(5.5 * 0.05, rel=0.05)  # P term dominates at first
    assert cmd.tau_ff_nm == pytest.approx(out.beta * out.tau_a_nm)
    assert out.consolidation == mode


def test_beta_follows_human_torque():
    core = ArbiterCore(TrialConfig(consolidation="adaptive"))
    _, out = run(core, 0.0, wheel(0.0, tau_h=1.7), plan(), est(w=50.0))
    assert out.beta == pytest.approx(beta_adaptive(50.0, 1.0))
    assert out.beta < 0.2
    _, out = run(core, 0.01, wheel(0.0, tau_h=-1.7), plan(), est(w=50.0))
    assert out.beta < 0.2  # magnitude of tau_h is used


def test_stale_workload_falls_back_to_one():
    core = ArbiterCore(TrialConfig(consolidation="adaptive"))
    _, out = run(core, 0.0, wheel(0.0, tau_h=1.7), plan(), None)
    assert out.beta == 1.0 and "workload-unknown" in out.flags and not out.header.valid
    _, out = run(core, 0.01, wheel(0.0, tau_h=1.7), plan(), est(state="no-eye-data"))
    assert out.beta == 1.0 and "workload-unknown" in out.flags


def test_stale_plan_zero_torque_and_disengage():
    core = ArbiterCore(TrialConfig(consolidation="none"))
    cmd, out = run(core, 0.0, wheel(0.0), None, est())
    assert cmd.tau_ff_nm == 0.0 and not cmd.engage and "plan-stale" in out.flags
    cmd, out = run(core, 10.0, wheel(0.0), plan(t0=0.0), est())  # plan expired
    assert not out.plan_ok and cmd.tau_ff_nm == 0.0 and "plan-expired" in out.flags


def test_stale_wheel_disengages():
    core = ArbiterCore(TrialConfig())
    cmd, out = run(core, 0.0, None, plan(), est())
    assert not cmd.engage and "wheel-stale" in out.flags


def test_modified_adds_assistance_when_eyes_off_road():
    core = ArbiterCore(TrialConfig(consolidation="modified"))
    _, on = run(core, 0.0, wheel(0.0, tau_h=1.0), plan(), est(w=100.0, e=1.0))
    _, off = run(core, 0.01, wheel(0.0, tau_h=1.0), plan(), est(w=100.0, e=0.0))
    assert off.beta == pytest.approx(on.beta + 0.9, abs=1e-6)
    assert math.isfinite(off.tau_ff_nm)


def test_engage_after_settle_with_single_rising_edge():
    core = ArbiterCore(TrialConfig())
    inp = Inputs(core.inputs)
    seen = []
    for k in range(60):
        t = k * 0.01
        inp.deliver("wheel/state", wheel(0.0), t)
        if k == 0:
            inp.deliver("autonomy/plan", plan(), t)
        seen.append(dict(core.step(t, inp))["wheel/command"].engage)
    first = seen.index(True)
    assert first * 0.01 >= core.p.engage_settle_s - 1e-9
    assert all(seen[first:]) and not any(seen[:first])


def test_wheel_dropout_gets_a_fresh_rising_edge():
    """After the wheel disengages (watchdog), the request goes low for a settle time and rises
    again: the envelope re-engages only on such a fresh edge."""
    core = ArbiterCore(TrialConfig())
    inp = Inputs(core.inputs)
    inp.deliver("autonomy/plan", plan(n=400), 0.0)
    engaged = True
    seq = []
    for k in range(300):
        t = k * 0.01
        w = wheel(0.0)
        w.engaged = engaged if k >= 40 else False
        if 100 <= k < 200:
            w.engaged = False  # the wheel dropped out at t = 1 s
        inp.deliver("wheel/state", w, t)
        outs = dict(core.step(t, inp))
        cmd, out = outs["wheel/command"], outs["arbiter/output"]
        seq.append((t, cmd.engage, "wheel-disengaged" in out.flags))
    low = [t for t, e, _ in seq if 1.0 < t < 2.0 and not e]
    assert low, "request lowered after the drop-out"
    assert any(f for _, _, f in seq)
    assert seq[-1][1] is True
