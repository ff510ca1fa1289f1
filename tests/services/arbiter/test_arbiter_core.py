"""Arbiter core: PID torque toward the plan, beta per mode, fallbacks as flags."""

import math

import pytest

from masc.runtime.core import Inputs
from schemas import (
    AutonomyPlan,
    EmergencyStop,
    TrialConfig,
    TrialControl,
    WheelState,
    WorkloadEstimate,
    unstamped,
)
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
    assert plan_sample(p, 1.25) == (0.5, True)
    assert plan_sample(p, 5.0)[1] is False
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


def _drive(core, inp, ks, wheel_at, controls=None):
    """Step the arbiter at 100 Hz over tick range `ks`; wheel_at(k) -> WheelState or None."""
    seq = []
    for k in ks:
        t = k * 0.01
        w = wheel_at(k)
        if w is not None:
            inp.deliver("wheel/state", w, t)
        for key, msg in (controls or {}).get(k, []):
            inp.deliver(key, msg, t)
        outs = dict(core.step(t, inp))
        inp.clear_queues()
        cmd, out = outs["wheel/command"], outs["arbiter/output"]
        seq.append((t, cmd.engage, out.flags))
    return seq


def _wheel(engaged, resume=False):
    w = wheel(0.0)
    w.engaged, w.resume_button = engaged, resume
    return w


def test_wheel_dropout_needs_the_resume_button():
    """After the wheel disengages by itself (its watchdog tripped) the permission is gone: no
    request rises again until a fresh press of the resume button, then after a settle time."""
    core = ArbiterCore(TrialConfig())
    inp = Inputs(core.inputs)
    inp.deliver("autonomy/plan", plan(n=600), 0.0)

    def w(k):
        engaged = 40 <= k < 100 or k >= 340
        return _wheel(engaged, resume=k in (300, 301))

    seq = _drive(core, inp, range(500), w)
    assert any(e for t, e, _ in seq if t < 1.0)
    after = [(t, e, f) for t, e, f in seq if 1.1 < t < 3.0]
    assert after and not any(e for _, e, _ in after), "no re-engagement without the driver"
    assert all("awaiting-resume" in f for _, _, f in after)
    assert any("wheel-disengaged" in f for _, _, f in seq)
    first = next(t for t, e, _ in seq if t >= 3.0 and e)
    assert first >= 3.0 + core.p.engage_settle_s - 0.011, "a settle time after the press"
    assert seq[-1][1] is True and "awaiting-resume" not in seq[-1][2]


@pytest.mark.parametrize("reengage", ["button", "experimenter", "either"])
def test_who_may_resume(reengage):
    core = ArbiterCore(TrialConfig(reengage=reengage))
    inp = Inputs(core.inputs)
    inp.deliver("autonomy/plan", plan(n=600), 0.0)
    resume = TrialControl(header=unstamped(), command="resume")

    def w(k):
        return _wheel(40 <= k < 100 or k >= 340, resume=k == 200)

    seq = _drive(core, inp, range(400), w, {250: [("trial/control", resume)]})
    by_button = any(e for t, e, _ in seq if 2.0 < t < 2.5)
    assert by_button == (reengage in ("button", "either"))
    assert seq[-1][1] is True or (reengage == "button" and not by_button)
    if reengage == "experimenter":
        assert seq[-1][1] is True, "the experimenter's resume"


def test_emergency_stop_clears_the_permission_and_holds_it():
    core = ArbiterCore(TrialConfig())
    inp = Inputs(core.inputs)
    inp.deliver("autonomy/plan", plan(n=600), 0.0)
    on = EmergencyStop(header=unstamped(), active=True, reason="test")
    off = EmergencyStop(header=unstamped(), active=False)
    seq = _drive(
        core,
        inp,
        range(400),
        lambda k: _wheel(40 <= k < 100, resume=k == 150),
        {100: [("system/estop", on)], 200: [("system/estop", off)]},
    )
    assert any(e for t, e, _ in seq if t < 1.0)
    assert not any(e for t, e, _ in seq if t >= 1.0), "no request during or after the stop"
    assert all("estop" in f for t, _, f in seq if 1.0 <= t < 2.0)
    # a press during the stop does not count; released, it still waits for a fresh action
    assert all("awaiting-resume" in f for t, _, f in seq if t >= 2.0)


