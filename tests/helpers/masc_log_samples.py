"""Builders shared by the log, metrics and analysis tests: one valid message per topic type."""

from __future__ import annotations

import schemas


def header(seq: int, t_sim_s: float, source: str) -> schemas.Header:
    return schemas.Header(
        t_mono_ns=1_000_000_000 + int(t_sim_s * 1e9),
        t_sim_s=t_sim_s,
        seq=seq,
        valid=True,
        trial_id="t1",
        source=source,
    )


def _fields(key: str, i: int, t: float) -> dict:
    """Field values (besides the header) of a valid message on `key`; vary with i."""
    f = 0.01 * i
    if key == "vehicle/state":
        vs = schemas.VehicleState.neutral(
            x_m=f,
            y_m=-f,
            z_m=0.5,
            yaw_rad=0.1,
            roll_rad=0.01,
            u_mps=12.5,
            ay_mps2=0.1,
            road_wheel_angle_rad=0.01,
            s_m=12.5 * t,
            lateral_error_m=0.2,
            wheel_loads_n=[6000.0, 6000.0, 7000.0, 7000.0],
            distance_m=12.5 * t,
        )
        return vs.model_dump(exclude={"header"})
    if key == "vehicle/event":
        return dict(kind="obstacle_hit", s_m=10.0, x_m=1.0, y_m=2.0, obstacle_index=i % 3)
    if key == "wheel/state":
        ws = schemas.WheelState.neutral(angle_rad=0.1, tau_h_nm=0.3 + f, tau_ff_applied_nm=0.1)
        return ws.model_dump(exclude={"header"})
    if key == "wheel/command":
        return dict(tau_ff_nm=0.2, engage=True)
    if key == "driver/torque":
        return dict(tau_h_nm=0.3, hands_on=True)
    if key == "arbiter/output":
        return dict(
            consolidation="adaptive",
            beta=0.5,
            tau_a_nm=0.4,
            tau_h_nm=0.3,
            tau_hat=0.18,
            tau_ff_nm=0.2,
            delta_a_rad=0.01,
            delta_c_rad=0.012,
            w=50.0,
            e=1.0,
            workload_ok=True,
            plan_ok=True,
            wheel_ok=True,
            flags=[],
        )
    if key == "autonomy/plan":
        return dict(
            t0_s=t,
            dt_s=0.1,
            delta_a_rad=[0.0, 0.01],
            speed_mps=[12.5, 12.5],
            status="ok",
            solver="pure-pursuit",
            solve_time_ms=0.1,
            iterations=0,
            cost=0.0,
        )
    if key == "autonomy/speed_limit":
        return dict(mode="low", speed_max_mps=12.5, tau_h_nm=0.0, gamma_hat=0.0, fallback=False)
    if key == "eyes/gaze":
        return dict(
            t_device_s=t,
            x_px=10.0,
            y_px=20.0,
            aoi="driving",
            pupil_left_mm=3.0,
            pupil_right_mm=3.1,
            valid=True,
            device="sim",
        )
    if key == "surveillance/screen":
        return dict(set_id=1, threat_area_px=120.0, threat_contrast=0.8, clutter=1.0)
    if key == "eyes/status":
        return dict(device="sim", state="connected", detail="", samples=30, reconnects=0)
    if key == "workload/estimate":
        return dict(
            w=50.0,
            e=0.9,
            p_high=0.2,
            model_probs={"hmm": 0.2},
            confidence=0.8,
            state="ok",
            source="known",
        )
    if key == "surveillance/set":
        return dict(
            set_id=i,
            phase="set",
            onset_s=t,
            deadline_s=t + 1.5,
            pace_s=1.5,
            stimulus_seed=i,
            difficulty=0.5,
            truth="danger",
        )
    if key == "surveillance/response":
        return dict(set_id=i, answer="clear", input="model")
    if key == "surveillance/outcome":
        return dict(
            set_id=i,
            onset_s=t,
            deadline_s=t + 1.5,
            truth="danger",
            answer="danger",
            response_time_s=0.7,
            correct=True,
            timed_out=False,
        )
    if key == "sim/clock":
        return dict(step=i, t_sim_s=t, expected={"vehicle": i})
    if key == "sim/ack":
        return dict(service="vehicle", step=i, published={"vehicle/state": i})
    if key == "system/processes":
        return dict(
            profile="all-in-one",
            processes=[dict(name="vehicle", pid=123, state="running", restarts=0, exit_code=None)],
        )
    if key == "system/status":
        return dict(
            service="vehicle",
            period_s=0.01,
            loops=i,
            lag_p50_ms=0.1,
            lag_p99_ms=0.5,
            lag_max_ms=1.0,
            overruns=0,
            rejected={},
            seq_gaps={},
            inputs={
                "wheel/state": dict(alive=True, rate_ok=True, valid=True, rate_hz=100.0, age_s=0.01)
            },
        )
    if key == "trial/control":
        return dict(command="start", reason="")
    if key == "recorder/attempt":
        return dict(state="finished", log_dir="logs/sub-01/sub-01-t01-a0", messages=i,
                    refused={"invalid": 1}, metrics={"completed": True, "faults": ""})  # fmt: skip
    if key == "system/heartbeat":
        return dict(process="vehicle", pid=123)
    if key == "system/estop":
        return dict(active=True, reason="test")
    if key == "sync/marker":
        return dict(label=f"m{i}")
    if key == "eyes/marker":
        return dict(label=f"m{i}", t_seen_s=t)
    if key == "system/clock_request":
        return dict(host="eye", exchange=i, t1_ns=1000 + i)
    if key == "system/clock_reply":
        return dict(host="eye", exchange=i, t1_ns=1000 + i, t2_ns=5000 + i, t3_ns=5100 + i)
    if key == "system/clock":
        return dict(host="eye", reference=False, offset_ns=-10_800 * 10**9, at_local_ns=10**9,
                    rtt_ns=300_000, drift_ppm=0.5, exchanges=8 * i, converged=True)  # fmt: skip
    if key == "participant/report":
        return dict(values={"tlx_raw": 40.0, "trust_scale": 5.0})
    if key == "display/status":
        return dict(
            theme="road",
            refresh_hz=20.0,
            clients=1,
            frames_sent=20 * i,
            frames_drawn=20 * i,
            frames_presented=20 * i,
            achieved_hz=20.0,
            page_visible=True,
            renderer="ANGLE (SwiftShader)",
            latency_p50_ms=8.0,
            latency_p95_ms=14.0,
            steering="off",
        )
    raise KeyError(key)


def sample_message(key: str, i: int = 1, t: float = 0.0) -> schemas.Message:
    spec = schemas.topic(key)
    source = next((p for p in spec.publishers if p != "*"), "runner")
    source = source.replace("_*", "_eye")  # one identity per host: the eye host's
    return spec.type(header=header(i, t, source), **_fields(key, i, t))
