"""Validated tuning of the arbiter (config/arbiter.yaml)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from masc.runtime.config import Params


class PidParams(Params):
    kp_nm_per_rad: float
    ki_nm_per_rad_s: float
    kd_nm_s_per_rad: float
    integral_limit_rad_s: float = Field(gt=0)
    derivative_filter_s: float = Field(gt=0)
    integral_reset: Literal["none", "zero-crossing"] = "none"


class TorqueFilterParams(Params):
    mode: Literal["lowpass", "raw"]
    time_constant_s: float = Field(gt=0)


class ArbiterParams(Params):
    tau_h_max_nm: float = Field(gt=0)
    pid: PidParams
    tau_a_limit_nm: float = Field(gt=0)
    beta_max: float = Field(gt=0)
    use_torque_magnitude: bool
    engage_settle_s: float = Field(ge=0)
    #: the wheel missing this long after the motor was engaged is a torque-path fault
    wheel_lost_after_s: float = Field(gt=0)
    #: an arbiter whose first step comes later than this into a trial was restarted
    restart_grace_s: float = Field(gt=0)
    tau_h_filter: TorqueFilterParams