def test_short_wheel_gap_and_plan_loss_only_flag():
    """Data fallbacks keep the motor engaged: a late wheel state (< wheel_lost_after_s) or a
    plan that runs out set tau_a to 0 but take no permission away."""
    core = ArbiterCore(TrialConfig())
    inp = Inputs(core.inputs)
    inp.deliver("autonomy/plan", plan(n=30), 0.0)  # the plan runs out at 1.5 s
    seq = _drive(core, inp, range(300), lambda k: None if 100 <= k < 110 else _wheel(k >= 40))
    late = [(e, f) for t, e, f in seq if t > 0.5]
    assert all(e for e, _ in late), "engaged throughout"
    assert not any("awaiting-resume" in f for _, f in late)
    assert any("plan-expired" in f or "plan-stale" in f for _, f in late)


def test_a_lost_torque_sensor_is_a_fault():
    """The wheel present but its readings invalid (the torque sensor lost, the motor still
    engaged): the permission is gone until a resume, even once the sensor is back."""
    core = ArbiterCore(TrialConfig())
    inp = Inputs(core.inputs)
    inp.deliver("autonomy/plan", plan(n=600), 0.0)

    def w(k):
        st = _wheel(k >= 40)
        if 100 <= k < 110:
            st.header = unstamped(valid=False)
        return st

    seq = _drive(core, inp, range(200), w)
    assert any(e for t, e, _ in seq if t < 1.0)
    assert any("torque-sensor-lost" in f for t, _, f in seq if 1.0 <= t < 1.1)
    after = [(e, f) for t, e, f in seq if t >= 1.0]
    assert not any(e for e, _ in after), "no engagement after the loss without a resume"
    assert "awaiting-resume" in seq[-1][2] and "torque-sensor-lost" in seq[-1][2]


def test_a_lost_wheel_is_a_fault():
    core = ArbiterCore(TrialConfig())
    inp = Inputs(core.inputs)
    inp.deliver("autonomy/plan", plan(n=600), 0.0)
    seq = _drive(core, inp, range(200), lambda k: None if 100 <= k < 140 else _wheel(k >= 40))
    assert any("wheel-lost" in f for _, _, f in seq)
    assert not seq[-1][1] and "awaiting-resume" in seq[-1][2]


def test_an_arbiter_started_mid_trial_waits_for_the_resume():
    core = ArbiterCore(TrialConfig())
    inp = Inputs(core.inputs)
    inp.deliver("autonomy/plan", plan(t0=10.0, n=600), 10.0)
    seq = _drive(core, inp, range(1000, 1100), lambda k: _wheel(False))
    assert not any(e for _, e, _ in seq)
    assert "arbiter-restarted" in seq[-1][2]


def test_integral_reset_rule():
    """The error integral winds while the error keeps its sign; with `zero-crossing` it restarts
    from zero when the error changes sign (no wound-up part keeps pushing the old way), with
    `none` it unwinds at the rate of the new error."""
    from masc.runtime.config import load_params
    from services.arbiter.core import SteeringPid
    from services.arbiter.params import ArbiterParams

    base = load_params("arbiter", ArbiterParams)
    taus, integrals = {}, {}
    for reset in ("none", "zero-crossing"):
        pid_p = base.pid.model_copy(update={"integral_reset": reset, "integral_limit_rad_s": 5.0})
        pid = SteeringPid(base.model_copy(update={"pid": pid_p}))
        for _ in range(200):  # 2 s of a -0.07 rad error: a person holding the car off the plan
            pid.update(-0.07, 0.01)
        assert pid.integral == pytest.approx(-0.14)
        taus[reset] = pid.update(0.02, 0.01)  # the car comes back past the plan
        integrals[reset] = pid.integral
    assert integrals["zero-crossing"] == pytest.approx(0.0002)
    assert integrals["none"] == pytest.approx(-0.1398)
    # same P and D, the integral's part apart: Ki x (0.0002 + 0.1398)
    ki = base.pid.ki_nm_per_rad_s
    assert taus["zero-crossing"] - taus["none"] == pytest.approx(ki * 0.14)
