"""The lab's time base: the sim host's monotonic clock is the reference; every other host
estimates its offset to it continuously, over the bus, as NTP and LSL do.

* `OffsetEstimator` (pure): exchanges (t1, t2, t3, t4) in, offset out. Every `period_s` the
  follower sends a burst of exchanges; the estimate is the exchange of least round trip over the
  last `window` bursts (the minimum round-trip filter: queueing only ever adds delay, so the
  fastest exchange is the least asymmetric; its error is at most rtt / 2), extrapolated with the
  drift, the least-squares slope of each burst's best offset over local time.
* `HostClock`: a process's view of its host's estimate (`system/clock`); on the reference host,
  or where no launcher says which host this is (a single machine, tests), the offset is 0.
* `main`: the `clock` process of every host (process table): on the sim host it answers the
  requests and announces itself; elsewhere it runs the exchanges and publishes the estimate on
  `system/clock` and `system/status` (offset, round trip, drift), both logged.

Offsets are reference minus local: reference time = local monotonic time + offset.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from masc.runtime.bus import Bus, BusArgs, add_bus_args, open_session
from schemas import ClockReply, ClockRequest, ClockStatus, ServiceStatus, unstamped

PERIOD_S = 2.0  # a burst every 2 s
BURST = 8  # exchanges per burst
BURST_GAP_S = 0.01  # between the exchanges of a burst
WINDOW = 15  # bursts the minimum round-trip filter looks over (30 s)
DRIFT_MIN_SPAN_S = 5.0  # no drift before the bursts span this long
REFERENCE_IDENTITY = "timebase"
FOLLOWER_PREFIX = "timesync_"


@dataclass(frozen=True)
class Exchange:
    t1: int  # follower sends (local clock)
    t2: int  # reference receives (reference clock)
    t3: int  # reference replies (reference clock)
    t4: int  # follower receives (local clock)

    @property
    def offset_ns(self) -> float:
        return ((self.t2 - self.t1) + (self.t3 - self.t4)) / 2.0

    @property
    def rtt_ns(self) -> int:
        return (self.t4 - self.t1) - (self.t3 - self.t2)


@dataclass(frozen=True)
class Estimate:
    offset_ns: float  # at `at_local_ns`
    at_local_ns: int
    rtt_ns: int  # of the exchange it comes from: |error| <= rtt / 2
    drift_ppm: float
    exchanges: int

    def offset_at(self, local_ns: int) -> float:
        return self.offset_ns + self.drift_ppm * 1e-6 * (local_ns - self.at_local_ns)


class OffsetEstimator:
    """Minimum round-trip filter over the last `window` bursts, with drift."""

    def __init__(self, window: int = WINDOW, burst: int = BURST) -> None:
        self.window = window
        self.burst_size = burst
        self.bursts: deque[list[Exchange]] = deque(maxlen=window)
        self.exchanges = 0
        self.full_bursts = 0

    def start_burst(self) -> None:
        if self.bursts and not self.bursts[-1]:
            return
        if self.bursts and len(self.bursts[-1]) >= self.burst_size // 2:
            self.full_bursts += 1
        self.bursts.append([])

    def add(self, ex: Exchange) -> None:
        if ex.rtt_ns < 0 or ex.t4 < ex.t1 or ex.t3 < ex.t2:
            return  # not a possible exchange (a reply to another request)
        if not self.bursts:
            self.bursts.append([])
        self.bursts[-1].append(ex)
        self.exchanges += 1

    @property
    def converged(self) -> bool:
        """A burst with at least half its exchanges answered is in."""
        return self.full_bursts > 0 or (
            bool(self.bursts) and len(self.bursts[-1]) >= self.burst_size // 2
        )

    def drift_ppm(self) -> float:
        best = [min(b, key=lambda e: e.rtt_ns) for b in self.bursts if b]
        if best:
            # bursts whose fastest exchange was queued too are left out (their offsets would
            # make a drift of their asymmetry)
            floor = min(e.rtt_ns for e in best)
            best = [e for e in best if e.rtt_ns <= 2 * floor + 100_000]
        if len(best) < 3 or (best[-1].t4 - best[0].t4) < DRIFT_MIN_SPAN_S * 1e9:
            return 0.0
        x0 = best[0].t4
        xs = [(e.t4 - x0) / 1e9 for e in best]
        ys = [e.offset_ns for e in best]
        mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
        sxx = sum((x - mx) ** 2 for x in xs)
        if sxx <= 0:
            return 0.0
        slope_ns_per_s = sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx
        return max(-1e4, min(1e4, slope_ns_per_s / 1e3))  # 1 ppm = 1000 ns/s

    def estimate(self) -> Estimate | None:
        all_ex = [e for b in self.bursts for e in b]
        if not all_ex:
            return None
        best = min(all_ex, key=lambda e: e.rtt_ns)
        return Estimate(best.offset_ns, best.t4, best.rtt_ns, self.drift_ppm(), self.exchanges)


def host_name(raw: str | None = None) -> str:
    """This host's profile name as a bus-safe word (MASC_HOST, set by the launcher)."""
    raw = os.environ.get("MASC_HOST", "local") if raw is None else raw
    return (re.sub(r"[^a-z0-9_]", "_", raw.lower()) or "local")[:32]


