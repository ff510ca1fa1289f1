"""Window features on synthetic signals with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from schemas.workload import GazeSampleData
from services.workload.features import (
    GazeBuffer,
    PupilBaseline,
    WindowArrays,
    detect_fixations,
    relative_pupil,
    transition_matrix,
    window_features,
)
from services.workload.params import load_workload_params
from world.screen import DRIVING, ELSEWHERE, SURVEILLANCE, UNKNOWN, load_layout

RATE = 30.0


@pytest.fixture(scope="module")
def fp():
    return load_workload_params().features


@pytest.fixture(scope="module")
def layout():
    return load_layout()


def _s(t, x, y, layout, pl=4.0, pr=4.0, valid=True):
    return GazeSampleData(t, x, y, layout.aoi_of(x, y, valid), pl if valid else None,
                          pr if valid else None, valid)  # fmt: skip


def test_fixed_gaze_is_one_fixation_of_known_duration(fp, layout):
    # 1 s of a sweeping gaze (60 deg/s, a saccade-speed motion), then a fixed gaze for 2 s.
    ppd = layout.px_per_deg
    samples = [_s(k / RATE, 200 + k * 3 * ppd, 300, layout) for k in range(30)]
    samples += [_s(1 + k / RATE, 1200, 500, layout) for k in range(60)]
    fixes = detect_fixations(WindowArrays.from_samples(samples), ppd, fp)
    assert len(fixes) == 1
    f = fixes[0]
    assert f.duration_s == pytest.approx(2.0, abs=1e-9)
    assert (f.x_px, f.y_px) == (1200, 500)
    assert f.dispersion_deg == 0.0
    assert f.aoi == DRIVING


def test_fixations_split_by_saccade_and_short_ones_dropped(fp, layout):
    samples = [_s(k / RATE, 500, 500, layout) for k in range(15)]  # 0.5 s
    samples += [_s(0.5 + k / RATE, 900, 500, layout) for k in range(2)]  # 67 ms: too short
    samples += [_s(0.5667 + k / RATE, 1300, 600, layout) for k in range(9)]  # 0.3 s
    fixes = detect_fixations(WindowArrays.from_samples(samples), layout.px_per_deg, fp)
    assert [round(f.duration_s, 3) for f in fixes] == [0.5, 0.3]


def test_short_blink_is_filled_long_blink_splits(fp, layout):
    def run(gap):
        s = [_s(k / RATE, 800, 400, layout) for k in range(20)]
        s += [_s((20 + k) / RATE, 0, 0, layout, valid=False) for k in range(gap)]
        s += [_s((20 + gap + k) / RATE, 800, 400, layout) for k in range(20)]
        return detect_fixations(WindowArrays.from_samples(s), layout.px_per_deg, fp)

    assert len(run(2)) == 1  # 67 ms <= 75 ms gap fill (Olsen 2012)
    assert run(2)[0].duration_s == pytest.approx(42 / RATE)
    assert len(run(5)) == 2


def test_known_aoi_sequence_gives_known_transitions():
    D, S, E, U = DRIVING, SURVEILLANCE, ELSEWHERE, UNKNOWN
    seq = np.array([D, D, S, S, U, S, D, U, U, D, E, E, D, S])
    m = transition_matrix(seq)
    want = np.zeros((3, 3))
    want[D, S] = 2
    want[S, D] = 1
    want[D, E] = 1
    want[E, D] = 1
    np.testing.assert_array_equal(m, want)


def test_pupil_normalised_by_baseline(fp, layout):
    base = PupilBaseline.from_samples(
        [[_s(k / RATE, 900, 500, layout, 4.0, 4.2) for k in range(30)],
         [_s(k / RATE, 900, 500, layout, 4.0, 4.2) for k in range(30)]]
    )  # fmt: skip
    assert (base.left_mm, base.right_mm, base.n_samples) == pytest.approx((4.0, 4.2, 60))
    s = [_s(k / RATE, 900, 500, layout, 4.4, 4.62) for k in range(60)]
    s[10] = GazeSampleData(s[10].t_device_s, 900, 500, "driving", None, 4.62, True)  # one eye lost
    s[11] = _s(s[11].t_device_s, 0, 0, layout, valid=False)
    w = WindowArrays.from_samples(s)
    rel = relative_pupil(w, base)
    assert np.isnan(rel[11])
    np.testing.assert_allclose(rel[~np.isnan(rel)], 0.1)
    f = window_features(w, base, layout, fp)
    assert f.pupil is not None
    assert f.pupil[0] == pytest.approx(0.1)
    assert f.pupil[1] == pytest.approx(0.0, abs=1e-12)
    assert f.pupil_valid_fraction == pytest.approx(59 / 60)


def test_eyes_on_road_is_fraction_of_valid_samples_on_driving(fp, layout):
    r = layout.rect("surveillance")
    cx, cy = r.center
    s = [_s(k / RATE, 900, 500, layout) for k in range(60)]
    s += [_s((60 + k) / RATE, cx, cy, layout) for k in range(30)]
    s += [_s((90 + k) / RATE, 0, 0, layout, valid=False) for k in range(30)]
    f = window_features(WindowArrays.from_samples(s), None, layout, fp)
    assert f.e == pytest.approx(60 / 90)
    assert f.valid_fraction == pytest.approx(0.75)
    assert f.pupil is None  # no baseline yet
    assert f.switches == 1


def test_fixation_features_and_trajectory(fp, layout):
    ppd = layout.px_per_deg
    pts = [(500, 500), (500 + 4 * ppd, 500), (500 + 4 * ppd, 500 + 3 * ppd)]
    s = []
    for i, (x, y) in enumerate(pts):
        s += [_s(i * 0.5 + k / RATE, x, y, layout) for k in range(15)]
    f = window_features(WindowArrays.from_samples(s), None, layout, fp)
    assert f.fixation is not None
    n, dmean, dsd, _disp, amp, frac = f.fixation
    assert n == 3
    assert dmean == pytest.approx(0.5)
    assert dsd == pytest.approx(0.0, abs=1e-12)
    assert amp == pytest.approx(3.5)  # (4 + 3) / 2 deg
    assert frac == pytest.approx(1.0)
    assert f.trajectory.shape == (2, 5)
    np.testing.assert_allclose(f.trajectory[:, 2:4], [[4.0, 0.0], [0.0, 3.0]])
    np.testing.assert_allclose(f.trajectory[:, 4], np.log(0.5))


def test_buffer_window_is_last_four_seconds(fp, layout):
    buf = GazeBuffer(128)
    for k in range(500):
        buf.append(_s(k / RATE, 100 + k, 200, layout))
    w = buf.window(4.0, 1 / RATE)
    assert len(w) == 120
    assert w.t[-1] == pytest.approx(499 / RATE)
    assert w.x[0] == 100 + 380
    buf.clear()
    assert buf.size == 0 and buf.last_t is None
