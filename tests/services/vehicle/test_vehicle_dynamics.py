"""Handling of the plant through the core: straight running, steady cornering, load transfer,
lift-off and rollover detection in an extreme manoeuvre."""

from __future__ import annotations

import math

import numpy as np
import pytest

import schemas
from services.vehicle.core import VehicleCore
from services.vehicle.harness import drive
from services.vehicle.params import load_vehicle_params
from world.track import Segment, Track

CFG = schemas.TrialConfig(track="1", obstacles=False)


def _straight(length_m: float = 3000.0, obstacles: tuple[float, ...] = ()) -> Track:
    return Track("straight", [Segment(length_m, 0.0, 0.0)], obstacles)


def _core(speed0: float, track: Track | None = None) -> VehicleCore:
    p = load_vehicle_params({"speed_control": {"initial_speed_mps": float(speed0)}})
    return VehicleCore(CFG, p, track if track is not None else _straight())


def _all_finite(run) -> bool:
    for s in run.states:
        vals = [v for v in s.model_dump().values() if isinstance(v, float)] + s.wheel_loads_n
        if not all(math.isfinite(v) for v in vals):
            return False
    return True


def test_straight_line_at_constant_speed_stays_straight():
    core = _core(20.0)
    run = drive(core, 20.0, wheel_angle=lambda t: 0.0, speed=lambda t: 20.0)
    last = run.states[-1]
    assert last.u_mps == pytest.approx(20.0, abs=0.05)
    assert max(abs(s.lateral_error_m) for s in run.states) < 1e-3
    assert max(abs(s.yaw_rad) for s in run.states) < 1e-5
    assert max(abs(s.roll_rad) for s in run.states) < 1e-5
    assert last.distance_m == pytest.approx(last.s_m, rel=1e-3)
    assert all(s.header.valid and s.on_road and not s.liftoff for s in run.states)
    assert run.kinds() == ["started"]


@pytest.mark.parametrize(("speed", "road_wheel_rad"), [(10.0, 0.1), (15.0, 0.05)])
def test_steady_state_cornering(speed, road_wheel_rad):
    """a_y = V^2 / R on the measured circle; understeer: delta exceeds the Ackermann angle L/R by
    a small positive gradient, like the spec's 3-DoF data (m/L (lb/Cf - la/Cr) = 2.4 mrad/g)."""
    core = _core(speed)
    ratio = core.params.steering.ratio
    run = drive(
        core, 25.0, wheel_angle=lambda t: ratio * road_wheel_rad if t > 1.0 else 0.0,
        speed=lambda t: speed,
    )  # fmt: skip
    tail = run.states[-600:]
    xs = np.array([s.x_m for s in tail])
    ys = np.array([s.y_m for s in tail])
    a = np.c_[2 * xs, 2 * ys, np.ones_like(xs)]
    cx, cy, c = np.linalg.lstsq(a, xs**2 + ys**2, rcond=None)[0]
    radius = math.sqrt(c + cx**2 + cy**2)
    last = tail[-1]
    v = math.hypot(last.u_mps, last.v_mps)
    assert v == pytest.approx(speed, rel=0.01)
    assert last.ay_mps2 == pytest.approx(v * v / radius, rel=0.01)
    assert last.ay_mps2 > 0.0 and last.r_radps > 0.0  # left steer turns left
    L = core.params.body.cog_to_front_axle_m + core.params.body.cog_to_rear_axle_m
    k_us = (last.road_wheel_angle_rad - L / radius) / (last.ay_mps2 / 9.81)  # rad/g
    assert 0.0005 < k_us < 0.03
    # Body rolls outward (right side down in a left turn), outer wheels carry more load.
    fl, fr, rl, rr = last.wheel_loads_n
    assert last.roll_rad > 0.0
    assert fr > fl and rr > rl


