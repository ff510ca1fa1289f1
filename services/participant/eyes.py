"""Eye sub-model of the simulated participant: eye-tracker samples at 30 Hz.

Given the participant's current attention target ("driving", "surveillance", anything else =
elsewhere) and the task load (0..1), `EyeModel.sample(t_s, target, load)` returns what an eye
tracker would report at time t_s: the gaze point on the screen layout (px) and its AOI, left and
right pupil diameters (mm) and validity. It only uses the participant's own state (where it
attends, how loaded it is) and the station geometry, never another service's signal.

Sub-models (parameters and their published sources in config/workload.yaml, section ``eyes``):

* Gaze: alternating fixations and saccades. Fixation durations are log-normal; within an AOI the
  next fixation lies one saccade (gamma-distributed amplitude) towards a point drawn from the
  AOI's spatial distribution; a change of attention target triggers a saccade to the new AOI.
  Saccade duration follows the main sequence D = d0 + k A (Carpenter 1988). During a fixation the
  eye drifts (Ornstein-Uhlenbeck) and makes microsaccades (Poisson, ~1-2/s, Martinez-Conde 2004).
* Load: the spatial spread of fixations on the road narrows with load (gaze concentration,
  Recarte & Nunes 2000; Victor et al. 2005); fixation durations scale with (1 + g load).
* Pupil: baseline + task-evoked response (TEPR, Beatty 1982; Kahneman & Beatty 1966): a first-order
  lag towards gain * load (time constant after Hoeks & Levelt 1993), plus slow pupillary unrest
  (Ornstein-Uhlenbeck) and a fixed left/right difference (physiological anisocoria).
* Blinks: Poisson onsets, log-normal durations; samples invalid during a blink. Random tracker
  data loss per sample. Tracker error: a per-participant calibration offset (accuracy) plus
  per-sample Gaussian noise (precision).
* Individual differences: baseline pupil, TEPR gain, anisocoria, fixation-duration scale, blink
  rate scale and calibration offset drawn per participant from `EyePopulation`, seeded.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from masc.runtime.config import Frac, NonNeg, Params, Pos, load_params
from schemas.workload import GazeSampleData
from world.screen import ScreenLayout, load_layout


class NormalDist(Params):
    """Normal distribution truncated (by clipping) to [min, max]."""

    mean: float
    sd: NonNeg
    min: float
    max: float

    def draw(self, rng: np.random.Generator) -> float:
        return float(np.clip(rng.normal(self.mean, self.sd), self.min, self.max))


class AoiGaze(Params):
    """Where fixations fall inside one AOI: a Gaussian around a focus point (fractions of the
    AOI's width/height from its top-left corner), SD as a fraction of the AOI size."""

    focus_x_frac: Frac
    focus_y_frac: Frac
    spread_x_frac: Pos
    spread_y_frac: Pos


class EyePopulation(Params):
    """Population parameters of the eye model (config/workload.yaml, section ``eyes``)."""

    # individual differences
    baseline_pupil_mm: NormalDist
    tepr_gain_mm: NormalDist
    anisocoria_mm: NormalDist
    fixation_scale_log_sd: NonNeg
    blink_rate_scale_log_sd: NonNeg
    calibration_offset_deg_sd: NonNeg
    # gaze dynamics
    fixation_median_s: Pos
    fixation_log_sd: NonNeg
    fixation_min_s: Pos
    fixation_load_gain: Annotated[float, Field(ge=-0.9, le=2.0)]
    saccade_amplitude_mean_deg: Pos
    saccade_amplitude_shape: Pos
    saccade_duration_intercept_s: Pos
    saccade_duration_slope_s_per_deg: Pos
    driving_gaze: AoiGaze
    surveillance_gaze: AoiGaze
    elsewhere_point_px: tuple[float, float]
    elsewhere_spread_px: Pos
    load_gaze_concentration: Frac
    drift_sd_deg: NonNeg
    drift_tau_s: Pos
    microsaccade_rate_hz: NonNeg
    microsaccade_amplitude_deg: NonNeg
    # pupil
    tepr_tau_s: Pos
    unrest_sd_mm: NonNeg
    unrest_tau_s: Pos
    pupil_noise_mm: NonNeg
    # blinks and tracker
    blink_rate_per_min: NonNeg
    blink_rate_load_gain: Annotated[float, Field(ge=-0.9, le=3.0)]
    blink_duration_median_s: Pos
    blink_duration_log_sd: NonNeg
    dropout_prob: Annotated[float, Field(ge=0.0, lt=1.0)]
    precision_deg_sd: NonNeg


class EyeParams(Params):
    """One participant's eye parameters (drawn from `EyePopulation`)."""

    population: EyePopulation
    baseline_pupil_mm: Pos
    tepr_gain_mm: NonNeg
    anisocoria_mm: float
    fixation_scale: Pos
    blink_rate_scale: Pos
    calibration_offset_deg: tuple[float, float]

    @classmethod
    def draw(cls, population: EyePopulation, seed: int) -> EyeParams:
        """Individual differences for participant `seed` (its own stream, independent of the
        per-sample noise stream of `EyeModel`)."""
        rng = np.random.default_rng([int(seed), 0xE7E5])
        p = population
        return cls(
            population=p,
            baseline_pupil_mm=p.baseline_pupil_mm.draw(rng),
            tepr_gain_mm=max(0.0, p.tepr_gain_mm.draw(rng)),
            anisocoria_mm=p.anisocoria_mm.draw(rng),
            fixation_scale=float(np.exp(rng.normal(0.0, p.fixation_scale_log_sd))),
            blink_rate_scale=float(np.exp(rng.normal(0.0, p.blink_rate_scale_log_sd))),
            calibration_offset_deg=(
                float(rng.normal(0.0, p.calibration_offset_deg_sd)),
                float(rng.normal(0.0, p.calibration_offset_deg_sd)),
            ),
        )


def load_eye_population(overrides: dict | None = None) -> EyePopulation:
    return load_params("eyes", EyePopulation, overrides)


class EyeModel:
    """Seeded, stateful generator of eye-tracker samples; call `sample` at the tracker rate."""

    def __init__(
        self,
        params: EyeParams,
        seed: int,
        layout: ScreenLayout | None = None,
        rate_hz: float = 30.0,
    ) -> None:
        self.p = params
        self.pop = params.population
        self.layout = layout if layout is not None else load_layout()
        self.ppd = self.layout.px_per_deg
        self.rng = np.random.default_rng([int(seed), 0x5A3])
        self._dt0 = 1.0 / rate_hz
        self._t: float | None = None
        self._target = "driving"
        # gaze state (true eye position, px)
        self._fix_c = np.array(self._draw_point("driving", 0.0), dtype=float)
        self._drift = np.zeros(2)
        self._fix_end = 0.0
        self._sacc: tuple[np.ndarray, np.ndarray, float, float] | None = None  # from, to, t0, t1
        # pupil state
        self._tepr = 0.0
        self._unrest = 0.0
        self._blink_until = -1.0

    # ---- helpers -------------------------------------------------------------------------
    def _aoi_name(self, target: str) -> str:
        return target if target in ("driving", "surveillance") else "elsewhere"

    def _draw_point(self, aoi: str, load: float) -> tuple[float, float]:
        pop = self.pop
        if aoi == "elsewhere":
            ex, ey = pop.elsewhere_point_px
            s = pop.elsewhere_spread_px
            return ex + self.rng.normal(0, s), ey + self.rng.normal(0, s)
        g = pop.driving_gaze if aoi == "driving" else pop.surveillance_gaze
        r = self.layout.rect(aoi)
        w, h = r.size
        # Gaze concentration under load (Recarte & Nunes 2000) narrows the road spread only.
        k = 1.0 - pop.load_gaze_concentration * load if aoi == "driving" else 1.0
        x = r.x_min_px + g.focus_x_frac * w + self.rng.normal(0, g.spread_x_frac * w * k)
        y = r.y_min_px + g.focus_y_frac * h + self.rng.normal(0, g.spread_y_frac * h * k)
        m = 0.5 * self.ppd  # keep fixations half a degree inside the screen edge
        return (
            float(np.clip(x, r.x_min_px + m, r.x_max_px - m)),
            float(np.clip(y, r.y_min_px + m, r.y_max_px - m)),
        )

    def _fixation_duration(self, load: float) -> float:
        pop = self.pop
        med = pop.fixation_median_s * self.p.fixation_scale * (1.0 + pop.fixation_load_gain * load)
        return max(pop.fixation_min_s, med * math.exp(self.rng.normal(0.0, pop.fixation_log_sd)))

    def _start_saccade(self, t: float, to: np.ndarray) -> None:
        start = self._fix_c + self._drift
        amp_deg = float(np.hypot(*(to - start))) / self.ppd
        # Main sequence (Carpenter 1988): duration grows linearly with amplitude.
        dur = (
            self.pop.saccade_duration_intercept_s
            + self.pop.saccade_duration_slope_s_per_deg * amp_deg
        )
        self._sacc = (start, to, t, t + dur)
        self._drift = np.zeros(2)

    def _next_in_aoi(self, aoi: str, load: float) -> np.ndarray:
        """Next fixation: one saccade (gamma amplitude) towards a point of the AOI distribution."""
        goal = np.array(self._draw_point(aoi, load))
        d = goal - self._fix_c
        dist = float(np.hypot(*d))
        pop = self.pop
        amp = self.rng.gamma(
            pop.saccade_amplitude_shape,
            pop.saccade_amplitude_mean_deg / pop.saccade_amplitude_shape,
        )
        amp_px = amp * self.ppd
        if dist < 1e-9 or amp_px >= dist:
            return goal
        return self._fix_c + d * (amp_px / dist)

    # ---- one sample ----------------------------------------------------------------------
    def sample(self, t_s: float, attention_target: str, load: float) -> GazeSampleData:
        pop, p = self.pop, self.p
        load = float(min(1.0, max(0.0, load)))
        dt = self._dt0 if self._t is None else max(1e-6, t_s - self._t)
        self._t = t_s
        aoi = self._aoi_name(attention_target)

        # Pupil: TEPR as a first-order lag towards gain * load (Beatty 1982; Hoeks & Levelt 1993),
        # unrest as an Ornstein-Uhlenbeck process.
        a = math.exp(-dt / pop.tepr_tau_s)
        self._tepr = a * self._tepr + (1.0 - a) * p.tepr_gain_mm * load
        b = math.exp(-dt / pop.unrest_tau_s)
        self._unrest = (
            b * self._unrest + pop.unrest_sd_mm * math.sqrt(1 - b * b) * self.rng.normal()
        )
        pupil = p.baseline_pupil_mm + self._tepr + self._unrest

        # Gaze: a new attention target starts a saccade to that AOI at once.
        if aoi != self._target:
            self._target = aoi
            self._start_saccade(t_s, np.array(self._draw_point(aoi, load)))
        if self._sacc is not None:
            start, to, t0, t1 = self._sacc
            if t_s >= t1:
                self._fix_c = to
                self._sacc = None
                self._fix_end = t1 + self._fixation_duration(load)
                eye = self._fix_c.copy()
            else:
                eye = start + (to - start) * ((t_s - t0) / (t1 - t0))
        else:
            if t_s >= self._fix_end:
                self._start_saccade(t_s, self._next_in_aoi(aoi, load))
                start, to, t0, t1 = self._sacc  # type: ignore[misc]
                eye = start + (to - start) * min(1.0, (t_s - t0) / (t1 - t0))
            else:
                # Fixational drift (OU) and microsaccades (Poisson onsets).
                c = math.exp(-dt / pop.drift_tau_s)
                sd = pop.drift_sd_deg * self.ppd * math.sqrt(1 - c * c)
                self._drift = c * self._drift + sd * self.rng.normal(size=2)
                if self.rng.random() < 1.0 - math.exp(-pop.microsaccade_rate_hz * dt):
                    ang = self.rng.uniform(0.0, 2 * math.pi)
                    amp = pop.microsaccade_amplitude_deg * self.ppd
                    self._fix_c = self._fix_c + amp * np.array([math.cos(ang), math.sin(ang)])
                eye = self._fix_c + self._drift

        # Blinks (Poisson onsets, log-normal durations) and random data loss.
        rate = (
            pop.blink_rate_per_min
            / 60.0
            * p.blink_rate_scale
            * (1 + pop.blink_rate_load_gain * load)
        )
        if t_s >= self._blink_until and self.rng.random() < 1.0 - math.exp(-rate * dt):
            dur = pop.blink_duration_median_s * math.exp(
                self.rng.normal(0, pop.blink_duration_log_sd)
            )
            self._blink_until = t_s + dur
        lost = t_s < self._blink_until or self.rng.random() < pop.dropout_prob
        noise = self.rng.normal(size=4)  # drawn every sample so the stream does not depend on loss
        if lost:
            return GazeSampleData(t_s, 0.0, 0.0, "unknown", None, None, False)

        # Tracker error: calibration offset (accuracy) + per-sample noise (precision).
        off = np.asarray(p.calibration_offset_deg) * self.ppd
        gx = float(eye[0] + off[0] + pop.precision_deg_sd * self.ppd * noise[0])
        gy = float(eye[1] + off[1] + pop.precision_deg_sd * self.ppd * noise[1])
        left = pupil + 0.5 * p.anisocoria_mm + pop.pupil_noise_mm * noise[2]
        right = pupil - 0.5 * p.anisocoria_mm + pop.pupil_noise_mm * noise[3]
        return GazeSampleData(
            t_device_s=float(t_s),
            x_px=gx,
            y_px=gy,
            aoi=self.layout.aoi_of(gx, gy),
            pupil_left_mm=float(min(12.0, max(0.5, left))),
            pupil_right_mm=float(min(12.0, max(0.5, right))),
            valid=True,
        )
