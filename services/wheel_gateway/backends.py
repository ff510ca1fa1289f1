"""Wheel backends: what the gateway core reads its wheel from and applies torque to.

* SimulatedWheelBackend: the wheel model of sim_wheel.py; the human torque, paddles and pedal come
  from the simulated participant (`driver/torque`); a stale driver input means hands off.
* G29Backend: a Logitech G29 through Linux evdev (angle, paddles, pedal, force feedback).
* CanTorqueSensor: the shaft torque sensor's frames on CAN through python-can.
* HardwareBackend: G29Backend + CanTorqueSensor (tau_h from the sensor).

Timing contract (all backends): ``read(t_s)`` returns the wheel as it is at t_s (the simulated wheel
integrates up to t_s with the torque applied before), ``apply(tau, t_s)`` sets the motor torque
from t_s on. The core reads, runs the envelope, then applies. ``close()`` zeroes the motor and is
idempotent.
"""

from __future__ import annotations

import contextlib
import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass, replace
from typing import Any, Literal

from schemas import HumanTorque

from .can_frame import CounterCheck, FrameError, decode_torque_frame
from .g29 import (
    axis_to_device_angle_rad,
    build_constant_effect,
    ff_gain_value,
    open_device,
    pedal_fraction,
    resolve_code,
    to_operating_window,
    torque_to_ff_level,
)
from .params import CanSensorParams, G29Params, WheelGatewayParams
from .sim_wheel import Hands, ShaftTorqueSensor, SimWheel


@dataclass(frozen=True)
class WheelReading:
    angle_rad: float
    rate_radps: float
    tau_h_nm: float
    paddle_left: bool
    paddle_right: bool
    pedal: float
    #: the resume button (a fresh press lets the torque path engage again after a fault)
    resume: bool = False
    #: the torque reading is real (a sensor that is present, alive and passed its checks)
    tau_h_ok: bool = True
    #: the device answered (no I/O error)
    ok: bool = True


class WheelBackend(ABC):
    name: str = ""

    @abstractmethod
    def read(self, t_s: float) -> WheelReading: ...

    @abstractmethod
    def apply(self, tau_ff_nm: float, t_s: float) -> None: ...

    @abstractmethod
    def close(self) -> None:
        """Zero the motor and release the device (idempotent)."""

    def set_driver_input(self, human: HumanTorque | None) -> None:  # noqa: B027
        """The simulated participant's hands (None: stale or absent). Hardware has a real person
        on the wheel and ignores it."""


# -- simulation -----------------------------------------------------------------------------------


class SimulatedWheelBackend(WheelBackend):
    name = "sim"

    def __init__(self, params: WheelGatewayParams, seed: int = 0) -> None:
        self.p = params.sim_wheel
        self.wheel = SimWheel(self.p)
        self.sensor = ShaftTorqueSensor(params.torque_sensor, seed)
        self.tau_ff = 0.0
        self.human: HumanTorque | None = None
        self.t: float | None = None
        self.closed = False

    def set_driver_input(self, human: HumanTorque | None) -> None:
        self.human = human

    def read(self, t_s: float) -> WheelReading:
        h = self.human  # None: stale or absent
        on = h is not None and h.hands_on
        hands = Hands.of(h) if h is not None and on else None
        tau_active = float(h.tau_h_nm) if h is not None and on else 0.0
        w = self.wheel
        tau_h = hands.torque(tau_active, w.theta, w.omega) if hands else tau_active
        if self.t is None:
            self.t = float(t_s)
        else:
            n = round((t_s - self.t) * self.p.internal_rate_hz)
            if n > 0:
                n_run = min(n, self.p.max_substeps_per_read)
                tau_h = w.advance(n_run, tau_active, self.tau_ff, hands)
                self.t += n / self.p.internal_rate_hz
        return WheelReading(
            angle_rad=float(self.wheel.theta),
            rate_radps=float(self.wheel.omega),
            tau_h_nm=self.sensor.read(tau_h),
            paddle_left=h is not None and h.paddle_left,
            paddle_right=h is not None and h.paddle_right,
            resume=h is not None and h.resume,
            pedal=float(h.pedal) if h is not None else 0.0,
        )

    def apply(self, tau_ff_nm: float, t_s: float) -> None:
        self.tau_ff = float(tau_ff_nm) if math.isfinite(tau_ff_nm) and not self.closed else 0.0

    def close(self) -> None:
        self.tau_ff = 0.0
        self.closed = True


