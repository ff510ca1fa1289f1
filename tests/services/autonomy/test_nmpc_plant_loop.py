"""The NMPC in closed loop with the real stack: arbiter PID, simulated wheel, 14-DoF vehicle.

Hands-off in-process trials (issue 3, "Done when"): the NMPC must complete the track with no tyre
lift-off within the lane-keeping goals (0.15 m at 12.5 m/s, 0.30 m at 22.5 m/s), and a biased
perception must move the vehicle onto the offset line.
"""

import math

import numpy as np
import pytest

from masc.lab.servo_id import fit, ramp_profile, record
from masc.lab.trial import run_inprocess
from masc.runtime.mcaplog import read_log
from schemas import TrialConfig

pytestmark = pytest.mark.slow

GOAL_M = {"low": 0.15, "high": 0.30}


def _trial(tmp_path, track: str, speed: str, bias_m: float = 0.0):
    cfg = TrialConfig(
        trial_id=f"nmpc-{track}-{speed}-b{round(bias_m * 10)}",
        track=track,
        autonomy="nmpc",
        driver="hands-off",
        obstacles=False,
        speed=speed,
        bias_m=bias_m,
        max_time_s=300.0,
    )
    return run_inprocess(cfg, tmp_path / cfg.trial_id)


def _lateral_at_speed(out_dir) -> np.ndarray:
    """Lateral error (left +) of the vehicle states once at 90 % of the top speed reached."""
    lat, u = [], []
    for _key, msg, _t in read_log(out_dir / "trial.mcap", ["vehicle/state"]):
        lat.append(msg.lateral_error_m)
        u.append(msg.u_mps)
    lat_a, u_a = np.asarray(lat), np.asarray(u)
    return lat_a[u_a > 0.9 * u_a.max()]


@pytest.mark.parametrize("track", ["1", "4"])
@pytest.mark.parametrize("speed", ["low", "high"])
def test_nmpc_tracks_the_road_hands_off(tmp_path, track, speed):
    res = _trial(tmp_path, track, speed)
    m = res.metrics
    assert m["completed"] and not m["rollover"]
    assert m["liftoff_s"] == 0.0
    assert m["faults"] == ""
    assert m["lane_keeping_error_m"] <= GOAL_M[speed]


def test_biased_perception_tracks_the_offset_line(tmp_path):
    res = _trial(tmp_path, "1", "low", bias_m=0.8)
    assert res.metrics["completed"] and res.metrics["liftoff_s"] == 0.0
    lat = _lateral_at_speed(res.out_dir)
    assert abs(float(np.mean(lat)) - 0.8) <= 0.1  # on the perceived line, 0.8 m left
    assert float(np.mean(np.abs(lat - 0.8))) <= GOAL_M["low"]


def test_servo_parameters_match_the_identified_chain():
    """config/nmpc.yaml's servo model is what the arbiter + wheel + vehicle chain does (10 %)."""
    from services.autonomy.nmpc_model import load_nmpc_params

    sv = load_nmpc_params().servo
    da = ramp_profile(60.0, 7, math.radians(5.0), math.radians(4.0))
    _, rw = record(da)
    got = fit(da, rw)
    assert got["wn_radps"] == pytest.approx(sv.wn_radps, rel=0.1)
    assert got["zeta"] == pytest.approx(sv.zeta, rel=0.1)
    assert got["rms_rad"] < 0.15 * got["signal_rms_rad"]
