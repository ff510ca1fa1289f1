"""The receding-horizon executor: buffering, latency modes, failures, time-outs and safe stop."""

import math
import threading

import numpy as np
import pytest

from services.autonomy.nmpc_model import ax_bounds, load_nmpc_params
from services.autonomy.planner import PlanRequest, PlanResult
from services.autonomy.receding import RecedingHorizon

NP = load_nmpc_params()


def params(**kw):
    return NP.receding.model_copy(update=kw)


def req(t: float, u: float = 12.0, delta: float = 0.0) -> PlanRequest:
    return PlanRequest(t, 0.0, 0.0, 0.0, u, 0.0, 0.0, 0.0, delta, 0.0, 22.5)


class ScriptedPlanner:
    """Returns, per call, the next scripted outcome: "ok", "failed", "nan", "raise" or "block"."""

    def __init__(self, script, delta=0.02, horizon_s=6.0):
        self.script = list(script)
        self.calls: list[float] = []
        self.delta = delta
        self.horizon_s = horizon_s
        self.release = threading.Event()
        self.blocked = threading.Event()  # set once a blocking solve has started

    def plan(self, r: PlanRequest) -> PlanResult:
        what = self.script.pop(0) if self.script else "ok"
        self.calls.append(r.t_s)
        n = int(self.horizon_s / 0.05) + 1
        d = np.full(n, self.delta + 0.001 * len(self.calls))
        u = np.full(n, 12.0)
        if what == "raise":
            raise RuntimeError("solver crashed")
        if what == "block":
            self.blocked.set()
            self.release.wait(10.0)
        if what == "nan":
            d[3] = math.nan
            return PlanResult(r.t_s, 0.05, d, u, "ok", "fake", 1.0, 3, 1.0)
        status = "failed" if what == "failed" else "ok"
        return PlanResult(r.t_s, 0.05, d, u, status, "fake", 1.0, 3, 1.0)


def run(rh: RecedingHorizon, t0: float, t1: float, dt: float = 0.01, **kw):
    outs = []
    t = t0
    while t <= t1 + 1e-9:
        o = rh.tick(round(t, 6), req(round(t, 6), **kw))
        if o is not None:
            outs.append((round(t, 6), o))
        t += dt
    return outs


def test_emulated_latency_and_buffer_truncation():
    pl = ScriptedPlanner(["ok"] * 50)
    rh = RecedingHorizon(pl, params(latency_s=0.22, replan_period_s=0.0), NP)
    assert rh.tick(0.0, req(0.0)) is None  # solve started, not yet available
    assert rh.current(0.0) is None
    assert rh.tick(0.21, req(0.21)) is None
    out = rh.tick(0.22, req(0.22))
    assert out is not None and out.status == "ok"
    assert out.t0_s == 0.0  # timestamped with the measurement time
    assert out.t_end_s == pytest.approx(3.0)  # first 3 s kept (control horizon)
    assert len(out.delta_a_rad) == 61
    # as fast as possible: the next solve started in the same tick
    assert pl.calls == [0.0, 0.22]


def test_fixed_replan_period():
    pl = ScriptedPlanner(["ok"] * 100)
    rh = RecedingHorizon(pl, params(latency_s=0.05, replan_period_s=0.22), NP)
    outs = run(rh, 0.0, 1.0)
    assert pl.calls == pytest.approx([0.0, 0.22, 0.44, 0.66, 0.88], abs=0.011)
    assert [t for t, _ in outs] == pytest.approx([0.05, 0.27, 0.49, 0.71, 0.93], abs=0.011)
    assert all(o.status == "ok" for _, o in outs)


def test_zero_latency_emulated_applies_within_the_tick():
    pl = ScriptedPlanner(["ok"] * 10)
    rh = RecedingHorizon(pl, params(latency_s=0.0, replan_period_s=0.1), NP)
    out = rh.tick(0.0, req(0.0))
    assert out is not None and out.status == "ok" and out.t0_s == 0.0


@pytest.mark.parametrize("failure", ["failed", "nan", "raise"])
def test_failure_keeps_buffer_then_safe_stop(failure):
    pl = ScriptedPlanner(["ok"] + [failure] * 1000)
    rh = RecedingHorizon(pl, params(latency_s=0.1, replan_period_s=0.2), NP)
    outs = run(rh, 0.0, 6.0, u=12.0)
    first = outs[0][1]
    assert first.status == "ok"
    statuses = [o.status for _, o in outs]
    assert "buffered" in statuses
    buffered = [o for _, o in outs if o.status == "buffered"]
    for b in buffered:  # the same executable plan stays in force
        assert b.t0_s == first.t0_s
        np.testing.assert_array_equal(b.delta_a_rad, first.delta_a_rad)
        assert b.finite()
    # after the buffer ran out (t > 3.0 + 0.1), a single switch to the safe stop
    ss = [(t, o) for t, o in outs if o.status == "safe-stop"]
    assert len(ss) == 1
    t_ss, plan = ss[0]
    assert first.t_end_s < t_ss <= first.t_end_s + 0.011
    assert rh.current(6.0).status == "safe-stop"
    check_safe_stop(plan, last_delta=float(first.delta_a_rad[-1]), u0=12.0)
    # never a non-finite value in anything the executor returned
    assert all(o.finite() for _, o in outs)