# -- Logitech G29 ---------------------------------------------------------------------------------


class G29Backend(WheelBackend):
    """G29 via python-evdev. Angle from ABS_X mapped to the operating window; rate by a filtered
    finite difference; pedal and paddles from their axis/buttons; force feedback as one FF_CONSTANT
    effect with a finite replay length, re-uploaded and replayed every cycle; autocenter 0.

    The G29 has no torque sensor: its readings carry tau_h_ok False (use HardwareBackend).
    `device` may be passed in (an already open evdev.InputDevice); otherwise it is opened from
    params (explicit path or vendor:product search), raising WheelDeviceNotFoundError."""

    name = "g29"

    def __init__(self, params: G29Params, device: Any | None = None) -> None:
        from evdev import ecodes

        self.p = params
        self._ec = ecodes
        self.dev = (
            device
            if device is not None
            else open_device(params.device_path, params.vendor_id, params.product_id)
        )
        self.closed = False
        try:
            self._setup()
        except Exception:
            self._release()
            raise

    def _setup(self) -> None:
        ec, p, dev = self._ec, self.p, self.dev
        self.steer_code = resolve_code(p.steer_axis)
        self.pedal_code = resolve_code(p.pedal_axis)
        self.left_code = resolve_code(p.paddle_left_button)
        self.right_code = resolve_code(p.paddle_right_button)
        self.resume_code = resolve_code(p.resume_button)
        caps = dev.capabilities()
        if ec.FF_CONSTANT not in caps.get(ec.EV_FF, []):
            raise RuntimeError(f"{getattr(dev, 'path', dev)}: no FF_CONSTANT force feedback")
        steer = dev.absinfo(self.steer_code)
        pedal = dev.absinfo(self.pedal_code)
        self.steer_range = (float(steer.min), float(steer.max))
        self.pedal_range = (float(pedal.min), float(pedal.max))
        self.raw_steer = float(steer.value)
        self.raw_pedal = float(pedal.value)
        keys = set(dev.active_keys())
        self.left = self.left_code in keys
        self.right = self.right_code in keys
        self.resume = self.resume_code in keys
        self.ok = True
        self.t_prev: float | None = None
        self.angle_prev = 0.0
        self.rate = 0.0
        # Autocenter off (the envelope owns every torque on the wheel), full gain so that the
        # effect level maps linearly to torque, then the one constant effect at level 0.
        dev.write(ec.EV_FF, ec.FF_AUTOCENTER, 0)
        dev.write(ec.EV_FF, ec.FF_GAIN, ff_gain_value(p.ff_gain))
        self.effect_id = int(dev.upload_effect(build_constant_effect(0, p.effect_length_ms)))
        dev.write(ec.EV_FF, self.effect_id, 1)

    def _drain(self) -> None:
        ec = self._ec
        while True:
            ev = self.dev.read_one()
            if ev is None:
                return
            if ev.type == ec.EV_ABS:
                if ev.code == self.steer_code:
                    self.raw_steer = float(ev.value)
                elif ev.code == self.pedal_code:
                    self.raw_pedal = float(ev.value)
            elif ev.type == ec.EV_KEY:
                if ev.code == self.left_code:
                    self.left = ev.value != 0
                elif ev.code == self.right_code:
                    self.right = ev.value != 0
                elif ev.code == self.resume_code:
                    self.resume = ev.value != 0

    def device_angle(self) -> float:
        lo, hi = self.steer_range
        return axis_to_device_angle_rad(
            self.raw_steer, lo, hi, self.p.device_range_deg, self.p.angle_sign
        )

    def read(self, t_s: float) -> WheelReading:
        if not self.closed:
            try:
                self._drain()
            except OSError:
                self.ok = False  # unplugged: the envelope sees tau_h unknown and winds down
        dev_angle = self.device_angle()
        if self.t_prev is not None and t_s > self.t_prev:
            dt = t_s - self.t_prev
            a = dt / (self.p.rate_filter_tau_s + dt)
            self.rate += a * ((dev_angle - self.angle_prev) / dt - self.rate)
        self.t_prev, self.angle_prev = t_s, dev_angle
        lo, hi = self.pedal_range
        return WheelReading(
            angle_rad=to_operating_window(dev_angle, self.p.operating_half_range_deg),
            rate_radps=float(self.rate),
            tau_h_nm=0.0,
            paddle_left=bool(self.left),
            paddle_right=bool(self.right),
            resume=bool(self.resume),
            pedal=pedal_fraction(self.raw_pedal, lo, hi, self.p.pedal_inverted),
            tau_h_ok=False,
            ok=self.ok,
        )

    def _set_level(self, level: int) -> None:
        eff = build_constant_effect(level, self.p.effect_length_ms, self.effect_id)
        self.dev.upload_effect(eff)
        self.dev.write(self._ec.EV_FF, self.effect_id, 1)

    def apply(self, tau_ff_nm: float, t_s: float) -> None:
        if self.closed:
            return
        level = torque_to_ff_level(tau_ff_nm, self.p.ff_full_scale_nm, self.p.ff_sign)
        try:
            self._set_level(level)
        except OSError:
            self.ok = False

    def _release(self) -> None:
        with contextlib.suppress(OSError):
            self.dev.close()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        try:
            self._set_level(0)
            self.dev.write(self._ec.EV_FF, self.effect_id, 0)  # stop
            self.dev.erase_effect(self.effect_id)
        except OSError:
            pass  # the device is gone: its effects went with the file descriptor
        finally:
            self._release()


