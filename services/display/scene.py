"""What the page draws of the world, computed once per track (pure, deterministic): the centre
line sampled for the road mesh, the centre-line marks of both themes, the obstacles and the
roadside speed cues. The page only turns these lists into meshes (static/scene.js)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from world.track import Track

from .params import SceneParams


def _r(v: float) -> float:
    return round(float(v), 3)


def centre_samples(track: Track, step_m: float) -> list[list[float]]:
    """[x, y, heading] every step_m along the centre line, both ends included."""
    n = max(2, math.ceil(track.length_m / step_m) + 1)
    out = []
    for s in np.linspace(0.0, track.length_m, n):
        x, y, psi, _ = track.at(float(s))
        out.append([_r(x), _r(y), round(psi, 5)])
    return out


def dashes(track: Track, p: SceneParams) -> list[list[float]]:
    """Road theme: [x, y, heading] of the centre of each white dash (length centre_dash_m,
    one every centre_dash_m + centre_gap_m, the first starting at the start line)."""
    pitch = p.centre_dash_m + p.centre_gap_m
    out = []
    s = p.centre_dash_m / 2.0
    while s <= track.length_m - p.centre_dash_m / 2.0:
        x, y, psi, _ = track.at(s)
        out.append([_r(x), _r(y), round(psi, 5)])
        s += pitch
    return out


def dash_stations(track: Track, p: SceneParams) -> list[float]:
    """Stations of the dash centres (the tests project them)."""
    pitch = p.centre_dash_m + p.centre_gap_m
    n = int((track.length_m - p.centre_dash_m) // pitch) + 1
    return [p.centre_dash_m / 2.0 + k * pitch for k in range(n)]


def dots(track: Track, p: SceneParams) -> list[list[float]]:
    """Offroad theme: [x, y] of the green dots on the centre line."""
    out = []
    s = 0.0
    while s <= track.length_m:
        x, y, _, _ = track.at(s)
        out.append([_r(x), _r(y)])
        s += p.dot_spacing_m
    return out


def _scatter(
    track: Track,
    rng: np.random.Generator,
    spacing_m: float,
    lo_m: float,
    hi_m: float,
    margin_m: float,
) -> list[list[float]]:
    """[x, y, size factor 0.7..1.3, variant 0..1] along both sides; a point nearer than lo_m to
    any part of the centre line is dropped (curves bring the other side of the road close)."""
    out = []
    s = -margin_m
    while s <= track.length_m + margin_m:
        for side in (1.0, -1.0):
            ds = float(rng.uniform(-0.4, 0.4)) * spacing_m
            # nearer the road more often: the cues that pass close give the speed
            off = lo_m + (hi_m - lo_m) * float(rng.random()) ** 2
            size = float(rng.uniform(0.7, 1.3))
            variant = float(rng.random())
            st = min(max(s + ds, 0.0), track.length_m)
            x, y, psi, _ = track.at(st)
            # past the ends the road goes on straight (the start and finish straights)
            ext = (s + ds) - st
            x += ext * math.cos(psi)
            y += ext * math.sin(psi)
            px, py = x - side * off * math.sin(psi), y + side * off * math.cos(psi)
            _, lat, _ = track.project(px, py)
            if abs(lat) < lo_m - 1e-6:
                continue
            out.append([_r(px), _r(py), round(size, 3), round(variant, 3)])
        s += spacing_m
    return out


def build_scene(track: Track, p: SceneParams) -> dict[str, Any]:
    """The scene description sent to pages in the `hello` message."""
    rng = np.random.default_rng(np.random.SeedSequence([p.cue_seed, _track_seed(track.name)]))
    return {
        "track": track.name,
        "length_m": _r(track.length_m),
        "half_width_m": track.half_width_m,
        "centre": centre_samples(track, p.sample_step_m),
        "dashes": dashes(track, p),
        "dots": dots(track, p),
        "obstacles": [
            {
                "index": i,
                "x": _r(x),
                "y": _r(y),
                "s": _r(s),
                "heading": round(track.at(s)[2], 5),
                "radius_m": track.obstacle_radius_m,
            }
            for i, (s, (x, y)) in enumerate(
                zip(track.obstacles_s, track.obstacle_xy(), strict=True)
            )
        ],
        # trees (road) or rocks (offroad), and grass tufts (offroad) nearer the road
        "cues": _scatter(
            track, rng, p.cue_spacing_m, p.cue_min_offset_m, p.cue_max_offset_m, 150.0
        ),
        "tufts": _scatter(track, rng, p.cue_spacing_m / 3.0, track.half_width_m + 0.5, 35.0, 150.0),
        "params": {
            "centre_dash_m": p.centre_dash_m,
            "centre_line_width_m": p.centre_line_width_m,
            "dot_radius_m": p.dot_radius_m,
            "obstacle_height_m": p.obstacle_height_m,
            "fog_near_m": p.fog_near_m,
            "fog_far_m": p.fog_far_m,
        },
    }


def _track_seed(name: str) -> int:
    """A stable number from the track's name (Python's hash() changes between runs)."""
    return sum((i + 1) * ord(c) for i, c in enumerate(name)) % (2**31)
