"""Shaft torque sensor on CAN: frame codec, counter and checksum rules, and the receiver over
python-can's `virtual` interface (one process; a test-side sender thread emits the frames)."""

from __future__ import annotations

import threading
import uuid

import can
import pytest

from masc.runtime.config import load_params
from services.wheel_gateway.backends import CanTorqueSensor
from services.wheel_gateway.can_frame import (
    FRAME_DLC,
    CounterCheck,
    FrameError,
    checksum,
    decode_torque_frame,
    encode_torque_frame,
)
from services.wheel_gateway.params import CanSensorParams, WheelGatewayParams

CAN: CanSensorParams = load_params("wheel_gateway", WheelGatewayParams).can
ID, LSB = CAN.arbitration_id, CAN.torque_lsb_nm


# -- frame codec ---------------------------------------------------------------------------------


@pytest.mark.parametrize("tau", [0.0, 0.001, -0.001, 1.234, -1.7, 12.5, -32.767, 32.767])
@pytest.mark.parametrize("counter", [0, 1, 127, 255])
def test_round_trip(tau, counter):
    data = encode_torque_frame(tau, counter, ID, LSB)
    assert len(data) == FRAME_DLC
    f = decode_torque_frame(data, ID, LSB)
    assert f.tau_nm == pytest.approx(tau, abs=LSB / 2) and f.counter == counter


def test_layout_is_little_endian_int16_counter_checksum():
    data = encode_torque_frame(1.0, 5, ID, LSB)  # 1000 mNm = 0x03e8
    assert data[:3] == bytes([0xE8, 0x03, 0x05])
    s = sum(ID.to_bytes(4, "little")) + 0xE8 + 0x03 + 0x05
    assert data[3] == 0xFF - (s & 0xFF) == checksum(ID, data[:3])
    neg = encode_torque_frame(-1.0, 0, ID, LSB)  # -1000 = 0xfc18
    assert neg[:2] == bytes([0x18, 0xFC])


def test_documented_example_frame():
    # docs/wheel_gateway.md: 1.000 Nm, counter 5, id 0x2A0 -> E8 03 05 6D
    assert encode_torque_frame(1.0, 5, 0x2A0, 0.001) == bytes([0xE8, 0x03, 0x05, 0x6D])


def test_encode_saturates_and_marks_faults():
    assert decode_torque_frame(encode_torque_frame(100.0, 0, ID, LSB), ID, LSB).tau_nm == 32.767
    assert decode_torque_frame(encode_torque_frame(-100.0, 0, ID, LSB), ID, LSB).tau_nm == -32.767
    for data in (
        encode_torque_frame(0.0, 0, ID, LSB, fault=True),
        encode_torque_frame(float("nan"), 0, ID, LSB),
    ):
        with pytest.raises(FrameError) as e:
            decode_torque_frame(data, ID, LSB)
        assert e.value.reason == "sensor_fault"


@pytest.mark.parametrize("byte", [0, 1, 2, 3])
@pytest.mark.parametrize("bit", [0, 3, 7])
def test_any_single_bit_flip_is_rejected(byte, bit):
    data = bytearray(encode_torque_frame(0.75, 9, ID, LSB))
    data[byte] ^= 1 << bit
    with pytest.raises(FrameError) as e:
        decode_torque_frame(bytes(data), ID, LSB)
    assert e.value.reason == "checksum"


def test_checksum_binds_the_arbitration_id():
    data = encode_torque_frame(0.75, 9, ID + 1, LSB)
    with pytest.raises(FrameError, match="checksum"):
        decode_torque_frame(data, ID, LSB)


@pytest.mark.parametrize("n", [0, 3, 5, 8])
def test_wrong_length_is_rejected(n):
    with pytest.raises(FrameError) as e:
        decode_torque_frame(bytes(n), ID, LSB)
    assert e.value.reason == "length"


def test_counter_rule():
    c = CounterCheck(max_skip=3)
    assert c.accept(254) and c.accept(255) and c.accept(0)  # wraps
    assert not c.accept(0)  # repeat: stuck sender
    assert c.accept(1)  # resynchronised on the repeat
    assert c.accept(4) and c.lost == 2  # two frames lost: tolerated, counted
    assert not c.accept(9)  # jump of 5 > max_skip + 1
    assert c.accept(10)  # resynchronised
    assert not c.accept(9)  # going back is a jump of 255


# -- receiver over the virtual bus -----------------------------------------------------------------


def channel() -> str:
    return f"masc-wheel-test-{uuid.uuid4().hex}"


