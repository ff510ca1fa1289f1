"""Online workload estimator: gaze samples in, w / e / state out at 10 Hz (pure, no I/O).

Per update (every `PERIOD_S`, the rate of `workload/estimate`):

1. features of the last 4 s of samples (features.py);
2. each model's calibrated P(high) and their fused window log-odds (models.py);
3. temporal prior: a two-state forward filter (HMM-style) over {moderate, high}:
   prior_k = (1 - s) post_{k-1} + s (1 - post_{k-1}), s = 1 - exp(-switch_rate * period);
   post_k = sigmoid(logit(prior_k) + evidence_weight * window log-odds). The evidence weight
   discounts consecutive windows, which share almost all their samples;
4. w: "decision" mapping (spec: w is the moving average of a binary classification) gives
   w_high when post_k >= 0.5 else w_moderate; "probability" mapping gives
   w_moderate + (w_high - w_moderate) post_k; then a 1 s moving average. e: fraction of the
   window's valid samples on the driving screen, same moving average.

States: `calibrating` until the pupil baseline is known and the window has filled once; `ok`
when every model had data; `degraded` when some model lacked data (too few fixations, pupils
invalid, window less than `min_coverage` full); `no-eye-data` when the caller reports the gaze
input stale (the filter then only predicts, and the moving averages restart on recovery).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from schemas.workload import GazeSampleData
from world.screen import ScreenLayout

from .features import GazeBuffer, PupilBaseline, WindowFeatures, window_features
from .models import ModelBundle, logit, sigmoid
from .params import PERIOD_S, WorkloadParams


@dataclass
class EstimateData:
    w: float
    e: float
    p_high: float
    p_window: float | None  # fused P(high) of this window alone (no temporal prior)
    model_probs: dict[str, float]
    confidence: float
    state: str
    features: WindowFeatures | None = None


class WorkloadEstimator:
    def __init__(
        self,
        bundle: ModelBundle,
        params: WorkloadParams,
        layout: ScreenLayout,
        baseline: PupilBaseline | None = None,
    ) -> None:
        self.bundle = bundle
        self.p = params
        self.fp = params.features
        self.op = params.output
        self.layout = layout
        self.baseline = baseline
        self.period = 1.0 / self.fp.sample_rate_hz
        self.n_window = round(self.fp.window_s * self.fp.sample_rate_hz)
        self.buf = GazeBuffer(self.n_window + 8)
        fu = params.fusion
        self._switch = 1.0 - math.exp(-fu.switch_rate_per_s * PERIOD_S)
        self._post = fu.prior_high
        k = max(1, round(self.op.smoothing_s / PERIOD_S))
        self._w_hist: deque[float] = deque(maxlen=k)
        self._e_hist: deque[float] = deque(maxlen=k)
        self._filled = False
        self._first_t: float | None = None
        self._base_l: list[float] = []
        self._base_r: list[float] = []
        self._base_t0: float | None = None
        self._last = EstimateData(
            w=self.op.w_moderate, e=0.0, p_high=self._post, p_window=None, model_probs={},
            confidence=0.0, state="calibrating",
        )  # fmt: skip

    # ---- input ----------------------------------------------------------------------------
    def push(self, s: GazeSampleData) -> None:
        last = self.buf.last_t
        if last is not None and s.t_device_s < last - 1e-9:
            # Tracker clock went back (device restarted): samples before are another timeline.
            # What was measured on it counts on: the times the window's fill and the in-trial
            # pupil baseline are reckoned from move to the new timeline with the clock.
            self.buf.clear()
            jump = s.t_device_s - last
            if self._first_t is not None:
                self._first_t += jump
            if self._base_t0 is not None:
                self._base_t0 += jump
        if last is not None and s.t_device_s == last:
            return  # duplicate delivery
        self.buf.append(s)
        if self._first_t is None:
            self._first_t = s.t_device_s
        if self.baseline is None:
            self._collect_baseline(s)

    def _collect_baseline(self, s: GazeSampleData) -> None:
        """In-trial fallback when no stored baseline was given: mean pupil over the first
        `baseline_in_trial_s` of tracker time."""
        if self._base_t0 is None:
            self._base_t0 = s.t_device_s
        if s.valid:
            if s.pupil_left_mm is not None:
                self._base_l.append(s.pupil_left_mm)
            if s.pupil_right_mm is not None:
                self._base_r.append(s.pupil_right_mm)
        if s.t_device_s - self._base_t0 >= self.op.baseline_in_trial_s and (
            self._base_l or self._base_r
        ):
            lm = float(np.mean(self._base_l or self._base_r))
            rm = float(np.mean(self._base_r)) if self._base_r else lm
            self.baseline = PupilBaseline(lm, rm, max(len(self._base_l), len(self._base_r)))

    # ---- output ---------------------------------------------------------------------------
    def _predict_only(self) -> None:
        s = self._switch
        self._post = (1.0 - s) * self._post + s * (1.0 - self._post)

    def update(self, stale: bool = False, keep_features: bool = False) -> EstimateData:
        fu = self.p.fusion
        if stale or self.buf.size == 0:
            self._predict_only()
            self._w_hist.clear()
            self._e_hist.clear()
            last = self._last
            self._last = EstimateData(
                w=last.w, e=last.e, p_high=self._post, p_window=None, model_probs={},
                confidence=0.0, state="no-eye-data",
            )  # fmt: skip
            return self._last

        win = self.buf.window(self.fp.window_s, self.period)
        f = window_features(win, self.baseline, self.layout, self.fp)
        coverage = f.n_samples / self.n_window
        span = float(win.t[-1] - self._first_t) + self.period if self._first_t is not None else 0.0
        if (
            not self._filled
            and coverage >= self.op.min_coverage
            and span >= self.fp.window_s - 1e-6
        ):
            self._filled = True

        probs = self.bundle.model_probs(f)
        self._predict_only()
        p_window = None
        if probs:
            lo = self.bundle.fused_logit(probs, fu.prior_high)
            p_window = sigmoid(lo)
            self._post = sigmoid(logit(self._post) + fu.evidence_weight * lo)

        if self.op.w_mapping == "decision":
            raw_w = self.op.w_high if self._post >= 0.5 else self.op.w_moderate
        else:
            raw_w = self.op.w_moderate + (self.op.w_high - self.op.w_moderate) * self._post
        self._w_hist.append(raw_w)
        if f.e is not None:
            self._e_hist.append(f.e)
        w = float(sum(self._w_hist) / len(self._w_hist))
        e = float(sum(self._e_hist) / len(self._e_hist)) if self._e_hist else self._last.e

        if self.baseline is None or not self._filled:
            state = "calibrating"
        elif coverage >= self.op.min_coverage and len(probs) == len(self.bundle.names):
            state = "ok"
        else:
            state = "degraded"
        conf = abs(2.0 * self._post - 1.0) * f.valid_fraction
        self._last = EstimateData(
            w=min(100.0, max(0.0, w)), e=min(1.0, max(0.0, e)), p_high=float(self._post),
            p_window=p_window, model_probs=probs, confidence=float(min(1.0, max(0.0, conf))),
            state=state, features=f if keep_features else None,
        )  # fmt: skip
        return self._last