def is_reference(roles: str | None = None) -> bool:
    """The host of the sim role is the time base; so is a process no launcher placed."""
    roles = os.environ.get("MASC_ROLES") if roles is None else roles
    return roles is None or "sim" in roles.split(",")


class HostClock:
    """The time base as seen from this process: `offset_ns()` (reference minus local, with
    drift), `known` once this host's estimate has converged (always on the reference host)."""

    def __init__(self, bus: Bus | None, host: str | None = None, reference: bool | None = None):
        self.host = host_name(host)
        self.reference = is_reference() if reference is None else reference
        self.last: ClockStatus | None = None
        self._est: Estimate | None = None
        self._inbox = None
        if not self.reference and bus is not None:
            self._inbox = bus.inbox(("system/clock",), maxlen=64, any_trial=True)

    def update(self) -> None:
        if self._inbox is None:
            return
        for r in self._inbox.poll():
            m = r.msg
            if isinstance(m, ClockStatus) and m.host == self.host and m.converged:
                self.last = m
                self._est = Estimate(
                    float(m.offset_ns), m.at_local_ns, m.rtt_ns, m.drift_ppm, m.exchanges
                )

    @property
    def known(self) -> bool:
        self.update()
        return self.reference or self._est is not None

    def offset_ns(self, local_ns: int | None = None) -> int:
        if self.reference:
            return 0
        self.update()
        if self._est is None:
            return 0
        return round(self._est.offset_at(time.monotonic_ns() if local_ns is None else local_ns))

    def now_ref_ns(self) -> int:
        t = time.monotonic_ns()
        return t + self.offset_ns(t)

    def to_local_ns(self, t_ref_ns: int) -> int:
        return t_ref_ns - self.offset_ns()

    def close(self) -> None:
        if self._inbox is not None:
            self._inbox.undeclare()
            self._inbox = None


def _status(host: str, est: Estimate | None, reference: bool) -> ServiceStatus:
    return ServiceStatus(
        header=unstamped(), service=REFERENCE_IDENTITY if reference else FOLLOWER_PREFIX + host,
        process="clock", state="running", period_s=PERIOD_S, loops=0, lag_p50_ms=0.0,
        lag_p99_ms=0.0, lag_max_ms=0.0, overruns=0, rejected={}, seq_gaps={}, inputs={},
        clock_offset_ms=0.0 if reference else (est.offset_ns / 1e6 if est else None),
        clock_rtt_ms=0.0 if reference else (est.rtt_ns / 1e6 if est else None),
        clock_drift_ppm=0.0 if reference else (est.drift_ppm if est else None),
    )  # fmt: skip


def serve_reference(bus: Bus, host: str, stop: threading.Event) -> None:
    """Answer every request at once (t2: when the sample reached this process, taken in the
    subscriber's callback; t3: just before the reply goes out); announce this host as the
    reference every period."""
    inbox = bus.inbox(("system/clock_request",), any_trial=True)
    next_status = 0.0
    try:
        while not stop.is_set():
            for r in inbox.poll():
                m = r.msg
                if isinstance(m, ClockRequest):
                    reply = ClockReply(header=unstamped(), host=m.host, exchange=m.exchange,
                                       t1_ns=m.t1_ns, t2_ns=r.t_recv_mono_ns,
                                       t3_ns=time.monotonic_ns())  # fmt: skip
                    bus.publish("system/clock_reply", reply, 0.0)
            now = time.monotonic()
            if now >= next_status:
                next_status = now + PERIOD_S
                bus.publish("system/clock", ClockStatus(
                    header=unstamped(), host=host, reference=True, offset_ns=0,
                    at_local_ns=time.monotonic_ns(), rtt_ns=0, drift_ppm=0.0, exchanges=0,
                    converged=True), 0.0)  # fmt: skip
                bus.publish("system/status", _status(host, None, True), 0.0)
            inbox.arrived.wait(0.1)
    finally:
        inbox.undeclare()


