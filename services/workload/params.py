"""Tuning parameters of the workload estimator (config/workload.yaml), validated."""

from __future__ import annotations

import hashlib
import json
from typing import Annotated, Literal

from pydantic import Field

from masc.runtime.config import Params, load_params
from schemas import TOPICS

Pos = Annotated[float, Field(gt=0.0)]
NonNeg = Annotated[float, Field(ge=0.0)]
Frac = Annotated[float, Field(ge=0.0, le=1.0)]
PosInt = Annotated[int, Field(ge=1)]


class FeatureParams(Params):
    sample_rate_hz: Pos
    window_s: Pos
    ivt_velocity_threshold_deg_s: Pos
    min_fixation_s: Pos
    max_gap_fill_s: NonNeg
    min_valid_pupil_fraction: Frac
    min_fixations: PosInt
    min_valid_fraction: Frac


class ModelParams(Params):
    hmm_states: PosInt
    hmm_iterations: PosInt
    hmm_chunk_s: Pos
    svm_c: Pos
    svm_gamma: Literal["scale", "auto"]
    gmm_components: PosInt
    gmm_covariance: Literal["full", "diag", "tied", "spherical"]
    calibration_folds: Annotated[int, Field(ge=2)]
    max_train_windows: PosInt
    seed: Annotated[int, Field(ge=0)]


class FusionParams(Params):
    #: "bi": the Bayesian-inference fusion of every model; or one model's evidence alone
    models: Literal["bi", "hmm_gaze", "svm_pupil", "svm_fixation", "gmm_fixation_trajectory"] = "bi"
    weights: Literal["learned", "equal"]
    prior_high: Annotated[float, Field(gt=0.0, lt=1.0)]
    switch_rate_per_s: NonNeg
    evidence_weight: Annotated[float, Field(gt=0.0, le=1.0)]


#: the estimate's period: the rate of `workload/estimate` in the topic table (10 Hz, spec
#: section 1: down-sampled to 10 Hz)
PERIOD_S = TOPICS["workload/estimate"].period_s


class OutputParams(Params):
    smoothing_s: Pos
    w_mapping: Literal["decision", "probability"]
    w_moderate: Annotated[float, Field(ge=0.0, le=100.0)]
    w_high: Annotated[float, Field(ge=0.0, le=100.0)]
    stale_after_s: Pos
    min_coverage: Frac
    baseline_in_trial_s: Pos


class TrainingParams(Params):
    window_step_s: Pos
    model_file: str


class WorkloadParams(Params):
    features: FeatureParams
    models: ModelParams
    fusion: FusionParams
    output: OutputParams
    training: TrainingParams


def load_workload_params(overrides: dict | None = None) -> WorkloadParams:
    return load_params("workload", WorkloadParams, overrides)


def feature_hash(features: FeatureParams, layout_dump: dict) -> str:
    """Hash of everything that defines the feature vectors a model bundle was trained on."""
    from .features import FEATURE_VERSION  # local: features imports this module's types

    blob = json.dumps(
        {"v": FEATURE_VERSION, "features": features.model_dump(), "layout": layout_dump},
        sort_keys=True,
    ).encode()
    return hashlib.sha256(blob).hexdigest()[:16]
