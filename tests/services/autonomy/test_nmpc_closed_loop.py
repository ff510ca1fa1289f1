"""Closed loop of planner + executor alone, on its own 3-DoF model as the plant."""

import time

import numpy as np
import pytest

from services.autonomy.nmpc import NmpcPlanner
from services.autonomy.nmpc_bench import bench_nmpc, closed_loop
from services.autonomy.nmpc_model import load_nmpc_params
from services.autonomy.planner import PlanRequest
from world.track import load_track


def test_closed_loop_low_speed_tracks_the_centre_line():
    r = closed_loop("1", 12.5, 0.0, s_end_m=420.0)  # start straight and the first curves
    assert r["completed"]
    assert r["statuses"].get("safe-stop", 0) == 0
    assert r["mean_abs_err_at_speed_m"] < 0.15
    assert r["max_abs_err_m"] < 0.5
    assert not r["lift_off"]
    assert 12.0 < r["max_speed_mps"] < 12.5 + 0.3


@pytest.mark.parametrize("bias", [0.8, -0.8])
def test_closed_loop_biased_tracks_the_offset_line(bias):
    r = closed_loop("2", 12.5, bias, s_start_m=0.0, s_end_m=360.0)
    assert r["completed"]
    assert r["mean_abs_err_at_speed_m"] < 0.15  # error to the offset (perceived) line
    assert r["mean_offset_m"] == pytest.approx(bias, abs=0.15)


@pytest.mark.slow
def test_closed_loop_high_speed_no_lift_off():
    r = closed_loop("3", 22.5, 0.0, s_end_m=700.0)
    assert r["completed"]
    assert r["mean_abs_err_at_speed_m"] < 0.30
    assert not r["lift_off"]


def test_bench_function_reports_figures():
    out = bench_nmpc("ipopt", solves=15)
    for key in ("solve_time_ms", "cpu_time_ms", "iterations"):
        assert set(out[key]) == {"median", "p95", "max"}
        assert 0 < out[key]["median"] <= out[key]["p95"] <= out[key]["max"]
    assert out["failures"] == 0 and out["solves"] == 15


def _acados_available() -> bool:
    try:
        import acados  # noqa: F401

        return True
    except ImportError:
        return False


@pytest.mark.skipif(not _acados_available(), reason="comma-deps-acados not installed")
@pytest.mark.parametrize("cost", ["exp1", "exp2", "exp3-5"])
def test_acados_solves_the_same_problem(cost):
    tr = load_track("1", obstacles=False)
    x, y, psi, _ = tr.at(150.0)
    req = PlanRequest(0.0, x, y, psi, 12.0, 0.0, 0.0, 0.0, 0.0, 150.0, 22.5)
    a = NmpcPlanner(tr, 0.0, backend="acados", cost=cost).plan(req)
    untimed = load_nmpc_params({"timeout_s": 60.0})  # its outcome not the machine's load
    i = NmpcPlanner(tr, 0.0, untimed, backend="ipopt", cost=cost).plan(req)
    assert a.status == "ok" and i.status == "ok" and a.solver == "acados"
    assert a.finite()
    assert a.cost == pytest.approx(i.cost, rel=2e-3, abs=2e-3)
    n = min(len(a.speed_mps), len(i.speed_mps))
    # exp1 weighs time lightly (w1 = 0.05): its optimum is flat in the speed profile, and the
    # backends stop at different tolerances (IPOPT 1e-5, acados 1e-3). The plan's angle is the
    # servo's command, which leads the road-wheel angle and swings wider than it: 3 mrad.
    tol_u, tol_d = (0.6, 5e-3) if cost == "exp1" else (0.05, 3e-3)
    assert np.max(np.abs(a.speed_mps[:n] - i.speed_mps[:n])) < tol_u
    assert np.max(np.abs(a.delta_a_rad[:n] - i.delta_a_rad[:n])) < tol_d


@pytest.mark.skipif(not _acados_available(), reason="comma-deps-acados not installed")
def test_acados_recovers_from_a_corrupted_solver_memory():
    """A failed SQP can leave non-finite multipliers in acados' memory (the plan's primal guess
    is set anew each solve, the multipliers are not); without a reset every later QP fails at
    once. Poison them as such a failure does: the planner must be back to `ok` within a solve."""
    tr = load_track("1", obstacles=False)
    pl = NmpcPlanner(tr, 0.0, backend="acados", cost="exp3-5")

    def req(s: float, t: float) -> PlanRequest:
        x, y, psi, _ = tr.at(s)
        return PlanRequest(t, x, y, psi, 12.0, 0.0, 0.0, 0.0, 0.0, s, 22.5)

    assert pl.plan(req(150.0, 0.0)).status == "ok"
    solver, n = pl.backend.solver, pl.backend.N
    for k in range(n):
        solver.set(k, "pi", np.full_like(solver.get(k, "pi"), np.nan))
    for k in range(n + 1):
        solver.set(k, "lam", np.full_like(solver.get(k, "lam"), np.nan))
    statuses = [pl.plan(req(162.0 + 12.0 * k, 1.0 + k)).status for k in range(3)]
    assert statuses == ["ok", "ok", "ok"]


def _build_acados_in(cache: str, go=None, out=None) -> str:
    from services.autonomy.nmpc import load_nmpc_params

    p = load_nmpc_params()
    d = p.model_dump(by_alias=True)
    d["backend"] = "acados"
    d["acados"] = {**d["acados"], "cache_dir": cache}
    tr = load_track("1", obstacles=False)
    if go is not None:
        go.wait()  # every process imported and ready: start the builds together
    try:
        pl = NmpcPlanner(tr, 0.0, type(p).model_validate(d))
        x, y, psi, _ = tr.at(150.0)
        plan = pl.plan(PlanRequest(0.0, x, y, psi, 12.0, 0.0, 0.0, 0.0, 0.0, 150.0, 22.5))
        status = plan.status + (" compiled" if pl.backend.compiled else "")
    except Exception as e:
        status = f"{type(e).__name__}: {e}"
    if out is not None:
        out.put(status)
    return status


@pytest.mark.slow
@pytest.mark.skipif(not _acados_available(), reason="comma-deps-acados not installed")
def test_acados_processes_started_together_share_one_fresh_cache(tmp_path):
    """`masc sim --jobs 2` on a machine with no compiled solver yet: the workers find the cache
    empty at once. One generates and compiles, the others wait and load it (the generator's
    `makedirs` refused the later ones before). A folder left by a build cut short (generated
    code, no library) is built again."""
    import multiprocessing as mp

    cache = tmp_path / "cache"
    ctx = mp.get_context("spawn")
    go, out = ctx.Event(), ctx.Queue()
    procs = [ctx.Process(target=_build_acados_in, args=(str(cache), go, out)) for _ in range(3)]
    for pr in procs:
        pr.start()
    time.sleep(8.0)  # let them import (spawned interpreters)
    go.set()
    statuses = [out.get(timeout=300) for _ in procs]
    for pr in procs:
        pr.join(timeout=30)
    assert sorted(statuses) == ["ok", "ok", "ok compiled"]  # compiled once, loaded twice
    built = list(cache.iterdir())
    assert len(built) == 1
    for so in built[0].glob("c_generated_code/*.so"):
        so.unlink()
    assert _build_acados_in(str(cache)) == "ok compiled"
