"""Tracks: centre lines built from clothoid/arc/straight segments, sampled densely.

Six reference tracks (1..6) come from the seeded generator with fixed seeds and are checked to be of
similar difficulty (total absolute heading change and minimum radius within a band); ``gen:SEED``
yields any number of further fixed-length tracks. The road is 20 m wide (10 m each side of the
centre line, spec section 1); obstacles stand on the centre line.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

ROAD_HALF_WIDTH_M = 10.0
DEFAULT_LENGTH_M = 1200.0
DS_M = 0.25
#: Seeds of the six reference tracks (turn per km 1.88..1.94 rad, minimum radius 151..159 m).
REFERENCE_SEEDS = {1: 6, 2: 9, 3: 24, 4: 33, 5: 38, 6: 57}


@dataclass(frozen=True)
class Segment:
    length_m: float
    k0: float  # curvature at start, 1/m (left +)
    k1: float  # curvature at end


@dataclass
class Track:
    name: str
    segments: list[Segment]
    obstacles_s: tuple[float, ...] = ()
    obstacle_radius_m: float = 0.6
    half_width_m: float = ROAD_HALF_WIDTH_M
    s: np.ndarray = field(init=False, repr=False)
    x: np.ndarray = field(init=False, repr=False)
    y: np.ndarray = field(init=False, repr=False)
    psi: np.ndarray = field(init=False, repr=False)
    kappa: np.ndarray = field(init=False, repr=False)
    #: the samples as Python floats, for the scalar arithmetic of `project` (the same doubles)
    _pts: tuple[list[float], list[float], list[float], list[float]] = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        total = sum(seg.length_m for seg in self.segments)
        n = math.ceil(total / DS_M) + 1
        s = np.linspace(0.0, total, n)
        kappa = np.empty(n)
        edges = np.cumsum([0.0] + [seg.length_m for seg in self.segments])
        for i, seg in enumerate(self.segments):
            m = (s >= edges[i]) & (s <= edges[i + 1])
            frac = (s[m] - edges[i]) / seg.length_m
            kappa[m] = seg.k0 + (seg.k1 - seg.k0) * frac
        ds = np.diff(s)
        psi = np.concatenate([[0.0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * ds)])
        pm = 0.5 * (psi[1:] + psi[:-1])
        x = np.concatenate([[0.0], np.cumsum(np.cos(pm) * ds)])
        y = np.concatenate([[0.0], np.cumsum(np.sin(pm) * ds)])
        self.s, self.x, self.y, self.psi, self.kappa = s, x, y, psi, kappa
        self._pts = (s.tolist(), x.tolist(), y.tolist(), psi.tolist())

    @property
    def length_m(self) -> float:
        return float(self.s[-1])

    def at(self, s: float) -> tuple[float, float, float, float]:
        """(x, y, heading, curvature) of the centre line at station s (clamped)."""
        s = min(max(s, 0.0), self.length_m)
        return (
            float(np.interp(s, self.s, self.x)),
            float(np.interp(s, self.s, self.y)),
            float(np.interp(s, self.s, self.psi)),
            float(np.interp(s, self.s, self.kappa)),
        )

    def offset_point(self, s: float, offset_m: float) -> tuple[float, float]:
        """Point at station s displaced `offset_m` to the left of the centre line."""
        x, y, psi, _ = self.at(s)
        return x - offset_m * math.sin(psi), y + offset_m * math.cos(psi)

    def project(
        self, x: float, y: float, s_hint: float | None = None
    ) -> tuple[float, float, float]:
        """Nearest centre-line point: (station s, signed lateral error left +, heading there).

        With a hint, searches +-40 m around it (O(1) per call); without, the whole track.
        """
        if s_hint is None:
            lo, hi = 0, len(self.s)
        else:
            i0 = int(s_hint / DS_M)
            lo, hi = max(0, i0 - 160), min(len(self.s), i0 + 160)
        if _compiled is not None:
            return _compiled(self.s, self.x, self.y, self.psi, float(x), float(y), lo, hi)
        return self._project_py(float(x), float(y), lo, hi)

    def _project_py(self, x: float, y: float, lo: int, hi: int) -> tuple[float, float, float]:
        """`project` in numpy and Python floats (the form every process runs unless
        `use_compiled` was called; the compiled kernel gives the same doubles)."""
        dx = self.x[lo:hi] - x
        dy = self.y[lo:hi] - y
        i = lo + int(np.argmin(dx * dx + dy * dy))
        # refine on both neighbouring segments and keep the closer foot point (Python floats:
        # the same double arithmetic as on numpy scalars, without their per-operation cost)
        ss, xs, ys, ps = self._pts
        best: tuple[float, float, float, float] | None = None
        for a in (i - 1, i):
            b = a + 1
            if a < 0 or b >= len(ss):
                continue
            ex, ey = xs[b] - xs[a], ys[b] - ys[a]
            seg2 = ex * ex + ey * ey
            t = ((x - xs[a]) * ex + (y - ys[a]) * ey) / seg2 if seg2 > 0 else 0.0
            t = min(max(t, 0.0), 1.0)
            px, py = xs[a] + t * ex, ys[a] + t * ey
            d2 = (x - px) ** 2 + (y - py) ** 2
            if best is None or d2 < best[0]:
                s_ = ss[a] + t * (ss[b] - ss[a])
                psi = ps[a] + t * (ps[b] - ps[a])
                lat = (x - px) * -math.sin(psi) + (y - py) * math.cos(psi)
                best = (d2, s_, float(lat), psi)
        assert best is not None
        return best[1], best[2], best[3]

    def obstacle_xy(self) -> list[tuple[float, float]]:
        return [self.at(s)[:2] for s in self.obstacles_s]

    def difficulty(self) -> dict[str, float]:
        """Figures used to check that tracks are of similar difficulty."""
        turn = float(np.sum(np.abs(self.kappa[1:]) * np.diff(self.s)))
        kmax = float(np.max(np.abs(self.kappa)))
        return {
            "length_m": self.length_m,
            "total_turn_rad": turn,
            "turn_per_km_rad": turn / self.length_m * 1000.0,
            "min_radius_m": 1.0 / kmax if kmax > 0 else math.inf,
        }

    def with_obstacles(self, obstacles_s: tuple[float, ...]) -> Track:
        return Track(
            self.name, self.segments, obstacles_s, self.obstacle_radius_m, self.half_width_m
        )


_ProjectKernel = Callable[
    [np.ndarray, np.ndarray, np.ndarray, np.ndarray, float, float, int, int],
    tuple[float, float, float],
]
_compiled: _ProjectKernel | None = None


def use_compiled() -> None:
    """Run `Track.project` in this process as the compiled kernel of `world.track_kernel`
    (numba; the same doubles, NaN and inf included; about 5x faster). For in-process trials,
    where it is a few per cent of a trial; services in real time keep the numpy form, since
    importing numba and loading the kernel would cost each process about half a second at
    start. Compiled, or loaded from numba's cache, here rather than on a first projection."""
    global _compiled
    if _compiled is None:
        from world.track_kernel import project

        z = np.zeros(2)
        project(z, z, z, z, 0.0, 0.0, 0, 2)
        _compiled = project