# -- shaft torque sensor on CAN -------------------------------------------------------------------


@dataclass(frozen=True)
class TorqueReading:
    tau_h_nm: float
    ok: bool
    age_s: float | None


class CanTorqueSensor:
    """Receives the sensor's frames (can_frame.py) without blocking: every read drains what the
    bus has buffered, checks length, id, checksum, fault marker and rolling counter, and keeps the
    last accepted torque. No accepted frame within stale_after_s -> ok False."""

    #: most frames handled per read (a flood cannot stall the control loop)
    MAX_FRAMES_PER_READ = 2000

    def __init__(self, params: CanSensorParams, bus: Any | None = None) -> None:
        self.p = params
        self._own_bus = bus is None
        if bus is None:
            import can

            mask = 0x1FFFFFFF if params.extended_id else 0x7FF
            bus = can.Bus(
                interface=params.interface,
                channel=params.channel,
                can_filters=[
                    {
                        "can_id": params.arbitration_id,
                        "can_mask": mask,
                        "extended": params.extended_id,
                    }
                ],
            )
        self.bus = bus
        self.counter = CounterCheck(params.max_counter_skip)
        self.tau_nm = 0.0
        self.last_t: float | None = None
        self.stats = {
            "accepted": 0,
            "length": 0,
            "id": 0,
            "checksum": 0,
            "sensor_fault": 0,
            "counter": 0,
            "bus_error": 0,
        }
        self.closed = False

    def _handle(self, msg: Any, t_s: float) -> None:
        p = self.p
        if (
            msg.arbitration_id != p.arbitration_id
            or bool(msg.is_extended_id) != p.extended_id
            or getattr(msg, "is_error_frame", False)
            or getattr(msg, "is_remote_frame", False)
        ):
            self.stats["id"] += 1
            return
        try:
            frame = decode_torque_frame(bytes(msg.data), p.arbitration_id, p.torque_lsb_nm)
        except FrameError as e:
            self.stats[e.reason] += 1
            return
        if not self.counter.accept(frame.counter):
            self.stats["counter"] += 1
            return
        self.stats["accepted"] += 1
        self.tau_nm = p.sign * frame.tau_nm - p.zero_offset_nm
        self.last_t = t_s

    def poll(self, t_s: float) -> None:
        if self.closed:
            return
        for _ in range(self.MAX_FRAMES_PER_READ):
            try:
                msg = self.bus.recv(timeout=0.0)
            except Exception:  # python-can raises CanError subclasses and OSError
                self.stats["bus_error"] += 1
                return
            if msg is None:
                return
            self._handle(msg, t_s)

    def read(self, t_s: float) -> TorqueReading:
        self.poll(t_s)
        age = None if self.last_t is None else max(0.0, t_s - self.last_t)
        ok = age is not None and age <= self.p.stale_after_s
        return TorqueReading(tau_h_nm=float(self.tau_nm) if ok else 0.0, ok=ok, age_s=age)

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self._own_bus:
            self.bus.shutdown()


