"""Tracks: six reference tracks of similar difficulty, seeded generator, projection."""

import math

import numpy as np
import pytest

from world.track import ROAD_HALF_WIDTH_M, generate, load_track


def test_reference_tracks_similar_difficulty():
    figs = [load_track(str(i)).difficulty() for i in range(1, 7)]
    turn = [f["turn_per_km_rad"] for f in figs]
    radius = [f["min_radius_m"] for f in figs]
    assert max(turn) / min(turn) < 1.1
    assert max(radius) / min(radius) < 1.1
    assert all(f["length_m"] == pytest.approx(1200.0) for f in figs)


def test_generator_deterministic_and_distinct():
    a, b, c = generate(5), generate(5), generate(6)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.y, b.y)
    assert not np.allclose(a.y, c.y)


def test_projection_signed_lateral_error():
    tr = load_track("1")
    for s in (10.0, 300.0, 700.0, 1100.0):
        _x, _y, _psi, _ = tr.at(s)
        for off in (-3.0, 0.0, 2.5):
            px, py = tr.offset_point(s, off)
            s2, lat, _ = tr.project(px, py, s + 5.0)
            assert s2 == pytest.approx(s, abs=0.05)
            assert lat == pytest.approx(off, abs=0.02)


def test_obstacles_on_centre_line_and_road_width():
    tr = load_track("2")
    assert len(tr.obstacles_s) == 4
    for (x, y), s in zip(tr.obstacle_xy(), tr.obstacles_s, strict=True):
        assert tr.project(x, y, s)[1] == pytest.approx(0.0, abs=1e-6)
    assert ROAD_HALF_WIDTH_M == 10.0
    assert load_track("2", obstacles=False).obstacles_s == ()


@pytest.mark.parametrize("bad", ["0", "7", "x", "gen:", "gen:a", "gen:1:50", "gen:1:2:3"])
def test_bad_track_specs(bad):
    with pytest.raises(ValueError):
        load_track(bad)


def test_short_generated_track():
    tr = load_track("gen:3:400")
    assert tr.length_m == pytest.approx(400.0)
    assert math.isfinite(tr.difficulty()["min_radius_m"])


def test_projection_exact_between_grid_nodes():
    tr = load_track("1")
    for s in np.linspace(100.0, 101.0, 41):  # includes points just before a grid node
        x, y = tr.offset_point(s, 0.0)
        assert tr.project(x, y, s)[0] == pytest.approx(s, abs=2e-3)
