"""Metrics of spec section 6 on hand-made traces with answers computed by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from masc_log_samples import header

import schemas
from masc.lab.metrics import (
    METRIC_KEYS,
    StageDefinition,
    compute_metrics,
    compute_metrics_from_messages,
    compute_trace,
    write_metrics,
)
from masc.runtime import mcaplog

DT = 0.01  # 100 Hz


def state(k: int, e: float, speed: float = 10.0, **kw) -> tuple[str, schemas.Message, int]:
    t = k * DT
    msg = schemas.VehicleState.neutral(
        header=header(k + 1, t, "vehicle"),
        x_m=speed * t, y_m=e, z_m=0.5, u_mps=speed, s_m=k * speed / 100.0, lateral_error_m=e,
        wheel_loads_n=[6e3, 6e3, 7e3, 7e3], distance_m=speed * t, **kw,
    )  # fmt: skip
    return "vehicle/state", msg, int(t * 1e9) + 1_000_000


def wheel(k: int, tau: float, offset_s: float = 0.003) -> tuple[str, schemas.Message, int]:
    t = k * DT + offset_s
    msg = schemas.WheelState.neutral(header=header(k + 1, t, "wheel_gateway"), tau_h_nm=tau)
    return "wheel/state", msg, int(t * 1e9) + 1_000_000


def event(kind: str, t: float, seq: int, idx: int | None = None):
    msg = schemas.VehicleEvent(
        header=header(seq, t, "vehicle"), kind=kind, s_m=0.0, x_m=0.0, y_m=0.0, obstacle_index=idx
    )
    return "vehicle/event", msg, int(t * 1e9) + 1_000_000


def outcome(i: int, correct: bool, timed_out: bool):
    msg = schemas.SurveillanceOutcome(
        header=header(i + 1, float(i), "surveillance"), set_id=i, onset_s=float(i),
        deadline_s=i + 1.5, truth="danger", answer=None if timed_out else "danger",
        response_time_s=None if timed_out else 0.8, correct=correct, timed_out=timed_out,
    )  # fmt: skip
    return "surveillance/outcome", msg, int(i * 1e9)


def test_lane_keeping_only_trace() -> None:
    """1000 samples, e alternating +0.2/-0.4, tau 0.5; finished at t = 8 s (sample 800)."""
    msgs = [event("started", 0.0, 1)]
    for k in range(1000):
        msgs.append(state(k, 0.2 if k % 2 == 0 else -0.4, liftoff=100 <= k < 150))
        msgs.append(wheel(k, -0.5 if k % 3 else 0.5))
    msgs += [
        event("obstacle_hit", 2.0, 2, 0),
        event("obstacle_hit", 2.1, 3, 0),  # the same obstacle again: one obstacle hit
        event("obstacle_hit", 5.0, 4, 1),
        event("finished", 8.0, 5),
    ]
    m = compute_metrics_from_messages(msgs, obstacles_s=[], track_length_m=None)
    # samples k = 0..800 are in the trial window: 401 with |e| = 0.2, 400 with 0.4
    assert m["lane_keeping_error_m"] == pytest.approx((401 * 0.2 + 400 * 0.4) / 801)
    assert m["lane_keeping_torque_nm"] == pytest.approx(0.5)
    assert m["emergency_deviation_m"] is None and m["obstacle_avoidance_torque_nm"] is None
    assert m["mission_duration_s"] == pytest.approx(8.0)
    assert m["obstacles_hit"] == 2
    assert m["liftoff_s"] == pytest.approx(0.5)  # 50 samples of 10 ms
    assert m["completed"] is True and m["rollover"] is False
    assert m["detection_accuracy_pct"] is None
    assert list(m) == list(METRIC_KEYS)


def avoidance_trace() -> list:
    """10 m/s, s = k/10 m, obstacle at s = 100 m, track 300 m (k = 0..2999)."""
    msgs = [event("started", 0.0, 1)]
    for k in range(3000):
        if 700 <= k < 800 or 1200 <= k < 1300:
            e = 0.5  # approach and return below the 1 m threshold: lane keeping
        elif 800 <= k < 1200:
            e = 2.0  # avoidance: s 80..119.9 m contains the obstacle
        elif 2000 <= k < 2100:
            e = -1.5  # drift at s 200..209.9 m, far from the obstacle: lane keeping
        else:
            e = 0.0
        msgs.append(state(k, e))
        tau = 1.0 if 800 <= k < 1200 else -0.2
        if not 2500 <= k < 2600:  # wheel-state gap: no torque for 100 samples
            msgs.append(wheel(k, tau))
    msgs.append(event("finished", 30.0, 2))
    return msgs


def test_avoidance_stage_means_by_hand() -> None:
    m = compute_metrics_from_messages(avoidance_trace(), obstacles_s=[100.0], track_length_m=300.0)
    # lane keeping: 3000 - 400 = 2600 samples; |e| sums to 100*0.5 + 100*0.5 + 100*1.5 = 250
    assert m["lane_keeping_error_m"] == pytest.approx(250.0 / 2600)
    assert m["lane_keeping_torque_nm"] == pytest.approx(0.2)  # 2500 paired samples of |-0.2|
    assert m["emergency_deviation_m"] == pytest.approx(2.0)
    assert m["obstacle_avoidance_torque_nm"] == pytest.approx(1.0)
    assert m["mission_duration_s"] == pytest.approx(30.0)
    assert m["completed"] is True


def test_stage_window_edges() -> None:
    """Excursions ending just inside / starting just outside the obstacle's window."""
    msgs = []
    for k in range(3000):
        s = k / 10
        e = 1.2 if 45.0 <= s < 50.05 else (1.4 if 131.0 <= s < 135.0 else 0.0)
        msgs.append(state(k, e))
    st = StageDefinition()
    assert (st.window_before_m, st.window_after_m) == (50.0, 30.0)
    m = compute_metrics_from_messages(msgs, obstacles_s=[100.0], track_length_m=None)
    # s 45.0..50.0 (51 samples) reaches s_k - 50 m: avoidance; s 131..134.9 lies past s_k + 30 m
    assert m["emergency_deviation_m"] == pytest.approx(1.2)
    assert m["lane_keeping_error_m"] == pytest.approx(40 * 1.4 / (3000 - 51))
    m2 = compute_metrics_from_messages(
        msgs, [100.0], None, StageDefinition(window_before_m=49.0, window_after_m=31.0)
    )
    assert m2["emergency_deviation_m"] == pytest.approx(1.4)


