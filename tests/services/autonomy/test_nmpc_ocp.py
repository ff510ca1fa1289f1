"""The NMPC OCP: every cost variant builds and solves, bounds hold, plans stay finite."""

import math

import numpy as np
import pytest

from services.autonomy.nmpc import NmpcPlanner
from services.autonomy.nmpc_model import COSTS, ax_bounds, load_nmpc_params
from services.autonomy.planner import PlanRequest
from world.track import load_track

TRACK = load_track("1", obstacles=False)
S_STRAIGHT = 30.0  # the reference tracks start with a 100 m straight
S_CURVE = float(TRACK.s[int(np.argmax(np.abs(TRACK.kappa)))]) - 40.0  # before the tightest arc


def lateral_along(X: np.ndarray, s0: float) -> np.ndarray:
    out, s = [], s0
    for x, y in X[:, :2]:
        s, lat, _ = TRACK.project(x, y, s)
        out.append(lat)
    return np.array(out)


#: the solve's wall-clock budget lifted: with it, a solve's outcome depends on the machine's
#: load (a clamped far-off state took longer than 0.5 s under a loaded CI); the budget has its
#: own test below
UNTIMED = load_nmpc_params({"timeout_s": 60.0})


def req_at(s: float, u: float, *, t: float = 0.0, limit: float = 22.5, lat: float = 0.0):
    x, y = TRACK.offset_point(s, lat)
    psi = TRACK.at(s)[2]
    return PlanRequest(t, x, y, psi, u, 0.0, 0.0, 0.0, 0.0, s, limit)


@pytest.fixture(scope="module", params=COSTS)
def planner(request):
    return NmpcPlanner(TRACK, 0.0, UNTIMED, cost=request.param, backend="ipopt")


def check_plan(res, limit: float):
    p = load_nmpc_params()
    assert res.status == "ok", res
    assert res.finite()
    assert res.iterations > 0 and res.solve_time_ms > 0 and math.isfinite(res.cost)
    assert np.all(np.abs(res.delta_a_rad) <= p.limits.delta_max_rad + 1e-9)
    assert np.all(res.speed_mps <= limit + 0.15)
    assert np.all(res.speed_mps >= 0.0)
    # the plan covers at least the control horizon
    assert res.t_end_s - res.t0_s >= p.receding.control_horizon_s


@pytest.mark.parametrize("s", [S_STRAIGHT, S_CURVE])
def test_cost_variant_builds_and_solves(planner, s):
    planner.reset()
    res = planner.plan(req_at(s, 12.0, limit=22.5))
    check_plan(res, 22.5)
    pred = planner.predicted()
    # over the control horizon the predicted path stays on the perceived (here: real) centre line
    n = int(3.0 / pred["h"]) + 1
    lat = lateral_along(pred["X"][:n], s)
    assert np.max(np.abs(lat)) < 0.3
    # the steering rate bound holds on the solution
    g = np.diff(pred["X"][:, 5]) / pred["h"]
    assert np.all(np.abs(g) <= load_nmpc_params().limits.gamma_max_radps + 1e-6)


def test_exp3_5_pushes_to_the_speed_limit():
    pl = NmpcPlanner(TRACK, 0.0, UNTIMED, cost="exp3-5")
    res = pl.plan(req_at(S_STRAIGHT, 10.0, limit=12.5))
    check_plan(res, 12.5)
    assert res.speed_mps[-1] == pytest.approx(12.5, abs=0.2)
    res = pl.plan(req_at(S_STRAIGHT, 10.0, limit=20.0, t=0.1))
    assert res.speed_mps[-1] > 15.0


def test_exp2_holds_constant_speed():
    pl = NmpcPlanner(TRACK, 0.0, UNTIMED, cost="exp2")
    res = pl.plan(req_at(S_STRAIGHT, 15.0))
    check_plan(res, 22.5)
    assert np.max(np.abs(res.speed_mps - 15.0)) < 0.3


def test_speed_limit_below_current_speed_brakes_within_bounds():
    p = load_nmpc_params()
    pl = NmpcPlanner(TRACK, 0.0, UNTIMED, cost="exp3-5")
    res = pl.plan(req_at(S_STRAIGHT, 20.0, limit=12.5))
    assert res.status == "ok" and res.finite()
    acc = np.diff(res.speed_mps) / res.dt_s
    amin = np.array([ax_bounds(float(u), p)[0] for u in res.speed_mps[1:]])
    assert np.all(acc >= amin - 0.1)
    assert acc.min() < -2.0  # it does brake
    assert res.speed_mps[-1] <= 12.5 + 0.15


