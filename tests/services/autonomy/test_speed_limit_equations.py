"""Eq. 4.2 / 4.3 at the published check values, every mode, and the fallback."""

import math

import pytest

from services.autonomy.speed_limit import MODES, SpeedLimiter, load_speed_limit_params


@pytest.fixture
def sl() -> SpeedLimiter:
    return SpeedLimiter("adaptive")


def test_f1_f2_check_values(sl):
    assert sl.f1(50) == pytest.approx(22.5)
    assert sl.f1(100) == pytest.approx(15.0)
    assert sl.f1(0) == pytest.approx(15.0)
    assert sl.f2(50) == pytest.approx(12.5)
    assert sl.f2(100) == pytest.approx(10.0)
    assert sl.f2(0) == pytest.approx(10.0)


def test_du_check_values(sl):
    for w in (0, 25, 50, 80, 100):
        assert sl.du(w, 0.0) == pytest.approx(0.0, abs=1e-12)
    assert sl.du(50, 1.0) == pytest.approx(2.0)
    assert sl.du(100, 1.0) == pytest.approx(0.4)
    assert sl.du(0, 1.0) == pytest.approx(0.4)
    # gamma_hat is clipped to [0, 1]
    assert sl.du(50, 3.0) == pytest.approx(2.0)


def test_torque_threshold_g(sl):
    assert sl.g(50) == pytest.approx(0.15)
    assert sl.g(100) == pytest.approx(0.5)
    assert sl.g(0) == pytest.approx(0.5)
    # below the threshold the limit is f1, just above it falls
    assert sl.u_bar(50, 0.149) == pytest.approx(22.5)
    assert sl.u_bar(50, 0.25) < 22.5
    assert sl.u_bar(100, 0.49) == pytest.approx(15.0)
    assert sl.u_bar(100, 0.6) < 15.0
    # continuous at the threshold, f2 at tau_max, the sign of the torque does not matter
    assert sl.u_bar(50, 0.15) == pytest.approx(22.5)
    assert sl.u_bar(50, 2.0) == pytest.approx(12.5)
    assert sl.u_bar(50, -1.0) == pytest.approx(sl.u_bar(50, 1.0))


def test_tau_above_tau_max_clamped_at_f2(sl):
    for tau in (2.0, 2.5, 5.0, 100.0):
        assert sl.u_bar(50, tau) == pytest.approx(12.5)
        assert sl.u_bar(100, tau) == pytest.approx(10.0)


def test_u_bar_midpoint_value(sl):
    # Eq. 4.2 second branch, w = 50, tau = 1.0: (22.5-12.5) (2-1)^2/(2-0.15)^2 + 12.5
    assert sl.u_bar(50, 1.0) == pytest.approx(10.0 / 1.85**2 + 12.5)


def test_f2_floor(sl):
    # maximum torque and maximum steering rate: u_bar - du = 12.5 - 2 < f2 -> floor 12.5
    assert sl.adaptive(50, 2.0, 1.0) == pytest.approx(12.5)
    assert sl.adaptive(100, 3.0, 1.0) == pytest.approx(10.0)
    # no torque, full steering rate: 22.5 - 2
    assert sl.adaptive(50, 0.0, 1.0) == pytest.approx(20.5)
    assert sl.adaptive(100, 0.0, 1.0) == pytest.approx(14.6)


def test_limit_never_below_floor_or_above_f1(sl):
    for w in range(0, 101, 5):
        for tau in (0.0, 0.1, 0.3, 0.7, 1.2, 1.9, 2.5):
            for gh in (0.0, 0.3, 0.7, 1.0):
                u, fb = sl.limit(float(w), tau, gh)
                assert not fb
                assert sl.f2(w) - 1e-9 <= u <= sl.f1(w) + 1e-9


def test_fixed_modes():
    p = load_speed_limit_params()
    assert SpeedLimiter("low", p).limit(None, 1.0, 1.0) == (12.5, False)
    assert SpeedLimiter("high", p).limit(50.0, 0.0, 0.0) == (22.5, False)
    assert SpeedLimiter("constant", p).limit(None, 0.0, 0.0) == (15.0, False)


def test_torque_adaptive_equals_adaptive_at_w50():
    ad, ta = SpeedLimiter("adaptive"), SpeedLimiter("torque-adaptive")
    for tau in (0.0, 0.1, 0.2, 0.5, 1.0, 1.5, 2.0, 3.0):
        for gh in (0.0, 0.5, 1.0):
            assert ta.limit(None, tau, gh)[0] == pytest.approx(ad.limit(50.0, tau, gh)[0])
            # the workload input is ignored
            assert ta.limit(95.0, tau, gh) == ta.limit(None, tau, gh)


def test_unknown_workload_falls_back():
    sl = SpeedLimiter("adaptive")
    assert sl.limit(None, 0.0, 0.0) == (12.5, True)
    assert sl.limit(math.nan, 0.0, 0.0) == (12.5, True)
    assert sl.limit(50.0, math.inf, 0.0) == (12.5, True)
    assert sl.limit(50.0, 0.0, math.nan) == (12.5, True)
    # fallback value is configurable
    p = load_speed_limit_params({"fallback_mps": 10.0})
    assert SpeedLimiter("adaptive", p).limit(None, 0.0, 0.0) == (10.0, True)


def test_every_mode_constructs_and_unknown_rejected():
    for m in MODES:
        u, _ = SpeedLimiter(m).limit(50.0, 0.0, 0.0)
        assert 10.0 <= u <= 22.5
    with pytest.raises(ValueError):
        SpeedLimiter("fast")
