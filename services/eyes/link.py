"""Link supervision of one eye-tracker source: connect, read, notice loss (an error or silence),
reconnect with a retry period, and record `LinkEvent`s (connecting / connected / disconnected /
reconnected / closed) and the device's state for `eyes/status`."""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass

from schemas.workload import GazeSampleData

from .sources import DeviceLibraryMissing, GazeSource, SourceLost


@dataclass(frozen=True)
class LinkEvent:
    t_s: float
    state: str  # schemas.workload.TrackerLinkState
    detail: str = ""


class TrackerLink:
    """Connects a source, reads it, and reconnects after loss.

    Loss = `read` raising (device error) or no sample for `silence_s` while connected. After a
    loss or a failed connect it retries every `retry_s`. Events are queued for `drain_events`.

    `background`: connect on a thread of its own (a device's connect may block for seconds:
    resolving an LSL stream, a tracker's handshake), so that the caller's loop keeps its rate
    and its heartbeat; the attempt's outcome is taken at the first poll after it ends. The
    default connects inline (deterministic, for in-process runs and tests).
    """

    def __init__(
        self,
        source: GazeSource,
        retry_s: float = 1.0,
        silence_s: float = 1.0,
        background: bool = False,
    ) -> None:
        self.source = source
        self.retry_s = retry_s
        self.silence_s = silence_s
        self.background = background
        self.connected = False
        self.ever_connected = False
        self.reconnects = 0
        self.samples = 0
        self.state = "connecting"
        self.last_error = ""
        self._next_try = -math.inf
        self._last_sample_t: float | None = None
        self._events: list[LinkEvent] = []
        self._announced_connecting = False
        self._opening: threading.Thread | None = None
        self._open_error: BaseException | None = None
        self._arrivals: deque[float] = deque(maxlen=512)

    def event(self, t: float, state: str, detail: str = "") -> None:
        self.state = state
        self._events.append(LinkEvent(t, state, detail[:256]))

    def drain_events(self) -> list[LinkEvent]:
        ev, self._events = self._events, []
        return ev

    def rate_hz(self, now_s: float, window_s: float = 1.0) -> float:
        """Samples received over the last `window_s` (per second)."""
        return sum(1 for a in self._arrivals if now_s - a <= window_s) / window_s

    def _lose(self, now: float, why: str) -> None:
        self.connected = False
        try:
            self.source.close()
        except Exception as exc:  # closing a dead device may fail; the loss is what matters
            why = f"{why}; close: {exc}"
        self.event(now, "disconnected", why)
        self._next_try = now + self.retry_s

    def _try_open(self) -> bool | None:
        """True: connected; False: this attempt failed; None: still connecting (background)."""
        if not self.background:
            try:
                self.source.open()
            except DeviceLibraryMissing:
                raise
            except Exception as exc:  # device absent or refusing: retry later
                self.last_error = str(exc)
                return False
            return True
        if self._opening is None:
            self._open_error = None

            def run() -> None:
                try:
                    self.source.open()
                except BaseException as exc:  # handed to the caller's thread at its next poll
                    self._open_error = exc

            self._opening = threading.Thread(target=run, name="tracker-connect", daemon=True)
            self._opening.start()
            return None
        if self._opening.is_alive():
            return None
        self._opening = None
        err = self._open_error
        if err is None:
            return True
        if isinstance(err, DeviceLibraryMissing):
            raise err
        self.last_error = str(err)
        return False

    def poll(self, now_s: float) -> list[GazeSampleData]:
        if not self.connected:
            if now_s < self._next_try and self._opening is None:
                return []
            if not self._announced_connecting:
                self.event(now_s, "connecting", self.source.device)
                self._announced_connecting = True
            ok = self._try_open()
            if ok is None:
                return []
            if not ok:
                self._next_try = now_s + self.retry_s
                return []
            self.connected = True
            self._last_sample_t = now_s
            if self.ever_connected:
                self.reconnects += 1
                self.event(now_s, "reconnected")
            else:
                self.event(now_s, "connected")
            self.ever_connected = True
        try:
            out = self.source.read(now_s)
        except (SourceLost, ConnectionError, OSError) as exc:
            self._lose(now_s, str(exc) or type(exc).__name__)
            return []
        if out:
            self.samples += len(out)
            self._last_sample_t = now_s
            self._arrivals.extend(now_s for _ in out)
        elif self._last_sample_t is not None and now_s - self._last_sample_t > self.silence_s:
            self._lose(now_s, f"no samples for {self.silence_s:g} s")
        return out

    def close(self, now_s: float) -> None:
        if self.connected:
            self.source.close()
            self.connected = False
        self.event(now_s, "closed")
