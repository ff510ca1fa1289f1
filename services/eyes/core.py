"""Eye-tracker service core: a tracker link's samples out on `eyes/gaze` (30 Hz), the device's
state on `eyes/status` at each link event and every second (pure but for the device I/O, which
lives in the source).

Device state: `connecting` until the first connect, `connected` / `reconnected` while samples
flow, `disconnected` after an error or `TrackerLink.silence_s` without a sample (retried every
`retry_s`), `closed` at the end. `rate_hz` is the measured sample rate over the last second, so a
consumer sees a tracker that delivers too slowly as well as one that stopped.
"""

from __future__ import annotations

from collections import deque

from masc.runtime.core import Core, Inputs, Output
from schemas import TOPICS, MarkerSeen, SyncMarker, unstamped
from schemas.workload import EyeTrackerStatus, GazeSample

from .link import LinkEvent, TrackerLink
from .sources import DeviceLibraryMissing

GAZE = "eyes/gaze"
STATUS = "eyes/status"
MARKER = "sync/marker"
SEEN = "eyes/marker"
STATUS_PERIOD_S = TOPICS[STATUS].period_s


class EyesCore(Core):
    """Publishes a tracker link's samples on `eyes/gaze` and its state on `eyes/status`."""

    name = "eyes"
    period_s = TOPICS[GAZE].period_s  # the rate of its output (topic table)
    #: the sim host's synchronisation markers, echoed into this host's stream with the trial
    #: time they arrived at (a tracker with an event input would get them too)
    inputs = (MARKER,)
    outputs = (GAZE, STATUS, SEEN)

    def __init__(self, link: TrackerLink) -> None:
        self.link = link
        #: recent link events (each also published on `eyes/status`)
        self.recent_events: deque[LinkEvent] = deque(maxlen=64)
        self._next_status = 0.0
        #: the device's library is not installed: said on `eyes/status`, never retried (the
        #: process stays up, so the rest of the trial runs on its fallbacks)
        self.missing: str | None = None

    @property
    def device(self) -> str:
        return self.link.source.device[:32]

    def _status(self, t_s: float, state: str, detail: str = "") -> EyeTrackerStatus:
        return EyeTrackerStatus(
            header=unstamped(valid=self.link.connected), device=self.device,
            state=state, detail=detail, samples=self.link.samples,  # type: ignore[arg-type]
            reconnects=self.link.reconnects, rate_hz=self.link.rate_hz(t_s),
        )  # fmt: skip

    def step(self, t_s: float, inp: Inputs) -> list[Output]:
        samples = []
        if self.missing is None:
            try:
                samples = self.link.poll(t_s)
            except DeviceLibraryMissing as exc:
                self.missing = str(exc)
                self.link.event(t_s, "disconnected", self.missing)
        out: list[Output] = [(GAZE, GazeSample.from_data(s, self.device)) for s in samples]
        for m, t_seen in inp.drain_timed(MARKER):
            if isinstance(m, SyncMarker):
                out.append((SEEN, MarkerSeen(header=unstamped(), label=m.label, t_seen_s=t_seen)))
        events = self.link.drain_events()
        self.recent_events.extend(events)
        out.extend((STATUS, self._status(t_s, ev.state, ev.detail)) for ev in events)
        if events:
            self._next_status = t_s + STATUS_PERIOD_S
        elif t_s >= self._next_status:
            self._next_status = t_s + STATUS_PERIOD_S
            detail = "" if self.link.connected else self.missing or self.link.last_error
            out.append((STATUS, self._status(t_s, self.link.state, detail)))
        return out

    def shutdown(self, t_s: float) -> list[Output]:
        self.link.close(t_s)
        events = self.link.drain_events()
        self.recent_events.extend(events)
        return [(STATUS, self._status(t_s, ev.state, ev.detail)) for ev in events]
