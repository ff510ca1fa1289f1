"""workload service."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from masc.runtime.core import Core
    from schemas import TrialConfig


def build(cfg: TrialConfig, argv: Sequence[str] = ()) -> Core:
    """The process table's factory (masc.runtime.service): the live estimator with its trained
    model (`--workload estimator`) and the session's pupil baseline, else the condition's known
    workload."""
    if cfg.workload == "estimator":
        from .core import WorkloadCore
        from .features import PupilBaseline
        from .models import load_default_bundle
        from .params import load_workload_params

        params = load_workload_params()
        # the trial's choice of evidence (a study's), else the config's (fusion.models)
        models = cfg.workload_fusion or params.fusion.models
        bundle = load_default_bundle()
        # the session's baseline step (else the estimator measures one in the trial's first 30 s)
        pb = cfg.pupil_baseline
        base = PupilBaseline(pb.left_mm, pb.right_mm, pb.n_samples) if pb is not None else None
        return WorkloadCore(
            cfg, bundle if models == "bi" else bundle.single(models), baseline=base, params=params
        )
    from .known import KnownWorkloadCore

    return KnownWorkloadCore(cfg)
