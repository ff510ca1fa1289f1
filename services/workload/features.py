"""Features of a sliding gaze window (4 s at 30 Hz, spec section 1).

One function, `window_features`, turns the samples of a window into the four evidence sources of
spec Table 2.2; training and the online estimator both call it, so features never differ
between the two:

* gaze trajectory: AOI code per sample (HMM input), AOI transition matrix and switch count;
* pupil size normalised by the participant's baseline: relative dilation p / p_baseline - 1 per
  eye, averaged over the valid eyes (SVM input: mean, SD, 10th and 90th percentile);
* fixation features from an I-VT filter (Salvucci & Goldberg 2000; Olsen 2012): count, mean and
  SD of durations, mean dispersion, mean saccade amplitude, fraction of time in fixations (SVM);
* fixation trajectory: the sequence of fixation centroids; GMM rows per fixation after the first
  (position on the canvas, displacement from the previous fixation in deg, log duration).

Plus eyes-on-road e: the fraction of valid samples of the window on the driving screen.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from schemas.workload import GazeSampleData
from world.screen import AOI_CODE, DRIVING, N_VALID_AOIS, UNKNOWN, ScreenLayout

from .params import FeatureParams

#: Bumped whenever the meaning or order of a feature changes (part of the bundle's hash).
FEATURE_VERSION = 1
PUPIL_FEATURES = ("pupil_rel_mean", "pupil_rel_sd", "pupil_rel_p10", "pupil_rel_p90")
FIXATION_FEATURES = (
    "fix_count",
    "fix_dur_mean_s",
    "fix_dur_sd_s",
    "fix_dispersion_mean_deg",
    "saccade_amp_mean_deg",
    "fix_time_fraction",
)
_ONEHOT = np.eye(4)
TRAJECTORY_FEATURES = ("x_frac", "y_frac", "dx_deg", "dy_deg", "log_dur")


@dataclass(frozen=True)
class PupilBaseline:
    """Per-eye baseline pupil diameters (mm), from the protocol's baseline recordings."""

    left_mm: float
    right_mm: float
    n_samples: int

    @classmethod
    def from_samples(cls, recordings: Iterable[Iterable[GazeSampleData]]) -> PupilBaseline:
        """Mean diameter per eye over all valid samples of all recordings (the protocol records
        the baseline twice, ~30 s each). An eye never seen falls back to the other eye."""
        left: list[float] = []
        right: list[float] = []
        for rec in recordings:
            for s in rec:
                if s.valid and s.pupil_left_mm is not None:
                    left.append(s.pupil_left_mm)
                if s.valid and s.pupil_right_mm is not None:
                    right.append(s.pupil_right_mm)
        if not left and not right:
            raise ValueError("no valid pupil sample in the baseline recordings")
        lm = float(np.mean(left)) if left else float(np.mean(right))
        rm = float(np.mean(right)) if right else lm
        return cls(left_mm=lm, right_mm=rm, n_samples=max(len(left), len(right)))


@dataclass
class WindowArrays:
    """Samples of one window as arrays; missing pupils are NaN."""

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    valid: np.ndarray
    aoi: np.ndarray
    pl: np.ndarray
    pr: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @classmethod
    def from_samples(cls, samples: Iterable[GazeSampleData]) -> WindowArrays:
        rows = list(samples)
        nan = float("nan")
        return cls(
            t=np.array([s.t_device_s for s in rows], dtype=float),
            x=np.array([s.x_px for s in rows], dtype=float),
            y=np.array([s.y_px for s in rows], dtype=float),
            valid=np.array([s.valid for s in rows], dtype=bool),
            aoi=np.array([AOI_CODE.get(s.aoi, UNKNOWN) if s.valid else UNKNOWN for s in rows]),
            pl=np.array([nan if s.pupil_left_mm is None else s.pupil_left_mm for s in rows]),
            pr=np.array([nan if s.pupil_right_mm is None else s.pupil_right_mm for s in rows]),
        )

    def slice(self, a: int, b: int) -> WindowArrays:
        return WindowArrays(
            self.t[a:b], self.x[a:b], self.y[a:b], self.valid[a:b], self.aoi[a:b],
            self.pl[a:b], self.pr[a:b],
        )  # fmt: skip


