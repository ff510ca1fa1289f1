"""Geometric fallback planner: finite plans, speed within the limit, slows for curves, bias."""

import math

import numpy as np
import pytest

from masc.runtime.config import load_params
from services.autonomy.core import AutonomyParams
from services.autonomy.geometric import GeometricPlanner
from services.autonomy.planner import PlanRequest
from world.track import load_track


def planner(bias=0.0, track="1"):
    p = load_params("autonomy", AutonomyParams)
    return GeometricPlanner(
        load_track(track, obstacles=False), bias, p.geometric, p.horizon_s, p.plan_dt_s
    )


def req_at(tr, s, u=12.0, vmax=12.5, lat=0.0):
    x, y = tr.offset_point(s, lat)
    return PlanRequest(
        t_s=3.0,
        x_m=x,
        y_m=y,
        yaw_rad=tr.at(s)[2],
        u_mps=u,
        v_mps=0.0,
        r_radps=0.0,
        ax_mps2=0.0,
        delta_rad=0.0,
        s_m=s,
        speed_max_mps=vmax,
    )


@pytest.mark.parametrize("vmax", [12.5, 15.0, 22.5])
def test_plan_finite_and_within_limit(vmax):
    pl = planner()
    for s in np.linspace(0, 1100, 23):
        res = pl.plan(req_at(pl.track, s, u=min(vmax, 12.0), vmax=vmax))
        assert res.finite() and res.t0_s == 3.0
        assert np.all(res.speed_mps <= vmax + 1e-9)
        assert np.all(np.abs(res.delta_a_rad) <= math.radians(30) + 1e-9)


def test_slows_for_tight_curves_at_high_limit():
    pl = planner()
    tr = pl.track
    k = np.abs(tr.kappa)
    s_curve = float(tr.s[int(np.argmax(k))])
    v_curve = pl._target_speed(s_curve, 22.5)
    assert v_curve < 22.5
    assert v_curve**2 * float(k.max()) <= pl.p.lat_accel_max_mps2 * 1.05


def test_steers_back_toward_perceived_line():
    pl = planner(bias=0.0)
    left = pl.plan(req_at(pl.track, 50.0, lat=1.0))  # on a straight, 1 m left of the line
    right = pl.plan(req_at(pl.track, 50.0, lat=-1.0))
    assert left.delta_a_rad[0] < 0 < right.delta_a_rad[0]


def test_bias_shifts_the_perceived_line():
    pl = planner(bias=1.0)
    on_offset = pl.plan(req_at(pl.track, 50.0, lat=1.0))
    assert abs(on_offset.delta_a_rad[0]) < 0.005  # already on its (biased) line
