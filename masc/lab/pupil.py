"""The pupil baseline step of a session (spec section 5): the participant looks at the road, no
secondary task, while the eye tracker records the pupil twice for about 30 s. The mean diameter
per eye over the valid samples is the baseline the workload estimator normalises the pupil by
(relative dilation p / p_baseline - 1); every trial of the session after the step carries it
(`TrialConfig.pupil_baseline`), so no trial spends its first 30 s calibrating.

One result for both paths: with a person the samples come from the eye-tracker host over the bus
(`eyes/gaze`, `record_from_bus`); in silico from the simulated participant's own eye model
(`simulated_recordings`). `summarise` judges them the same way: a recording in which fewer than
`MIN_VALID_FRACTION` of the samples the tracker's rate promises carry a pupil fails the step
(tracker lost, eyes closed, participant looking away), with the reason, and it is repeated.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from masc.runtime.bus import Bus
from schemas import PupilBaselineMm
from schemas.workload import GazeSample, GazeSampleData
from services.participant.eyes import EyeModel, EyeParams
from services.workload.features import PupilBaseline

#: a recording with fewer valid pupil samples than this share of rate x duration fails
MIN_VALID_FRACTION = 0.5
#: the rest between two recordings (s): the participant blinks and looks back at the road
PAUSE_S = 2.0


@dataclass(frozen=True)
class RecordingStats:
    samples: int
    valid: int
    left_mm: float | None
    right_mm: float | None

    def as_dict(self) -> dict[str, Any]:
        return {
            "samples": self.samples,
            "valid": self.valid,
            "left_mm": self.left_mm,
            "right_mm": self.right_mm,
        }


def _mean(xs: list[float]) -> float | None:
    return float(np.mean(xs)) if xs else None


def recording_stats(rec: Sequence[GazeSampleData]) -> RecordingStats:
    left = [s.pupil_left_mm for s in rec if s.valid and s.pupil_left_mm is not None]
    right = [s.pupil_right_mm for s in rec if s.valid and s.pupil_right_mm is not None]
    valid = sum(
        1 for s in rec if s.valid and (s.pupil_left_mm is not None or s.pupil_right_mm is not None)
    )
    return RecordingStats(len(rec), valid, _mean(left), _mean(right))


def summarise(
    recordings: Sequence[Sequence[GazeSampleData]], seconds: float, rate_hz: float
) -> tuple[dict[str, Any], bool]:
    """The step's result (what the session journals and the dashboard shows) and whether it
    passed. A passed result holds `left_mm`, `right_mm` and `n_samples`: the baseline."""
    stats = [recording_stats(r) for r in recordings]
    need = MIN_VALID_FRACTION * rate_hz * seconds
    res: dict[str, Any] = {
        "recordings": [s.as_dict() for s in stats],
        "seconds": seconds,
        "rate_hz": rate_hz,
    }
    bad = [i + 1 for i, s in enumerate(stats) if s.valid < need]
    if not stats or bad:
        res["error"] = (
            "no recording"
            if not stats
            else f"recording {', '.join(map(str, bad))}: fewer than {need:.0f} valid pupil "
            f"samples ({MIN_VALID_FRACTION:.0%} of {rate_hz:g} Hz x {seconds:g} s): check the "
            "tracker and that the participant looks at the road, then record again"
        )
        return res, False
    base = PupilBaseline.from_samples(recordings)
    res.update(left_mm=base.left_mm, right_mm=base.right_mm, n_samples=base.n_samples)
    return res, True


def baseline_of(result: dict[str, Any] | None) -> PupilBaselineMm | None:
    """The baseline in a passed step's result (None: no step, failed, or marked by hand)."""
    if not result or not result.get("ok", True) or "left_mm" not in result:
        return None
    return PupilBaselineMm(
        left_mm=float(result["left_mm"]),
        right_mm=float(result["right_mm"]),
        n_samples=int(result["n_samples"]),
    )


# -- in silico ---------------------------------------------------------------------------------


def simulated_recordings(
    eye: EyeModel, n: int, seconds: float, rate_hz: float, t0_s: float = 0.0
) -> list[list[GazeSampleData]]:
    """The protocol's recordings from a simulated participant's eye model: looking at the road,
    no task load. Consecutive samples of one model (its pupil unrest runs on between them)."""
    out = []
    k = 0
    for _ in range(n):
        rec = []
        for _ in range(round(seconds * rate_hz)):
            rec.append(eye.sample(t0_s + k / rate_hz, "driving", 0.0))
            k += 1
        out.append(rec)
    return out


def simulated_step(eyes: EyeParams, seed: int, n: int, seconds: float, rate_hz: float) -> tuple[
    dict[str, Any], bool
]:  # fmt: skip
    """The step for a simulated participant with these eyes (its tracker at `rate_hz`)."""
    model = EyeModel(eyes, seed=seed, rate_hz=rate_hz)
    res, ok = summarise(simulated_recordings(model, n, seconds, rate_hz), seconds, rate_hz)
    return {**res, "simulated": True}, ok


# -- with a person -------------------------------------------------------------------------------


def record_from_bus(
    bus: Bus,
    n: int,
    seconds: float,
    progress: Callable[[int, float, int], None] | None = None,
    pause_s: float = PAUSE_S,
    sleep: Callable[[float], None] = time.sleep,
) -> list[list[GazeSampleData]]:
    """`n` recordings of `seconds` each of the eye-tracker host's `eyes/gaze`, between trials.
    `progress(recording, elapsed_s, samples)` is called about 5 times a second."""
    inbox = bus.inbox(("eyes/gaze",), any_trial=True)
    out: list[list[GazeSampleData]] = []
    try:
        for i in range(n):
            if i:
                sleep(pause_s)
            inbox.poll()  # what arrived before the recording starts is not part of it
            rec: list[GazeSampleData] = []
            t0 = time.monotonic()
            last = 0.0
            while (el := time.monotonic() - t0) < seconds:
                rec += _samples(r.msg for r in inbox.poll())
                if progress is not None and el - last >= 0.2:
                    progress(i + 1, el, len(rec))
                    last = el
                sleep(0.02)
            rec += _samples(r.msg for r in inbox.poll())
            out.append(rec)
            if progress is not None:
                progress(i + 1, seconds, len(rec))
    finally:
        inbox.undeclare()
    return out


def _samples(msgs: Iterable[Any]) -> list[GazeSampleData]:
    return [m.data() for m in msgs if isinstance(m, GazeSample)]


__all__ = [
    "MIN_VALID_FRACTION",
    "baseline_of",
    "record_from_bus",
    "recording_stats",
    "simulated_recordings",
    "simulated_step",
    "summarise",
]
