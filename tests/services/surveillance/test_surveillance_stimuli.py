"""Stimulus generator: determinism, where the threat is, and what difficulty does to the pixels."""

from __future__ import annotations

import hashlib
from functools import cache

import numpy as np
import pytest

from services.surveillance.params import StimulusParams, load
from services.surveillance.stimuli import (
    difficulty_terms,
    grid_size,
    render_png,
    render_set,
    render_tile,
    threat_tile,
    tile_origin,
)

BASE = load().stimuli
LUMA = np.array([0.2126, 0.7152, 0.0722])
SEEDS = (0, 1, 2, 3)


#: The difficulty measurements use smaller tiles (same ground resolution) to keep them fast.
SMALL = BASE.model_copy(update={"tile_width_px": 320, "tile_height_px": 240})
VARIANTS: dict[str, StimulusParams] = {"base": SMALL}


def only(**ends) -> str:
    """Params whose hard end differs from the easy end only in the given terms (by name)."""
    name = ",".join(f"{k}={v}" for k, v in sorted(ends.items()))
    hard = SMALL.easy.model_copy(update=ends)
    VARIANTS[name] = SMALL.model_copy(update={"hard": hard})
    return name


@cache
def threat_diff(seed: int, d: float, variant: str = "base") -> np.ndarray:
    """|danger - clear| of the threat's tile of one seed (float RGB): the threat and its shadow."""
    p = VARIANTS[variant]
    k = threat_tile(seed)
    a = render_tile(seed, k, True, d, p).rgb.astype(float)
    b = render_tile(seed, k, False, d, p).rgb.astype(float)
    return np.abs(a - b)


@cache
def counts(seed: int, d: float, variant: str = "base") -> int:
    """Distractor objects drawn in the four tiles of a clear set."""
    tiles = [render_tile(seed, k, False, d, VARIANTS[variant]) for k in range(4)]
    return sum(t.counts["trees"] + t.counts["buildings"] + t.counts["vehicles"] for t in tiles)


def test_same_seed_same_pixels_and_png_bytes():
    a = render_set(11, True, 0.4, BASE)
    b = render_set(11, True, 0.4, BASE)
    assert a.rgb.dtype == np.uint8 and a.rgb.shape == (*grid_size(BASE)[::-1], 3)
    assert np.array_equal(a.rgb, b.rgb)
    h1 = hashlib.sha256(render_png(11, True, 0.4, BASE)).hexdigest()
    h2 = hashlib.sha256(render_png(11, True, 0.4, BASE)).hexdigest()
    assert h1 == h2
    c = render_set(12, True, 0.4, BASE)
    assert not np.array_equal(a.rgb, c.rgb)


def test_png_decodes_to_the_rendered_pixels():
    import io

    from PIL import Image

    r = render_set(5, False, 0.5, BASE)
    img = np.asarray(Image.open(io.BytesIO(render_png(5, False, 0.5, BASE))).convert("RGB"))
    assert np.array_equal(img, r.rgb)


