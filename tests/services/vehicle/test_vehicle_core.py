"""The vehicle core's contract: steering from the wheel, speed from the plan, fallbacks, events."""

from __future__ import annotations

import math

import numpy as np
import pytest

import schemas
from masc.runtime.core import Inputs
from services.vehicle.core import VehicleCore
from services.vehicle.harness import drive, speed_plan, wheel_state
from services.vehicle.params import load_vehicle_params
from world.track import Segment, Track, load_track

CFG = schemas.TrialConfig(track="1", obstacles=False)


def _poly(c, u):
    return float(np.polyval(c, min(max(u, 0.0), 29.0)))


def _straight(length_m: float = 3000.0, obstacles: tuple[float, ...] = ()) -> Track:
    return Track("straight", [Segment(length_m, 0.0, 0.0)], obstacles)


def _core(speed0: float = 0.0, track: Track | None = None, **over) -> VehicleCore:
    o = {"speed_control": {"initial_speed_mps": float(speed0)}}
    o.update(over)
    return VehicleCore(CFG, load_vehicle_params(o), track if track is not None else _straight())


def test_interface():
    core = VehicleCore(CFG)
    assert core.name == "vehicle" and core.period_s == 0.01
    assert core.inputs == ("wheel/state", "autonomy/plan")
    assert core.outputs == ("vehicle/state", "vehicle/event")
    assert core.track.name == "track1" and core.track.obstacles_s == ()
    with_obs = VehicleCore(schemas.TrialConfig(track="gen:5", obstacles=True, obstacle_count=3))
    assert len(with_obs.track.obstacles_s) == 3


def test_starts_at_rest_on_the_centre_line_and_stands_still_without_a_plan():
    track = load_track("2", obstacles=False)
    core = VehicleCore(CFG, track=track)
    run = drive(core, 5.0, wheel_angle=lambda t: 0.0)
    first, last = run.states[0], run.states[-1]
    x0, y0, psi0, _ = track.at(0.0)
    assert (first.x_m, first.y_m, first.yaw_rad) == pytest.approx((x0, y0, psi0))
    assert first.s_m == pytest.approx(0.0, abs=1e-9) and first.lateral_error_m == 0.0
    assert run.kinds() == ["started"]
    assert abs(last.u_mps) < 1e-3 and last.distance_m < 1e-3
    assert core.speed_mode == "stop"
    # Every state is complete and typed as the schema demands (Python floats, valid header).
    for s in run.states:
        assert s.header.valid and isinstance(s.u_mps, float) and len(s.wheel_loads_n) == 4
        assert all(type(v) is float for v in s.wheel_loads_n)


def test_speed_tracks_the_plan_within_the_ax_bounds():
    core = _core(0.0)
    sc = core.params.speed_control
    # 0 -> 18 m/s step, then 18 -> 8 m/s step: the controller saturates at the bounds.
    run = drive(core, 40.0, wheel_angle=lambda t: 0.0, speed=lambda t: 18.0 if t < 22.0 else 8.0)
    u = np.array([s.u_mps for s in run.states])
    ax = np.array([s.ax_mps2 for s in run.states])
    t = np.array(run.times)
    assert abs(u[np.searchsorted(t, 21.5)] - 18.0) < 0.1
    assert abs(u[-1] - 8.0) < 0.1
    hi = np.array([_poly(sc.ax_max_poly, v) for v in u])
    lo = np.array([_poly(sc.ax_min_poly, v) for v in u])
    assert np.all(ax <= hi + 0.05) and np.all(ax >= lo - 0.05)
    # It used the range: close to a_x,max while accelerating and a_x,min while braking.
    assert ax.max() > 0.9 * hi[np.argmax(ax)]
    assert ax.min() < 0.9 * lo[np.argmin(ax)]
    assert core.speed_mode == "plan"


def test_plan_speed_is_interpolated_at_t_minus_t0():
    core = _core(10.0)
    inp = Inputs(core.inputs)
    plan = speed_plan(0.0, lambda t: 10.0 + t, horizon_s=3.0, dt_s=0.5)
    inp.deliver("autonomy/plan", plan, 0.0)
    ref = core._plan_speed_at(plan, 1.25)
    assert ref == pytest.approx((11.25, 1.0))
    assert core._plan_speed_at(plan, 3.5) is None  # beyond the plan's end


