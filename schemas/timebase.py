"""The lab's time base: one reference clock (the sim host's monotonic clock) and each other
host's estimated offset to it (masc/runtime/timebase.py).

An exchange is NTP's: the follower sends a request at t1 (its clock), the reference receives it
at t2 and replies at t3 (the reference's clock), the follower receives the reply at t4. Then
offset = ((t2 - t1) + (t3 - t4)) / 2 (reference minus follower) and round trip
rtt = (t4 - t1) - (t3 - t2); the error of the offset is at most rtt / 2.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from .base import Message

#: a host of the profile (lower case, digits, underscore: it is part of a bus identity)
HostName = Annotated[str, Field(min_length=1, max_length=32, pattern=r"^[a-z0-9_]{1,32}$")]
Ns = Annotated[int, Field(ge=0, le=2**63 - 1)]
#: an offset between two monotonic clocks (either sign, bounded to 100 days)
OffsetNs = Annotated[int, Field(ge=-(10**16), le=10**16)]


class ClockRequest(Message):
    """A follower host's request of one exchange (`t1_ns`: its clock when it sent it)."""

    host: HostName
    exchange: Annotated[int, Field(ge=0, le=2**63 - 1)]
    t1_ns: Ns


class ClockReply(Message):
    """The reference's answer: the request's `t1_ns`, its receipt `t2_ns` and this reply's
    send time `t3_ns` on the reference clock."""

    host: HostName
    exchange: Annotated[int, Field(ge=0, le=2**63 - 1)]
    t1_ns: Ns
    t2_ns: Ns
    t3_ns: Ns


class ClockStatus(Message):
    """A host's clock against the time base, every few seconds (the reference's own too, with
    offset 0): reference time = this host's monotonic time + `offset_ns` (+ drift since
    `at_local_ns`). `rtt_ns` is the round trip of the exchange the offset comes from (its error
    is at most half of it); `drift_ppm` the rate of change of the offset; `converged` once a
    full burst of exchanges was answered."""

    host: HostName
    reference: bool
    offset_ns: OffsetNs
    at_local_ns: Ns
    rtt_ns: Ns
    drift_ppm: Annotated[float, Field(ge=-1e4, le=1e4)]
    exchanges: Annotated[int, Field(ge=0)]
    converged: bool


class SyncMarker(Message):
    """A synchronisation marker (an event of the sim host: a stimulus, a trigger, a test's
    probe) published at a known time on the time base (`header.t_mono_ns`); every host that
    records a stream of its own echoes it into that stream (the eye tracker: `eyes/marker`), so
    the alignment of two hosts' streams can be read off a log."""

    label: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.:-]{1,64}$")]


class MarkerSeen(Message):
    """A marker as another host saw it: `t_seen_s` the trial time (on that host's view of the
    time base) at which the marker reached it."""

    label: Annotated[str, Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.:-]{1,64}$")]
    t_seen_s: Annotated[float, Field(ge=-1e6, le=1e9)]
