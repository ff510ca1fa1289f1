"""Parameters of the vehicle plant, validated from ``config/vehicle.yaml``.

Every default lives in the YAML (with its unit in the key and its source in a comment); this module
only declares the shape and the bounds. Load with :func:`load_vehicle_params`.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

from masc.runtime.config import NonNeg, Pos, load_params


class _P(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class BodyParams(_P):
    mass_kg: Pos
    yaw_inertia_kgm2: Pos
    cog_to_front_axle_m: Pos
    cog_to_rear_axle_m: Pos
    cog_height_m: Pos
    track_width_m: Pos
    sprung_roll_inertia_kgm2: Pos
    sprung_pitch_inertia_kgm2: Pos
    roll_axis_height_m: NonNeg
    pitch_axis_height_m: NonNeg
    length_m: Pos
    width_m: Pos
    gravity_mps2: Pos


class SuspensionParams(_P):
    unsprung_mass_kg: Pos
    spring_front_npm: Pos
    spring_rear_npm: Pos
    damper_front_nspm: NonNeg
    damper_rear_nspm: NonNeg


class TyreParams(_P):
    radius_m: Pos
    vertical_stiffness_npm: Pos
    vertical_damping_nspm: NonNeg
    FZ0_n: Pos
    # lateral, pure slip (Pacejka 2002 / MF 5.2 names)
    PCY1: float
    PDY1: float
    PDY2: float
    PEY1: float
    PEY2: float
    PEY3: float
    PKY1: float
    PKY2: float
    PHY1: float
    PHY2: float
    PVY1: float
    PVY2: float
    # longitudinal, pure slip
    PCX1: float
    PDX1: float
    PDX2: float
    PEX1: float
    PEX2: float
    PEX3: float
    PEX4: float
    PKX1: float
    PKX2: float
    PKX3: float
    # combined slip
    RBX1: float
    RBX2: float
    RCX1: float
    REX1: float
    REX2: float
    RHX1: float
    RBY1: float
    RBY2: float
    RBY3: float
    RCY1: float
    REY1: float
    REY2: float
    RHY1: float
    RHY2: float
    rolling_resistance: NonNeg
    slip_speed_floor_mps: Pos
    liftoff_load_n: NonNeg


class DrivelineParams(_P):
    wheel_spin_inertia_kgm2: Pos
    drive_torque_max_nm: Pos
    brake_torque_max_nm: Pos
    engine_power_max_w: Pos
    power_limit_speed_floor_mps: Pos
    drive_front_share: Annotated[float, Field(ge=0.0, le=1.0)]
    brake_front_share: Annotated[float, Field(ge=0.0, le=1.0)]


class SteeringParams(_P):
    ratio: Pos
    road_wheel_max_rad: Annotated[float, Field(gt=0.0, le=1.0)]
    lag_s: Pos


class SpeedControlParams(_P):
    kp_per_s: NonNeg
    ki_per_s2: NonNeg
    integrator_max_mps2: NonNeg
    jerk_max_mps3: Pos
    safe_stop_decel_mps2: Pos
    standstill_speed_mps: Pos
    hold_brake_torque_nm: NonNeg
    ax_max_poly: Annotated[list[float], Field(min_length=1, max_length=8)]
    ax_min_poly: Annotated[list[float], Field(min_length=1, max_length=8)]
    ax_poly_speed_max_mps: Pos
    initial_speed_mps: Annotated[float, Field(ge=0.0, le=40.0)]


class EventParams(_P):
    rollover_roll_rad: Annotated[float, Field(gt=0.0, le=1.6)]
    rollover_two_wheel_lift_s: Pos


class IntegrationParams(_P):
    step_s: Annotated[float, Field(gt=0.0, le=0.01)]
    max_substeps_per_call: Annotated[int, Field(ge=1, le=1000)]


class VehicleParams(_P):
    body: BodyParams
    suspension: SuspensionParams
    tyre: TyreParams
    driveline: DrivelineParams
    steering: SteeringParams
    speed_control: SpeedControlParams
    events: EventParams
    integration: IntegrationParams


def load_vehicle_params(overrides: dict[str, Any] | None = None) -> VehicleParams:
    """``config/vehicle.yaml`` validated, with optional nested overrides. The steering ratio and
    the road-wheel limit come from ``config/steering.yaml``, shared with the arbiter and the
    drivers (one source for the steering geometry)."""
    import math

    from masc.runtime.config import merge_config, raw_config

    geo = raw_config("steering")
    shared = {
        "steering": {
            "ratio": float(geo["steering_ratio"]),
            "road_wheel_max_rad": math.radians(float(geo["road_wheel_limit_deg"])),
        }
    }
    return load_params("vehicle", VehicleParams, merge_config(shared, overrides or {}))
