"""Logitech G29 backend: mapping and scaling functions, effect building, and the backend's event and
force-feedback handling against an in-memory event device (no wheel and no /dev/uinput here)."""

from __future__ import annotations

import math
import os
import uuid
from typing import ClassVar

import can
import pytest

from masc.runtime.config import load_params
from services.wheel_gateway.backends import CanTorqueSensor, HardwareBackend, make_backend
from services.wheel_gateway.can_frame import encode_torque_frame
from services.wheel_gateway.g29 import (
    FF_LEVEL_MAX,
    WheelDeviceNotFoundError,
    axis_to_device_angle_rad,
    ff_gain_value,
    open_device,
    pedal_fraction,
    select_device,
    to_operating_window,
    torque_to_ff_level,
)
from services.wheel_gateway.params import G29Params, WheelGatewayParams

PARAMS = load_params("wheel_gateway", WheelGatewayParams)
G: G29Params = PARAMS.g29


# -- pure mapping ----------------------------------------------------------------------------------


def test_default_ids_are_the_g29s():
    assert (G.vendor_id, G.product_id) == (0x046D, 0xC24F)
    assert G.device_range_deg == 900.0 and G.operating_half_range_deg == 90.0


@pytest.mark.parametrize(
    "raw,deg",
    [
        (0, -450.0),
        (65535, 450.0),
        (32767.5, 0.0),
        (32767.5 + 6553.5, 90.0),
        (-10, -450.0),
        (70000, 450.0),
    ],
)
def test_axis_maps_linearly_onto_the_device_range(raw, deg):
    a = axis_to_device_angle_rad(raw, 0, 65535, 900.0, sign=1)
    assert math.degrees(a) == pytest.approx(deg)
    assert axis_to_device_angle_rad(raw, 0, 65535, 900.0, sign=-1) == pytest.approx(-a)


def test_axis_degenerate_inputs_map_to_centre():
    assert axis_to_device_angle_rad(5, 10, 10, 900.0) == 0.0
    assert axis_to_device_angle_rad(float("nan"), 0, 65535, 900.0) == 0.0


def test_operating_window_saturates_at_90_deg():
    lim = math.radians(90.0)
    assert to_operating_window(math.radians(45.0), 90.0) == pytest.approx(math.radians(45.0))
    assert to_operating_window(math.radians(300.0), 90.0) == pytest.approx(lim)
    assert to_operating_window(-math.radians(300.0), 90.0) == pytest.approx(-lim)
    assert to_operating_window(float("nan"), 90.0) == 0.0


def test_pedal_fraction():
    assert pedal_fraction(255, 0, 255, inverted=True) == 0.0  # G29: 255 released
    assert pedal_fraction(0, 0, 255, inverted=True) == 1.0
    assert pedal_fraction(51, 0, 255, inverted=False) == pytest.approx(0.2)
    assert pedal_fraction(300, 0, 255, inverted=False) == 1.0
    assert pedal_fraction(3, 5, 5, inverted=False) == 0.0
    assert pedal_fraction(float("inf"), 0, 255, inverted=False) == 0.0


def test_torque_to_level():
    assert torque_to_ff_level(2.5, 2.5) == FF_LEVEL_MAX
    assert torque_to_ff_level(-2.5, 2.5) == -FF_LEVEL_MAX
    assert torque_to_ff_level(1.25, 2.5) == round(FF_LEVEL_MAX / 2)
    assert torque_to_ff_level(1.25, 2.5, sign=-1) == -round(FF_LEVEL_MAX / 2)
    assert torque_to_ff_level(10.0, 2.5) == FF_LEVEL_MAX  # saturates, never wraps
    assert torque_to_ff_level(-10.0, 2.5) == -FF_LEVEL_MAX
    for bad in (float("nan"), float("inf")):
        assert torque_to_ff_level(bad, 2.5) == 0
    assert torque_to_ff_level(1.0, 0.0) == 0
    assert isinstance(torque_to_ff_level(0.3, 2.5), int)


def test_gain_value():
    assert ff_gain_value(1.0) == 0xFFFF and ff_gain_value(0.0) == 0
    assert ff_gain_value(2.0) == 0xFFFF and ff_gain_value(0.5) == 0x8000


def test_select_device_by_vendor_product():
    cands = [("/dev/input/event3", 0x046D, 0xC52B), ("/dev/input/event7", 0x046D, 0xC24F)]
    assert select_device(cands, 0x046D, 0xC24F) == "/dev/input/event7"
    assert select_device(cands, 0x046D, 0xC260) is None


