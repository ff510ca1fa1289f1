"""The time base's offset estimator (pure): NTP's offset and round trip of an exchange, the
minimum round-trip filter against queueing delays, drift from successive bursts, convergence;
and the host clock's conversions."""

from __future__ import annotations

import random

import pytest

from masc.runtime.timebase import Estimate, Exchange, HostClock, OffsetEstimator

S = 1_000_000_000


def exchange(t_local: int, offset: int, up: int, down: int, proc: int = 20_000) -> Exchange:
    """One exchange sent at local time t_local; reference = local + offset; `up`/`down` the
    one-way delays, `proc` the reference's time between receipt and reply."""
    t2 = t_local + up + offset
    t3 = t2 + proc
    return Exchange(t_local, t2, t3, t3 - offset + down)


def test_symmetric_exchange_is_exact():
    ex = exchange(5 * S, -3 * 3600 * S, 400_000, 400_000)
    assert ex.offset_ns == -3 * 3600 * S
    assert ex.rtt_ns == 800_000


def test_asymmetry_error_is_within_half_the_round_trip():
    ex = exchange(5 * S, 1234, 100_000, 900_000)
    assert abs(ex.offset_ns - 1234) <= ex.rtt_ns / 2
    assert ex.offset_ns - 1234 == pytest.approx(-400_000)


def test_minimum_round_trip_filter_rejects_queueing_delays():
    rng = random.Random(3)
    est = OffsetEstimator(window=15, burst=8)
    offset = 7 * 3600 * S + 123_456
    t = 100 * S
    for _ in range(5):
        est.start_burst()
        for _ in range(8):
            # queueing adds 2 ms on average (up to 30 ms), one way or the other
            up = 200_000 + int(rng.expovariate(1 / 2e6))
            down = 200_000 + int(rng.expovariate(1 / 2e6))
            est.add(exchange(t, offset, min(up, 30_000_000), min(down, 30_000_000)))
            t += 10_000_000
        t += 2 * S
    e = est.estimate()
    assert e is not None and est.converged
    naive = sum(x.offset_ns for b in est.bursts for x in b) / est.exchanges
    assert abs(e.offset_ns - offset) <= e.rtt_ns / 2
    assert abs(e.offset_ns - offset) < 0.5e6, "within 0.5 ms"
    assert abs(e.offset_ns - offset) < abs(naive - offset) or abs(naive - offset) < 0.5e6


def test_drift_is_measured_and_extrapolated():
    est = OffsetEstimator(window=15, burst=4)
    drift_ppm = 40.0
    t = 0
    for _k in range(10):
        est.start_burst()
        for _ in range(4):
            offset = 5 * S + int(drift_ppm * 1e-6 * t)
            est.add(exchange(t, offset, 300_000, 300_000))
            t += 10_000_000
        t += 2 * S
    e = est.estimate()
    assert e is not None
    assert e.drift_ppm == pytest.approx(drift_ppm, rel=0.02)
    later = t + 10 * S
    assert e.offset_at(later) == pytest.approx(5 * S + drift_ppm * 1e-6 * later, abs=20_000)


def test_no_drift_from_a_short_span_and_impossible_exchanges_ignored():
    est = OffsetEstimator(burst=4)
    assert est.estimate() is None and not est.converged
    est.start_burst()
    est.add(Exchange(10, 5, 4, 9))  # t4 < t1: a reply to another request
    assert est.exchanges == 0
    for k in range(2):
        est.add(exchange(k * 10_000_000, 99, 1000, 1000))
    assert est.converged and est.drift_ppm() == 0.0


def test_host_clock_conversions():
    ref = HostClock(None, host="sim", reference=True)
    assert ref.known and ref.offset_ns() == 0 and ref.to_local_ns(123) == 123
    eye = HostClock(None, host="eye", reference=False)
    assert not eye.known and eye.offset_ns() == 0
    eye._est = Estimate(-3600 * S, 0, 500_000, 0.0, 8)
    assert eye.known
    assert eye.to_local_ns(10 * S) == 10 * S + 3600 * S
    assert eye.now_ref_ns() - eye.offset_ns() > 0
