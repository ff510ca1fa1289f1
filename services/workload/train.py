"""Training and evaluation of the workload models, on recorded or simulated labelled sessions.

A `LabelledSession` is one participant's gaze stream with its pupil baseline and labelled
segments (label 0 = low urgency / moderate workload, 1 = high urgency / high workload; the
protocol's training trials give these). `train` fits the bundle; `evaluate` runs the online
estimator (the same code as the service) over held-out sessions at 10 Hz and reports precision,
recall and F1 of the positive class (high workload) per model and fused. `simulate_sessions`
generates labelled sessions from the simulated participant's eye model with a simple glance
schedule at the paces of low (6.5 s) and high (1.5 s) urgency.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import GroupKFold

from schemas.workload import GazeSampleData
from world.gaze import read_gaze_file
from world.screen import ScreenLayout, load_layout

from .estimator import WorkloadEstimator
from .features import PupilBaseline, WindowArrays, WindowFeatures, window_features
from .models import (
    MODEL_NAMES,
    FeatureSVM,
    GazeHMM,
    ModelBundle,
    Platt,
    RawModels,
    TrajectoryGMM,
    logit,
    model_input,
)
from .params import PERIOD_S, WorkloadParams, feature_hash, load_workload_params

LABELS = {"low": 0, "high": 1}


@dataclass
class LabelledSession:
    participant: str
    baseline: PupilBaseline
    samples: list[GazeSampleData]
    segments: list[tuple[float, float, int]]  # (t0_s, t1_s, label) in tracker time

    def arrays(self) -> WindowArrays:
        return WindowArrays.from_samples(self.samples)

    def label_at(self, t: float) -> int | None:
        for t0, t1, lab in self.segments:
            if t0 <= t < t1:
                return lab
        return None


# ---- recorded sessions -----------------------------------------------------------------------
# The gaze file formats (CSV, MCAP) are shared with the eye-tracker service's replay: world.gaze.


class _M(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class SegmentSpec(_M):
    t0_s: float
    t1_s: float
    label: str = Field(pattern="^(low|high)$")


class SessionSpec(_M):
    participant: str = Field(pattern=r"^[A-Za-z0-9_.-]{1,64}$")
    gaze: str
    baseline: list[str] = []
    baseline_left_mm: float | None = None
    baseline_right_mm: float | None = None
    segments: list[SegmentSpec]


class Manifest(_M):
    sessions: list[SessionSpec] = Field(min_length=1)


def load_manifest(path: str | Path) -> list[LabelledSession]:
    """Labelled sessions from a YAML manifest (paths relative to the manifest):

    sessions:
      - participant: sub-01
        gaze: sub-01/training.mcap      # or .csv
        baseline: [sub-01/baseline1.csv, sub-01/baseline2.csv]   # or baseline_left_mm/right_mm
        segments: [{t0_s: 0, t1_s: 60, label: low}, {t0_s: 60, t1_s: 180, label: high}]
    """
    path = Path(path)
    m = Manifest.model_validate(yaml.safe_load(path.read_text()), strict=False)
    out = []
    for s in m.sessions:
        if s.baseline:
            base = PupilBaseline.from_samples(read_gaze_file(path.parent / b) for b in s.baseline)
        elif s.baseline_left_mm is not None:
            r = s.baseline_right_mm if s.baseline_right_mm is not None else s.baseline_left_mm
            base = PupilBaseline(s.baseline_left_mm, r, 0)
        else:
            raise ValueError(f"{path}: session {s.participant} has no pupil baseline")
        segs = [(g.t0_s, g.t1_s, LABELS[g.label]) for g in s.segments]
        out.append(LabelledSession(s.participant, base, read_gaze_file(path.parent / s.gaze), segs))
    return out


# ---- windows ---------------------------------------------------------------------------------
@dataclass
class WindowSet:
    group: np.ndarray  # participant index per window
    y: np.ndarray
    feats: list[WindowFeatures]
    # HMM training chunks per session: (group, label, aoi codes)
    chunks: list[tuple[int, int, np.ndarray]] = field(default_factory=list)

    def subset(self, idx: np.ndarray) -> WindowSet:
        keep = set(int(g) for g in np.unique(self.group[idx]))
        return WindowSet(
            self.group[idx], self.y[idx], [self.feats[i] for i in idx],
            [c for c in self.chunks if c[0] in keep],
        )  # fmt: skip


def extract_windows(
    sessions: Sequence[LabelledSession], params: WorkloadParams, layout: ScreenLayout
) -> WindowSet:
    fp = params.features
    period = 1.0 / fp.sample_rate_hz
    step = params.training.window_step_s
    groups, ys, feats, chunks = [], [], [], []
    for gi, sess in enumerate(sessions):
        arr = sess.arrays()
        for t0, t1, lab in sess.segments:
            a, b = np.searchsorted(arr.t, [t0, t1])
            seg = arr.slice(int(a), int(b))
            n_chunk = max(2, round(params.models.hmm_chunk_s * fp.sample_rate_hz))
            for c in range(0, len(seg), n_chunk):
                if len(seg) - c >= 2:
                    chunks.append((gi, lab, seg.aoi[c : c + n_chunk].astype(np.int64)))
            t_end = t0 + fp.window_s
            while t_end <= t1 + 1e-9:
                i0, i1 = np.searchsorted(
                    arr.t, [t_end - fp.window_s + 0.5 * period, t_end + 0.5 * period]
                )
                if i1 - i0 >= 2:
                    feats.append(
                        window_features(arr.slice(int(i0), int(i1)), sess.baseline, layout, fp)
                    )
                    groups.append(gi)
                    ys.append(lab)
                t_end += step
    return WindowSet(np.array(groups), np.array(ys), feats, chunks)


def _fit_raw(ws: WindowSet, params: WorkloadParams) -> RawModels:
    mp = params.models
    mv = params.features.min_valid_fraction
    rng = np.random.default_rng(mp.seed)
    idx = np.arange(len(ws.y))
    if len(idx) > mp.max_train_windows:
        idx = np.sort(rng.choice(idx, mp.max_train_windows, replace=False))
    raw = RawModels()
    by_cls: dict[int, list[np.ndarray]] = {0: [], 1: []}
    for _, lab, seq in ws.chunks:
        by_cls[lab].append(seq)
    if by_cls[0] and by_cls[1]:
        raw.hmm_gaze = GazeHMM(mp).fit(by_cls)
    for name, cls_ in (("svm_pupil", FeatureSVM), ("svm_fixation", FeatureSVM)):
        pairs = [(model_input(name, ws.feats[i], mv), ws.y[i]) for i in idx]
        pairs = [(x, y) for x, y in pairs if x is not None]
        if pairs and len({y for _, y in pairs}) == 2:
            setattr(
                raw,
                name,
                cls_(mp).fit(np.array([x for x, _ in pairs]), np.array([y for _, y in pairs])),
            )
    rows: dict[int, list[np.ndarray]] = {0: [], 1: []}
    for i in idx:
        x = ws.feats[i].trajectory
        if x is not None:
            rows[int(ws.y[i])].append(x)
    if rows[0] and rows[1]:
        raw.gmm_fixation_trajectory = TrajectoryGMM(mp).fit(
            {c: np.vstack(r) for c, r in rows.items()}
        )
    return raw


def _raw_scores(raw: RawModels, ws: WindowSet, mv: float) -> dict[str, np.ndarray]:
    """Raw score per model and window (NaN where the model lacks data or is absent)."""
    out = {}
    for name in MODEL_NAMES:
        m = raw.get(name)
        sc = np.full(len(ws.y), np.nan)
        if m is not None:
            if isinstance(m, FeatureSVM):
                idx = [i for i, f in enumerate(ws.feats) if model_input(name, f, mv) is not None]
                if idx:
                    X = np.array([model_input(name, ws.feats[i], mv) for i in idx])
                    sc[idx] = m.score_many(X)
            else:
                for i, f in enumerate(ws.feats):
                    x = model_input(name, f, mv)
                    if x is not None:
                        sc[i] = m.score(x)
        out[name] = sc
    return out


def train(
    sessions: Sequence[LabelledSession],
    params: WorkloadParams | None = None,
    layout: ScreenLayout | None = None,
) -> ModelBundle:
    """Fit the four models, their Platt calibrators and the fusion weights.

    Calibration and fusion weights come from participant-grouped out-of-fold scores (models
    fitted without the participant they score), then every model is refitted on all sessions.
    """
    params = params or load_workload_params()
    layout = layout or load_layout()
    mv = params.features.min_valid_fraction
    if len({s.participant for s in sessions}) < params.models.calibration_folds:
        raise ValueError(
            f"training needs at least {params.models.calibration_folds} participants "
            "(grouped calibration folds)"
        )
    ws = extract_windows(sessions, params, layout)
    if len(set(ws.y.tolist())) < 2:
        raise ValueError("training sessions must contain both low and high labels")
    oof = {n: np.full(len(ws.y), np.nan) for n in MODEL_NAMES}
    folds = GroupKFold(n_splits=params.models.calibration_folds)
    for tr, te in folds.split(np.zeros(len(ws.y)), ws.y, ws.group):
        raw = _fit_raw(ws.subset(tr), params)
        sc = _raw_scores(raw, ws.subset(te), mv)
        for n in MODEL_NAMES:
            oof[n][te] = sc[n]
    calibrators: dict[str, Platt] = {}
    probs: dict[str, np.ndarray] = {}
    for n in MODEL_NAMES:
        ok = ~np.isnan(oof[n])
        if ok.sum() >= 10 and len(np.unique(ws.y[ok])) == 2:
            cal = Platt.fit(oof[n][ok], ws.y[ok])
            calibrators[n] = cal
            p = np.full(len(ws.y), np.nan)
            p[ok] = [cal(float(s)) for s in oof[n][ok]]
            probs[n] = p
    names = [n for n in MODEL_NAMES if n in calibrators]
    L = np.column_stack(
        [[0.0 if np.isnan(v) else logit(float(v)) for v in probs[n]] for n in names]
    )
    base_rate = float(ws.y.mean())
    if params.fusion.weights == "learned":
        lr = LogisticRegression(C=1.0).fit(L, ws.y)
        weights = {n: float(w) for n, w in zip(names, lr.coef_[0], strict=True)}
        bias = float(lr.intercept_[0])
    else:
        weights = {n: 1.0 for n in names}
        bias = logit(base_rate)
    final = _fit_raw(ws, params)
    for n in list(calibrators):
        if final.get(n) is None:
            del calibrators[n]
            weights.pop(n, None)
    return ModelBundle(
        feature_hash=feature_hash(params.features, layout.model_dump()),
        models=final,
        calibrators=calibrators,
        fusion_weights=weights,
        fusion_bias=bias,
        train_base_rate=base_rate,
        min_valid_fraction=mv,
        meta={
            "participants": len({s.participant for s in sessions}),
            "windows": len(ws.y),
            "fusion": params.fusion.weights,
        },
    )


# ---- evaluation ------------------------------------------------------------------------------
def prf(y: np.ndarray, yhat: np.ndarray) -> dict[str, float]:
    """Precision, recall and F1 of the positive class (high workload)."""
    tp = float(np.sum((yhat == 1) & (y == 1)))
    fp = float(np.sum((yhat == 1) & (y == 0)))
    fn = float(np.sum((yhat == 0) & (y == 1)))
    prec = tp / (tp + fp) if tp + fp else 0.0
    rec = tp / (tp + fn) if tp + fn else 0.0
    f1 = 2 * prec * rec / (prec + rec) if prec + rec else 0.0
    return {"precision": prec, "recall": rec, "f1": f1, "n": len(y)}


def run_estimator(
    bundle: ModelBundle, sess: LabelledSession, params: WorkloadParams, layout: ScreenLayout
) -> list[tuple[float, Any]]:
    """Run the online estimator over one session at the output rate; (t, EstimateData) list."""
    est = WorkloadEstimator(bundle, params, layout, baseline=sess.baseline)
    period = PERIOD_S
    out = []
    samples = sess.samples
    i = 0
    t = samples[0].t_device_s + period
    t_end = samples[-1].t_device_s
    while t <= t_end + 1e-9:
        while i < len(samples) and samples[i].t_device_s <= t + 1e-9:
            est.push(samples[i])
            i += 1
        out.append((t, est.update()))
        t += period
    return out


def evaluate(
    bundle: ModelBundle,
    sessions: Sequence[LabelledSession],
    params: WorkloadParams | None = None,
    layout: ScreenLayout | None = None,
) -> dict[str, Any]:
    """Precision/recall/F1 per model and fused over the online estimates of held-out sessions.

    Scored at every 10 Hz update that has a label and is past calibration. A single model is
    scored where it had data (its P(high) >= 0.5); `fused_window` is the Bayesian fusion of one
    window; `fused` adds the temporal prior (the estimator's output p_high)."""
    params = params or load_workload_params()
    layout = layout or load_layout()
    ys: dict[str, list[int]] = {n: [] for n in (*MODEL_NAMES, "fused_window", "fused")}
    yh: dict[str, list[int]] = {n: [] for n in ys}
    for sess in sessions:
        for t, est in run_estimator(bundle, sess, params, layout):
            lab = sess.label_at(t)
            if lab is None or est.state in ("calibrating", "no-eye-data"):
                continue
            for n, p in est.model_probs.items():
                ys[n].append(lab)
                yh[n].append(int(p >= 0.5))
            if est.p_window is not None:
                ys["fused_window"].append(lab)
                yh["fused_window"].append(int(est.p_window >= 0.5))
            ys["fused"].append(lab)
            yh["fused"].append(int(est.p_high >= 0.5))
    return {n: prf(np.array(ys[n]), np.array(yh[n])) for n in ys if ys[n]}