def test_params_reject_a_window_wider_than_the_device():
    with pytest.raises(ValueError, match="operating_half_range_deg"):
        G29Params.model_validate(G.model_dump() | {"device_range_deg": 90.0})


# -- evdev-dependent parts -------------------------------------------------------------------------

evdev = pytest.importorskip("evdev")
from evdev import AbsInfo, InputEvent, ecodes  # noqa: E402

from services.wheel_gateway.backends import G29Backend  # noqa: E402
from services.wheel_gateway.g29 import build_constant_effect, resolve_code  # noqa: E402


def test_constant_effect_structure():
    e = build_constant_effect(-1234, G.effect_length_ms)
    assert e.type == ecodes.FF_CONSTANT and e.id == -1 and e.direction == 0x4000
    assert e.ff_replay.length == G.effect_length_ms and e.ff_replay.delay == 0
    assert e.u.ff_constant_effect.level == -1234
    assert len(memoryview(e).tobytes()) > 0  # what upload_effect sends to the kernel
    e = build_constant_effect(10**6, 10**6, effect_id=3)
    assert e.u.ff_constant_effect.level == FF_LEVEL_MAX and e.ff_replay.length == 0xFFFF
    assert e.id == 3


def test_effect_length_is_finite_and_a_few_control_periods():
    assert 20 <= G.effect_length_ms <= 100


def test_resolve_codes():
    assert resolve_code("ABS_X") == ecodes.ABS_X
    assert resolve_code(G.paddle_right_button) == ecodes.BTN_TOP2 == 292
    assert resolve_code(G.paddle_left_button) == ecodes.BTN_PINKIE == 293
    with pytest.raises(ValueError, match="unknown evdev code"):
        resolve_code("BTN_NOPE")


def test_missing_device_raises_a_clear_error(tmp_path):
    with pytest.raises(WheelDeviceNotFoundError, match="does not exist"):
        open_device(str(tmp_path / "event99"), 0x046D, 0xC24F)
    with pytest.raises(WheelDeviceNotFoundError, match="does not exist"):
        G29Backend(G.model_copy(update={"device_path": str(tmp_path / "event99")}))


@pytest.mark.skipif(os.geteuid() == 0, reason="root may open any file")
def test_unwritable_device_raises_a_clear_error(tmp_path):
    f = tmp_path / "event5"
    f.write_bytes(b"")
    f.chmod(0o400)
    with pytest.raises(WheelDeviceNotFoundError, match="no read-write access"):
        open_device(str(f), 0x046D, 0xC24F)


def test_search_without_a_wheel_raises_a_clear_error(monkeypatch):
    monkeypatch.setattr(evdev, "list_devices", lambda *a, **k: [])
    with pytest.raises(WheelDeviceNotFoundError, match="046d:c24f"):
        G29Backend(G)
    with pytest.raises(WheelDeviceNotFoundError):
        make_backend("g29", PARAMS)


class FakeG29:
    """In-memory stand-in for evdev.InputDevice with the G29's capabilities."""

    def __init__(self, ff=True, steer=32767, pedal=255, keys=()):
        self.path = "/dev/input/fake"
        self.events: list = []
        self.writes: list[tuple[int, int, int]] = []
        self.uploads: list[tuple[int, int, int]] = []  # (id, level, length)
        self.erased: list[int] = []
        self.closed = False
        self.fail_read = False
        self.ff = ff
        self.abs = {
            ecodes.ABS_X: AbsInfo(steer, 0, 65535, 0, 0, 0),
            ecodes.ABS_Z: AbsInfo(pedal, 0, 255, 0, 0, 0),
        }
        self.keys = list(keys)

    def capabilities(self):
        ff = [ecodes.FF_CONSTANT, ecodes.FF_GAIN, ecodes.FF_AUTOCENTER] if self.ff else []
        return {ecodes.EV_ABS: list(self.abs), ecodes.EV_FF: ff}

    def absinfo(self, code):
        return self.abs[code]

    def active_keys(self):
        return self.keys

    def read_one(self):
        if self.fail_read:
            raise OSError(19, "No such device")
        return self.events.pop(0) if self.events else None

    def write(self, etype, code, value):
        self.writes.append((etype, code, value))

    def upload_effect(self, effect):
        eid = 0 if effect.id == -1 else effect.id
        self.uploads.append((eid, effect.u.ff_constant_effect.level, effect.ff_replay.length))
        return eid

    def erase_effect(self, eid):
        self.erased.append(eid)

    def close(self):
        self.closed = True

    def push(self, etype, code, value):
        self.events.append(InputEvent(0, 0, etype, code, value))