def test_tiles_are_textured_scenes_not_blank():
    r = render_set(2, False, 0.5, BASE)
    for k in range(4):
        x0, y0 = tile_origin(k, BASE)
        tile = r.rgb[y0 : y0 + BASE.tile_height_px, x0 : x0 + BASE.tile_width_px].astype(float)
        assert tile.std() > 8.0
        assert len(np.unique(tile.reshape(-1, 3) // 8, axis=0)) > 50
    # Gaps between tiles have the gap colour.
    assert np.all(r.rgb[0, :, :] == BASE.gap_rgb)


def test_danger_differs_from_clear_only_at_the_threat():
    for seed in SEEDS[:2]:
        r = render_set(seed, True, 0.5, BASE)
        assert r.threat_tile == threat_tile(seed) and r.threat_box_px is not None
        clear = render_set(seed, False, 0.5, BASE)
        diff = np.abs(r.rgb.astype(int) - clear.rgb.astype(int)).max(axis=2)
        ys, xs = np.nonzero(diff)
        assert len(ys) > 100
        x0, y0, x1, y1 = r.threat_box_px
        assert xs.min() >= x0 and xs.max() < x1 and ys.min() >= y0 and ys.max() < y1
        tx, ty = tile_origin(r.threat_tile, BASE)
        assert x0 >= tx and x1 <= tx + BASE.tile_width_px
        assert y0 >= ty and y1 <= ty + BASE.tile_height_px
    assert clear.threat_tile is None and clear.threat_box_px is None
    # The tile renderer gives the same pixels as the grid.
    tx, ty = tile_origin(1, BASE)
    tile = render_tile(SEEDS[1], 1, True, 0.5, BASE).rgb
    assert np.array_equal(tile, r.rgb[ty : ty + BASE.tile_height_px, tx : tx + BASE.tile_width_px])


def test_threat_appears_in_every_tile_over_seeds():
    assert {threat_tile(s) for s in range(40)} == {0, 1, 2, 3}


def test_difficulty_terms_interpolate_the_yaml_ends():
    e, h = BASE.easy, BASE.hard
    t0, t1 = difficulty_terms(0.0, BASE), difficulty_terms(1.0, BASE)
    assert (t0.ground_m_per_px, t0.threat_contrast, t0.clutter) == (
        e.ground_m_per_px,
        e.threat_contrast,
        e.clutter,
    )
    assert (t1.ground_m_per_px, t1.threat_contrast, t1.clutter) == (
        h.ground_m_per_px,
        h.threat_contrast,
        h.clutter,
    )
    mid = difficulty_terms(0.5, BASE)
    assert mid.ground_m_per_px == pytest.approx(0.5 * (e.ground_m_per_px + h.ground_m_per_px))
    for bad in (-0.1, 1.1, float("nan")):
        with pytest.raises(ValueError):
            difficulty_terms(bad, BASE)


def test_threat_size_shrinks_with_altitude():
    """Only the ground resolution changes: threat area in pixels ~ 1 / (m per px)^2."""
    p = only(ground_m_per_px=BASE.easy.ground_m_per_px * 3.0)
    assert VARIANTS[p].easy.threat_contrast == VARIANTS[p].hard.threat_contrast
    for seed in SEEDS:
        areas = [int((threat_diff(seed, d, p).max(axis=2) > 3).sum()) for d in (0.0, 0.5, 1.0)]
        assert areas[0] > areas[1] > areas[2] > 0
        assert 5.0 < areas[0] / areas[2] < 13.0  # 3x the m/px: ~9x fewer pixels


def test_threat_contrast_scales_its_difference_from_the_ground():
    """Only the contrast changes (same scene, same pose): the threat's pixel difference from the
    clear image falls with it, about linearly."""
    p = only(threat_contrast=0.0)
    for seed in SEEDS:
        energy = [threat_diff(seed, d, p) @ LUMA for d in (0.0, 0.5, 1.0)]
        total = [float(e.sum()) for e in energy]
        assert total[0] > total[1] > total[2]
        assert 0.3 < total[1] / total[0] < 0.7
        mask = energy[0] > 3
        assert float(energy[2][mask].mean()) < 0.35 * float(energy[0][mask].mean())


def test_clutter_adds_distractors():
    p = only(clutter=BASE.easy.clutter * 4.0)
    low = sum(counts(s, 0.0, p) for s in SEEDS)
    high = sum(counts(s, 1.0, p) for s in SEEDS)
    assert high > 2.5 * low


def test_full_difficulty_range_makes_the_threat_smaller_and_fainter():
    for seed in SEEDS[:3]:
        e = [threat_diff(seed, d) @ LUMA for d in (0.0, 0.5, 1.0)]
        area = [int((x > 3).sum()) for x in e]
        total = [float(x.sum()) for x in e]
        assert area[0] > area[1] > area[2]
        assert total[0] > total[1] > total[2]
        assert counts(seed, 1.0) > counts(seed, 0.0)
