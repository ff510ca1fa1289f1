"""Whole trials through the real process stack: real router, one OS process per service."""

import itertools
import json
import signal

import pytest

from masc.lab.trial import run_inprocess, run_lockstep, run_realtime
from masc.runtime.mcaplog import read_log
from schemas import TrialConfig

pytestmark = [pytest.mark.bus, pytest.mark.slow]

SHORT = "gen:3:450"  # start straight, one curve, finish straight


def _cfg(**kw):
    base = dict(
        trial_id="sys",
        track=SHORT,
        autonomy="geometric",
        driver="hands-off",
        obstacles=False,
        speed="low",
        max_time_s=60.0,
    )
    base.update(kw)
    return TrialConfig(**base)


def _signal_at(t_s, service, sig):
    """Fault injection for run_realtime(on_tick=...): send `sig` to `service` once at t_s."""
    done = []

    def fault(launcher, t):
        if t >= t_s and not done:
            launcher.signal(service, sig)
            done.append(t)

    return fault


def _series(path, key):
    return [m for k, m, _ in read_log(path) if k == key]


def test_lockstep_equals_inprocess(tmp_path):
    cfg = _cfg(driver="preview", obstacles=True, obstacle_count=1, consolidation="adaptive")
    a = run_inprocess(cfg, tmp_path / "ip")
    b = run_lockstep(cfg, tmp_path / "ls")
    assert a.metrics["completed"] and a.metrics["obstacles_hit"] == 0
    for k, v in a.metrics.items():
        if isinstance(v, float):
            assert b.metrics[k] == pytest.approx(v, rel=1e-9, abs=1e-9), k
        else:
            assert b.metrics[k] == v, k
    # and the logs agree message for message on the vehicle state
    sa = _series(tmp_path / "ip" / "trial.mcap", "vehicle/state")
    sb = _series(tmp_path / "ls" / "trial.mcap", "vehicle/state")
    assert len(sa) == len(sb)
    assert all(x.x_m == y.x_m and x.y_m == y.y_m for x, y in zip(sa, sb, strict=True))


