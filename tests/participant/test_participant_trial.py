"""The simulated participant in a whole in-process trial with the real stack: fighting the
autonomy does not make the wheel-arm loop chatter (the hands' impedance acts at the wheel)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.signal import welch

from masc.mcaplog import read_log
from masc.trial import run_inprocess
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
    torque had more power above 2 Hz than below (ratio ~10) and beta's step-to-step SD was ~0.1;
    with the impedance evaluated at the wheel both stay small."""
    tau, beta, m = _trace(tmp_path)
    f, p = welch(tau - tau.mean(), fs=100.0, nperseg=512)
    hf_ratio = p[f > 2.0].sum() / p[f <= 2.0].sum()
    assert hf_ratio < 0.5
    assert float(np.std(np.diff(beta))) < 0.05
    assert m["completed"] and m["lane_keeping_error_m"] < 1.5