def test_detection_accuracy_time_outs_are_incorrect() -> None:
    msgs = [state(0, 0.0)]
    msgs += [outcome(i, True, False) for i in range(3)]
    msgs += [outcome(3, False, False), outcome(4, False, True), outcome(5, True, True)]
    m = compute_metrics_from_messages(msgs, [], None)
    assert m["detection_accuracy_pct"] == pytest.approx(50.0)


def test_rollover_is_not_completed() -> None:
    msgs = [state(k, 0.1, rollover=k >= 50) for k in range(100)]
    msgs += [event("rollover", 0.5, 1), event("finished", 0.99, 2)]
    m = compute_metrics_from_messages(msgs, [], 100.0)
    assert m["rollover"] is True and m["completed"] is False
    unfinished = compute_metrics_from_messages([state(k, 0.1) for k in range(10)], [], None)
    assert unfinished["completed"] is False and unfinished["mission_duration_s"] is None


def test_empty_inputs_give_nulls_not_nan(tmp_path: Path) -> None:
    m = compute_metrics_from_messages([], [50.0], 100.0)
    for v in m.values():
        assert not (isinstance(v, float) and math.isnan(v))
    assert m["lane_keeping_error_m"] is None and m["lane_keeping_torque_nm"] is None
    assert m["mission_duration_s"] is None and m["liftoff_s"] == 0.0
    assert m["obstacles_hit"] == 0 and m["completed"] is False
    write_metrics(m, tmp_path / "metrics.json")
    assert json.loads((tmp_path / "metrics.json").read_text()) == m


def test_from_log_equals_from_messages(tmp_path: Path) -> None:
    msgs = avoidance_trace()
    cfg = schemas.TrialConfig(trial_id="t1", track="gen:3")
    path = tmp_path / "trial.mcap"
    with mcaplog.TrialLogWriter(path, mcaplog.trial_metadata(cfg, [100.0], 300.0)) as log:
        for k, msg, lt in sorted(msgs, key=lambda x: x[2]):
            log.write(k, msg, lt)
    direct = compute_metrics_from_messages(msgs, [100.0], 300.0)
    assert compute_metrics(path) == direct
    _, trace = compute_trace(path)
    assert int(trace.avoidance.sum()) == 400 and len(trace.excursions) == 2