def generate(
    seed: int,
    length_m: float = DEFAULT_LENGTH_M,
    min_radius_m: float = 140.0,
    max_radius_m: float = 400.0,
    name: str | None = None,
) -> Track:
    """Seeded fixed-length track: a start straight, alternating clothoid-arc-clothoid curves
    separated by straights, and a finish straight. Same seed, same track."""
    rng = np.random.default_rng(seed)
    segs: list[Segment] = [Segment(100.0, 0.0, 0.0)]
    used = 100.0
    finish = 80.0
    sign = 1.0 if rng.random() < 0.5 else -1.0
    while True:
        radius = float(rng.uniform(min_radius_m, max_radius_m))
        k = sign / radius
        tr = float(rng.uniform(20.0, 40.0))
        arc = float(rng.uniform(40.0, 140.0))
        gap = float(rng.uniform(30.0, 90.0))
        need = 2 * tr + arc + gap
        if used + need + finish > length_m:
            break
        segs += [
            Segment(tr, 0.0, k),
            Segment(arc, k, k),
            Segment(tr, k, 0.0),
            Segment(gap, 0.0, 0.0),
        ]
        used += need
        sign = -sign if rng.random() < 0.8 else sign
    segs.append(Segment(length_m - used, 0.0, 0.0))
    return Track(name or f"gen:{seed}", segs)


def default_obstacles(track: Track, count: int = 4) -> tuple[float, ...]:
    """Obstacles evenly spaced on the centre line between 250 m and 150 m before the end."""
    a, b = 250.0, track.length_m - 150.0
    if count <= 0 or b <= a:
        return ()
    return tuple(float(v) for v in np.linspace(a, b, count))


def load_track(spec: str, obstacles: bool = True, obstacle_count: int = 4) -> Track:
    """`"1"`..`"6"` (reference tracks), `"gen:SEED"` (1200 m) or `"gen:SEED:LENGTH_M"`."""
    spec = str(spec).strip()
    if spec.startswith("gen:"):
        parts = spec[4:].split(":")
        try:
            seed = int(parts[0])
            length = float(parts[1]) if len(parts) > 1 else DEFAULT_LENGTH_M
        except (ValueError, IndexError):
            raise ValueError(
                f"bad track {spec!r}: expected gen:SEED or gen:SEED:LENGTH_M"
            ) from None
        if len(parts) > 2 or not 200.0 <= length <= 20000.0:
            raise ValueError(f"bad track {spec!r}: length must be 200..20000 m")
        tr = generate(seed, length_m=length)
    else:
        try:
            idx = int(spec)
        except ValueError:
            raise ValueError(f"bad track {spec!r}: expected 1..6 or gen:SEED") from None
        if idx not in REFERENCE_SEEDS:
            raise ValueError(f"bad track {spec!r}: reference tracks are 1..6")
        tr = generate(REFERENCE_SEEDS[idx], name=f"track{idx}")
    if obstacles:
        tr = tr.with_obstacles(default_obstacles(tr, obstacle_count))
    return tr


class LaneChange(Protocol):
    """The shape of an evasive lane change (a driver's tuning provides it)."""

    avoid_ramp_in_m: float
    avoid_hold_after_m: float
    avoid_ramp_out_m: float
    avoid_offset_m: float


def lane_change_offset(s: float, obstacles_s: list[float], p: LaneChange) -> float:
    """Intended lateral offset (left +) at station s around the obstacles seen so far: a smooth
    (raised-cosine) lane change that reaches the clearance before each obstacle."""
    off = 0.0
    for so in obstacles_s:
        a = so - p.avoid_ramp_in_m
        b = so + p.avoid_hold_after_m
        c = b + p.avoid_ramp_out_m
        if s < a or s > c:
            continue
        if s < so:
            f = 0.5 - 0.5 * math.cos(math.pi * min(1.0, (s - a) / (p.avoid_ramp_in_m * 0.8)))
        elif s <= b:
            f = 1.0
        else:
            f = 0.5 + 0.5 * math.cos(math.pi * (s - b) / p.avoid_ramp_out_m)
        if abs(f * p.avoid_offset_m) > abs(off):
            off = f * p.avoid_offset_m
    return off