def test_open_turns_autocenter_off_sets_gain_and_uploads_a_finite_effect():
    dev = FakeG29(keys=[ecodes.BTN_TOP2])
    b = G29Backend(G, device=dev)
    assert (ecodes.EV_FF, ecodes.FF_AUTOCENTER, 0) in dev.writes
    assert (ecodes.EV_FF, ecodes.FF_GAIN, ff_gain_value(G.ff_gain)) in dev.writes
    assert dev.uploads == [(0, 0, G.effect_length_ms)]
    assert (ecodes.EV_FF, 0, 1) in dev.writes  # played
    r = b.read(0.0)
    assert r.paddle_right and not r.paddle_left and r.pedal == 0.0
    assert abs(r.angle_rad) < 2e-4 and not r.tau_h_ok and r.ok  # within one count of centre
    b.close()


def test_events_drive_angle_pedal_and_paddles():
    dev = FakeG29()
    b = G29Backend(G, device=dev)
    b.read(0.0)
    # turn right by 45 deg (+6553.5/2 counts), press the throttle fully, press the left paddle
    dev.push(ecodes.EV_ABS, ecodes.ABS_X, round(32767.5 + 3276.75))
    dev.push(ecodes.EV_ABS, ecodes.ABS_Z, 0)
    dev.push(ecodes.EV_KEY, ecodes.BTN_PINKIE, 1)
    dev.push(ecodes.EV_ABS, ecodes.ABS_Y, 17)  # clutch: ignored
    r = b.read(0.01)
    assert math.degrees(r.angle_rad) == pytest.approx(G.angle_sign * 45.0, abs=0.01)
    assert r.pedal == 1.0 and r.paddle_left and not r.paddle_right
    assert r.rate_radps * G.angle_sign > 0.0  # filtered finite difference follows the motion
    dev.push(ecodes.EV_KEY, ecodes.BTN_PINKIE, 0)
    dev.push(ecodes.EV_ABS, ecodes.ABS_X, 65535)  # full lock: +450 deg on the device
    r = b.read(0.02)
    assert not r.paddle_left
    assert abs(math.degrees(r.angle_rad)) == pytest.approx(G.operating_half_range_deg)
    for k in range(3, 200):  # still: the rate decays
        r = b.read(0.01 * k)
    assert abs(r.rate_radps) < 1e-3
    b.close()


def test_apply_refreshes_the_effect_every_cycle_with_scaled_level():
    dev = FakeG29()
    b = G29Backend(G, device=dev)
    dev.uploads.clear()
    b.apply(1.25, 0.0)
    b.apply(-2.5, 0.01)
    b.apply(float("nan"), 0.02)
    lv = round(FF_LEVEL_MAX / 2) * G.ff_sign
    assert dev.uploads == [
        (0, lv, G.effect_length_ms),
        (0, -G.ff_sign * FF_LEVEL_MAX, G.effect_length_ms),
        (0, 0, G.effect_length_ms),
    ]
    assert dev.writes.count((ecodes.EV_FF, 0, 1)) == 4  # open + each refresh replays it
    b.close()


def test_close_zeroes_stops_erases_and_closes_once():
    dev = FakeG29()
    b = G29Backend(G, device=dev)
    b.apply(2.0, 0.0)
    b.close()
    assert dev.uploads[-1][1] == 0
    assert dev.writes[-1] == (ecodes.EV_FF, 0, 0)  # stop
    assert dev.erased == [0] and dev.closed
    n = len(dev.uploads)
    b.apply(2.0, 0.01)  # after close: nothing reaches the device
    b.close()
    assert len(dev.uploads) == n and dev.erased == [0]


def test_device_without_constant_force_is_refused_and_released():
    dev = FakeG29(ff=False)
    with pytest.raises(RuntimeError, match="FF_CONSTANT"):
        G29Backend(G, device=dev)
    assert dev.closed


def test_unplugged_device_reports_not_ok():
    dev = FakeG29()
    b = G29Backend(G, device=dev)
    dev.fail_read = True
    assert not b.read(0.01).ok

    def gone(*a):
        raise OSError(19, "No such device")

    dev.upload_effect = gone
    b.apply(1.0, 0.02)
    assert not b.ok
    b.close()  # does not raise with the device gone
    assert dev.closed


