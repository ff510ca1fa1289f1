"""Known workload source (Experiment 1): the workload is given by the condition (spec section 5)."""

from __future__ import annotations

from masc.runtime.core import Core, Inputs, Output
from schemas import TOPICS, TrialConfig, WorkloadEstimate, unstamped


class KnownWorkloadCore(Core):
    """Publishes a constant w (and eyes-on-road e = 1) at 10 Hz with state `ok`."""

    name = "workload"
    period_s = TOPICS["workload/estimate"].period_s  # the rate of its output (topic table)
    inputs = ()
    outputs = ("workload/estimate",)

    def __init__(self, cfg: TrialConfig, w: float | None = None) -> None:
        known = cfg.known_workload() if w is None else w
        if known is None:
            raise ValueError("KnownWorkloadCore needs --workload known:W")
        self.w = float(known)

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        p_high = min(1.0, max(0.0, (self.w - 50.0) / 50.0))
        return [
            (
                "workload/estimate",
                WorkloadEstimate(
                    header=unstamped(),
                    w=self.w,
                    e=1.0,
                    p_high=p_high,
                    model_probs={},
                    confidence=1.0,
                    state="ok",
                    source="known",
                ),
            )
        ]
