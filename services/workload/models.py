"""Workload models of spec Table 2.2 and their Bayesian-inference fusion.

* `hmm_gaze`: gaze trajectory (AOI symbol per sample) -> one categorical HMM per class
  (hmmlearn); evidence = log-likelihood ratio log p(seq | high) - log p(seq | low).
* `svm_pupil`: baseline-normalised pupil features -> RBF SVM (scikit-learn).
* `svm_fixation`: I-VT fixation features -> RBF SVM.
* `gmm_fixation_trajectory`: fixation-trajectory rows -> one Gaussian mixture per class;
  evidence = mean over fixations of the per-row log-likelihood ratio.

Every model's raw score is turned into a calibrated P(high) by Platt scaling (a logistic fit of
the score, Platt 1999), fitted on participant-grouped out-of-fold scores. Fusion (Bayesian
inference under conditional independence): fused log-odds = bias + sum_m weight_m logit(p_m);
"equal" weights are plain naive Bayes, "learned" weights (logistic regression on the
out-of-fold logits) discount correlated evidence. The temporal prior is applied online by the
estimator (estimator.py).
"""

from __future__ import annotations

import math
import pickle
import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import joblib
import numpy as np
from hmmlearn import _hmmc
from hmmlearn.hmm import CategoricalHMM
from sklearn.linear_model import LogisticRegression
from sklearn.mixture import GaussianMixture
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from masc.runtime.config import REPO_ROOT

from .features import WindowFeatures
from .params import ModelParams

MODEL_NAMES = ("hmm_gaze", "svm_pupil", "svm_fixation", "gmm_fixation_trajectory")
BUNDLE_FORMAT = "masc-workload-bundle"
BUNDLE_VERSION = 1
_EPS = 1e-6


def logit(p: float) -> float:
    p = min(1.0 - _EPS, max(_EPS, p))
    return math.log(p / (1.0 - p))


def sigmoid(x: float) -> float:
    if x >= 0:
        return 1.0 / (1.0 + math.exp(-x))
    z = math.exp(x)
    return z / (1.0 + z)


@dataclass
class Platt:
    """P(high | score) = sigmoid(a * score + b)."""

    a: float = 1.0
    b: float = 0.0

    @classmethod
    def fit(cls, scores: np.ndarray, y: np.ndarray) -> Platt:
        if len(np.unique(y)) < 2:
            raise ValueError("calibration needs both classes")
        lr = LogisticRegression(C=1e4)
        lr.fit(np.asarray(scores, dtype=float).reshape(-1, 1), y)
        return cls(float(lr.coef_[0, 0]), float(lr.intercept_[0]))

    def __call__(self, score: float) -> float:
        return sigmoid(self.a * score + self.b)


# ---- raw models ------------------------------------------------------------------------------
# Each model scores through plain numpy on its fitted parameters (`_compile`): the library's
# per-call input validation costs more than the arithmetic at one window per 0.1 s. Tests check
# the fast path against the library's own scoring.