def test_faults_flag_only_after_engagement():
    from masc.lab.metrics import compute_metrics_from_messages
    from schemas import ArbiterOutput, unstamped

    def arb(t, plan_ok, flags, workload_ok=True):
        m = ArbiterOutput(header=unstamped(), consolidation="none", beta=1.0, tau_a_nm=0.0,
                          tau_h_nm=0.0, tau_hat=0.0, tau_ff_nm=0.0, delta_a_rad=0.0,
                          delta_c_rad=0.0, workload_ok=workload_ok, plan_ok=plan_ok,
                          wheel_ok=True, flags=flags)  # fmt: skip
        m.header = m.header.model_copy(update={"t_sim_s": t, "seq": int(t * 100) + 1})
        return ("arbiter/output", m, int(t * 1e9))

    start = [arb(0.0, False, ["plan-stale"]), arb(0.01, True, [])]
    assert compute_metrics_from_messages(start, [], 100.0)["faults"] == ""
    later = [*start, arb(0.02, False, ["plan-stale", "workload-unknown"], workload_ok=False)]
    # the estimate was ok and then lost: beta fell back to 1, the trial is flagged
    assert compute_metrics_from_messages(later, [], 100.0)["faults"] == (
        "plan-stale;workload-unknown"
    )
    # an estimator still calibrating at the start of a trial is no fault
    calibrating = [arb(0.0, True, ["workload-unknown"], False), arb(0.01, True, [], True)]
    assert compute_metrics_from_messages(calibrating, [], 100.0)["faults"] == ""


def test_faults_read_from_a_log_file(tmp_path):
    from masc.lab.metrics import compute_metrics
    from masc.runtime.mcaplog import TrialLogWriter
    from schemas import ArbiterOutput, unstamped

    with TrialLogWriter(tmp_path / "t.mcap", {"obstacles_s": "[]", "track_length_m": "100"}) as w:
        for k, (ok, flags) in enumerate([(True, []), (False, ["plan-expired"])]):
            m = ArbiterOutput(header=unstamped(), consolidation="none", beta=1.0, tau_a_nm=0.0,
                              tau_h_nm=0.0, tau_hat=0.0, tau_ff_nm=0.0, delta_a_rad=0.0,
                              delta_c_rad=0.0, workload_ok=True, plan_ok=ok, wheel_ok=True,
                              flags=flags)  # fmt: skip
            m.header = m.header.model_copy(update={"t_sim_s": k * 0.01, "seq": k + 1})
            w.write("arbiter/output", m, k * 10_000_000)
    assert compute_metrics(tmp_path / "t.mcap")["faults"] == "plan-expired"


def test_system_topics_flag_restarts_hangs_gaps_and_rejections():
    from masc.lab.metrics import compute_metrics_from_messages
    from schemas import ProcessInfo, ProcessStates, ServiceStatus, unstamped

    def procs(t, restarts, hangs=0):
        m = ProcessStates(header=unstamped(), profile="p", processes=[ProcessInfo(
            name="autonomy", pid=1, state="running", restarts=restarts, exit_code=None,
            hangs=hangs)])  # fmt: skip
        return ("system/processes", m, int(t * 1e9))

    def status(t, gaps, rejected):
        m = ServiceStatus(header=unstamped(), service="arbiter", process="arbiter",
                          period_s=0.01, loops=1, lag_p50_ms=0, lag_p99_ms=0, lag_max_ms=0,
                          overruns=0, rejected={"wheel/state": rejected},
                          seq_gaps={"wheel/state": gaps}, inputs={})  # fmt: skip
        return ("system/status", m, int(t * 1e9))

    def faults(msgs):
        return compute_metrics_from_messages(msgs, [], 100.0)["faults"]

    steady = [procs(0, 1), procs(1, 1), status(1, 2, 3), status(2, 2, 3)]
    assert faults(steady) == ""  # counts from before the trial are not its faults
    assert faults([*steady, procs(3, 2, 1)]) == "process-hung:autonomy;process-restart:autonomy"
    assert faults([*steady, status(3, 5, 3)]) == "seq-gaps"
    assert faults([*steady, status(3, 2, 4)]) == "rejected-messages"
