"""Validated parameters of the simulated participant (config/participant.yaml) and one
participant's individual draw from a named population."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from pydantic import Field

from masc.runtime.config import NonNeg, Params, Pos, load_params
from services.participant.eyes import EyeParams, NormalDist, load_eye_population


class DriverModelParams(Params):
    pedal_delay_s: NonNeg
    perception_delay_s: NonNeg
    perception_delay_load_s: NonNeg
    near_point_m: Pos
    far_point_time_s: Pos
    far_point_min_m: Pos
    k_far: NonNeg
    k_near: NonNeg
    k_integral_per_s: NonNeg
    theta_near_max_rad: Pos
    reference_steering_ratio: Pos
    gain_scale: Pos
    gain_ref_speed_mps: Pos
    gain_min_speed_mps: Pos
    intention_relax_s: Pos
    max_road_wheel_rate_radps: Pos
    arm_stiffness_nm_per_rad: Pos
    arm_stiffness_load_gain: NonNeg
    # the wheel's impedance message (schemas.HumanTorque) accepts up to 200 Nm/rad
    arm_stiffness_max_nm_per_rad: Annotated[float, Field(gt=0.0, le=200.0)] = 200.0
    arm_damping_nm_s_per_rad: NonNeg
    activation_lag_s: Pos
    torque_max_nm: Pos
    motor_noise_nm: NonNeg
    motor_noise_fraction: NonNeg
    motor_noise_load_gain: NonNeg
    motor_noise_tau_s: Pos
    obstacle_preview_m: Pos
    avoid_offset_m: float
    avoid_ramp_in_m: Pos
    avoid_hold_after_m: NonNeg
    avoid_ramp_out_m: Pos
    avoid_gain_boost: Annotated[float, Field(ge=1.0, le=10.0)]
    evasive_stiffness_scale: Annotated[float, Field(ge=1.0, le=10.0)]
    brace_lag_s: Pos
    off_road_stiffness_scale: Annotated[float, Field(gt=0.0, le=1.0)] = 1.0
    pedal_press_at_s: NonNeg
    pedal_hold_s: NonNeg


class AttentionParams(Params):
    alert_latency_s: NonNeg
    alert_latency_load_s: NonNeg
    gaze_shift_s: NonNeg
    max_off_road_s: Pos
    off_road_ref_speed_mps: Pos
    min_off_road_s: Pos
    relaxed_glance_s: Pos
    min_road_glance_s: NonNeg
    hurried_road_glance_s: NonNeg
    defer_before_lane_change_s: NonNeg
    defer_lane_change_share: Annotated[float, Field(ge=0.0, le=1.0)]
    defer_lateral_error_m: Pos
    tlc_margin_s: NonNeg


class ObserverParams(Params):
    inspect_base_s: Pos
    inspect_difficulty_s: NonNeg
    inspect_load_gain: NonNeg
    inspect_log_sd: NonNeg
    motor_time_s: NonNeg
    press_hold_s: Pos
    dprime_easy: NonNeg
    dprime_hard: NonNeg
    sat_intercept_s: NonNeg
    sat_tau_s: Pos
    criterion: float
    lapse_rate: Annotated[float, Field(ge=0.0, le=0.5)]
    window_prior_s: Pos
    window_forget_s: Pos
    deadline_margin_s: NonNeg


class LoadParams(Params):
    tau_s: Pos
    driving_base: NonNeg
    lateral_error_per_m: NonNeg
    frame_interval_per_s: NonNeg
    speed_per_mps: NonNeg
    effort_per_nm: NonNeg
    surveillance_gain: NonNeg
    looking_away_gain: NonNeg


class Subscale(Params):
    """One TLX subscale: base + sum of gain * experienced quantity (names in SurveyParams doc)."""

    base: float
    load: float = 0.0
    time_pressure: float = 0.0
    torque_nm: float = 0.0
    disagreement_nm: float = 0.0
    lane_error_m: float = 0.0
    miss_fraction: float = 0.0
    obstacles_hit: float = 0.0


class SurveyParams(Params):
    tlx_noise_sd: NonNeg
    mental: Subscale
    physical: Subscale
    temporal: Subscale
    performance: Subscale
    effort: Subscale
    frustration: Subscale
    workload_noise_sd: NonNeg
    trust_base: float
    trust_disagreement_per_nm: float
    trust_lane_error_per_m: float
    trust_obstacle_hit: float
    trust_noise_sd: NonNeg


#: Normal distribution clipped to [min, max] (the eye model's type).
Dist = NormalDist


class PopulationParams(Params):
    perception_delay_s: Dist
    steering_gain_scale: Dist
    arm_stiffness_scale: Dist
    motor_noise_scale: Dist
    inspect_time_scale: Dist
    dprime_scale: Dist
    off_road_scale: Dist
    tlx_bias: Dist
    trust_propensity: Dist
    #: what the demographic survey asks (spec section 5); drawn apart from the rest
    age_years: Dist
    driving_years: Dist
    eyes: dict[str, Any] = Field(default_factory=dict)


class ParticipantParams(Params):
    driver: DriverModelParams
    attention: AttentionParams
    surveillance: ObserverParams
    load: LoadParams
    surveys: SurveyParams
    populations: dict[str, PopulationParams]


def load_participant_params(overrides: dict[str, Any] | None = None) -> ParticipantParams:
    return load_params("participant", ParticipantParams, overrides)


#: Purpose tag of the individual-differences stream (independent of every per-trial stream).
_INDIVIDUAL = 0x1D1F


@dataclass
class Individual:
    """One simulated participant: its drawn parameters and what it has learnt across trials."""

    population: str
    seed: int
    perception_delay_s: float
    steering_gain_scale: float
    arm_stiffness_scale: float
    motor_noise_scale: float
    inspect_time_scale: float
    dprime_scale: float
    off_road_scale: float
    tlx_bias: float
    trust_propensity: float
    age_years: float
    driving_years: float
    eyes: EyeParams
    #: experience carried from trial to trial (the answer window it expects, s)
    experience: dict[str, float] = field(default_factory=dict)

    @classmethod
    def draw(cls, params: ParticipantParams, population: str, seed: int) -> Individual:
        if population not in params.populations:
            known = ", ".join(sorted(params.populations))
            raise ValueError(f"unknown population {population!r}; known: {known}")
        pop = params.populations[population]
        rng = np.random.default_rng([int(seed), _INDIVIDUAL])
        # Draw order is fixed: adding a population key never changes existing draws.
        vals = {
            k: getattr(pop, k).draw(rng)
            for k in (
                "perception_delay_s",
                "steering_gain_scale",
                "arm_stiffness_scale",
                "motor_noise_scale",
                "inspect_time_scale",
                "dprime_scale",
                "off_road_scale",
                "tlx_bias",
                "trust_propensity",
            )
        }
        eyes = EyeParams.draw(load_eye_population(pop.eyes or None), seed)
        # demographics from their own stream: they change no other draw
        demo = np.random.default_rng([int(seed), _INDIVIDUAL, 0xDE30])
        age = round(pop.age_years.draw(demo))
        years = min(max(0.0, age - 16.0), round(2 * pop.driving_years.draw(demo)) / 2)
        return cls(
            population=population,
            seed=int(seed),
            eyes=eyes,
            age_years=float(age),
            driving_years=float(years),
            **vals,
        )
