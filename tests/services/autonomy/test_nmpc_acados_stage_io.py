"""The acados backend loads each solve's stage data through the solver's C functions directly
(nmpc_acados._StageIO); the template's per-stage ``set``/``constraints_set``/``get`` are the
reference: both must give the solver the same data, hence bit-identical plans."""

from __future__ import annotations

import re

import numpy as np
import pytest

from services.autonomy.nmpc import NmpcPlanner
from services.autonomy.nmpc_model import NX
from services.autonomy.planner import PlanRequest
from world.track import load_track


def _acados_available() -> bool:
    try:
        import acados  # noqa: F401

        return True
    except ImportError:
        return False


def _template_load(backend):
    """The per-stage loading through the template's methods (the backend's former code)."""
    s, N, p = backend.solver, backend.N, backend.p
    lim = p.limits

    def load(prob) -> None:
        for k in range(N + 1):
            third = prob.dist_req_m if backend.free_t else prob.u_c_mps
            s.set(k, "p", np.concatenate([prob.refs[k], [prob.t_p_s, prob.prog_off_m, third]]))
            xg = prob.x_guess[k]
            if backend.free_t:
                xg = np.concatenate([xg, [prob.t_p_s]])
            s.set(k, "x", xg)
            if k < N:
                s.set(k, "u", prob.u_guess[k])
            if k > 0:
                lb = [-lim.delta_max_rad, lim.u_min_mps]
                ub = [lim.delta_max_rad, float(prob.u_ub[k])]
                if backend.free_t:
                    lb.append(p.horizon.t_min_s)
                    ub.append(p.horizon.t_max_s)
                s.constraints_set(k, "lbx", np.array(lb))
                s.constraints_set(k, "ubx", np.array(ub))
        s.constraints_set(0, "lbx", prob.x0)
        s.constraints_set(0, "ubx", prob.x0)

    def solution():
        xs = np.array([s.get(k, "x") for k in range(N + 1)])
        us = np.array([s.get(k, "u") for k in range(N)])
        return xs, us

    return load, solution


@pytest.mark.skipif(not _acados_available(), reason="comma-deps-acados not installed")
@pytest.mark.parametrize("cost", ["exp1", "exp3-5"])
def test_stage_io_gives_the_plans_of_the_template_setters(cost):
    tr = load_track("1", obstacles=False)
    fast = NmpcPlanner(tr, 0.0, backend="acados", cost=cost)
    ref = NmpcPlanner(tr, 0.0, backend="acados", cost=cost)
    load, solution = _template_load(ref.backend)
    ref.backend._load = load
    ref.backend._io.solution = solution
    loaded = []
    orig = fast.backend._load

    def spy(prob) -> None:
        orig(prob)
        loaded.append(prob)

    fast.backend._load = spy
    for k, (s, u, vmax) in enumerate(
        [(150.0, 12.0, 22.5), (162.0, 12.3, 22.5), (175.0, 12.6, 14.0)]
    ):
        x, y, psi, _ = tr.at(s)
        req = PlanRequest(0.5 * k, x, y, psi + 0.01 * k, u, 0.05 * k, 0.0, 0.0, 0.01, s, vmax)
        a, b = fast.plan(req), ref.plan(req)
        assert a.status == b.status == "ok"
        assert np.array_equal(a.delta_a_rad, b.delta_a_rad)
        assert np.array_equal(a.speed_mps, b.speed_mps)
        assert a.cost == b.cost and a.iterations == b.iterations
        assert np.array_equal(fast.last_solve.x, ref.last_solve.x)
        assert fast.last_solve.x.shape[1] == NX
    assert loaded  # the fast path was the one taken