class GazeHMM:
    """One categorical HMM per class over AOI symbols (driving, surveillance, elsewhere,
    unknown). States are initialised one per valid AOI (emissions peaked on it), so that
    Baum-Welch starts from "attending the road / the surveillance screen / elsewhere" and
    learns the dwell (self-transition) and switching structure of each class."""

    def __init__(self, mp: ModelParams) -> None:
        self.mp = mp
        self.hmms: dict[int, CategoricalHMM] = {}
        self._fast: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def _init_emissions(self, k: int) -> np.ndarray:
        em = np.full((k, 4), 0.05)
        for i in range(k):
            em[i, i % 3] = 0.85
        return em / em.sum(axis=1, keepdims=True)

    def fit(self, chunks: dict[int, list[np.ndarray]]) -> GazeHMM:
        for cls_, seqs in chunks.items():
            seqs = [s for s in seqs if len(s) >= 2]
            X = np.concatenate(seqs).reshape(-1, 1)
            k = self.mp.hmm_states
            hmm = CategoricalHMM(
                n_components=k, n_features=4, n_iter=self.mp.hmm_iterations,
                random_state=self.mp.seed, tol=1e-3, init_params="", params="ste",
            )  # fmt: skip
            # Start from sticky states (a random transition matrix lets EM collapse every state
            # onto the stationary AOI distribution, which carries no dwell information).
            hmm.startprob_ = np.full(k, 1.0 / k)
            T = np.full((k, k), 0.05 / max(1, k - 1))
            np.fill_diagonal(T, 0.95)
            hmm.transmat_ = T / T.sum(axis=1, keepdims=True)
            hmm.emissionprob_ = self._init_emissions(k)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                hmm.fit(X, lengths=[len(s) for s in seqs])
            # Smooth emissions so that a symbol unseen in training cannot give -inf.
            em = hmm.emissionprob_ + 1e-3
            hmm.emissionprob_ = em / em.sum(axis=1, keepdims=True)
            self.hmms[cls_] = hmm
        self._compile()
        return self

    def _compile(self) -> None:
        self._fast = {
            c: (
                np.ascontiguousarray(h.startprob_, dtype=float),
                np.ascontiguousarray(h.transmat_, dtype=float),
                np.ascontiguousarray(h.emissionprob_.T, dtype=float),  # symbol -> state probs
            )
            for c, h in self.hmms.items()
        }

    def loglik(self, cls_: int, seq: np.ndarray) -> float:
        start, trans, emis_t = self._fast[cls_]
        frameprob = np.ascontiguousarray(emis_t[seq])
        return float(_hmmc.forward_scaling(start, trans, frameprob)[0])

    def score(self, seq: np.ndarray) -> float:
        return self.loglik(1, seq) - self.loglik(0, seq)


def _gmm_compile(g: GaussianMixture) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    # log N(x; mu, Sigma) = -d/2 log 2pi + log|P| - 1/2 |(x - mu) P|^2, P = precision Cholesky
    d = g.means_.shape[1]
    if g.covariance_type == "full":
        P = g.precisions_cholesky_
        logdet = np.array([np.sum(np.log(np.diag(p))) for p in P])
    elif g.covariance_type == "diag":
        P = g.precisions_cholesky_
        logdet = np.sum(np.log(P), axis=1)
    else:
        raise ValueError("fast GMM scoring supports full and diag covariances")
    const = np.log(g.weights_) + logdet - 0.5 * d * math.log(2 * math.pi)
    return g.covariance_type, g.means_.copy(), np.asarray(P).copy(), const


def _gmm_score_samples(c: tuple[str, np.ndarray, np.ndarray, np.ndarray], X: np.ndarray):
    kind, mu, P, const = c
    if kind == "full":
        diff = X[None, :, :] - mu[:, None, :]  # (k, n, d)
        y = np.einsum("knd,kde->kne", diff, P)
    else:
        y = (X[None, :, :] - mu[:, None, :]) * P[:, None, :]
    lp = const[:, None] - 0.5 * np.sum(y * y, axis=2)  # (k, n)
    m = lp.max(axis=0)
    return m + np.log(np.sum(np.exp(lp - m), axis=0))


class TrajectoryGMM:
    def __init__(self, mp: ModelParams) -> None:
        self.mp = mp
        self.gmms: dict[int, GaussianMixture] = {}
        self._fast: dict[int, Any] = {}

    def fit(self, rows: dict[int, np.ndarray]) -> TrajectoryGMM:
        for cls_, X in rows.items():
            g = GaussianMixture(
                n_components=min(self.mp.gmm_components, len(X)),
                covariance_type=self.mp.gmm_covariance, reg_covar=1e-3,
                random_state=self.mp.seed,
            )  # fmt: skip
            g.fit(X)
            self.gmms[cls_] = g
        self._fast = {}
        if self.mp.gmm_covariance in ("full", "diag"):
            self._fast = {c: _gmm_compile(g) for c, g in self.gmms.items()}
        return self

    def score_samples(self, cls_: int, rows: np.ndarray) -> np.ndarray:
        if cls_ in self._fast:
            return _gmm_score_samples(self._fast[cls_], rows)
        return self.gmms[cls_].score_samples(rows)

    def score(self, rows: np.ndarray) -> float:
        # Mean (not sum) per-fixation log-likelihood ratio: the number of fixations per window
        # differs between participants and would otherwise dominate the evidence.
        return float(np.mean(self.score_samples(1, rows) - self.score_samples(0, rows)))


