"""Eye tracking and workload estimation messages (services/workload).

`GazeSample` is the one gaze-sample type every eye-tracker adapter publishes (Tobii, Pupil Labs,
LSL, file replay, the simulated participant). `GazeSampleData` is the same content without the
envelope: the light value eye-tracker sources and the eye model produce, converted with
`GazeSample.from_data` / `GazeSample.data`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import Field

from .base import Message, Prob, Workload, unstamped

AOI = Literal["driving", "surveillance", "elsewhere", "unknown"]
EstimatorState = Literal["calibrating", "ok", "degraded", "no-eye-data"]
#: Link events of an eye-tracker adapter.
TrackerLinkState = Literal["connecting", "connected", "disconnected", "reconnected", "closed"]

#: Physiological pupil diameters lie within about 1.5..9 mm; 12 mm bounds any real tracker output.
PupilMM = Annotated[float, Field(ge=0.0, le=12.0)]


class GazeSample(Message):
    """One eye-tracker sample (30 Hz): gaze on the screen plane and pupil diameters.

    `x_px`, `y_px`: gaze point in the screen-layout coordinates of config/screen_layout.yaml
    (pixels, origin top-left of the layout canvas); meaningless when `valid` is false.
    `aoi`: the area of interest of the gaze point ("unknown" when the gaze is invalid).
    Pupil diameters are None when the tracker lost that eye.
    """

    t_device_s: float = Field(description="tracker's own timestamp")
    x_px: float
    y_px: float
    aoi: AOI
    pupil_left_mm: PupilMM | None
    pupil_right_mm: PupilMM | None
    valid: bool
    device: Annotated[str, Field(max_length=32)]

    @classmethod
    def from_data(cls, d: GazeSampleData, device: str, header_valid: bool = True) -> GazeSample:
        return cls(
            header=unstamped(valid=header_valid),
            t_device_s=float(d.t_device_s),
            x_px=float(d.x_px),
            y_px=float(d.y_px),
            aoi=d.aoi,
            pupil_left_mm=None if d.pupil_left_mm is None else float(d.pupil_left_mm),
            pupil_right_mm=None if d.pupil_right_mm is None else float(d.pupil_right_mm),
            valid=bool(d.valid),
            device=device,
        )

    def data(self) -> GazeSampleData:
        return GazeSampleData(
            t_device_s=self.t_device_s,
            x_px=self.x_px,
            y_px=self.y_px,
            aoi=self.aoi,
            pupil_left_mm=self.pupil_left_mm,
            pupil_right_mm=self.pupil_right_mm,
            valid=self.valid,
        )


@dataclass(frozen=True, slots=True)
class GazeSampleData:
    """Envelope-free gaze sample (same fields and units as `GazeSample`, minus `device`)."""

    t_device_s: float
    x_px: float
    y_px: float
    aoi: AOI
    pupil_left_mm: float | None
    pupil_right_mm: float | None
    valid: bool


class EyeTrackerStatus(Message):
    """The eye tracker's device state (services/eyes): published at every link event
    (connecting, connected, disconnected, reconnected, closed) and every second in between.
    `header.valid` is true while the device is connected; `rate_hz` is the sample rate measured
    over the last second; `detail` says why a connect failed or the link was lost."""

    device: Annotated[str, Field(max_length=32)]
    state: TrackerLinkState
    detail: Annotated[str, Field(max_length=256)] = ""
    samples: Annotated[int, Field(ge=0)] = 0
    reconnects: Annotated[int, Field(ge=0)] = 0
    rate_hz: Annotated[float, Field(ge=0.0, le=10000.0)] = 0.0


class WorkloadEstimate(Message):
    """Online workload w (0..100) and eyes-on-road e (0..1) at 10 Hz.

    `p_high`: fused, temporally filtered P(high workload). `model_probs`: each model's calibrated
    P(high) for the current window (only models that had data). `confidence`: |2 p_high - 1| times
    the fraction of valid samples in the window. Consumers use their fallbacks unless
    `state == "ok"` (then also `header.valid`).
    """

    w: Workload
    e: Prob
    p_high: Prob
    model_probs: dict[Annotated[str, Field(max_length=32)], Prob]
    confidence: Prob
    state: EstimatorState
    source: Literal["known", "estimator"]