def check_safe_stop(plan: PlanResult, last_delta: float, u0: float):
    assert plan.finite()
    assert plan.speed_mps[0] == pytest.approx(u0)
    assert plan.speed_mps[-1] == 0.0
    assert np.all(np.diff(plan.speed_mps) <= 1e-12)  # monotone deceleration
    acc = np.diff(plan.speed_mps) / plan.dt_s
    amin = np.array([ax_bounds(float(u), NP)[0] for u in plan.speed_mps[:-1]])
    assert np.all(acc >= amin - 1e-9)  # within a_x,min(u)
    assert np.all(acc >= NP.receding.safe_stop_ax_mps2 - 1e-9)
    assert np.all(plan.delta_a_rad == pytest.approx(last_delta))  # keeps the last steering


def test_emulated_timeout_keeps_buffer():
    pl = ScriptedPlanner(["ok"] * 100)
    rh = RecedingHorizon(pl, params(latency_s=0.0, replan_period_s=0.2, timeout_s=0.6), NP)
    outs = run(rh, 0.0, 0.1)
    assert outs[0][1].status == "ok"
    rh.p = params(latency_s=1.0, replan_period_s=0.2, timeout_s=0.6)  # the solver slows down
    outs = run(rh, 0.11, 1.5)
    # the solve started at 0.2 is abandoned at 0.8 (not applied at 1.2)
    assert outs[0][0] == pytest.approx(0.8, abs=0.011)
    assert outs[0][1].status == "buffered"
    assert rh.stats["timeouts"] >= 1
    assert all(o.status != "ok" for _, o in outs)


def test_recovery_after_safe_stop():
    pl = ScriptedPlanner(["ok"] + ["failed"] * 20 + ["ok"] * 100)
    rh = RecedingHorizon(pl, params(latency_s=0.1, replan_period_s=0.2), NP)
    outs = run(rh, 0.0, 6.0)
    statuses = [o.status for _, o in outs]
    i = statuses.index("safe-stop")
    assert "ok" in statuses[i:]
    assert rh.current(6.0).status == "ok"


def test_first_solve_failing_starts_safe_stop():
    pl = ScriptedPlanner(["failed"])
    rh = RecedingHorizon(pl, params(latency_s=0.1, replan_period_s=0.2), NP)
    outs = run(rh, 0.0, 0.15, u=5.0, delta=0.01)
    assert [o.status for _, o in outs] == ["safe-stop"]
    check_safe_stop(outs[0][1], last_delta=0.01, u0=5.0)


def test_latency_samples_are_seeded():
    def draws(seed):
        pl = ScriptedPlanner(["ok"] * 100)
        p = params(latency_source="samples", latency_samples_s=[0.1, 0.2, 0.5], latency_seed=seed)
        rh = RecedingHorizon(pl, p, NP)
        run(rh, 0.0, 3.0)
        return rh.latencies_s

    a, b = draws(1), draws(1)
    assert a == b and set(a) <= {0.1, 0.2, 0.5} and len(set(a)) > 1


def wait_done(rh: RecedingHorizon):
    fut = rh._pending.future if rh._pending is not None else rh._abandoned
    if fut is not None:
        fut.result(timeout=10.0)


def test_threaded_applies_when_ready():
    pl = ScriptedPlanner(["block", "ok"])
    rh = RecedingHorizon(pl, params(latency_mode="threaded", replan_period_s=0.0), NP)
    try:
        assert rh.tick(0.0, req(0.0)) is None
        assert rh.tick(0.1, req(0.1)) is None  # still solving
        pl.release.set()
        wait_done(rh)
        out = rh.tick(0.2, req(0.2))
        assert out is not None and out.status == "ok" and out.t0_s == 0.0
    finally:
        pl.release.set()
        rh.close()


def test_threaded_timeout_then_safe_stop():
    pl = ScriptedPlanner(["ok", "block"])
    p = params(latency_mode="threaded", replan_period_s=0.0, timeout_s=0.6)
    rh = RecedingHorizon(pl, p, NP)
    try:
        rh.tick(0.0, req(0.0))
        wait_done(rh)
        assert rh.tick(0.05, req(0.05)).status == "ok"  # and the blocking solve starts now
        assert rh.tick(0.5, req(0.5)) is None
        out = rh.tick(0.7, req(0.7))
        assert out is not None and out.status == "buffered"
        # no second solve while the abandoned one still runs; the buffer runs out
        out = rh.tick(3.1, req(3.1))
        assert out is not None and out.status == "safe-stop"
        assert pl.blocked.wait(10.0)
        assert len(pl.calls) == 2
    finally:
        pl.release.set()
        rh.close()
