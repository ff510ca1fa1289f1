"""Torque envelope and watchdog (services/wheel_gateway/envelope.py), in the manner of opendbc's
safety tests: sweep every limit over +-1.5x, check the engagement state machine, and check the
limits as properties over random command sequences."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from masc.runtime.config import load_params
from schemas import TOPICS
from services.wheel_gateway.envelope import Mode, Reason, TorqueEnvelope, rate_bounds
from services.wheel_gateway.params import EnvelopeParams, WheelGatewayParams

P: EnvelopeParams = load_params("wheel_gateway", WheelGatewayParams).envelope
DT = 0.01
EPS = 1e-9


class Run:
    """Steps an envelope at DT with a fresh command each step unless told otherwise; records the
    trace (t, out, engaged) for the limit checks."""

    def __init__(self, p: EnvelopeParams = P) -> None:
        self.env = TorqueEnvelope(p)
        self.p = p
        self.t = 0.0
        self.t_cmd: float | None = None
        self.trace: list[tuple[float, float, bool]] = []

    def step(self, cmd, engage=True, tau_h=0.0, fresh=True):
        if fresh:
            self.t_cmd = self.t
        age = None if self.t_cmd is None else self.t - self.t_cmd
        s = self.env.step(self.t, cmd, engage, age, tau_h)
        self.trace.append((self.t, s.tau_ff_nm, s.engaged))
        self.t = round(self.t + DT, 9)
        return s

    def engage(self):
        self.step(0.0, engage=False)
        s = self.step(0.0, engage=True)
        assert s.engaged
        return s

    def hold(self, cmd, n, **kw):
        s = None
        for _ in range(n):
            s = self.step(cmd, **kw)
        return s


def check_limits(p: EnvelopeParams, trace) -> None:
    """Every limit of the envelope on a recorded trace."""
    for _t, out, _ in trace:
        assert isinstance(out, float) and math.isfinite(out)
        assert abs(out) <= p.tau_ff_max_nm + EPS
    for (t0, a, _), (t1, b, eng1) in itertools.pairwise(trace):
        dt = t1 - t0
        up, down = p.rate_up_nm_per_s * dt + EPS, p.rate_down_nm_per_s * dt + EPS
        if a * b < 0.0:  # sign change: toward zero, then the new side from zero
            assert abs(a) + abs(b) <= down
            assert abs(b) <= up
        elif abs(b) > abs(a):
            assert abs(b) - abs(a) <= up
        else:
            assert abs(a) - abs(b) <= down
        if not eng1:  # not engaged: never growing, and exactly 0 once at 0
            assert abs(b) <= abs(a) + EPS
            if a == 0.0:
                assert b == 0.0
    for i, (ti, vi, _) in enumerate(trace):
        for tj, vj, _ in trace[i + 1 :]:
            if tj - ti > p.window_s:
                break
            assert abs(vj - vi) <= p.window_max_change_nm + EPS


# -- configuration ---------------------------------------------------------------------------------


def test_deadline_is_the_topic_tables():
    assert TOPICS["wheel/command"].deadline_s == P.command_deadline_s


def test_limits_are_those_documented():
    # G29 peak ~2.5 Nm; the allowance well above the spec's tau_h_max = 1.7 Nm (Eq. 3.1) and
    # tau_max = 2 Nm (Eq. 4.3).
    assert P.tau_ff_max_nm == pytest.approx(2.5)
    assert P.driver_allowance_nm >= 1.5 * 2.0
    assert P.window_s == pytest.approx(0.25)
    assert P.window_max_change_nm >= P.tau_ff_max_nm


def test_params_reject_a_window_that_could_block_the_release():
    bad = P.model_dump() | {"window_max_change_nm": P.tau_ff_max_nm * 0.5}
    with pytest.raises(ValueError, match="window_max_change_nm"):
        EnvelopeParams.model_validate(bad)


# -- engagement --------------------------------------------------------------------------------


def test_not_engaged_by_default_even_if_command_says_engage():
    r = Run()
    for _ in range(100):
        s = r.step(2.0, engage=True)
        assert not s.engaged
        assert s.tau_ff_nm == 0.0
        assert s.reason is Reason.NOT_ENGAGED
    assert r.env.mode is Mode.DISENGAGED


def test_new_envelope_is_not_engaged_after_restart():
    r = Run()
    r.engage()
    r.hold(1.0, 50)
    assert r.trace[-1][1] == pytest.approx(1.0)
    r2 = Run()  # a restart: the same command stream, a new envelope
    s = r2.hold(1.0, 50, engage=True)
    assert not s.engaged and s.tau_ff_nm == 0.0


def test_reset_returns_to_creation_state():
    r = Run()
    r.engage()
    r.hold(1.0, 30)
    r.env.reset()
    s = r.hold(1.0, 10)
    assert not s.engaged and s.tau_ff_nm == 0.0


def test_engage_needs_a_fresh_rising_edge():
    r = Run()
    s = r.step(1.0, engage=True)
    assert not s.engaged
    r.step(1.0, engage=False)
    s = r.step(1.0, engage=True)
    assert s.engaged and s.reason is Reason.OK


def test_engage_false_releases_at_down_rate_then_exactly_zero():
    r = Run()
    r.engage()
    r.hold(2.0, 40)
    s = r.step(2.0, engage=False)
    assert not s.engaged and s.reason is Reason.RELEASED
    assert s.tau_ff_nm == pytest.approx(2.0 - P.rate_down_nm_per_s * DT)
    s = r.hold(2.0, 20, engage=False)
    assert s.tau_ff_nm == 0.0 and s.mode is Mode.DISENGAGED
    # engage=False was seen: the next True engages again
    assert r.step(2.0, engage=True).engaged
    check_limits(P, r.trace)


def test_rising_edge_during_a_release_re_engages_from_the_current_output():
    r = Run()
    r.engage()
    r.hold(2.0, 40)
    r.step(2.0, engage=False)
    s = r.step(2.0, engage=True)
    assert s.engaged and 0.0 < s.tau_ff_nm < 2.0
    check_limits(P, r.trace)


# -- sweeps over +-1.5x the maximum ------------------------------------------------------------

SWEEP = np.linspace(-1.5 * P.tau_ff_max_nm, 1.5 * P.tau_ff_max_nm, 61)


@pytest.mark.parametrize("cmd", SWEEP)
def test_sweep_engaged_output_clamped(cmd):
    r = Run()
    r.engage()
    s = r.hold(float(cmd), 80)
    expected = min(max(float(cmd), -P.tau_ff_max_nm), P.tau_ff_max_nm)
    assert s.tau_ff_nm == pytest.approx(expected, abs=1e-12)
    assert abs(s.tau_ff_nm) <= P.tau_ff_max_nm
    check_limits(P, r.trace)


@pytest.mark.parametrize("cmd", SWEEP)
@pytest.mark.parametrize("engage", [True, False])
def test_sweep_not_engaged_output_exactly_zero(cmd, engage):
    r = Run()  # never armed: engage True is not a rising edge, engage False releases
    for _ in range(30):
        s = r.step(float(cmd), engage=engage)
        assert s.tau_ff_nm == 0.0 and not s.engaged


# -- rate and window limits --------------------------------------------------------------------


def test_rate_up_then_down_exact_steps():
    r = Run()
    r.engage()
    outs = [r.step(P.tau_ff_max_nm).tau_ff_nm for _ in range(40)]
    steps_up = np.diff([0.0, *outs])
    n_up = round(P.tau_ff_max_nm / (P.rate_up_nm_per_s * DT))
    assert np.allclose(steps_up[:n_up], P.rate_up_nm_per_s * DT)
    assert outs[-1] == pytest.approx(P.tau_ff_max_nm)
    outs = [r.step(0.0).tau_ff_nm for _ in range(20)]
    steps_down = -np.diff([P.tau_ff_max_nm, *outs])
    n_down = round(P.tau_ff_max_nm / (P.rate_down_nm_per_s * DT))
    assert np.allclose(steps_down[:n_down], P.rate_down_nm_per_s * DT)
    assert outs[-1] == 0.0
    check_limits(P, r.trace)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_reversal_goes_through_zero_at_down_then_up_rate(sign):
    r = Run()
    r.engage()
    r.hold(sign * 2.0, 40)
    r.hold(-sign * 2.0, 60)
    check_limits(P, r.trace)
    assert r.trace[-1][1] == pytest.approx(-sign * 2.0)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_crossing_zero_within_one_step(sign):
    """From a small value, one step toward the other side: at most down_step in total and at most
    up_step on the new side."""
    r = Run()
    r.engage()
    r.hold(sign * 0.1, 5)
    s = r.step(-sign * 2.0)
    assert s.tau_ff_nm == pytest.approx(-sign * P.rate_up_nm_per_s * DT)
    r.hold(sign * 0.2, 20)
    s = r.step(-sign * 2.0)  # the down step ends past zero, within the up step
    assert s.tau_ff_nm == pytest.approx(-sign * (P.rate_down_nm_per_s * DT - 0.2))
    check_limits(P, r.trace)


def test_window_limit_binds_where_rates_alone_would_allow_more():
    loose = EnvelopeParams.model_validate(P.model_dump() | {"window_max_change_nm": 100.0})
    tight, free = Run(P), Run(loose)
    for r in (tight, free):
        r.engage()
        r.hold(-0.5, 30)
        r.hold(P.tau_ff_max_nm, 26)
    # Rates alone go from -0.5 through 0 to ~2.3 within 250 ms: more than the window allows.
    t_start = tight.trace[-27][0]
    free_vals = [v for t, v, _ in free.trace if t_start <= t <= t_start + P.window_s + EPS]
    tight_vals = [v for t, v, _ in tight.trace if t_start <= t <= t_start + P.window_s + EPS]
    assert max(free_vals) - min(free_vals) > P.window_max_change_nm
    assert max(tight_vals) - min(tight_vals) <= P.window_max_change_nm + EPS
    check_limits(P, tight.trace)
    tight.hold(P.tau_ff_max_nm, 30)
    assert tight.trace[-1][1] == pytest.approx(P.tau_ff_max_nm)


def test_rate_bounds_cover_both_signs():
    assert rate_bounds(1.0, 0.1, 0.25) == (0.75, 1.1)
    assert rate_bounds(0.1, 0.1, 0.25) == (-0.1, 0.2)
    lo, hi = rate_bounds(-0.2, 0.1, 0.25)
    assert lo == pytest.approx(-0.3) and hi == pytest.approx(0.05)
    assert rate_bounds(0.0, 0.1, 0.25) == (-0.1, 0.1)


def test_time_standing_still_or_going_back_holds_the_output():
    r = Run()
    r.engage()
    r.hold(2.0, 5)
    t_last, before, _ = r.trace[-1]
    s = r.env.step(t_last, 0.0, True, 0.0, 0.0)  # same instant as the last step
    assert s.tau_ff_nm == before
    s = r.env.step(t_last - 0.5, 0.0, True, 0.0, 0.0)  # earlier
    assert s.tau_ff_nm == before


def test_non_finite_time_holds_and_is_not_recorded():
    r = Run()
    r.engage()
    r.hold(2.0, 5)
    before = r.trace[-1][1]
    s = r.env.step(float("nan"), 0.0, True, 0.0, 0.0)
    assert s.tau_ff_nm == before
    assert all(math.isfinite(t) for t, _ in r.env.history)


def test_degenerate_bounds_hold_the_previous_output():
    # White-box: a history entry inconsistent with the current output (possible only through
    # rounding) makes the window band miss the rate band; the envelope then holds its output.
    r = Run()
    r.engage()
    r.hold(1.0, 30)
    r.env.history.append((r.t - DT / 2, 1.0 + 2 * P.window_max_change_nm))
    s = r.env.step(r.t, 0.0, True, 0.0, 0.0)
    assert s.tau_ff_nm == pytest.approx(1.0)


# -- driver torque allowance -------------------------------------------------------------------


def test_driver_torque_within_allowance_does_not_touch_the_output():
    r = Run()
    r.engage()
    s = r.hold(2.0, 40, tau_h=0.9 * P.driver_allowance_nm)
    assert s.tau_ff_nm == pytest.approx(2.0) and s.reason is Reason.OK


@pytest.mark.parametrize("tau_h_sign", [1.0, -1.0])
def test_driver_torque_above_allowance_winds_down_at_down_rate(tau_h_sign):
    r = Run()
    r.engage()
    r.hold(2.0, 40)
    over = tau_h_sign * 1.2 * P.driver_allowance_nm
    s = r.step(2.0, tau_h=over)
    assert s.reason is Reason.DRIVER_OVERRIDE and s.engaged
    assert s.tau_ff_nm == pytest.approx(2.0 - P.rate_down_nm_per_s * DT)
    s = r.hold(2.0, 10, tau_h=over)
    assert s.tau_ff_nm == 0.0 and s.engaged
    # the driver lets go: back at the up rate, no re-engagement needed
    s = r.step(2.0, tau_h=0.0)
    assert s.tau_ff_nm == pytest.approx(P.rate_up_nm_per_s * DT)
    check_limits(P, r.trace)


# -- watchdog and faults -----------------------------------------------------------------------


def test_watchdog_ramps_to_zero_within_deadline_plus_ramp_and_disengages():
    r = Run()
    r.engage()
    r.hold(P.tau_ff_max_nm, 40)
    t_last = r.t_cmd
    tripped_at = zero_at = None
    for _ in range(100):
        s = r.step(P.tau_ff_max_nm, fresh=False)
        if s.watchdog_tripped and tripped_at is None:
            tripped_at = r.trace[-1][0]
            assert not s.engaged and s.reason is Reason.WATCHDOG
        if s.tau_ff_nm == 0.0 and zero_at is None:
            zero_at = r.trace[-1][0]
    assert tripped_at is not None and zero_at is not None
    assert tripped_at - t_last <= P.command_deadline_s + DT + EPS
    ramp = P.tau_ff_max_nm / P.rate_down_nm_per_s
    assert zero_at - t_last <= P.command_deadline_s + ramp + DT + EPS
    check_limits(P, r.trace)
    # commands come back already engage=True: no engagement until False then True
    s = r.hold(1.0, 20, engage=True)
    assert not s.engaged and s.tau_ff_nm == 0.0 and not s.watchdog_tripped
    r.step(1.0, engage=False)
    assert r.step(1.0, engage=True).engaged


def test_no_command_ever_is_a_tripped_watchdog():
    env = TorqueEnvelope(P)
    s = env.step(0.0, None, False, None, 0.0)
    assert s.watchdog_tripped and s.tau_ff_nm == 0.0


def test_command_just_inside_deadline_is_not_a_trip():
    env = TorqueEnvelope(P)
    s = env.step(0.0, 0.0, False, P.command_deadline_s, 0.0)
    assert not s.watchdog_tripped


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_command_is_a_fault(bad):
    r = Run()
    r.engage()
    r.hold(2.0, 40)
    s = r.step(bad)
    assert s.reason is Reason.NONFINITE_COMMAND and not s.engaged
    assert math.isfinite(s.tau_ff_nm) and s.tau_ff_nm < 2.0
    r.hold(bad, 20)
    assert r.trace[-1][1] == 0.0
    s = r.hold(1.0, 10, engage=True)  # good again, but needs a fresh rising edge
    assert not s.engaged and s.tau_ff_nm == 0.0
    check_limits(P, r.trace)


@pytest.mark.parametrize("bad", [None, float("nan"), float("inf")])
def test_unknown_driver_torque_is_a_fault(bad):
    r = Run()
    r.engage()
    r.hold(2.0, 40)
    s = r.step(2.0, tau_h=bad)
    assert s.reason is Reason.DRIVER_TORQUE_UNKNOWN and not s.engaged
    s = r.hold(2.0, 20, tau_h=0.0)
    assert s.tau_ff_nm == 0.0 and not s.engaged
    check_limits(P, r.trace)


@pytest.mark.parametrize("age", [float("nan"), float("inf")])
def test_non_finite_age_is_a_watchdog_trip(age):
    env = TorqueEnvelope(P)
    s = env.step(0.0, 1.0, True, age, 0.0)
    assert s.watchdog_tripped


# -- properties over random sequences ----------------------------------------------------------

floats_any = st.one_of(
    st.floats(-10.0, 10.0),
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 0.0]),
)
event = st.tuples(
    st.sampled_from([0.001, 0.005, 0.01, 0.01, 0.01, 0.02, 0.05]),  # dt
    floats_any,  # command torque
    st.booleans(),  # engage
    st.one_of(st.none(), st.floats(0.0, 0.2), st.just(float("nan"))),  # command age
    st.one_of(st.none(), floats_any),  # driver torque
)


@settings(max_examples=300, deadline=None)
@given(st.lists(event, min_size=1, max_size=120))
def test_property_limits_always_hold(events):
    env = TorqueEnvelope(P)
    t = 0.0
    trace = []
    for dt, cmd, engage, age, tau_h in events:
        t += dt
        s = env.step(t, cmd, engage, age, tau_h)
        trace.append((t, s.tau_ff_nm, s.engaged))
        if not s.engaged and s.mode is Mode.DISENGAGED:
            assert s.tau_ff_nm == 0.0
        if s.engaged:
            assert age is not None and age <= P.command_deadline_s
    check_limits(P, trace)


healthy = st.tuples(
    st.sampled_from([0.005, 0.01, 0.01, 0.01, 0.02]),
    st.one_of(st.floats(-4.0, 4.0), st.sampled_from([float("nan"), 0.0, 2.5, -2.5])),
    st.sampled_from([True] * 6 + [False]),
    st.sampled_from([0.0] * 8 + [0.06, None]),
    st.sampled_from([0.0] * 6 + [4.0, -4.0, None]),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(healthy, min_size=1, max_size=150))
def test_property_limits_hold_on_mostly_healthy_streams(events):
    """Streams that mostly engage and follow the command, with occasional faults: the limits are
    exercised while engaged (sign changes, saturation, window) and not only at zero."""
    env = TorqueEnvelope(P)
    t = 0.0
    trace = []
    for dt, cmd, engage, age, tau_h in events:
        t += dt
        s = env.step(t, cmd, engage, age, tau_h)
        trace.append((t, s.tau_ff_nm, s.engaged))
    check_limits(P, trace)


@settings(max_examples=200, deadline=None)
@given(st.lists(event, min_size=1, max_size=80), st.lists(st.floats(-5.0, 5.0), max_size=40))
def test_property_no_engagement_without_false_after_a_fault(prefix, tail):
    """After any history followed by a watchdog trip, commands that only ever say engage=True
    never move the motor."""
    env = TorqueEnvelope(P)
    t = 0.0
    for dt, cmd, engage, age, tau_h in prefix:
        t += dt
        env.step(t, cmd, engage, age, tau_h)
    t += 1.0
    env.step(t, 0.0, True, 1.0, 0.0)  # stale command: trip
    for _ in range(round(P.tau_ff_max_nm / (P.rate_down_nm_per_s * DT)) + 1):
        t += DT
        env.step(t, 0.0, True, 1.0, 0.0)
    for cmd in tail:
        t += DT
        s = env.step(t, cmd, True, 0.0, 0.0)
        assert not s.engaged and s.tau_ff_nm == 0.0


# -- stalls: the per-frame bound and the lapse of the device's output ----------------------------


def check_frame_bound(p: EnvelopeParams, trace) -> None:
    """The magnitude grows by at most one frame's step, whatever the time since the last frame;
    after a gap longer than the lapse it starts again from 0 (what the device then applies)."""
    step = p.rate_up_nm_per_s * p.frame_dt_max_s + EPS
    for (t0, a, _), (t1, b, _) in itertools.pairwise(trace):
        prev = 0.0 if t1 - t0 > p.output_lapse_s else a
        assert abs(b) <= abs(prev) + step, (t0, t1, a, b)


stall = st.tuples(
    st.sampled_from([0.01] * 8 + [0.03, 0.08, 0.15, 0.3, 0.6, 1.0]),  # dt: frames and stalls
    st.one_of(st.floats(-4.0, 4.0), st.sampled_from([2.5, -2.5])),
    st.sampled_from([True] * 8 + [False]),
    st.sampled_from([0.0] * 8 + [0.06]),
    st.sampled_from([0.0] * 8 + [4.0]),
)


@settings(max_examples=300, deadline=None)
@given(st.lists(stall, min_size=1, max_size=150))
def test_property_steps_up_to_one_second_and_stalls(events):
    env = TorqueEnvelope(P)
    t = 0.0
    trace = []
    for dt, cmd, engage, age, tau_h in events:
        t += dt
        s = env.step(t, cmd, engage, age, tau_h)
        trace.append((t, s.tau_ff_nm, s.engaged))
    check_limits(P, trace)
    check_frame_bound(P, trace)


@pytest.mark.parametrize("stall_s", [0.05, 0.3, 1.0])
def test_after_a_stall_the_output_moves_one_frame_step_at_most(stall_s):
    h = Run()
    h.engage()
    h.hold(2.5, 60)  # at the limit
    assert h.trace[-1][1] == pytest.approx(P.tau_ff_max_nm)
    out0 = h.trace[-1][1]
    h.t = round(h.t + stall_s, 9)
    s = h.step(-2.5)  # a frame after the stall asks for the other extreme
    step = P.rate_up_nm_per_s * P.frame_dt_max_s
    if stall_s > P.output_lapse_s:
        # the device's effect ended during the stall: from 0, one frame's step at most
        assert abs(s.tau_ff_nm) <= step + EPS
    else:
        assert s.tau_ff_nm >= out0 - P.rate_down_nm_per_s * P.frame_dt_max_s - EPS
    # and then it moves on at the rate limits only
    prev = s.tau_ff_nm
    for _ in range(5):
        s = h.step(-2.5)
        assert abs(abs(s.tau_ff_nm) - abs(prev)) <= P.rate_down_nm_per_s * DT + EPS
        prev = s.tau_ff_nm


def test_the_g29_effect_covers_the_watchdog_budget():
    from masc.runtime.config import load_params
    from services.wheel_gateway.params import WheelGatewayParams

    wp = load_params("wheel_gateway", WheelGatewayParams)
    assert wp.g29.effect_length_ms / 1000.0 >= wp.envelope.command_deadline_s
    assert wp.g29.effect_length_ms / 1000.0 == pytest.approx(wp.envelope.output_lapse_s)