def test_bias_shifts_the_tracked_line():
    pl = NmpcPlanner(TRACK, 0.8, UNTIMED, cost="exp3-5")
    pl.plan(req_at(S_STRAIGHT, 12.0, lat=0.8))
    X = pl.predicted()["X"]
    n = int(3.0 / pl.predicted()["h"]) + 1  # the control horizon
    lat = lateral_along(X[:n], S_STRAIGHT)
    assert np.allclose(lat, 0.8, atol=0.05)
    # starting on the centre line it steers over to the left-offset line
    pl.reset()
    pl.plan(req_at(S_STRAIGHT, 12.0, lat=0.0))
    X = pl.predicted()["X"]
    assert lateral_along(X, S_STRAIGHT)[-1] == pytest.approx(0.8, abs=0.1)


def test_warm_start_lowers_iterations():
    """The same sequence of states, solved warm vs cold."""
    warm = NmpcPlanner(TRACK, 0.0, UNTIMED, cost="exp3-5", warm_start=True)
    cold = NmpcPlanner(TRACK, 0.0, UNTIMED, cost="exp3-5", warm_start=False)
    it_w, it_c = [], []
    r = warm.plan(req_at(S_CURVE, 12.0, t=0.0, limit=12.5))
    for k in range(1, 8):
        X = warm.predicted()["X"]
        # the next state: 0.1 s along the warm solution
        t = 0.1 * k
        h = warm.predicted()["h"]
        x = [np.interp(0.1, h * np.arange(len(X)), X[:, i]) for i in range(X.shape[1])]
        s = TRACK.project(x[0], x[1], S_CURVE)[0]
        req = PlanRequest(t, x[0], x[1], x[2], x[6], x[3], x[4], x[7], x[5], s, 12.5)
        r = warm.plan(req)
        rc = cold.plan(req)
        assert r.status == "ok" and rc.status == "ok"
        it_w.append(r.iterations)
        it_c.append(rc.iterations)
    assert sum(it_w) < sum(it_c)
    assert np.median(it_w) < np.median(it_c)


@pytest.mark.parametrize(
    "field", ["x_m", "u_mps", "yaw_rad", "delta_rad", "speed_max_mps", "t_s", "ax_mps2"]
)
def test_non_finite_request_fails_with_finite_plan(field):
    pl = NmpcPlanner(TRACK, 0.0, UNTIMED, cost="exp3-5")
    base = req_at(S_STRAIGHT, 12.0).__dict__.copy()
    for bad in (math.nan, math.inf):
        base[field] = bad
        res = pl.plan(PlanRequest(**base))
        assert res.status == "failed"
        assert np.all(np.isfinite(res.delta_a_rad)) and np.all(np.isfinite(res.speed_mps))
        assert len(res.delta_a_rad) == len(res.speed_mps) >= 1


def test_solver_timeout_reports_failed():
    p = load_nmpc_params({"timeout_s": 1e-4})
    pl = NmpcPlanner(TRACK, 0.0, p, cost="exp3-5")
    res = pl.plan(req_at(S_CURVE, 12.0))
    assert res.status == "failed"
    assert "Time" in pl.last_solve.status or "time" in pl.last_solve.status
    assert np.all(np.isfinite(res.delta_a_rad)) and np.all(np.isfinite(res.speed_mps))


def test_out_of_bounds_state_is_clamped_not_failed():
    pl = NmpcPlanner(TRACK, 0.0, UNTIMED, cost="exp3-5")
    base = req_at(S_STRAIGHT, 12.0).__dict__.copy()
    for upd in ({"delta_rad": 0.7, "u_mps": 3.0}, {"ax_mps2": 9.0, "u_mps": 40.0}):
        res = pl.plan(PlanRequest(**{**base, **upd}))
        assert res.status == "ok" and res.finite()
        assert np.all(np.abs(res.delta_a_rad) <= math.radians(30) + 1e-9)
        assert np.all(res.speed_mps <= 29.0 + 1e-9)
        pl.reset()