def send_all(ch: str, frames: list[can.Message]) -> None:
    """Emit the frames from a sender thread with its own bus, as the sensor node would."""

    def run() -> None:
        bus = can.Bus(interface="virtual", channel=ch)
        try:
            for m in frames:
                bus.send(m)
        finally:
            bus.shutdown()

    th = threading.Thread(target=run)
    th.start()
    th.join(timeout=10.0)
    assert not th.is_alive()


def frame(tau, counter, arb=ID, data=None, extended=CAN.extended_id):
    payload = encode_torque_frame(tau, counter, arb, LSB) if data is None else data
    return can.Message(arbitration_id=arb, data=payload, is_extended_id=extended)


def virtual_params(ch: str) -> CanSensorParams:
    return CAN.model_copy(update={"interface": "virtual", "channel": ch})


def test_sensor_receives_over_the_virtual_bus():
    ch = channel()
    sensor = CanTorqueSensor(virtual_params(ch))  # opens its own bus with the id filter
    try:
        torques = [0.01 * k - 1.0 for k in range(200)]
        send_all(ch, [frame(tau, k % 256) for k, tau in enumerate(torques)])
        r = sensor.read(1.0)
        assert r.ok and r.age_s == 0.0
        assert r.tau_h_nm == pytest.approx(torques[-1], abs=LSB)
        assert sensor.stats["accepted"] == len(torques)
        assert isinstance(r.tau_h_nm, float)
    finally:
        sensor.close()
    sensor.close()  # idempotent


def test_bad_frames_are_rejected_and_counted_over_the_bus():
    ch = channel()
    rx = can.Bus(interface="virtual", channel=ch)
    sensor = CanTorqueSensor(virtual_params(ch), bus=rx)
    try:
        good = frame(0.5, 10)
        bad_ck = bytearray(encode_torque_frame(3.0, 11, ID, LSB))
        bad_ck[3] ^= 0xFF
        frames = [
            good,
            frame(3.0, 11, data=bytes(bad_ck)),  # checksum
            frame(3.0, 10),  # repeated counter (stuck sender)
            frame(3.0, 200),  # counter jump
            frame(3.0, 12, arb=ID + 1),  # another node's id
            frame(3.0, 12, data=encode_torque_frame(3.0, 12, ID, LSB) + b"\x00"),  # length
            frame(0.0, 12, data=encode_torque_frame(0.0, 12, ID, LSB, fault=True)),  # fault
        ]
        send_all(ch, frames)
        r = sensor.read(2.0)
        assert r.ok and r.tau_h_nm == pytest.approx(0.5)
        st = sensor.stats
        assert st["accepted"] == 1 and st["checksum"] == 1 and st["counter"] == 2
        assert st["id"] == 1 and st["length"] == 1 and st["sensor_fault"] == 1
        # after the counter jump to 200 the counter re-synchronised: 201 is accepted
        send_all(ch, [frame(-0.25, 201)])
        assert sensor.read(2.01).tau_h_nm == pytest.approx(-0.25)
    finally:
        sensor.close()
        rx.shutdown()


def test_staleness_sign_and_tare():
    ch = channel()
    p = virtual_params(ch).model_copy(update={"sign": -1, "zero_offset_nm": 0.1})
    sensor = CanTorqueSensor(p)
    try:
        assert not sensor.read(0.0).ok and sensor.read(0.0).age_s is None
        send_all(ch, [frame(1.0, 0)])
        r = sensor.read(1.0)
        assert r.ok and r.tau_h_nm == pytest.approx(-1.1)
        assert sensor.read(1.0 + CAN.stale_after_s - 0.001).ok
        r = sensor.read(1.0 + CAN.stale_after_s + 0.001)
        assert (
            not r.ok and r.tau_h_nm == 0.0 and r.age_s == pytest.approx(CAN.stale_after_s + 0.001)
        )
    finally:
        sensor.close()


class FailingBus:
    def recv(self, timeout=None):
        raise can.CanOperationError("bus off")

    def shutdown(self):
        pass


def test_bus_errors_are_counted_not_raised():
    sensor = CanTorqueSensor(CAN, bus=FailingBus())
    r = sensor.read(0.5)
    assert not r.ok and sensor.stats["bus_error"] == 1
    sensor.close()
    sensor.read(0.6)  # closed: no further polling
    assert sensor.stats["bus_error"] == 1


def test_params_reject_an_11_bit_id_above_0x7ff():
    with pytest.raises(ValueError, match="0x7FF"):
        CanSensorParams.model_validate(CAN.model_dump() | {"arbitration_id": 0x800})
