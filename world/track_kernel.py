"""The compiled form of `Track.project` (numba), loaded by `world.track.use_compiled`."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def project(  # pragma: no cover - compiled (numba)
    ss: np.ndarray, xs: np.ndarray, ys: np.ndarray, ps: np.ndarray,
    x: float, y: float, lo: int, hi: int,
) -> tuple[float, float, float]:  # fmt: skip
    """`Track.project` on samples lo..hi-1: the nearest sample (the first of equals, or the
    first NaN distance, as numpy's argmin), then the closer foot point on its two neighbouring
    segments. Plain IEEE arithmetic (no fast-math): the doubles numpy and Python floats give."""
    i = lo
    best_d = math.inf
    for k in range(lo, hi):
        dx = xs[k] - x
        dy = ys[k] - y
        d = dx * dx + dy * dy
        if d != d:
            i = k
            break
        if d < best_d:
            best_d = d
            i = k
    n = len(ss)
    found = False
    bd2 = 0.0
    bs = 0.0
    blat = 0.0
    bpsi = 0.0
    for a in (i - 1, i):
        b = a + 1
        if a < 0 or b >= n:
            continue
        ex = xs[b] - xs[a]
        ey = ys[b] - ys[a]
        seg2 = ex * ex + ey * ey
        t = ((x - xs[a]) * ex + (y - ys[a]) * ey) / seg2 if seg2 > 0 else 0.0
        t = min(max(t, 0.0), 1.0)
        px = xs[a] + t * ex
        py = ys[a] + t * ey
        d2 = (x - px) * (x - px) + (y - py) * (y - py)
        if not found or d2 < bd2:
            found = True
            bd2 = d2
            bs = ss[a] + t * (ss[b] - ss[a])
            bpsi = ps[a] + t * (ps[b] - ps[a])
            blat = (x - px) * -math.sin(bpsi) + (y - py) * math.cos(bpsi)
    return bs, blat, bpsi