class FeatureSVM:
    """Standardised features -> RBF SVC; raw score = the SVC decision function."""

    def __init__(self, mp: ModelParams) -> None:
        self.mp = mp
        self.pipe: Pipeline | None = None
        self._fast: tuple[np.ndarray, ...] | None = None

    def fit(self, X: np.ndarray, y: np.ndarray) -> FeatureSVM:
        self.pipe = make_pipeline(
            StandardScaler(), SVC(C=self.mp.svm_c, gamma=self.mp.svm_gamma, kernel="rbf")
        )
        self.pipe.fit(X, y)
        sc: StandardScaler = self.pipe[0]
        svc: SVC = self.pipe[1]
        # decision(x) = sum_i alpha_i y_i exp(-gamma |sv_i - z|^2) + b, z = (x - mean) / scale;
        # positive means classes_[1] (high).
        sign = 1.0 if svc.classes_[1] == 1 else -1.0
        self._fast = (
            sc.mean_.copy(), sc.scale_.copy(), svc.support_vectors_.copy(),
            sign * svc.dual_coef_[0].copy(), np.array([sign * svc.intercept_[0], svc._gamma]),
        )  # fmt: skip
        return self

    def score_many(self, X: np.ndarray) -> np.ndarray:
        assert self._fast is not None
        mean, scale, sv, coef, bg = self._fast
        Z = (np.atleast_2d(X) - mean) / scale
        d2 = np.sum(Z * Z, axis=1)[:, None] + self._sv_sq()[None, :] - 2.0 * Z @ sv.T
        return np.exp(-bg[1] * np.maximum(d2, 0.0)) @ coef + bg[0]

    def _sv_sq(self) -> np.ndarray:
        """|sv_i|^2 of the support vectors, computed once (on first use: bundles saved before
        it was kept load without it) instead of at every window."""
        sq = self.__dict__.get("_sv_sq_cache")
        if sq is None:
            assert self._fast is not None
            sv = self._fast[2]
            sq = self.__dict__["_sv_sq_cache"] = np.sum(sv * sv, axis=1)
        return sq

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k != "_sv_sq_cache"}  # derived

    def score(self, x: np.ndarray) -> float:
        return float(self.score_many(x)[0])


# ---- model inputs of one window --------------------------------------------------------------
def model_input(name: str, f: WindowFeatures, min_valid_fraction: float) -> Any | None:
    """The input of model `name` for window `f`, or None when the window lacks its data."""
    if name == "hmm_gaze":
        return f.aoi_seq if f.n_samples >= 2 and f.valid_fraction >= min_valid_fraction else None
    if name == "svm_pupil":
        return f.pupil
    if name == "svm_fixation":
        return f.fixation
    if name == "gmm_fixation_trajectory":
        return f.trajectory
    raise KeyError(name)


@dataclass
class RawModels:
    """The four raw (uncalibrated) models; a model without training data is None."""

    hmm_gaze: GazeHMM | None = None
    svm_pupil: FeatureSVM | None = None
    svm_fixation: FeatureSVM | None = None
    gmm_fixation_trajectory: TrajectoryGMM | None = None

    def get(self, name: str):
        return getattr(self, name)

    def score(self, name: str, x: Any) -> float:
        return self.get(name).score(x)