def test_realtime_trial_end_to_end(tmp_path):
    res = run_realtime(_cfg(driver="preview", obstacles=True, obstacle_count=1), tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert res.stopped_by == "vehicle"
    assert m["completed"] and m["obstacles_hit"] == 0 and not m["rollover"]
    assert m["lane_keeping_error_m"] < 0.5
    procs = _series(tmp_path / "trial.mcap", "system/processes")
    assert procs and {p.name for p in procs[-1].processes} >= {"vehicle", "arbiter", "router"}
    status = _series(tmp_path / "trial.mcap", "system/status")
    assert {s.service for s in status} >= {"vehicle", "wheel_gateway", "arbiter", "autonomy"}


def test_frozen_autonomy_is_flagged_found_hung_and_restarted(tmp_path):
    """SIGSTOP of the autonomy: the arbiter flags the stale plan and takes its torque off at
    once; the launcher finds the autonomy hung by its missing heartbeat, kills and restarts it;
    the vehicle drives on safely and the trial is flagged."""
    t_freeze = 8.0
    fault = _signal_at(t_freeze, "autonomy", signal.SIGSTOP)

    run_realtime(_cfg(max_time_s=22.0), tmp_path, on_tick=fault)
    log = tmp_path / "trial.mcap"
    veh = _series(log, "vehicle/state")
    arb = _series(log, "arbiter/output")
    before = [v.u_mps for v in veh if 6.0 < v.header.t_sim_s < t_freeze]
    assert before and min(before) > 2.0, "was driving before the freeze"
    assert not any(v.rollover or v.liftoff for v in veh)
    # while its plan is stale (if the restart takes longer than the plan's deadline) the arbiter
    # flags it and its torque is off
    flagged = [
        a
        for a in arb
        if a.header.t_sim_s > t_freeze and ("plan-stale" in a.flags or "plan-expired" in a.flags)
    ]
    assert all(a.tau_ff_nm == 0.0 for a in flagged)
    plans = [p.header.t_sim_s for p in _series(log, "autonomy/plan")]
    gap = max(b - a for a, b in itertools.pairwise(plans) if a >= t_freeze - 0.2)
    assert 0.5 < gap < 8.0, f"the autonomy was silent for {gap:.2f} s, then planned again"
    assert plans[-1] > t_freeze + gap, "the restarted autonomy plans again"
    faults = json.loads((tmp_path / "metrics.json").read_text())["faults"]
    assert "process-hung:autonomy" in faults, faults


def test_killed_autonomy_is_restarted_and_trial_recovers(tmp_path):
    t_kill = 6.0
    fault = _signal_at(t_kill, "autonomy", signal.SIGKILL)

    run_realtime(_cfg(max_time_s=20.0), tmp_path, on_tick=fault)
    log = tmp_path / "trial.mcap"
    procs = _series(log, "system/processes")
    auto = [p for s in procs for p in s.processes if p.name == "autonomy"]
    assert max(p.restarts for p in auto) == 1
    plans = _series(log, "autonomy/plan")
    late = [p for p in plans if p.header.t_sim_s > t_kill + 1.0]
    assert late and late[0].header.seq < 100, "plans from the new process are accepted"
    veh = _series(log, "vehicle/state")
    assert veh[-1].u_mps > 8.0, "driving resumed"


def test_frozen_arbiter_wheel_torque_ramps_to_zero(tmp_path):
    t_freeze = 9.0
    fault = _signal_at(t_freeze, "arbiter", signal.SIGSTOP)

    # a biased autonomy keeps a steady force-feedback torque on the wheel before the freeze
    run_realtime(_cfg(driver="preview", bias_m=1.0, max_time_s=14.0), tmp_path, on_tick=fault)
    log = tmp_path / "trial.mcap"
    cmds = _series(log, "wheel/command")
    wheel = _series(log, "wheel/state")
    t_last = max(c.header.t_sim_s for c in cmds if c.header.t_sim_s < t_freeze + 1.0)
    after = [w for w in wheel if w.header.t_sim_s > t_last]
    assert any(
        abs(w.tau_ff_applied_nm) > 0.05 for w in wheel if t_last - 1.0 < w.header.t_sim_s <= t_last
    )
    zero = [w for w in after if w.tau_ff_applied_nm == 0.0 and not w.engaged]
    assert zero, "torque reached zero"
    # deadline 50 ms + ramp at the down-rate from at most the envelope's maximum + one period
    from masc.runtime.config import load_params
    from services.wheel_gateway.params import WheelGatewayParams

    env = load_params("wheel_gateway", WheelGatewayParams).envelope
    budget = env.command_deadline_s + env.tau_ff_max_nm / env.rate_down_nm_per_s + 0.03
    assert zero[0].header.t_sim_s - t_last <= budget
    assert any(w.watchdog_tripped for w in after)
    assert "wheel-watchdog" in json.loads((tmp_path / "metrics.json").read_text())["faults"]


def test_nmpc_adaptive_speed_in_all_three_modes(tmp_path):
    """`--autonomy nmpc --speed adaptive` in-process, lockstep (same result) and real time."""
    cfg = _cfg(autonomy="nmpc", speed="adaptive", workload="known:50", max_time_s=40.0)
    a = run_inprocess(cfg, tmp_path / "ip")
    b = run_lockstep(cfg, tmp_path / "ls")
    c = run_realtime(cfg, tmp_path / "rt")
    for r in (a, b, c):
        assert r.metrics["completed"] and r.metrics["liftoff_s"] == 0.0, r.metrics
        assert r.metrics["lane_keeping_error_m"] < 0.15
    assert b.metrics["lane_keeping_error_m"] == pytest.approx(
        a.metrics["lane_keeping_error_m"], rel=1e-6
    )
    plans = _series(tmp_path / "rt" / "trial.mcap", "autonomy/plan")
    assert plans and all(p.solver.startswith("nmpc") or "ipopt" in p.solver for p in plans[:5])
    limits = _series(tmp_path / "rt" / "trial.mcap", "autonomy/speed_limit")
    assert limits and all(s.mode == "adaptive" and not s.fallback for s in limits[20:])
