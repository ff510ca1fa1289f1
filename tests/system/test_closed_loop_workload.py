"""Issue 5 closed loop: in a real-time trial with the simulated participant, the estimator's live
w and e drive the modified consolidation (Eq. 3.4) and the adaptive speed limit (Eq. 4.2/4.3);
before the estimate is `ok` both use their fallbacks."""

import pytest

from masc.lab.pupil import baseline_of, simulated_step
from masc.lab.trial import run_realtime
from masc.runtime.mcaplog import read_log
from schemas import PupilBaselineMm, TrialConfig
from services.autonomy.speed_limit import SpeedLimiter
from services.participant.params import Individual, load_participant_params

pytestmark = [pytest.mark.bus, pytest.mark.slow]


def _baseline(participant_seed: int) -> PupilBaselineMm:
    """The session's pupil baseline step of the simulated participant (its own eyes)."""
    eyes = Individual.draw(load_participant_params(), "default", participant_seed).eyes
    step, ok = simulated_step(eyes, 1, 2, 30.0, 30.0)
    base = baseline_of(step)
    assert ok and base is not None, step
    return base


def test_modified_and_adaptive_speed_on_live_estimate(tmp_path):
    # the session's baseline step done: the estimate is live after its first window (4 s)
    cfg = TrialConfig(trial_id="wl", track="gen:5:400", driver="model", autonomy="geometric",
                      workload="estimator", consolidation="modified", speed="adaptive",
                      urgency="high", obstacles=False, max_time_s=60.0,
                      pupil_baseline=_baseline(0))  # fmt: skip
    run_realtime(cfg, tmp_path)
    log = list(read_log(tmp_path / "trial.mcap"))
    est = [m for k, m, _ in log if k == "workload/estimate"]
    arb = [m for k, m, _ in log if k == "arbiter/output"]
    lim = [m for k, m, _ in log if k == "autonomy/speed_limit"]
    gaze = [m for k, m, _ in log if k == "eyes/gaze"]
    assert len(gaze) > 20 * 30, "the participant's eyes stream at 30 Hz"
    states = {e.state for e in est}
    assert "calibrating" in states and "ok" in states
    ok_from = min(e.header.t_sim_s for e in est if e.state == "ok")
    assert ok_from < 10.0, "live from the session's baseline, not after a 30 s in-trial one"
    # fallbacks while the estimate is not ok
    early = [a for a in arb if a.header.t_sim_s < ok_from - 0.5]
    assert early and all(a.beta == 1.0 and "workload-unknown" in a.flags for a in early)
    assert all(s.fallback for s in lim if s.header.t_sim_s < ok_from - 0.5)
    # the live estimate in use afterwards
    live = [a for a in arb if a.workload_ok and a.w is not None and a.e is not None]
    assert len(live) > 100
    assert any(abs(a.beta - 1.0) > 0.05 for a in live)
    # the limit in use is Eq. 4.2/4.3 of the live w (not the 12.5 m/s fallback); w itself may sit
    # at one level for the whole trial (a constant high estimate), so the check is the formula
    used = [s for s in lim if not s.fallback and s.w is not None]
    assert len(used) > 100
    estimated = {e.w for e in est if e.state == "ok"}
    assert {s.w for s in used} <= estimated
    limiter = SpeedLimiter("adaptive")
    for s in used:
        expect = limiter.adaptive(s.w, s.tau_h_nm, s.gamma_hat)
        assert s.speed_max_mps == pytest.approx(expect, abs=1e-6)
    assert any(abs(s.speed_max_mps - limiter.p.fallback_mps) > 0.5 for s in used)