class GazeBuffer:
    """Ring of recent samples with O(1) append and a contiguous view of the last window.

    Each sample is written twice (at i and i + capacity) so the newest `capacity` samples are
    always one contiguous slice.
    """

    def __init__(self, capacity: int) -> None:
        self.cap = int(capacity)
        n = 2 * self.cap
        self._t = np.zeros(n)
        self._x = np.zeros(n)
        self._y = np.zeros(n)
        self._v = np.zeros(n, dtype=bool)
        self._a = np.full(n, UNKNOWN, dtype=np.int64)
        self._pl = np.full(n, np.nan)
        self._pr = np.full(n, np.nan)
        self._i = 0
        self.size = 0

    def clear(self) -> None:
        self._i = 0
        self.size = 0

    @property
    def last_t(self) -> float | None:
        return None if self.size == 0 else float(self._t[(self._i - 1) % self.cap])

    def append(self, s: GazeSampleData) -> None:
        nan = math.nan
        row = (
            s.t_device_s, s.x_px, s.y_px, s.valid,
            AOI_CODE.get(s.aoi, UNKNOWN) if s.valid else UNKNOWN,
            nan if s.pupil_left_mm is None else s.pupil_left_mm,
            nan if s.pupil_right_mm is None else s.pupil_right_mm,
        )  # fmt: skip
        for j in (self._i, self._i + self.cap):
            self._t[j], self._x[j], self._y[j], self._v[j], self._a[j], self._pl[j], self._pr[j] = (
                row
            )
        self._i = (self._i + 1) % self.cap
        self.size = min(self.cap, self.size + 1)

    def window(self, window_s: float, period_s: float) -> WindowArrays:
        """Samples with t > t_newest - window_s (half a period of tolerance)."""
        end = self._i + self.cap
        start = end - self.size
        t = self._t[start:end]
        if self.size:
            start += int(np.searchsorted(t, t[-1] - window_s + 0.5 * period_s, side="left"))
        sl = slice(start, end)
        return WindowArrays(
            self._t[sl], self._x[sl], self._y[sl], self._v[sl], self._a[sl],
            self._pl[sl], self._pr[sl],
        )  # fmt: skip


@dataclass(frozen=True)
class Fixation:
    t_start_s: float
    t_end_s: float
    x_px: float
    y_px: float
    dispersion_deg: float
    aoi: int
    n_samples: int

    @property
    def duration_s(self) -> float:
        return self.t_end_s - self.t_start_s


def _fill_gaps(x: np.ndarray, y: np.ndarray, valid: np.ndarray, max_gap: int):
    """Olsen 2012 gap fill-in: linear interpolation over invalid runs of at most `max_gap`
    samples bounded by valid samples on both sides."""
    if max_gap <= 0 or valid.all():
        return x, y, valid
    x, y, v = x.copy(), y.copy(), valid.copy()
    n = len(v)
    i = 0
    while i < n:
        if v[i]:
            i += 1
            continue
        j = i
        while j < n and not v[j]:
            j += 1
        if i > 0 and j < n and (j - i) <= max_gap:
            for k in range(i, j):
                f = (k - i + 1) / (j - i + 1)
                x[k] = x[i - 1] + f * (x[j] - x[i - 1])
                y[k] = y[i - 1] + f * (y[j] - y[i - 1])
                v[k] = True
        i = j
    return x, y, v


def detect_fixations(w: WindowArrays, px_per_deg: float, fp: FeatureParams) -> list[Fixation]:
    """I-VT fixation identification (Salvucci & Goldberg 2000; Olsen 2012).

    Consecutive valid samples whose point-to-point angular velocity is below the threshold form
    a run; runs are fixations, kept if at least `min_fixation_s` long. Duration of a run of
    n samples = t_last - t_first + one sample period (a fixed gaze of 2 s at 30 Hz, 60 samples,
    is one fixation of 2.0 s). Dispersion = (max x - min x) + (max y - min y), in deg (the I-DT
    dispersion measure of Salvucci & Goldberg 2000).
    """
    n = len(w)
    if n < 2:
        return []
    period = 1.0 / fp.sample_rate_hz
    x, y, v = _fill_gaps(w.x, w.y, w.valid, math.floor(fp.max_gap_fill_s / period + 1e-9))
    dt = np.diff(w.t)
    dt = np.where(dt > 0, dt, period)
    vel = np.hypot(np.diff(x), np.diff(y)) / px_per_deg / dt  # deg/s, between i and i+1
    slow = np.zeros(n, dtype=bool)
    # slow[i]: samples i-1 and i both valid and the velocity between them below threshold
    slow[1:] = v[1:] & v[:-1] & (vel < fp.ivt_velocity_threshold_deg_s)
    # Runs break wherever the pair (i-1, i) is not slow; a run is a fixation candidate when it
    # starts on a valid sample (every later sample of the run is valid by construction).
    breaks = np.flatnonzero(~slow)  # every segment [breaks[k], breaks[k+1]) is one run
    ends = np.append(breaks[1:], n)
    dur = w.t[ends - 1] - w.t[breaks] + period
    keep = v[breaks] & (dur >= fp.min_fixation_s - 1e-9)
    if not keep.any():
        return []
    cnt = (ends - breaks)[keep].astype(float)
    cx = np.add.reduceat(x, breaks)[keep]
    cy = np.add.reduceat(y, breaks)[keep]
    xr = (np.maximum.reduceat(x, breaks) - np.minimum.reduceat(x, breaks))[keep]
    yr = (np.maximum.reduceat(y, breaks) - np.minimum.reduceat(y, breaks))[keep]
    votes = np.add.reduceat(_ONEHOT[w.aoi], breaks, axis=0)[keep]
    starts, dur = breaks[keep], dur[keep]
    votes[:, UNKNOWN] = 0.0
    aoi = np.where(votes.max(axis=1) > 0, votes.argmax(axis=1), UNKNOWN)
    disp = (xr + yr) / px_per_deg
    t0 = w.t[starts]
    return [
        Fixation(float(t0[k]), float(t0[k] + dur[k]), float(cx[k] / cnt[k]), float(cy[k] / cnt[k]),
                 float(disp[k]), int(aoi[k]), int(cnt[k]))
        for k in range(len(starts))
    ]  # fmt: skip