@pytest.mark.parametrize("how", ["stale", "beyond-end", "failed", "wheel-stale"])
def test_safe_stop(how):
    """Plan stale (older than its 3 s deadline), exhausted, failed, or the wheel stale: the
    vehicle decelerates to rest within a_x,min holding its steering, then stays at rest."""
    core = _core(15.0)
    sc = core.params.speed_control
    steer = 0.06  # hand-wheel angle held during the stop

    def wheel(t: float) -> float | None:
        return None if how == "wheel-stale" and t > 2.0 else steer

    if how == "failed":
        # The plan is replaced at 2 s by one that says the planner failed.
        inp = Inputs(core.inputs)
        run = drive(core, 2.0, wheel_angle=wheel, speed=lambda t: 15.0, inputs=inp)
        inp.deliver("autonomy/plan", speed_plan(2.0, lambda t: 15.0, status="failed"), 2.0)
        rest = drive(core, 20.0, wheel_angle=wheel, t_start_s=2.01, inputs=inp)
        run.states += rest.states
        run.times += rest.times
    elif how == "beyond-end":
        # One 2 s plan that stays fresh (long deadline) but runs out.
        inp = Inputs(core.inputs, overrides={"autonomy/plan": 1000.0})
        run = drive(
            core, 20.0, wheel_angle=wheel, speed=lambda t: 15.0, plan_until_s=0.0,
            plan_horizon_s=2.0, inputs=inp,
        )  # fmt: skip
    elif how == "stale":
        run = drive(core, 20.0, wheel_angle=wheel, speed=lambda t: 15.0, plan_until_s=2.0)
    else:
        run = drive(core, 20.0, wheel_angle=wheel, speed=lambda t: 15.0)
    t = np.array(run.times)
    u = np.array([s.u_mps for s in run.states])
    ax = np.array([s.ax_mps2 for s in run.states])
    onset = {"stale": 5.0, "beyond-end": 2.0, "failed": 2.0, "wheel-stale": 2.05}[how]
    before = t < onset - 0.05
    assert np.all(u[before] > 14.0)
    after = t > onset + 0.5
    decel = ax[after & (u > 0.5)]
    assert decel.size > 100
    lo = np.array([_poly(sc.ax_min_poly, v) for v in u[after & (u > 0.5)]])
    assert np.all(decel >= lo - 0.05)
    assert np.median(decel) == pytest.approx(-sc.safe_stop_decel_mps2, abs=0.3)
    assert abs(u[-1]) < 0.05 and abs(run.states[-1].ax_mps2) < 0.05
    assert core.speed_mode == "stop"
    # Steering held at the last command from the wheel.
    road = steer / core.params.steering.ratio
    assert run.states[-1].road_wheel_angle_rad == pytest.approx(road, rel=1e-3)


def test_plan_resumes_after_a_safe_stop():
    core = _core(0.0)
    inp = Inputs(core.inputs)
    drive(core, 4.0, wheel_angle=lambda t: 0.0, inputs=inp)
    assert core.speed_mode == "stop"
    run = drive(
        core, 20.0, wheel_angle=lambda t: 0.0, speed=lambda t: 10.0, t_start_s=4.01, inputs=inp
    )
    assert core.speed_mode == "plan" and run.states[-1].u_mps == pytest.approx(10.0, abs=0.1)


def test_steering_ratio_lag_and_clamp():
    core = _core(10.0)
    p = core.params.steering
    run = drive(core, 1.0, wheel_angle=lambda t: 0.3, speed=lambda t: 10.0)
    d = [s.road_wheel_angle_rad for s in run.states]
    # First-order lag: 63 % of the step after one time constant.
    k = round(p.lag_s / core.period_s)  # the first step (t = 0) does not advance
    assert d[k] == pytest.approx(0.1 * (1 - math.exp(-1.0)), rel=0.05)
    assert d[-1] == pytest.approx(0.3 / p.ratio, rel=1e-4)
    core2 = _core(5.0)
    run2 = drive(core2, 1.0, wheel_angle=lambda t: -3.5, speed=lambda t: 5.0)
    assert run2.states[-1].road_wheel_angle_rad == pytest.approx(-p.road_wheel_max_rad, rel=1e-6)


def test_obstacle_hit_reported_once_with_its_index():
    track = _straight(400.0, obstacles=(80.0, 200.0))
    core = _core(12.0, track=track)
    run = drive(core, 20.0, wheel_angle=lambda t: 0.0, speed=lambda t: 12.0)
    hits = [e for e in run.events if e.kind == "obstacle_hit"]
    assert [e.obstacle_index for e in hits] == [0, 1]
    # Hit when the front of the footprint reaches the obstacle's circle.
    b = core.params.body
    front_from_cog = 0.5 * (b.cog_to_front_axle_m - b.cog_to_rear_axle_m) + 0.5 * b.length_m
    expect = 80.0 - track.obstacle_radius_m - front_from_cog
    # Within one step of travel, plus the track projection's 0.25 m grid (it snaps points just
    # before a grid node onto the node).
    assert expect - 0.01 <= hits[0].s_m <= expect + 12.0 * core.period_s + 0.13