def run_follower(
    bus: Bus,
    host: str,
    stop: threading.Event,
    period_s: float = PERIOD_S,
    burst: int = BURST,
    on_estimate: Callable[[Estimate], None] | None = None,
) -> OffsetEstimator:
    """Bursts of exchanges every `period_s`; the estimate on `system/clock` after each burst
    (and on `system/status`). Returns the estimator when `stop` is set."""
    inbox = bus.inbox(("system/clock_reply",), any_trial=True)
    est = OffsetEstimator(burst=burst)
    sent: dict[int, int] = {}
    n = 0
    next_burst = 0.0
    try:
        while not stop.is_set():
            now = time.monotonic()
            if now >= next_burst:
                next_burst = now + period_s
                est.start_burst()
                sent.clear()
                for _ in range(burst):
                    n += 1
                    t1 = time.monotonic_ns()
                    sent[n] = t1
                    req = ClockRequest(header=unstamped(), host=host, exchange=n, t1_ns=t1)
                    bus.publish("system/clock_request", req, 0.0)
                    deadline = time.monotonic() + BURST_GAP_S
                    while time.monotonic() < deadline:
                        _take(inbox, host, sent, est)
                        inbox.arrived.wait(max(0.0, deadline - time.monotonic()))
                # the burst's last replies, then its estimate
                deadline = time.monotonic() + 0.2
                while time.monotonic() < deadline and len(est.bursts[-1]) < burst:
                    _take(inbox, host, sent, est)
                    inbox.arrived.wait(0.01)
                e = est.estimate()
                if e is not None:
                    status = ClockStatus(
                        header=unstamped(valid=est.converged), host=host, reference=False,
                        offset_ns=round(e.offset_ns), at_local_ns=e.at_local_ns, rtt_ns=e.rtt_ns,
                        drift_ppm=e.drift_ppm, exchanges=e.exchanges, converged=est.converged,
                    )  # fmt: skip
                    bus.publish("system/clock", status, 0.0)
                    bus.publish("system/status", _status(host, e, False), 0.0)
                    if on_estimate is not None:
                        on_estimate(e)
            _take(inbox, host, sent, est)
            inbox.arrived.wait(min(0.1, max(0.0, next_burst - time.monotonic())))
    finally:
        inbox.undeclare()
    return est


def _take(inbox: object, host: str, sent: dict[int, int], est: OffsetEstimator) -> None:
    for r in inbox.poll():  # type: ignore[attr-defined]
        m = r.msg
        if isinstance(m, ClockReply) and m.host == host and sent.get(m.exchange) == m.t1_ns:
            del sent[m.exchange]
            est.add(Exchange(m.t1_ns, m.t2_ns, m.t3_ns, r.t_recv_mono_ns))


def main(argv: list[str] | None = None) -> int:
    from masc.runtime.shell import EXIT_DEADLINE_S, StopFlag

    ap = argparse.ArgumentParser(prog="masc-clock", description=__doc__.split("\n\n")[0])
    ap.add_argument("--trial-config", default=None, help="(unused: the clock runs for every trial)")
    ap.add_argument("--reference", action="store_true", default=None,
                    help="this host is the time base (default: the sim role's host)")  # fmt: skip
    ap.add_argument("--period-s", type=float, default=PERIOD_S)
    add_bus_args(ap)
    a, _ = ap.parse_known_args(argv)
    host = host_name()
    reference = is_reference() if a.reference is None else a.reference
    stop = StopFlag()
    stop.install(exit_deadline_s=EXIT_DEADLINE_S)
    identity = REFERENCE_IDENTITY if reference else FOLLOWER_PREFIX + host
    args = BusArgs.from_namespace(a).with_identity(identity)  # its certificate, under a lab PKI
    with open_session(args) as session:
        bus = Bus(session, identity, "", args.namespace)
        bus.declare_alive("clock")
        print(f"clock of host {host}: {'reference' if reference else 'follower'}", flush=True)
        try:
            if reference:
                serve_reference(bus, host, stop.event)
            else:

                def say(e: Estimate) -> None:
                    print(f"offset {e.offset_ns / 1e6:.3f} ms rtt {e.rtt_ns / 1e6:.3f} ms "
                          f"drift {e.drift_ppm:.2f} ppm", flush=True)  # fmt: skip

                run_follower(bus, host, stop.event, a.period_s, on_estimate=say)
        finally:
            bus.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
