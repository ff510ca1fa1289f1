"""The latency compensation predicts with ``Plant.predict`` (one CasADi call for n steps): it must
give exactly what n calls of ``Plant.step`` give, on the servo laws' clipped and free branches."""

from __future__ import annotations

import numpy as np

from services.autonomy.nmpc_bench import Plant
from services.autonomy.nmpc_model import IAX, IDA, IU, NX, load_nmpc_params
from services.autonomy.planner import PlanResult


def test_predict_equals_the_stepping_loop_bit_for_bit():
    plant = Plant(load_nmpc_params(), dt_s=0.01)
    rng = np.random.default_rng(1)
    for _ in range(200):
        n = int(rng.integers(0, 30))
        m = int(rng.integers(2, 80))
        plan = PlanResult(
            float(rng.uniform(0.0, 10.0)),
            0.02,
            rng.normal(0.0, 0.1, m),  # steps up to 0.3 rad: the rate bound is met
            rng.uniform(0.0, 25.0, m),  # the speed servo's acceleration bounds are met
            "ok",
            "nmpc",
            0.0,
            0,
            0.0,
        )
        x = rng.normal(0.0, 0.5, NX)
        x[IU], x[IDA], x[IAX] = rng.uniform(0.5, 20.0), rng.normal(0.0, 0.1), rng.normal(0.0, 1.0)
        t = plan.t0_s + float(rng.uniform(-0.05, 0.5))
        xa, ta = x.copy(), t
        for _ in range(n):
            xa = plant.step(xa, plan, ta)
            ta += plant.dt_s
        xb, tb = plant.predict(x.copy(), plan, t, n)
        assert tb == ta
        assert np.array_equal(xa, xb)


def test_samples_are_the_samples_one_by_one():
    plan = PlanResult(
        1.0, 0.02, np.linspace(-0.1, 0.2, 30), np.linspace(5, 9, 30), "ok", "x", 0, 0, 0
    )
    ts = 1.0 + np.array([-0.1, 0.0, 0.013, 0.3, 0.58, 0.7])
    d, u = plan.samples(ts)
    assert [(float(a), float(b)) for a, b in zip(d, u, strict=True)] == [plan.sample(t) for t in ts]


def test_references_in_one_call_are_the_references_one_by_one():
    from services.autonomy.nmpc import NmpcPlanner
    from world.track import load_track

    tr = load_track("2", obstacles=False)
    rng = np.random.default_rng(3)
    for bias in (0.0, 0.7, -1.5):
        pl = NmpcPlanner(tr, bias, backend="ipopt")
        st = np.maximum.accumulate(rng.uniform(-5.0, tr.length_m + 5.0, 41))
        st[:3] = (-1.0, 0.0, 0.0)  # clamped at the start too
        rows = pl._refs_at(st)
        assert np.array_equal(rows, np.array([_ref_one_by_one(tr, bias, s) for s in st]))


def _ref_one_by_one(tr, b: float, s: float) -> np.ndarray:
    """The reference of one station as the planner computed it before: Track.at, then the
    bias offset and the offset line's curvature."""
    import math

    x, y, psi, kappa = tr.at(s)
    den = 1.0 - b * kappa
    return np.array(
        [x - b * math.sin(psi), y + b * math.cos(psi), math.cos(psi), math.sin(psi),
         kappa / den if den > 0.1 else 0.0]
    )  # fmt: skip
