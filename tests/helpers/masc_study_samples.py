"""Seeded synthetic studies for the analysis tests (generated per test, never shipped)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

import numpy as np
import pandas as pd
from masc_log_samples import header

import schemas
from masc.runtime import mcaplog

FACTORS3 = {
    "consolidation": ["none", "adaptive"],
    "speed": ["low", "high", "adaptive"],
    "urgency": ["low", "high"],
}


def make_study(
    directory: Path,
    factors: dict[str, list[str]],
    n_participants: int = 6,
    seed: int = 0,
    drop: list[tuple[str, str]] = (),
    restarted: int = 0,
    write_study_json: bool = True,
) -> pd.DataFrame:
    """trials.csv (+ study.json) of a within-subject study with known effects plus noise."""
    rng = np.random.default_rng(seed)
    conds = list(itertools.product(*factors.values()))
    names = ["-".join(c) for c in conds]
    rows = []
    for p in range(1, n_participants + 1):
        pid = f"sub-{p:02d}"
        offset = rng.normal(0, 0.05)
        for k, (combo, cname) in enumerate(zip(conds, names, strict=True)):
            if (pid, cname) in drop:
                continue
            lv = dict(zip(factors, combo, strict=True))
            idx = [factors[f].index(v) for f, v in lv.items()]
            base = 0.3 + 0.05 * idx[0] + offset
            row = {
                "participant": pid,
                "trial_index": k,
                "condition": cname,
                **lv,
                "completed": True,
                "lane_keeping_error_m": base + rng.normal(0, 0.03),
                "lane_keeping_torque_nm": 0.4 + 0.1 * idx[-1] + rng.normal(0, 0.05),
                "emergency_deviation_m": 2.0 + rng.normal(0, 0.2),
                "obstacle_avoidance_torque_nm": 1.0 + rng.normal(0, 0.1),
                "mission_duration_s": 100 + 10 * idx[0] + rng.normal(0, 3),
                "obstacles_hit": 0,
                "liftoff_s": abs(rng.normal(0.2, 0.1)),
                "rollover": False,
                "detection_accuracy_pct": 80 - 5 * idx[-1] + rng.normal(0, 4),
                "restarts": 0,
                "tlx_raw": 40 + 8 * idx[-1] + rng.normal(0, 5),
                "workload_scale": "",
                "trust_scale": 5 + rng.normal(0, 1),
                "restarted": False,
                "attempt": 1,
            }
            for a in range(restarted if k == 0 else 0):
                rows.append({**row, "restarted": True, "attempt": a + 1, "obstacles_hit": 1,
                             "lane_keeping_error_m": 5.0})  # fmt: skip
            row["attempt"] = 1 + (restarted if k == 0 else 0)
            rows.append(row)
    df = pd.DataFrame(rows)
    directory.mkdir(parents=True, exist_ok=True)
    df.to_csv(directory / "trials.csv", index=False)
    if write_study_json:
        (directory / "study.json").write_text(json.dumps({"name": "synthetic", "factors": factors}))
    return df


def write_trial_log(path: Path, participant: str, condition: str, trial_index: int) -> None:
    """A short (20 s) trial log with an avoidance manoeuvre around an obstacle at s = 100 m."""
    cfg = schemas.TrialConfig(trial_id=f"{participant}-{trial_index}", track="1")
    md = mcaplog.trial_metadata(
        cfg,
        [100.0],
        200.0,
        participant=participant,
        extra={"condition": condition, "trial_index": str(trial_index)},
    )
    with mcaplog.TrialLogWriter(path, md) as log:
        for k in range(2000):
            t = k * 0.01
            s = 10.0 * t
            e = 2.0 * np.exp(-(((s - 100.0) / 12.0) ** 2)) + 0.1 * np.sin(0.05 * s)
            lt = int(t * 1e9)
            log.write("vehicle/state", schemas.VehicleState.neutral(
                header=header(k + 1, t, "vehicle"), x_m=s, y_m=e, z_m=0.5, u_mps=10.0, s_m=s,
                lateral_error_m=float(e), wheel_loads_n=[6e3, 6e3, 7e3, 7e3], distance_m=s,
            ), lt)  # fmt: skip
            tau = 0.8 if abs(s - 100) < 20 else 0.1
            log.write("wheel/state", schemas.WheelState.neutral(
                header=header(k + 1, t, "wheel_gateway"), tau_h_nm=tau, tau_ff_applied_nm=0.1
            ), lt)  # fmt: skip
            log.write("arbiter/output", schemas.ArbiterOutput(
                header=header(k + 1, t, "arbiter"), consolidation="adaptive",
                beta=0.3 if tau > 0.5 else 1.0, tau_a_nm=0.2, tau_h_nm=tau, tau_hat=tau / 1.7,
                tau_ff_nm=0.2 * (0.3 if tau > 0.5 else 1.0), delta_a_rad=0.0, delta_c_rad=0.0,
                w=50.0, e=1.0, workload_ok=True, plan_ok=True, wheel_ok=True, flags=[],
            ), lt)  # fmt: skip
            if k % 10 == 0:
                log.write("workload/estimate", schemas.WorkloadEstimate(
                    header=header(k // 10 + 1, t, "workload"), w=50.0 + 20 * np.sin(t),
                    e=0.8, p_high=0.3, model_probs={}, confidence=0.9, state="ok",
                    source="estimator",
                ), lt)  # fmt: skip
        log.write("vehicle/event", schemas.VehicleEvent(
            header=header(1, 19.99, "vehicle"), kind="finished", s_m=199.9, x_m=199.9, y_m=0.0
        ), int(19.99e9))  # fmt: skip
