"""Steering-wheel messages (services/wheel_gateway)."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field

from .base import Message

Torque = Annotated[float, Field(ge=-50.0, le=50.0)]


class WheelState(Message):
    """What the wheel and its torque sensor read, at 100 Hz."""

    angle_rad: Annotated[float, Field(ge=-4.0, le=4.0)] = Field(description="hand-wheel angle")
    rate_radps: Annotated[float, Field(ge=-100.0, le=100.0)]
    tau_h_nm: Torque = Field(description="human torque as the shaft torque sensor reads it")
    tau_ff_applied_nm: Torque = Field(description="force-feedback torque applied after envelope")
    engaged: bool
    watchdog_tripped: bool
    paddle_left: bool = Field(description="left (green) paddle: 'clear'")
    paddle_right: bool = Field(description="right (red) paddle: 'danger'")
    pedal: Annotated[float, Field(ge=0.0, le=1.0)]
    backend: Annotated[str, Field(max_length=32)]
    #: the driver's resume button (after a torque-path fault only a fresh press of it, or the
    #: experimenter's resume, lets the motor engage again); not the paddles, which answer the task
    resume_button: bool = False
    #: the emergency stop is latched: the torque is zero until it is released
    estop: bool = False

    @classmethod
    def neutral(cls, **fields: Any) -> WheelState:
        """An engaged wheel at rest in the centre with no torque and nothing pressed, unstamped;
        `fields` set what matters. For scripted inputs of harnesses, benchmarks and tests."""
        base = cls.zeroed_fields()
        base.update(engaged=True, backend="sim")
        base.update(fields)
        return cls.model_validate(base)


class WheelCommand(Message):
    """Force-feedback torque request from the arbiter (tau_ff = beta * tau_a)."""

    tau_ff_nm: Torque
    engage: bool = Field(description="request the motor to be engaged")


class HumanTorque(Message):
    """The hands of a simulated participant on the simulated wheel (absent with hardware).

    The torque the hands put on the wheel is

        tau_h = clip(tau_h_nm + K (theta_set - theta) - B theta', +-strength_nm)

    evaluated by the simulated wheel at its own integration rate: the arm's intrinsic
    visco-elastic impedance (K, B about the set point) acts through the grip without neural
    delay (intrinsic vs reflex muscle response, Pick & Cole 2008), while the set point and the
    active torque come from the participant's step. K = B = 0 (the defaults) is a pure torque.
    """

    tau_h_nm: Torque = Field(description="active torque (the whole torque when K = B = 0)")
    hands_on: bool
    arm_stiffness_nm_per_rad: Annotated[float, Field(ge=0.0, le=200.0)] = 0.0
    arm_damping_nm_s_per_rad: Annotated[float, Field(ge=0.0, le=20.0)] = 0.0
    arm_setpoint_rad: Annotated[float, Field(ge=-4.0, le=4.0)] = 0.0
    strength_nm: Annotated[float, Field(ge=0.0, le=50.0)] = 50.0
    paddle_left: bool = False
    paddle_right: bool = False
    pedal: Annotated[float, Field(ge=0.0, le=1.0)] = 0.0
    resume: bool = Field(default=False, description="the resume button of the simulated wheel")