def test_obstacle_passed_beside_is_not_hit():
    track = _straight(400.0, obstacles=(120.0,))
    core = _core(15.0, track=track)
    ratio = core.params.steering.ratio

    def lane_change(t: float) -> float:
        if 1.0 <= t < 2.0:
            return ratio * 0.05
        if 2.0 <= t < 3.0:
            return -ratio * 0.05
        return 0.0

    run = drive(core, 12.0, wheel_angle=lane_change, speed=lambda t: 15.0)
    s_at = min(run.states, key=lambda s: abs(s.s_m - 120.0))
    assert s_at.lateral_error_m > 1.09 + 0.6 + 0.3  # half width + radius + margin
    assert "obstacle_hit" not in run.kinds()


def test_off_road_and_back_on_road_events():
    track = _straight(800.0)
    core = _core(15.0, track=track)
    ratio = core.params.steering.ratio

    def steer_to_offset(t: float) -> float:
        # A simple closed-loop driver: go to 14 m left of the centre line, then come back.
        target = 14.0 if t < 10.0 else 0.0
        st = core.state_vector
        cmd = 0.02 * (target - st[1]) - 0.3 * st[2]
        return ratio * min(max(cmd, -0.08), 0.08)

    run = drive(core, 25.0, wheel_angle=steer_to_offset, speed=lambda t: 15.0)
    kinds = run.kinds()
    assert kinds.count("off_road") == 1 and kinds.count("back_on_road") == 1
    assert kinds.index("off_road") < kinds.index("back_on_road")
    assert max(s.lateral_error_m for s in run.states) > 12.0
    for s in run.states:
        assert s.on_road == (abs(s.lateral_error_m) <= track.half_width_m)
    ev = next(e for e in run.events if e.kind == "off_road")
    assert ev.y_m == pytest.approx(track.half_width_m, abs=0.2)


def test_finished_event_and_done():
    track = _straight(60.0)
    core = _core(15.0, track=track)
    run = drive(core, 10.0, wheel_angle=lambda t: 0.0, speed=lambda t: 15.0, stop_when_done=True)
    assert run.kinds() == ["started", "finished"]
    assert core.done() and run.states[-1].finished
    assert run.states[-1].s_m == pytest.approx(60.0)
    assert run.times[-1] == pytest.approx((60.0 - 0.0) / 15.0, abs=0.05)


def test_divergence_is_frozen_and_reported_invalid():
    """A 100 Hz internal step cannot hold a stiffly damped wheel-hop mode (c dt / m_u = 11): the
    plant diverges, and the core freezes the last finite state and marks it invalid instead of
    publishing NaN."""
    core = _core(
        20.0,
        integration={"step_s": 0.01, "max_substeps_per_call": 1},
        suspension={"damper_front_nspm": 1e5, "damper_rear_nspm": 1e5},
    )
    run = drive(core, 3.0, wheel_angle=lambda t: 0.0, speed=lambda t: 20.0)
    assert core.diverged
    invalid = [s for s in run.states if not s.header.valid]
    assert invalid and all(not s.header.valid for s in run.states[run.states.index(invalid[0]) :])
    frozen = [(s.x_m, s.u_mps) for s in invalid]
    assert all(f == frozen[0] for f in frozen)
    for s in invalid:
        assert all(math.isfinite(v) for v in [s.x_m, s.y_m, s.u_mps, *s.wheel_loads_n])


def test_wheel_state_message_roundtrip_through_inputs():
    """The core reads the hand-wheel angle only from a fresh, valid wheel state."""
    core = _core(10.0)
    inp = Inputs(core.inputs)
    inp.deliver("wheel/state", wheel_state(0.3, valid=False), 0.0)
    inp.deliver("autonomy/plan", speed_plan(0.0, lambda t: 10.0), 0.0)
    core.step(0.0, inp)
    for k in range(1, 50):
        core.step(k * 0.01, inp)
    # Invalid wheel state: treated as stale -> command held at 0 and safe stop.
    assert core.state_vector[-1] == pytest.approx(0.0, abs=1e-12)
    assert core.speed_mode == "stop"
