"""The simulated participant in whole in-process trials with the real stack: fighting the
autonomy does not make the wheel-arm loop chatter (the hands' impedance acts at the wheel); at
22.5 m/s with the task it keeps its lane and clears the barrels; the acados NMPC holds up with
it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.signal import welch

from masc.lab.trial import run_inprocess
from masc.runtime.mcaplog import read_log
from schemas import TrialConfig


def _trace(tmp_path: Path) -> tuple[np.ndarray, np.ndarray, dict]:
    cfg = TrialConfig(
        trial_id="chatter",
        driver="model",
        urgency="high",
        track="gen:5:700",
        autonomy="geometric",
        obstacles=False,
        consolidation="modified",
        speed="adaptive",
    )
    r = run_inprocess(cfg, tmp_path)
    tau, beta = [], []
    for key, msg, _t in read_log(tmp_path / "trial.mcap", ["wheel/state", "arbiter/output"]):
        if key == "wheel/state":
            tau.append(msg.tau_h_nm)  # type: ignore[attr-defined]
        else:
            beta.append(msg.beta)  # type: ignore[attr-defined]
    return np.asarray(tau[500:]), np.asarray(beta[500:]), r.metrics


def test_fighting_the_autonomy_does_not_chatter(tmp_path: Path) -> None:
    """Modified consolidation makes beta follow |tau_h| (Eq. 3.2/3.4), so a chattering arm shows
    as beta jumping between its bounds. With the arm's spring fed back through the bus delay the
    torque had ~10 times more power above 2 Hz than below and beta's step-to-step SD was ~0.1;
    with the impedance evaluated at the wheel the torque above 2 Hz stays below that below 2 Hz
    (~0.5; the slow part is the steering itself) and is a few hundredths of a Nm RMS."""
    tau, beta, m = _trace(tmp_path)
    f, p = welch(tau - tau.mean(), fs=100.0, nperseg=512)
    hf, lf = p[f > 2.0].sum(), p[f <= 2.0].sum()
    assert hf / lf < 1.0
    assert float(np.sqrt(hf * (f[1] - f[0]))) < 0.06  # RMS torque above 2 Hz, Nm
    assert float(np.std(np.diff(beta))) < 0.05
    assert m["completed"] and m["lane_keeping_error_m"] < 1.5


def _run(tmp_path: Path, **kw: object) -> dict:
    base: dict[str, object] = {
        "trial_id": "fast",
        "driver": "model",
        "urgency": "high",
        "track": "1",
        "autonomy": "geometric",
        "speed": "high",
        "workload": "known:50",
    }
    base.update(kw)
    return run_inprocess(TrialConfig(**base), tmp_path).metrics  # type: ignore[arg-type]


def test_keeps_its_lane_at_speed_while_doing_the_task(tmp_path: Path) -> None:
    """22.5 m/s, high urgency, adaptive consolidation: the participant's torque takes the
    autonomy's authority away (Eq. 3.2), so it steers nearly alone between glances. Glancing
    away regardless of the car's drift made each return correction larger than the last (lane
    error ~9 m, off the road); looking away only with time to line crossing to spare keeps it
    under a metre."""
    m = _run(tmp_path, obstacles=False, consolidation="adaptive")
    assert m["completed"] and m["lane_keeping_error_m"] < 1.2


def test_clears_the_obstacles_at_speed_while_doing_the_task(tmp_path: Path) -> None:
    """22.5 m/s against an autonomy that steers back to the centre line: with the arm braced
    during the lane change the participant clears the barrels (with the unbraced arm it hit 2 of
    the 4 of this track)."""
    m = _run(tmp_path, obstacles=True)
    assert m["completed"] and m["obstacles_hit"] == 0


def test_acados_nmpc_with_the_participant(tmp_path: Path, monkeypatch) -> None:
    """The faster NMPC backend in the closed loop with the participant fighting its plan (the
    in-silico studies' `--set nmpc.backend=acados`): the trial completes in the lane, the plan's
    failed solves recovering (a failed solve used to leave every later one failing)."""
    pytest.importorskip("acados")
    from masc.runtime import config

    monkeypatch.setenv(config.SETTINGS_ENV, "")  # restored after the test
    config.apply_settings({"nmpc": {"backend": "acados"}})
    try:
        r = run_inprocess(
            TrialConfig(
                trial_id="acados",
                driver="model",
                urgency="high",
                track="1",
                autonomy="nmpc",
                speed="adaptive",
                consolidation="adaptive",
                workload="known:50",
            ),
            tmp_path,
        )
        plans = [m for _k, m, _t in read_log(tmp_path / "trial.mcap", ["autonomy/plan"])]
    finally:
        config.raw_config.cache_clear()
    assert {p.solver for p in plans} == {"acados"}  # type: ignore[attr-defined]
    ok = sum(p.status == "ok" for p in plans)  # type: ignore[attr-defined]
    assert ok / len(plans) > 0.9
    assert r.metrics["completed"] and r.metrics["lane_keeping_error_m"] < 1.0
