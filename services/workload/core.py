"""Workload service core: `eyes/gaze` in, `workload/estimate` out at 10 Hz (pure).

Wraps `WorkloadEstimator`. The gaze input is stale when no sample arrived for
`output.stale_after_s` (0.5 s): the state becomes `no-eye-data` at the next update, so a tracker
disconnect is reported within stale_after_s + one period (0.6 s < 1 s); samples flowing again
bring it back to `ok` once the window is covered again (`output.min_coverage`). `header.valid`
is true only in state `ok`; consumers use their fallbacks otherwise.
"""

from __future__ import annotations

from masc.runtime.core import Core, Inputs, Output
from schemas import TOPICS, TrialConfig, unstamped
from schemas.workload import GazeSample, WorkloadEstimate
from world.screen import ScreenLayout, load_layout

from .estimator import EstimateData, WorkloadEstimator
from .features import PupilBaseline
from .models import ModelBundle
from .params import WorkloadParams, load_workload_params

GAZE = "eyes/gaze"
OUT = "workload/estimate"


class WorkloadCore(Core):
    name = "workload"
    period_s = TOPICS["workload/estimate"].period_s  # the rate of its output (topic table)
    inputs = (GAZE,)
    outputs = (OUT,)

    def __init__(
        self,
        trial: TrialConfig,
        bundle: ModelBundle,
        baseline: PupilBaseline | None = None,
        params: WorkloadParams | None = None,
        layout: ScreenLayout | None = None,
    ) -> None:
        self.trial = trial
        self.params = params or load_workload_params()
        self.layout = layout or load_layout()
        self.deadlines = {GAZE: self.params.output.stale_after_s}
        self.est = WorkloadEstimator(bundle, self.params, self.layout, baseline=baseline)
        self.last: EstimateData | None = None

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        for msg in inp.drain(GAZE):
            if isinstance(msg, GazeSample):
                self.est.push(msg.data())
        tracker = inp.trackers[GAZE]
        age = tracker.age(t_s)
        stale = age is None or age > self.params.output.stale_after_s
        d = self.est.update(stale=stale)
        self.last = d
        msg = WorkloadEstimate(
            header=unstamped(valid=d.state == "ok"),
            w=float(d.w),
            e=float(d.e),
            p_high=float(d.p_high),
            model_probs={k: float(v) for k, v in d.model_probs.items()},
            confidence=float(d.confidence),
            state=d.state,  # type: ignore[arg-type]
            source="estimator",
        )
        return [(OUT, msg)]
