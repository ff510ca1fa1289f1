"""The resume press of a person at the wheel (world/station.py)."""

from __future__ import annotations

from world.station import ResumePress


def test_presses_after_the_wheel_stopped_assisting_and_again_later():
    r = ResumePress(after_s=1.5, hold_s=0.2, repeat_s=3.0)
    held = [(k * 0.01, r.step(k * 0.01, engaged=k < 100)) for k in range(1000)]
    presses = [t for (t, h), (_, h0) in zip(held[1:], held, strict=False) if h and not h0]
    assert [round(p, 2) for p in presses] == [2.5, 5.5, 8.5]
    assert not any(h for t, h in held if t < 2.5)


def test_never_presses_before_the_wheel_ever_assisted():
    r = ResumePress()
    assert not any(r.step(k * 0.01, engaged=False) for k in range(1000))