# -- G29 + CAN torque sensor ----------------------------------------------------------------------


class HardwareBackend(WheelBackend):
    """The reference testbed's wheel: G29 (angle, paddles, pedal, force feedback) with the shaft
    torque sensor on CAN (tau_h)."""

    name = "g29+can"

    def __init__(self, g29: G29Backend, sensor: CanTorqueSensor) -> None:
        self.g29 = g29
        self.sensor = sensor

    def read(self, t_s: float) -> WheelReading:
        r = self.g29.read(t_s)
        s = self.sensor.read(t_s)
        return replace(r, tau_h_nm=s.tau_h_nm, tau_h_ok=s.ok)

    def apply(self, tau_ff_nm: float, t_s: float) -> None:
        self.g29.apply(tau_ff_nm, t_s)

    def close(self) -> None:
        try:
            self.g29.close()  # motor first
        finally:
            self.sensor.close()


BackendKind = Literal["sim", "g29", "hardware"]


class SharedDevice(WheelBackend):
    """A hardware backend kept open for the whole life of the wheel-gateway process while cores
    come and go (one between trials, one per attempt). ``close()`` zeroes the motor and keeps the
    device; ``release()`` closes it (at process exit, and the kernel drops the force-feedback
    effects with the file descriptor anyway). The device is read on its own monotonic clock, so
    the jump of trial time from one core to the next never reaches its rate estimates."""

    def __init__(self, inner: WheelBackend) -> None:
        self.inner = inner
        self.name = inner.name
        self._t0 = time.monotonic()

    def _t(self) -> float:
        return time.monotonic() - self._t0

    def read(self, t_s: float) -> WheelReading:
        return self.inner.read(self._t())

    def apply(self, tau_ff_nm: float, t_s: float) -> None:
        self.inner.apply(tau_ff_nm, self._t())

    def close(self) -> None:
        self.inner.apply(0.0, self._t())

    def release(self) -> None:
        self.inner.close()


def make_backend(kind: BackendKind, params: WheelGatewayParams, seed: int = 0) -> WheelBackend:
    """Backend by name (for the service's command line): sim, g29 (no torque sensor: force
    feedback stays disengaged), hardware (G29 + CAN torque sensor)."""
    if kind == "sim":
        return SimulatedWheelBackend(params, seed)
    if kind == "g29":
        return G29Backend(params.g29)
    if kind == "hardware":
        g29 = G29Backend(params.g29)
        try:
            sensor = CanTorqueSensor(params.can)
        except Exception:
            g29.close()
            raise
        return HardwareBackend(g29, sensor)
    raise ValueError(f"unknown wheel backend {kind!r}; choose sim, g29 or hardware")