@dataclass
class ModelBundle:
    """Trained models, calibrators and fusion weights: what `masc workload train` writes."""

    feature_hash: str
    models: RawModels
    calibrators: dict[str, Platt]
    fusion_weights: dict[str, float]
    fusion_bias: float
    train_base_rate: float
    min_valid_fraction: float
    meta: dict[str, Any] = field(default_factory=dict)
    version: int = BUNDLE_VERSION

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n in MODEL_NAMES if n in self.calibrators)

    def model_probs(self, f: WindowFeatures) -> dict[str, float]:
        """Calibrated P(high) of every model that has data in window `f`."""
        out: dict[str, float] = {}
        for name in self.names:
            x = model_input(name, f, self.min_valid_fraction)
            if x is None:
                continue
            out[name] = float(self.calibrators[name](self.models.score(name, x)))
        return out

    def fused_logit(self, probs: dict[str, float], prior_high: float) -> float:
        """Window log-odds of high workload from the available models' evidence (Bayes' rule
        with conditionally independent, reliability-weighted evidence) and the prior."""
        lo = self.fusion_bias + logit(prior_high) - logit(self.train_base_rate)
        for name, p in probs.items():
            lo += self.fusion_weights.get(name, 0.0) * logit(p)
        return lo

    def single(self, name: str) -> ModelBundle:
        """The same trained models with the evidence of `name` alone: its calibrated P(high) is
        the window's (weight 1, no fusion bias), e.g. Experiment 2's HMM on the gaze trajectory."""
        if name not in self.calibrators:
            raise ValueError(f"model {name!r} not in the bundle (has {list(self.names)})")
        return replace(
            self,
            calibrators={name: self.calibrators[name]},
            fusion_weights={name: 1.0},
            fusion_bias=0.0,
        )

    # ---- persistence -----------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "format": BUNDLE_FORMAT,
            "version": self.version,
            "feature_hash": self.feature_hash,
            "bundle": self,
        }
        tmp = path.with_suffix(path.suffix + ".tmp")
        joblib.dump(payload, tmp, compress=3)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path, expected_hash: str | None = None) -> ModelBundle:
        """Load a bundle from disk (pickle: load only files you trust, e.g. your own training
        output). Refuses other formats, versions, and bundles trained on other features."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(
                f"no workload model file {path} (train one: masc workload train)"
            )
        try:
            payload = joblib.load(path)
        except (pickle.UnpicklingError, EOFError, ValueError) as exc:
            raise ValueError(f"{path}: not a readable workload model file ({exc})") from None
        if not isinstance(payload, dict) or payload.get("format") != BUNDLE_FORMAT:
            raise ValueError(f"{path}: not a {BUNDLE_FORMAT} file")
        if payload.get("version") != BUNDLE_VERSION:
            raise ValueError(
                f"{path}: bundle version {payload.get('version')}, this code reads {BUNDLE_VERSION}"
            )
        if expected_hash is not None and payload.get("feature_hash") != expected_hash:
            raise ValueError(
                f"{path}: trained with feature config {payload.get('feature_hash')}, current "
                f"config is {expected_hash}; retrain (masc workload train)"
            )
        bundle = payload["bundle"]
        if not isinstance(bundle, cls):
            raise ValueError(f"{path}: payload is not a ModelBundle")
        return bundle


def default_model_path() -> Path:
    """The model file the live estimator loads (`training.model_file` of config/workload.yaml,
    relative to the repository root)."""
    from .params import load_workload_params

    p = Path(load_workload_params().training.model_file)
    return p if p.is_absolute() else REPO_ROOT / p


def load_default_bundle() -> ModelBundle:
    """The live estimator's model, checked against the feature configuration in force. A missing
    or outdated file is an error that says how to make one (`make setup` trains it)."""
    from world.screen import load_layout

    from .params import feature_hash, load_workload_params

    path = default_model_path()
    h = feature_hash(load_workload_params().features, load_layout().model_dump())
    try:
        return ModelBundle.load(path, expected_hash=h)
    except (FileNotFoundError, ValueError) as exc:
        raise ModelUnavailable(
            f"workload estimator: {exc}. Train the model with "
            f"`masc workload train --simulated` (from labelled recordings: "
            f"`masc workload train --sessions MANIFEST.yaml`); `make setup` trains it."
        ) from None


class ModelUnavailable(RuntimeError):
    """The live estimator has no usable model file."""
