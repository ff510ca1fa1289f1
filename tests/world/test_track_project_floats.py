"""Track.project, in its numpy form and as the compiled kernel `use_compiled` switches to: the
same doubles as the numpy arithmetic of the reference below, for points on, near and off the
track, with and without a hint, and the same non-finite results for non-finite points."""

from __future__ import annotations

import math

import numpy as np
import pytest

import world.track
from world.track import DS_M, load_track


def _reference(tr, x, y, s_hint=None):
    if s_hint is None:
        lo, hi = 0, len(tr.s)
    else:
        i0 = int(s_hint / DS_M)
        lo, hi = max(0, i0 - 160), min(len(tr.s), i0 + 160)
    dx, dy = tr.x[lo:hi] - x, tr.y[lo:hi] - y
    i = lo + int(np.argmin(dx * dx + dy * dy))
    best = None
    for a in (i - 1, i):
        b = a + 1
        if a < 0 or b >= len(tr.s):
            continue
        ex, ey = tr.x[b] - tr.x[a], tr.y[b] - tr.y[a]
        seg2 = ex * ex + ey * ey
        t = ((x - tr.x[a]) * ex + (y - tr.y[a]) * ey) / seg2 if seg2 > 0 else 0.0
        t = min(max(t, 0.0), 1.0)
        px, py = tr.x[a] + t * ex, tr.y[a] + t * ey
        d2 = (x - px) ** 2 + (y - py) ** 2
        if best is None or d2 < best[0]:
            s_ = float(tr.s[a] + t * (tr.s[b] - tr.s[a]))
            psi = float(tr.psi[a] + t * (tr.psi[b] - tr.psi[a]))
            lat = (x - px) * -math.sin(psi) + (y - py) * math.cos(psi)
            best = (d2, s_, float(lat), psi)
    return best[1], best[2], best[3]


@pytest.fixture(params=["numpy", "compiled"])
def form(request, monkeypatch):
    """Each test in both forms; the compiled one only for the test (restored after it)."""
    monkeypatch.setattr(world.track, "_compiled", None)
    if request.param == "compiled":
        world.track.use_compiled()
        assert world.track._compiled is not None
    return request.param


def test_project_gives_the_numpy_scalar_results(form):
    rng = np.random.default_rng(0)
    for name in ("1", "4"):
        tr = load_track(name, obstacles=False)
        for i in range(20000):
            s = float(rng.uniform(-20.0, tr.length_m + 20.0))
            x, y = tr.offset_point(min(max(s, 0.0), tr.length_m), float(rng.normal(0.0, 4.0)))
            x, y = x + float(rng.normal(0.0, 0.3)), y + float(rng.normal(0.0, 0.3))
            if i % 3 == 0:
                x, y = np.float64(x), np.float64(y)
            hint = None if i % 5 == 0 else s + float(rng.normal(0.0, 5.0))
            got = tr.project(x, y, hint)
            assert got == _reference(tr, x, y, hint)
            assert all(type(v) is float for v in got)


def test_project_keeps_the_references_non_finite_results(form):
    tr = load_track("1", obstacles=False)
    for x, y, hint in ((math.nan, 0.0, 100.0), (0.0, math.nan, None), (math.inf, 0.0, 50.0),
                       (1e9, 1e9, None), (-5.0, -3.0, 0.0)):  # fmt: skip
        with np.errstate(invalid="ignore"):  # the reference's numpy scalars warn on inf * 0
            got, ref = tr.project(x, y, hint), _reference(tr, x, y, hint)
        assert np.array_equal(got, ref, equal_nan=True), (x, y, hint, got, ref)
