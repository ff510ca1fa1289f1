"""The input tracker: alive, rate_ok, valid, as data."""

from masc.runtime.core import Inputs, InputTracker
from schemas import HumanTorque, unstamped


def _msg(valid=True):
    return HumanTorque(header=unstamped(valid=valid), tau_h_nm=0.0, hands_on=True)


def test_never_received_is_dead():
    tr = InputTracker("driver/torque")
    assert not tr.alive(0.0) and not tr.ok(0.0) and tr.age(0.0) is None


def test_deadline_and_rate():
    tr = InputTracker("driver/torque")  # 100 Hz, deadline 50 ms
    for k in range(200):
        tr.update(k * 0.01, _msg())
    t = 1.99
    assert tr.alive(t) and tr.rate_ok(t) and tr.ok(t)
    assert tr.alive(1.99 + 0.049) and not tr.alive(1.99 + 0.051)


def test_rate_below_nominal_flagged():
    tr = InputTracker("vehicle/state", stale_after_s=1.0)  # 100 Hz nominal
    for k in range(100):
        tr.update(k * 0.02, _msg())  # 50 Hz
    assert tr.alive(1.99) and not tr.rate_ok(1.99)


def test_invalid_header():
    tr = InputTracker("driver/torque")
    tr.update(0.0, _msg(valid=False))
    assert tr.alive(0.0) and not tr.ok(0.0)


def test_inputs_fresh_and_drain():
    inp = Inputs(["driver/torque"])
    inp.deliver("driver/torque", _msg(), 0.0)
    inp.deliver("driver/torque", _msg(), 0.01)
    assert inp.fresh("driver/torque", 0.02) is not None
    assert inp.fresh("driver/torque", 1.0) is None
    assert inp.latest("driver/torque") is not None
    assert len(inp.drain("driver/torque")) == 2 and inp.drain("driver/torque") == []
