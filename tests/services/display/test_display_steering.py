"""Keyboard and gamepad steering torque (services/display/steering.py): ramp, release, the
stale-input cut-off, the gamepad's dead zone and signs (left positive)."""

from __future__ import annotations

import itertools

import pytest

from services.display.params import load
from services.display.steering import SteeringInput

P = load().steering
DT = 0.01


def run(s: SteeringInput, t0: float, t1: float) -> list[float]:
    out, t = [], t0
    while t < t1 - 1e-9:
        t += DT
        out.append(s.step(t).torque_nm)
    return out


def test_key_torque_ramps_up_holds_and_ramps_down():
    s = SteeringInput(P)
    s.update(0.0, left=True, right=False, axis=None)
    taus = []
    t = 0.0
    for _ in range(60):  # held 0.6 s, the page repeating its state
        t += DT
        if round(t / P.heartbeat_s, 6) % 1 == 0:
            s.update(t, True, False, None)
        taus.append(s.step(t).torque_nm)
    ramp = P.key_torque_nm / P.ramp_nm_per_s
    assert all(b >= a - 1e-12 for a, b in itertools.pairwise(taus))
    assert max(taus) == pytest.approx(P.key_torque_nm)
    reached = next(i for i, v in enumerate(taus) if v >= P.key_torque_nm - 1e-9)
    assert reached * DT == pytest.approx(ramp, abs=2 * DT)
    s.update(t, False, False, None)  # released
    down = run(s, t, t + ramp + 2 * DT)
    assert down[-1] == 0.0 and all(v >= 0 for v in down)


def test_right_is_negative_and_both_keys_cancel():
    s = SteeringInput(P)
    s.update(0.0, False, True, None)
    right = run(s, 0.0, 0.05)[-1]
    assert right < 0
    s.update(0.05, True, True, None)
    assert right < run(s, 0.05, 0.08)[-1] <= 0.0  # back toward 0
    s2 = SteeringInput(P)
    s2.update(0.0, True, True, None)
    assert run(s2, 0.0, 0.05) == [0.0] * 5


def test_stale_input_is_zero_torque_at_once():
    s = SteeringInput(P)
    t = 0.0
    while t < 0.5:  # held for 0.5 s
        s.update(t, True, False, None)
        s.step(t)
        t += P.heartbeat_s
    last_input = t - P.heartbeat_s
    assert s.step(last_input + 0.01).torque_nm == pytest.approx(P.key_torque_nm)
    out = s.step(last_input + P.input_stale_s + 1e-6)
    assert out.torque_nm == 0.0 and not out.hands_on and out.source == "idle"
    # within 100 ms of the last input: the cut-off, then at most one 10 ms publishing period
    assert P.input_stale_s + 0.01 < 0.1


def test_release_is_hands_off_at_once():
    s = SteeringInput(P)
    s.update(0.0, True, False, None)
    run(s, 0.0, 0.3)
    s.release()
    assert s.step(0.31).torque_nm == 0.0


@pytest.mark.parametrize(
    ("axis", "expected"),
    [
        (0.0, 0.0),
        (P.gamepad_deadzone * 0.9, 0.0),
        (-P.gamepad_deadzone * 0.9, 0.0),
        (1.0, -P.gamepad_torque_nm),
        (-1.0, P.gamepad_torque_nm),
        (0.5, -P.gamepad_torque_nm * (0.5 - P.gamepad_deadzone) / (1 - P.gamepad_deadzone)),
    ],
)
def test_gamepad_axis_maps_linearly_past_the_dead_zone(axis, expected):
    s = SteeringInput(P)
    s.update(0.0, False, False, axis)
    out = s.step(0.01)
    assert out.torque_nm == pytest.approx(expected) and out.source == "gamepad" and out.hands_on


def test_keys_win_over_the_gamepad():
    s = SteeringInput(P)
    s.update(0.0, True, False, 1.0)
    s.step(0.0)
    out = s.step(0.01)
    assert out.source == "keyboard" and out.torque_nm > 0