def test_step_steer_at_high_speed_transfers_load():
    core = _core(22.0)
    ratio = core.params.steering.ratio
    run = drive(
        core, 4.0, wheel_angle=lambda t: ratio * math.radians(4.0) if t >= 1.0 else 0.0,
        speed=lambda t: 22.0,
    )  # fmt: skip
    mg = core.params.body.mass_kg * core.params.body.gravity_mps2
    before = run.states[int(0.9 / core.period_s)].wheel_loads_n
    after = run.states[-1].wheel_loads_n
    # Before: symmetric. After: load moves from the inner (left) to the outer (right) wheels.
    assert before[0] == pytest.approx(before[1], rel=1e-3)
    assert after[1] - after[0] > 2000.0
    assert after[3] - after[2] > 2000.0
    assert sum(after) == pytest.approx(mg, rel=0.02)
    # Lateral load transfer of the rear axle per unit a_y, near the spec's KZYR = 1040 N/(m/s^2).
    last = run.states[-1]
    kzy_rear = 0.5 * (after[3] - after[2]) / last.ay_mps2
    assert 700.0 < kzy_rear < 1200.0
    assert not any(s.liftoff for s in run.states)
    assert _all_finite(run)


def _fishhook(ratio: float, deg: float = 30.0):
    """Hand-wheel angle of a fishhook: full road-wheel lock left at 0.5 s, right at 1.5 s."""

    def angle(t: float) -> float:
        if t < 0.5:
            return 0.0
        return ratio * math.radians(deg) * (1.0 if t < 1.5 else -1.0)

    return angle


def test_extreme_manoeuvre_lifts_a_wheel_and_is_reported():
    """Full lock (30 deg road wheel) at 25 m/s, reversed after 1 s: the inner rear tyre lifts off
    (the HMMWV's rear axle carries most of the roll stiffness), the front tyres stay down."""
    core = _core(25.0)
    run = drive(core, 4.0, wheel_angle=_fishhook(core.params.steering.ratio), speed=lambda t: 25.0)
    assert "liftoff" in run.kinds()
    ev = next(e for e in run.events if e.kind == "liftoff")
    assert ev.detail in ("rl", "rr", "rl,rr")
    thr = core.params.tyre.liftoff_load_n
    assert min(min(s.wheel_loads_n[2:]) for s in run.states) <= thr
    assert min(min(s.wheel_loads_n[:2]) for s in run.states) > 1000.0
    assert any(s.liftoff for s in run.states)
    # Lift-off of one wheel is not a rollover.
    assert "rollover" not in run.kinds() and not core.done()
    assert all(s.header.valid for s in run.states)
    assert _all_finite(run)


@pytest.mark.parametrize(("roll_threshold_rad", "criterion"), [(0.35, "roll"), (1.5, "two-wheel")])
def test_rollover_of_a_high_cog_variant_is_detected(roll_threshold_rad, criterion):
    """With the CoG raised to 1.5 m (static stability factor 0.61) a 30 deg step steer at 25 m/s
    rolls the vehicle over. Either criterion detects it: |roll| beyond the threshold, or both
    tyres of one side lifted for the documented time. done() becomes true."""
    p = load_vehicle_params(
        {
            "speed_control": {"initial_speed_mps": 25.0},
            "body": {"cog_height_m": 1.5},
            "events": {"rollover_roll_rad": roll_threshold_rad},
        }
    )
    core = VehicleCore(CFG, p, _straight())
    ratio = p.steering.ratio
    run = drive(
        core, 4.0, wheel_angle=lambda t: ratio * math.radians(30.0) if t >= 0.5 else 0.0,
        speed=lambda t: 25.0, stop_when_done=True,
    )  # fmt: skip
    assert run.kinds().count("rollover") == 1
    assert core.done() and run.states[-1].rollover
    ev = next(e for e in run.events if e.kind == "rollover")
    roll = abs(run.states[-1].roll_rad)
    if criterion == "roll":
        assert roll > roll_threshold_rad
    else:
        assert roll < roll_threshold_rad
        left = [s.wheel_loads_n[0] <= 10.0 and s.wheel_loads_n[2] <= 10.0 for s in run.states]
        assert sum(left[-int(p.events.rollover_two_wheel_lift_s / core.period_s) :]) >= 45
    assert ev.detail.startswith("roll")
    assert _all_finite(run)


def test_no_rollover_for_the_reference_vehicle_in_a_step_steer():
    core = _core(25.0)
    ratio = core.params.steering.ratio
    run = drive(
        core, 4.0, wheel_angle=lambda t: ratio * math.radians(30.0) if t >= 0.5 else 0.0,
        speed=lambda t: 25.0,
    )  # fmt: skip
    assert not core.done() and "rollover" not in run.kinds()
    assert max(abs(s.roll_rad) for s in run.states) < 0.1