def test_hardware_backend_takes_tau_h_from_the_can_sensor():
    ch = f"masc-wheel-hw-{uuid.uuid4().hex}"
    p = PARAMS.can.model_copy(update={"interface": "virtual", "channel": ch})
    dev = FakeG29()
    hw = HardwareBackend(G29Backend(G, device=dev), CanTorqueSensor(p))
    tx = can.Bus(interface="virtual", channel=ch)
    try:
        assert hw.name == "g29+can"
        r = hw.read(0.0)
        assert not r.tau_h_ok and r.tau_h_nm == 0.0  # no frame yet
        tx.send(
            can.Message(
                arbitration_id=p.arbitration_id,
                is_extended_id=p.extended_id,
                data=encode_torque_frame(0.42, 0, p.arbitration_id, p.torque_lsb_nm),
            )
        )
        r = hw.read(0.01)
        assert r.tau_h_ok and r.tau_h_nm == pytest.approx(0.42)
        hw.apply(1.0, 0.01)
        assert dev.uploads[-1][1] != 0
    finally:
        hw.close()
        tx.shutdown()
    assert dev.uploads[-1][1] == 0 and dev.erased == [0] and dev.closed


def test_make_backend_names():
    assert make_backend("sim", PARAMS).name == "sim"
    with pytest.raises(ValueError, match="unknown wheel backend"):
        make_backend("joystick", PARAMS)  # type: ignore[arg-type]


class FakeInputDevice(FakeG29):
    """evdev.InputDevice stand-in for the search: opened by path, with a vendor/product id."""

    ids: ClassVar[dict[str, tuple[int, int]]] = {}

    def __init__(self, path, *a, **k):
        if path not in self.ids:
            raise PermissionError(13, "Permission denied")
        super().__init__()
        self.path = path
        vendor, product = self.ids[path]
        self.info = evdev.device.DeviceInfo(3, vendor, product, 0x111)


def test_search_finds_the_g29_among_other_devices(monkeypatch, tmp_path):
    paths = [str(tmp_path / f"event{i}") for i in range(3)]
    for p in paths:
        (tmp_path / p).write_bytes(b"")
    FakeInputDevice.ids = {paths[0]: (0x046D, 0xC52B), paths[2]: (0x046D, 0xC24F)}
    monkeypatch.setattr(evdev, "list_devices", lambda *a, **k: paths)
    monkeypatch.setattr(evdev, "InputDevice", FakeInputDevice)
    dev = open_device(None, 0x046D, 0xC24F)
    assert dev.path == paths[2]
    b = G29Backend(G)  # the search path of the backend itself
    assert b.dev.path == paths[2]
    b.close()
    # explicit path
    dev = open_device(paths[2], 0x046D, 0xC24F)
    assert dev.path == paths[2]
    # none matching: the error counts what was seen, including the unreadable one
    FakeInputDevice.ids = {paths[0]: (0x046D, 0xC52B)}
    with pytest.raises(WheelDeviceNotFoundError, match=r"among 1 readable .*\(2 unreadable\)"):
        open_device(None, 0x046D, 0xC24F)


def test_hardware_factory_opens_both_and_releases_the_wheel_if_can_fails(monkeypatch, tmp_path):
    path = str(tmp_path / "event0")
    (tmp_path / "event0").write_bytes(b"")
    FakeInputDevice.ids = {path: (0x046D, 0xC24F)}
    monkeypatch.setattr(evdev, "list_devices", lambda *a, **k: [path])
    monkeypatch.setattr(evdev, "InputDevice", FakeInputDevice)
    ch = f"masc-wheel-hw-{uuid.uuid4().hex}"
    ok = PARAMS.model_copy(
        update={"can": PARAMS.can.model_copy(update={"interface": "virtual", "channel": ch})}
    )
    hw = make_backend("hardware", ok)
    assert isinstance(hw, HardwareBackend)
    hw.close()
    g29_only = make_backend("g29", ok)
    assert g29_only.name == "g29"
    g29_only.close()
    bad = PARAMS.model_copy(
        update={"can": PARAMS.can.model_copy(update={"interface": "no-such-interface"})}
    )
    opened: list[FakeInputDevice] = []
    monkeypatch.setattr(
        evdev, "InputDevice", lambda p, *a, **k: opened.append(FakeInputDevice(p)) or opened[-1]
    )
    with pytest.raises(Exception, match="no-such-interface"):
        make_backend("hardware", bad)
    assert opened and opened[-1].closed and opened[-1].erased == [0]


def test_right_paddle_events():
    dev = FakeG29()
    b = G29Backend(G, device=dev)
    dev.push(ecodes.EV_KEY, ecodes.BTN_TOP2, 1)
    dev.push(ecodes.EV_KEY, ecodes.BTN_TRIGGER, 1)  # another button: ignored
    r = b.read(0.0)
    assert r.paddle_right and not r.paddle_left
    dev.push(ecodes.EV_KEY, ecodes.BTN_TOP2, 0)
    assert not b.read(0.01).paddle_right
    b.close()