@pytest.mark.slow
@pytest.mark.skipif(not _acados_available(), reason="comma-deps-acados not installed")
def test_the_generated_functions_flags_keep_the_plans_bit_for_bit():
    """config/nmpc.yaml compiles the generated functions with -O3 (the template: -O2): IEEE
    semantics are kept, so a sequence of warm-started solves gives the same plans bit for bit."""
    from services.autonomy.nmpc_model import load_nmpc_params

    p = load_nmpc_params()
    assert p.acados.compile_flags == "-O3"
    o2 = p.model_copy(update={"acados": p.acados.model_copy(update={"compile_flags": "-O2"})})
    tr = load_track("1", obstacles=False)
    fast = NmpcPlanner(tr, 0.0, params=p, backend="acados", cost="exp3-5")
    ref = NmpcPlanner(tr, 0.0, params=o2, backend="acados", cost="exp3-5")
    assert fast.backend.build_dir != ref.backend.build_dir  # two builds, one per set of flags
    for planner, flags in ((fast, "-O3"), (ref, "-O2")):  # the flags reach the compiler
        make = (planner.backend.build_dir / "c_generated_code" / "Makefile").read_text()
        assert re.search(rf"^CFLAGS = .*{flags}", make, re.M), flags
    for k, (s, u, vmax) in enumerate(
        [(150.0, 12.0, 22.5), (158.0, 14.0, 22.5), (171.0, 16.5, 22.5), (186.0, 17.2, 14.0)]
    ):
        x, y, psi, _ = tr.at(s)
        req = PlanRequest(0.5 * k, x, y, psi - 0.02 * k, u, 0.03 * k, 0.0, 0.0, 0.01, s, vmax)
        a, b = fast.plan(req), ref.plan(req)
        assert a.status == b.status == "ok"
        assert a.iterations == b.iterations and a.cost == b.cost
        assert np.array_equal(fast.last_solve.x, ref.last_solve.x)
        assert np.array_equal(fast.last_solve.u, ref.last_solve.u)


@pytest.mark.slow
@pytest.mark.skipif(not _acados_available(), reason="comma-deps-acados not installed")
def test_the_condensed_warm_started_qp_solves_the_same_problem_deterministically():
    """config/nmpc.yaml condenses the QP's 40 stages into 8 blocks and warm-starts HPIPM. The
    options reach the generated solver; two planners fed the same requests give the same plans
    bit for bit (the plans depend on the requests only); and the uncondensed, cold QP reaches
    the same plans within the SQP's tolerance (the same problem, solved faster)."""
    import json

    from services.autonomy.nmpc_model import load_nmpc_params

    p = load_nmpc_params()
    assert (p.acados.qp_cond_n, p.acados.qp_warm_start, p.acados.hpipm_mode) == (8, 1, "BALANCE")
    plain = p.model_copy(
        update={"acados": p.acados.model_copy(update={"qp_cond_n": None, "qp_warm_start": 0})}
    )
    tr = load_track("1", obstacles=False)
    a = NmpcPlanner(tr, 0.0, params=p, backend="acados", cost="exp3-5")
    b = NmpcPlanner(tr, 0.0, params=p, backend="acados", cost="exp3-5")
    ref = NmpcPlanner(tr, 0.0, params=plain, backend="acados", cost="exp3-5")
    for planner, cond_n, warm in ((a, 8, 1), (ref, None, 0)):  # None: the template uses N
        (spec,) = planner.backend.build_dir.glob("masc_nmpc_*.json")
        opts = json.loads(spec.read_text())["solver_options"]
        assert (opts["qp_solver_cond_N"], opts["qp_solver_warm_start"]) == (cond_n, warm)
    for k, (s, u, vmax) in enumerate(
        [(150.0, 12.0, 22.5), (158.0, 14.0, 22.5), (171.0, 16.5, 22.5), (186.0, 17.2, 14.0)]
    ):
        x, y, psi, _ = tr.at(s)
        req = PlanRequest(0.5 * k, x, y, psi - 0.02 * k, u, 0.03 * k, 0.0, 0.0, 0.01, s, vmax)
        pa, pb, pr = a.plan(req), b.plan(req), ref.plan(req)
        assert pa.status == pb.status == pr.status == "ok"
        assert pa.cost == pb.cost and pa.iterations == pb.iterations
        assert np.array_equal(a.last_solve.x, b.last_solve.x)
        assert np.array_equal(a.last_solve.u, b.last_solve.u)
        assert np.max(np.abs(pa.delta_a_rad - pr.delta_a_rad)) < 2e-3  # rad, about 0.1 deg
        assert np.max(np.abs(pa.speed_mps - pr.speed_mps)) < 0.05
        assert abs(pa.cost - pr.cost) <= 1e-3 * max(1.0, abs(pr.cost))


def test_a_condensing_beyond_the_horizon_is_refused_with_a_clear_error():
    from pydantic import ValidationError

    from services.autonomy.nmpc_model import load_nmpc_params

    with pytest.raises(ValidationError, match=r"qp_cond_n 41: at most horizon.n_intervals \(40\)"):
        load_nmpc_params({"acados": {"qp_cond_n": 41}})
    with pytest.raises(ValidationError, match="qp_warm_start"):
        load_nmpc_params({"acados": {"qp_warm_start": 3}})
    assert load_nmpc_params({"acados": {"qp_cond_n": 40}}).acados.qp_cond_n == 40
    assert load_nmpc_params({"acados": {"qp_cond_n": None}}).acados.qp_cond_n is None