def transition_matrix(aoi: np.ndarray) -> np.ndarray:
    """Counts of AOI changes a -> b (a != b) between consecutive valid samples, invalid samples
    skipped (a blink on the road is no transition)."""
    seq = aoi[aoi != UNKNOWN]
    m = np.zeros((N_VALID_AOIS, N_VALID_AOIS))
    if len(seq) >= 2:
        a, b = seq[:-1], seq[1:]
        ch = a != b
        np.add.at(m, (a[ch], b[ch]), 1.0)
    return m


@dataclass
class WindowFeatures:
    n_samples: int
    valid_fraction: float
    aoi_seq: np.ndarray  # int codes incl. UNKNOWN, HMM observation sequence
    transitions: np.ndarray  # 3x3 counts
    e: float | None  # eyes-on-road
    pupil: np.ndarray | None  # PUPIL_FEATURES
    pupil_valid_fraction: float
    fixations: list[Fixation]
    fixation: np.ndarray | None  # FIXATION_FEATURES
    trajectory: np.ndarray | None  # rows of TRAJECTORY_FEATURES

    @property
    def switches(self) -> int:
        return int(self.transitions.sum())


def relative_pupil(w: WindowArrays, baseline: PupilBaseline) -> np.ndarray:
    """Relative dilation per sample, p / p_baseline - 1 per eye, mean of the valid eyes (NaN when
    neither eye is valid)."""
    rl = w.pl / baseline.left_mm - 1.0
    rr = w.pr / baseline.right_mm - 1.0
    both = np.vstack([rl, rr])
    cnt = np.sum(~np.isnan(both), axis=0)
    tot = np.nansum(both, axis=0)
    rel = np.full(len(w), np.nan)
    ok = (cnt > 0) & w.valid
    rel[ok] = tot[ok] / cnt[ok]
    return rel


def window_features(
    w: WindowArrays, baseline: PupilBaseline | None, layout: ScreenLayout, fp: FeatureParams
) -> WindowFeatures:
    n = len(w)
    nv = int(w.valid.sum())
    valid_fraction = nv / n if n else 0.0
    aoi = w.aoi
    e = float(np.count_nonzero(aoi == DRIVING)) / nv if nv else None

    pupil = None
    pvf = 0.0
    if baseline is not None and n:
        rel = relative_pupil(w, baseline)
        good = rel[~np.isnan(rel)]
        pvf = len(good) / n
        if pvf >= fp.min_valid_pupil_fraction and len(good) >= 2:
            p10, p90 = np.percentile(good, [10.0, 90.0])
            pupil = np.array([good.mean(), good.std(), p10, p90])

    fixes = detect_fixations(w, layout.px_per_deg, fp)
    fixation = None
    trajectory = None
    if len(fixes) >= fp.min_fixations:
        durs = np.array([f.duration_s for f in fixes])
        cx = np.array([f.x_px for f in fixes])
        cy = np.array([f.y_px for f in fixes])
        amps = np.hypot(np.diff(cx), np.diff(cy)) / layout.px_per_deg
        span = float(w.t[-1] - w.t[0]) + 1.0 / fp.sample_rate_hz
        fixation = np.array([
            float(len(fixes)), durs.mean(), durs.std(),
            float(np.mean([f.dispersion_deg for f in fixes])),
            float(amps.mean()), float(durs.sum() / span),
        ])  # fmt: skip
        trajectory = np.column_stack([
            cx[1:] / layout.canvas_width_px, cy[1:] / layout.canvas_height_px,
            np.diff(cx) / layout.px_per_deg, np.diff(cy) / layout.px_per_deg, np.log(durs[1:]),
        ])  # fmt: skip
    return WindowFeatures(
        n_samples=n,
        valid_fraction=valid_fraction,
        aoi_seq=aoi.astype(np.int64),
        transitions=transition_matrix(aoi),
        e=e,
        pupil=pupil,
        pupil_valid_fraction=pvf,
        fixations=fixes,
        fixation=fixation,
        trajectory=trajectory,
    )
