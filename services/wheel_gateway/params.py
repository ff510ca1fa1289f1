"""Validated tuning of the wheel gateway (config/wheel_gateway.yaml).

The YAML is the only source of every default; these models only check it (units in key names,
bounds, cross-field rules that the safety argument relies on).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from masc.runtime.config import Params


class EnvelopeParams(Params):
    """Torque envelope and watchdog (services/wheel_gateway/envelope.py)."""

    tau_ff_max_nm: float = Field(gt=0.0)
    rate_up_nm_per_s: float = Field(gt=0.0)
    rate_down_nm_per_s: float = Field(gt=0.0)
    window_s: float = Field(gt=0.0)
    window_max_change_nm: float = Field(gt=0.0)
    driver_allowance_nm: float = Field(gt=0.0)
    command_deadline_s: float = Field(gt=0.0)
    #: the rate limits apply to at most this much time per frame, so that after a stall the
    #: output still moves by at most one frame's step
    frame_dt_max_s: float = Field(gt=0.0)
    #: a gap between frames longer than this means the device's output lapsed (the G29's effect
    #: ended): the output is taken as 0 and rises again under the rate limits
    output_lapse_s: float = Field(gt=0.0)

    @model_validator(mode="after")
    def _ramp_to_zero_never_blocked(self) -> EnvelopeParams:
        # A ramp toward 0 from any reachable value moves at most |tau| <= tau_ff_max from every
        # value in the window, so the window limit can never hold the output away from zero.
        if self.window_max_change_nm < self.tau_ff_max_nm:
            raise ValueError("window_max_change_nm must be >= tau_ff_max_nm")
        if self.output_lapse_s < self.command_deadline_s:
            raise ValueError("output_lapse_s must cover command_deadline_s (the watchdog budget)")
        return self


class SimWheelParams(Params):
    """Simulated wheel dynamics (services/wheel_gateway/sim_wheel.py)."""

    inertia_kg_m2: float = Field(gt=0.0)
    damping_nm_s_per_rad: float = Field(ge=0.0)
    coulomb_friction_nm: float = Field(ge=0.0)
    coulomb_smoothing_radps: float = Field(gt=0.0)
    end_stop_deg: float = Field(gt=0.0, le=180.0)
    end_stop_stiffness_nm_per_rad: float = Field(gt=0.0)
    end_stop_damping_nm_s_per_rad: float = Field(ge=0.0)
    internal_rate_hz: float = Field(gt=0.0)
    max_substeps_per_read: int = Field(gt=0)


class TorqueSensorParams(Params):
    """Model of the shaft torque sensor in simulation."""

    noise_std_nm: float = Field(ge=0.0)
    quantum_nm: float = Field(ge=0.0)


class G29Params(Params):
    """Logitech G29 over Linux evdev (services/wheel_gateway/g29.py)."""

    device_path: str | None = None
    vendor_id: int = Field(ge=0, le=0xFFFF)
    product_id: int = Field(ge=0, le=0xFFFF)
    device_range_deg: float = Field(gt=0.0, le=1080.0)
    operating_half_range_deg: float = Field(gt=0.0, le=540.0)
    angle_sign: Literal[-1, 1]
    ff_full_scale_nm: float = Field(gt=0.0)
    ff_sign: Literal[-1, 1]
    ff_gain: float = Field(ge=0.0, le=1.0)
    effect_length_ms: int = Field(ge=10, le=1000)
    steer_axis: str
    pedal_axis: str
    pedal_inverted: bool
    paddle_left_button: str
    paddle_right_button: str
    resume_button: str
    rate_filter_tau_s: float = Field(gt=0.0)

    @model_validator(mode="after")
    def _window_inside_device(self) -> G29Params:
        if self.operating_half_range_deg > self.device_range_deg / 2.0:
            raise ValueError("operating_half_range_deg exceeds half the device range")
        return self


class CanSensorParams(Params):
    """Shaft torque sensor on CAN (services/wheel_gateway/can_sensor.py)."""

    interface: str
    channel: str
    bitrate_bps: int = Field(gt=0)
    arbitration_id: int = Field(ge=0, le=0x1FFFFFFF)
    extended_id: bool
    torque_lsb_nm: float = Field(gt=0.0)
    sign: Literal[-1, 1]
    zero_offset_nm: float
    max_counter_skip: int = Field(ge=0, le=127)
    stale_after_s: float = Field(gt=0.0)
    expected_rate_hz: float = Field(gt=0.0)

    @model_validator(mode="after")
    def _id_fits(self) -> CanSensorParams:
        if not self.extended_id and self.arbitration_id > 0x7FF:
            raise ValueError("standard (11-bit) arbitration_id must be <= 0x7FF")
        return self


class WheelGatewayParams(Params):
    envelope: EnvelopeParams
    sim_wheel: SimWheelParams
    torque_sensor: TorqueSensorParams
    g29: G29Params
    can: CanSensorParams
